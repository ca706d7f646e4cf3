//! `bodycal.landmarks`: functional joint centres against the anatomical
//! landmarks of a C3D recording (`bodycal_core::analysis::landmarks`; the CLI's
//! `bodycal-rs landmarks`), as a dict of plain values and small arrays.

use crate::errors::invalid;
use crate::options;
use bodycal_core::analysis::landmarks::{check_file, AxisSource, CheckOptions, FileCheck, Interval, LandmarkPair};
use bodycal_core::io::ReadOptions;
use bodycal_core::maths::Vec3;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use std::path::PathBuf;

fn interval<'py>(py: Python<'py>, i: &Interval) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("median", i.median)?;
    d.set_item("lo", i.lo)?;
    d.set_item("hi", i.hi)?;
    Ok(d)
}

fn v3<'py>(py: Python<'py>, v: Vec3) -> Bound<'py, PyAny> {
    crate::arrays::small(py, &[v.x, v.y, v.z])
}

/// `joints=`: a list of `"JOINT=A,B"` / `"JOINT=A"`, or a dict of joint
/// name to its landmarks (`"A"`, `"A,B"` or a sequence of one or two names).
fn joint_specs(joints: &Bound<'_, PyAny>) -> PyResult<Vec<String>> {
    use pyo3::types::PyString;
    let bad = |what: String| invalid(format!("joints: {what}"));
    if joints.is_instance_of::<PyString>() {
        return Err(bad("expected a list of \"JOINT=A,B\" or a dict {joint: (A, B)}, got a single str".into()));
    }
    if let Ok(d) = joints.cast::<PyDict>() {
        let mut out = Vec::new();
        for (k, v) in d.iter() {
            let joint: String = k.extract().map_err(|_| {
                bad(format!(
                    "the key {} is not a joint name (str)",
                    k.repr().map(|r| r.to_string()).unwrap_or_default()
                ))
            })?;
            let names: Vec<String> = if v.is_instance_of::<PyString>() {
                vec![v.extract()?]
            } else {
                v.extract().map_err(|_| {
                    bad(format!(
                        "{joint:?}: expected a landmark name or a sequence of one or two names, got {}",
                        v.repr().map(|r| r.to_string()).unwrap_or_default()
                    ))
                })?
            };
            out.push(format!("{joint}={}", names.join(",")));
        }
        return Ok(out);
    }
    joints.extract().map_err(|_| bad("expected a list of \"JOINT=A,B\" strings or a dict {joint: (A, B)}".into()))
}

/// Functional joint centres against anatomical landmarks of a C3D
/// recording (``bodycal-rs landmarks``, docs/recordings.md).
///
/// Three fits are compared: bodycal's default, the same without the
/// soft-tissue refit, and the seed's plain eq. (6). Per frame the
/// functional centre (the midpoint of the two sides' predictions) is
/// compared with the midpoint of two landmark markers (``"JOINT=A,B"``) or
/// one marker (``"JOINT=A"``); medians over frames with 95 % block-bootstrap
/// intervals (one-second blocks, each replicate recalibrated).
///
/// Parameters
/// ----------
/// path : str or os.PathLike
///     The C3D recording: the template's marker clusters and the landmarks.
/// template : Template or str or os.PathLike
///     Skeleton template whose marker clusters are the sensors.
/// joints : list of str, or dict
///     ``"JOINT=A,B"`` or ``"JOINT=A"`` per joint (``--joint``), or a dict
///     of joint name to its landmark marker(s): ``{"r_elbow":
///     ("LateralEpicondyleR", "MedialEpicondyleR"), "r_wrist": "RadialStyloidR"}``.
///     A landmark the file lacks raises with the file's marker names.
/// landmarks_from : str or os.PathLike, optional
///     ``--landmarks-from``: another trial with the same clusters to take
///     the landmarks from that ``path`` lacks (each as the point fixed in the
///     cluster where it moves least there, at most 2 mm rms).
/// units, up, accept, fps
///     As in :func:`bodycal.read_take` and :func:`bodycal.calibrate`.
/// replicates : int, default 200
///     Bootstrap replicates; 0 = no intervals (``lo``/``hi`` are NaN).
/// threads : int, optional
///     Worker threads (default: all cores; at most 4 per core).
///
/// Returns
/// -------
/// dict
///     ``checks``: one dict per fit and joint (``fit``, ``joint``,
///     ``landmarks``, ``kind``, ``frames``, ``axis_source``, ``rms_gap``,
///     the intervals ``distance``, ``from_axis``, ``along_axis``,
///     ``axis_angle_deg`` and ``components`` (three), each a dict of
///     ``median``, ``lo``, ``hi``, and the arrays ``in_parent_sensor``,
///     ``in_child_sensor``, ``axis``); ``spreads`` (each landmark's scatter
///     in the segment frames); ``carried`` (landmarks taken from
///     ``landmarks_from``); ``replicates``, ``failed_replicates``, and
///     ``markdown`` (the CLI's tables). Lengths in metres.
///
/// Raises
/// ------
/// bodycal.InvalidInputError
///     A malformed joint spec, a joint the template lacks, a landmark in
///     neither file, a file without markers.
///
/// Warns
/// -----
/// bodycal.BodycalWarning
///     What reading the recording found (for example a cluster with too few
///     markers in some frames), as ``bodycal-rs landmarks`` prints it.
#[pyfunction]
#[pyo3(signature = (path, template, joints, *, landmarks_from=None, units="m", up="auto", accept=None, fps=None, replicates=200, threads=None))]
#[allow(clippy::too_many_arguments)]
pub fn landmarks<'py>(
    py: Python<'py>,
    path: PathBuf,
    template: &Bound<'py, PyAny>,
    joints: &Bound<'py, PyAny>,
    landmarks_from: Option<PathBuf>,
    units: &str,
    up: &str,
    accept: Option<Vec<String>>,
    fps: Option<f64>,
    replicates: i64,
    threads: Option<i64>,
) -> PyResult<Bound<'py, PyDict>> {
    let template = crate::template::resolve(Some(template))?;
    let joints = joint_specs(joints)?;
    if joints.is_empty() {
        return Err(invalid("joints: at least one \"JOINT=A,B\" or \"JOINT=A\" is needed"));
    }
    let pairs = joints
        .iter()
        .map(|j| LandmarkPair::parse(j).map_err(|e| invalid(format!("joints: {e}"))))
        .collect::<PyResult<Vec<_>>>()?;
    let read = ReadOptions {
        units: options::choice::<bodycal_core::take::Units>(units)?,
        fps: options::fps(fps)?,
        ..Default::default()
    };
    // the checks before calibrating: the recording's size and its up axis
    let (take, info) = crate::run(py, None, || bodycal_core::io::read_recording(&path, &read, &template, None))?;
    let up = options::check_take(&take, &template, info.units, up, &options::accept(accept)?)?;
    let replicates = options::count("replicates", replicates, 0)?;
    let base = bodycal_core::calibrate::CalibrateOptions { up, ..Default::default() };
    let FileCheck { report, carried, warnings } = crate::run(py, options::threads(threads)?, || {
        let opts = CheckOptions { replicates, ..Default::default() };
        check_file(&path, landmarks_from.as_deref(), &read, None, &template, &pairs, &base, &opts)
    })?;
    // the recording's reading warnings, as the CLI prints them
    for w in &warnings {
        crate::errors::warn(py, w)?;
    }
    let checks = PyList::empty(py);
    for c in &report.checks {
        let d = PyDict::new(py);
        d.set_item("fit", &c.fit)?;
        d.set_item("joint", &c.joint)?;
        d.set_item("landmarks", (c.landmarks.a.clone(), c.landmarks.b.clone()))?;
        d.set_item("kind", c.kind.name())?;
        d.set_item("frames", c.frames)?;
        d.set_item("distance", interval(py, &c.distance)?)?;
        d.set_item("from_axis", interval(py, &c.from_axis)?)?;
        d.set_item("along_axis", interval(py, &c.along_axis)?)?;
        d.set_item("axis_angle_deg", interval(py, &c.axis_angle_deg)?)?;
        let comps = c.components.iter().map(|i| interval(py, i)).collect::<PyResult<Vec<_>>>()?;
        d.set_item("components", comps)?;
        let source = match c.axis_source {
            AxisSource::Hinge => "hinge",
            AxisSource::LeastDetermined => "least-determined",
        };
        d.set_item("axis_source", source)?;
        d.set_item("rms_gap", c.rms_gap)?;
        d.set_item("in_parent_sensor", v3(py, c.in_parent))?;
        d.set_item("in_child_sensor", v3(py, c.in_child))?;
        d.set_item("axis", v3(py, c.axis))?;
        checks.append(d)?;
    }
    let spreads = PyList::empty(py);
    for s in &report.spreads {
        let d = PyDict::new(py);
        d.set_item("landmark", &s.landmark)?;
        d.set_item("segment", &s.segment)?;
        d.set_item("frames", s.frames)?;
        d.set_item("rms", s.rms)?;
        d.set_item("p95", s.p95)?;
        spreads.append(d)?;
    }
    let carried_list = PyList::empty(py);
    for c in &carried {
        let d = PyDict::new(py);
        d.set_item("landmark", &c.landmark)?;
        d.set_item("segment", &c.segment)?;
        d.set_item("frames", c.frames)?;
        d.set_item("scatter", c.scatter)?;
        d.set_item("shape_difference", c.shape_difference)?;
        carried_list.append(d)?;
    }
    let out = PyDict::new(py);
    out.set_item("checks", checks)?;
    out.set_item("spreads", spreads)?;
    out.set_item("carried", carried_list)?;
    out.set_item("replicates", report.replicates)?;
    out.set_item("failed_replicates", report.failed_replicates)?;
    out.set_item("markdown", report.markdown())?;
    Ok(out)
}
