//! Keyword options: the CLI's flags one to one (same names, same defaults,
//! same units). Values with a fixed set of spellings parse with the core's
//! `FromStr` (`bodycal_core::options`), and the core's `validate` checks the
//! ranges, so a keyword is refused exactly where its flag is. Defaults live
//! in the `#[pyo3(signature)]` of each function (and are tested against
//! `bodycal-rs --help`). Errors name the keyword (`stride=`).

use crate::errors::to_py;
use bodycal_core::calibrate::CalibrateOptions;
use bodycal_core::options::{Choice, Up};
use bodycal_core::relax::RelaxOptions;
use bodycal_core::Error;
use pyo3::prelude::*;

/// A value of an option with a fixed set of spellings (`solver="newton"`).
pub fn choice<T: Choice>(s: &str) -> PyResult<T> {
    T::parse(s).map_err(to_py)
}

/// `threads=`: `None` for all cores; at most
/// [`bodycal_core::options::max_threads`].
pub fn threads(n: Option<i64>) -> PyResult<Option<usize>> {
    n.map(|n| count("threads", n, 1).and_then(|n| bodycal_core::options::check_threads(n).map_err(to_py))).transpose()
}

/// An integer option at least `min`.
pub fn count(name: &str, n: i64, min: i64) -> PyResult<usize> {
    if n < min {
        return Err(to_py(Error::option(name, format!("{n}: expected an integer of at least {min}"))));
    }
    usize::try_from(n).map_err(|_| to_py(Error::option(name, format!("{n} is too large"))))
}

/// `fps=`, checked as the reader checks `--fps`.
pub fn fps(fps: Option<f64>) -> PyResult<Option<f64>> {
    let read = bodycal_core::io::ReadOptions { fps, ..Default::default() };
    read.validate().map_err(to_py)?;
    Ok(fps)
}

/// `accept=`: the checks before calibrating to override (`"units"`, `"up"`).
pub fn accept(names: Option<Vec<String>>) -> PyResult<Vec<bodycal_core::options::Accept>> {
    bodycal_core::calibrate::checks::parse_accept(&names.unwrap_or_default()).map_err(to_py)
}

/// The checks before calibrating (units, then the up axis: `auto` found in
/// the take, an explicit axis checked against it); the axis to use.
pub fn check_take(
    take: &bodycal_core::take::Take,
    template: &bodycal_core::subject::template::Template,
    units: bodycal_core::take::Units,
    up: &str,
    accept: &[bodycal_core::options::Accept],
) -> PyResult<bodycal_core::maths::Vec3> {
    let up = choice::<Up>(up)?;
    bodycal_core::calibrate::checks::before_calibration(take, template, units, up, accept)
        .map(|u| u.vector())
        .map_err(to_py)
}

/// The step-1 options (`--up`, `--stride`, `--min-rotation`, `--tpose-frame`,
/// `--no-soft-tissue`, `--joint-fit`, `--offsets`, `--bone-lengths`).
pub struct Step1 {
    pub up: String,
    pub stride: i64,
    pub min_rotation: f64,
    pub tpose_frame: Option<i64>,
    pub no_soft_tissue: bool,
    pub joint_fit: String,
    pub offsets: String,
    /// Segment name -> metres (sorted by name, so that the first bad entry
    /// named is the same whatever the dict's order).
    pub bone_lengths: std::collections::BTreeMap<String, f64>,
}

impl Step1 {
    /// The up axis.
    pub fn up(&self) -> PyResult<Up> {
        choice(&self.up)
    }

    /// True when the up axis is left to the take (`"auto"`).
    pub fn up_is_auto(&self) -> PyResult<bool> {
        Ok(self.up()? == Up::Auto)
    }

    /// The core's options, checked by the core.
    pub fn to_core(&self) -> PyResult<CalibrateOptions> {
        let opts = CalibrateOptions {
            stride: count("stride", self.stride, 1)?,
            min_rotation_deg: self.min_rotation,
            tpose_frame: self.tpose_frame.map(|f| count("tpose_frame", f, 0)).transpose()?,
            up: self.up()?.vector(),
            soft_tissue: !self.no_soft_tissue,
            joint_fit: choice(&self.joint_fit)?,
            offsets: choice(&self.offsets)?,
            bone_lengths: self.bone_lengths.iter().map(|(k, v)| (k.clone(), *v)).collect(),
            ..Default::default()
        };
        opts.validate().map_err(to_py)?;
        Ok(opts)
    }

    /// True when the frame-selection options keep the core's defaults
    /// (`up` also orients the glTF character, so it may differ with a given
    /// subject).
    pub fn selection_is_default(&self) -> PyResult<bool> {
        let (s, d) = (self.to_core()?, CalibrateOptions::default());
        Ok(s.stride == d.stride
            && s.min_rotation_deg == d.min_rotation_deg
            && s.tpose_frame.is_none()
            && s.soft_tissue == d.soft_tissue
            && s.joint_fit == d.joint_fit
            && s.offsets == d.offsets
            && s.bone_lengths.is_empty())
    }
}

/// The relaxation options (`--steps`, `--tolerance-mm`, `--cold-start`,
/// `--solver`, `--spring`, `--anchor`), checked by the core.
pub fn relax(
    steps: i64,
    tolerance_mm: f64,
    cold_start: bool,
    solver: &str,
    spring: f64,
    anchor: f64,
) -> PyResult<RelaxOptions> {
    let opts = RelaxOptions {
        steps: count("steps", steps, 0)?,
        tolerance: tolerance_mm * 1e-3,
        warm_start: !cold_start,
        solver: choice(solver)?,
        spring,
        anchor,
        ..Default::default()
    };
    opts.validate().map_err(to_py)?;
    Ok(opts)
}

/// `--character default|none|PATH.glb` (and `--map`), as the CLI reads them;
/// the glTF's up axis is the input's.
pub fn character(
    character: &str,
    map: Option<std::path::PathBuf>,
    step1: &Step1,
) -> PyResult<bodycal_core::export::character::CharacterOptions> {
    use bodycal_core::export::character::{Character, CharacterOptions};
    let character: Character = character.parse().map_err(to_py)?;
    if let Character::File(p) = &character {
        if !p.exists() {
            let e = std::io::Error::from(std::io::ErrorKind::NotFound);
            return Err(to_py(Error::io(p, e)));
        }
    }
    Ok(CharacterOptions { character, map, up: step1.up()?.vector() })
}

/// `start=`/`end=` (`--start`/`--end`): an int is a frame, a float seconds
/// on the take's time axis, a str as the CLI spells it (`"2.5s"`).
pub fn frame_range(
    start: Option<&Bound<'_, PyAny>>,
    end: Option<&Bound<'_, PyAny>>,
) -> PyResult<bodycal_core::options::FrameRange> {
    Ok(bodycal_core::options::FrameRange { start: frame_bound("start", start)?, end: frame_bound("end", end)? })
}

fn frame_bound(name: &str, v: Option<&Bound<'_, PyAny>>) -> PyResult<Option<bodycal_core::options::FrameBound>> {
    use bodycal_core::options::FrameBound;
    let Some(v) = v.filter(|v| !v.is_none()) else { return Ok(None) };
    let kind = || {
        to_py(Error::option(
            name,
            format!(
                "{}: expected a frame number (int), a time in seconds (float) or a str such as \"2.5s\"",
                v.repr().map(|r| r.to_string()).unwrap_or_default()
            ),
        ))
    };
    if v.is_instance_of::<pyo3::types::PyBool>() {
        return Err(kind());
    }
    if v.is_instance_of::<pyo3::types::PyString>() {
        let s: String = v.extract()?;
        return FrameBound::parse_for(name, &s).map(Some).map_err(to_py);
    }
    // numpy integers and floats too (`__index__`, `__float__`)
    if let Ok(n) = v.extract::<i64>() {
        if v.is_instance_of::<pyo3::types::PyFloat>() {
            // a float that happens to be whole is still seconds
        } else {
            return match usize::try_from(n) {
                Ok(f) => Ok(Some(FrameBound::Frame(f))),
                Err(_) => Err(to_py(Error::option(name, format!("{n}: expected a frame number of at least 0")))),
            };
        }
    }
    let x: f64 = v.extract().map_err(|_| kind())?;
    FrameBound::seconds(name, x).map(Some).map_err(to_py)
}
