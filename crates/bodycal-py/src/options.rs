//! Keyword options: the CLI's flags one to one (same names, same defaults,
//! same units), checked as the CLI checks them. Defaults live in the
//! `#[pyo3(signature)]` of each function (and are tested against
//! `bodycal-rs --help`).

use crate::errors::invalid;
use bodycal_core::analysis::simulate::NoiseLevel;
use bodycal_core::calibrate::{CalibrateOptions, JointFit};
use bodycal_core::export::bvh::BvhUnits;
use bodycal_core::relax::RelaxOptions;
use bodycal_core::take::Units;
use pyo3::prelude::*;

pub fn units(s: &str) -> PyResult<Units> {
    match s {
        "m" | "cm" | "mm" | "in" => Ok(Units::parse(s).expect("known units")),
        _ => Err(invalid(format!("units {s:?}: expected one of 'm', 'cm', 'mm', 'in'"))),
    }
}

pub fn bvh_units(s: &str) -> PyResult<BvhUnits> {
    match s {
        "m" => Ok(BvhUnits::Metres),
        "cm" => Ok(BvhUnits::Centimetres),
        _ => Err(invalid(format!("bvh_units {s:?}: expected 'm' or 'cm'"))),
    }
}

pub fn noise(s: &str) -> PyResult<NoiseLevel> {
    NoiseLevel::parse(s).ok_or_else(|| invalid(format!("noise {s:?}: expected 'clean', 'realistic' or 'hard'")))
}

pub fn threads(n: Option<i64>) -> PyResult<Option<usize>> {
    match n {
        None => Ok(None),
        Some(n) if n >= 1 => Ok(Some(n as usize)),
        Some(n) => Err(invalid(format!("threads must be at least 1, got {n}"))),
    }
}

pub fn count(name: &str, n: i64, min: i64) -> PyResult<usize> {
    if n < min {
        return Err(invalid(format!("{name} must be at least {min}, got {n}")));
    }
    Ok(n as usize)
}

pub fn fps(fps: Option<f64>) -> PyResult<Option<f64>> {
    match fps {
        Some(f) if !(f.is_finite() && f > 0.0) => Err(invalid(format!("fps {f}: expected a positive number"))),
        other => Ok(other),
    }
}

/// The step-1 options (`--up`, `--stride`, `--min-rotation`, `--tpose-frame`,
/// `--no-soft-tissue`, `--joint-fit`).
pub struct Step1 {
    pub up: String,
    pub stride: i64,
    pub min_rotation: f64,
    pub tpose_frame: Option<i64>,
    pub no_soft_tissue: bool,
    pub joint_fit: String,
}

impl Step1 {
    /// True when the frame-selection options keep their defaults (`up` also
    /// orients the glTF character, so it may differ with a given subject).
    pub fn selection_is_default(&self) -> bool {
        self.stride == 1
            && self.min_rotation == 0.0
            && self.tpose_frame.is_none()
            && !self.no_soft_tissue
            && self.joint_fit == "lengths"
    }

    pub fn to_core(&self) -> PyResult<CalibrateOptions> {
        let up = bodycal_core::export::arrays::parse_up(&self.up).map_err(crate::errors::to_py)?;
        if !(self.min_rotation.is_finite() && self.min_rotation >= 0.0) {
            return Err(invalid(format!(
                "min_rotation must be a non-negative number of degrees, got {}",
                self.min_rotation
            )));
        }
        Ok(CalibrateOptions {
            stride: count("stride", self.stride, 1)?,
            min_rotation_deg: self.min_rotation,
            tpose_frame: self.tpose_frame.map(|f| count("tpose_frame", f, 0)).transpose()?,
            up,
            soft_tissue: !self.no_soft_tissue,
            joint_fit: match self.joint_fit.as_str() {
                "lengths" => JointFit::Lengths,
                "squares" => JointFit::Squares,
                other => return Err(invalid(format!("joint_fit {other:?}: expected \"lengths\" or \"squares\""))),
            },
            ..Default::default()
        })
    }
}

/// The relaxation options (`--steps`, `--tolerance` in mm, `--cold-start`,
/// `--solver`, `--spring`, `--anchor`).
pub fn relax(
    steps: i64,
    tolerance: f64,
    cold_start: bool,
    solver: &str,
    spring: f64,
    anchor: f64,
) -> PyResult<RelaxOptions> {
    let solver = match solver {
        "newton" => bodycal_core::relax::Solver::Newton,
        "seed" => bodycal_core::relax::Solver::Seed,
        other => return Err(invalid(format!("solver: expected \"newton\" or \"seed\", got {other:?}"))),
    };
    let ok = |x: f64, zero_ok: bool| x.is_finite() && (x > 0.0 || (zero_ok && x == 0.0));
    if !(ok(tolerance, true) && ok(spring, false) && ok(anchor, true)) {
        return Err(invalid(format!(
            "tolerance, spring and anchor must be positive numbers, got tolerance={tolerance}, spring={spring}, anchor={anchor}"
        )));
    }
    Ok(RelaxOptions {
        steps: count("steps", steps, 0)?,
        tolerance: tolerance * 1e-3,
        warm_start: !cold_start,
        solver,
        spring,
        anchor,
        ..Default::default()
    })
}

/// `--character default|none|PATH.glb` (and `--map`), as the CLI reads them;
/// the glTF's up axis is the input's.
pub fn character(
    character: &str,
    map: Option<std::path::PathBuf>,
    step1: &Step1,
) -> PyResult<bodycal_core::export::character::CharacterOptions> {
    use bodycal_core::export::character::{Character, CharacterOptions};
    let character = match character {
        "default" => Character::Default,
        "none" => Character::None,
        path => {
            let p = std::path::PathBuf::from(path);
            if !p.exists() {
                let e = std::io::Error::from(std::io::ErrorKind::NotFound);
                return Err(crate::errors::to_py(bodycal_core::Error::io(&p, e)));
            }
            Character::File(p)
        }
    };
    let up = bodycal_core::export::arrays::parse_up(&step1.up).map_err(crate::errors::to_py)?;
    Ok(CharacterOptions { character, map, up })
}
