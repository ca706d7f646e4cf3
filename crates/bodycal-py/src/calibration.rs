//! `Calibration`, `Joint` and `calibrate` (step 1, seed eqs. 1-7).

use crate::arrays::{self, small};
use crate::errors::warn;
use crate::options::{self, Step1};
use crate::take::PyTake;
use crate::template::{self, PyTemplate};
use bodycal_core::calibrate::Calibration;
use bodycal_core::error::{spell, Caller};
use bodycal_core::export::calibration_json::subject_json;
use bodycal_core::subject::report::JointReport;
use bodycal_core::subject::JointCal;
use pyo3::prelude::*;
use pyo3::types::PyDict;
use std::path::PathBuf;

/// A calibrated subject: what step 1 found (seed eqs. 1-7) and the rules
/// placed.
///
/// Returned by :func:`bodycal.calibrate` (and as :attr:`Motion.calibration`);
/// pass it to :func:`bodycal.solve` as ``calibration=`` to solve other takes
/// of the same subject. Immutable.
///
/// Attributes
/// ----------
/// template : Template
/// joint_names : list of str
///     The joint axis ``J`` of the position arrays: each segment's proximal
///     joint in template order, the root (``"HumanoidRoot"``) first.
/// segment_names : list of str
///     Segment names in the same order.
/// joints : dict of str to Joint
///     The joints between segments (all but the root), in template order.
/// bone_lengths : dict of str to float
///     Length of every segment (m): proximal joint to the joint of its
///     primary child or to its End Site (seed eq. 7).
/// length_interval95 : dict of str to (float, float) or None
///     Per segment, the stated 95 % interval ``(lo, hi)`` of its bone
///     length (m), or None where none is stated (an End Site, the root, a
///     bone ended by a fixed joint, a take of fewer than four bootstrap
///     blocks, a subject file written before it); ``length_interval95`` of
///     calibration.json.
/// length_from : dict of str to str or None
///     Per segment, where its length came from: ``"data"``, ``"rule"``,
///     ``"prior"``, ``"measured"`` (``bone_lengths`` of
///     :func:`bodycal.calibrate`), ``"end_site"`` or ``"root"``
///     (docs/formats.md); None for
///     a bone of length 0 or a subject file written before it.
/// chain_bone_lengths : list of float
///     The equal bone length of each unsensored chain (m).
/// reference_frame : int
///     The frame that defines the rest T-pose.
/// prior_scale : float
///     The subject's size relative to the template's priors.
/// up : numpy.ndarray, shape (3,)
///     The up axis the calibration used.
/// frames : int
///     Frames of the take it was computed on.
/// fps : float
/// warnings : list of str
///     Joints placed by rules rather than data (also issued as
///     :class:`bodycal.BodycalWarning` by :func:`bodycal.calibrate`).
/// verdict : dict
///     Whether the calibration can be used (docs/verdict.md): ``"overall"``
///     (``"good"``, ``"fair"``, ``"poor"`` or ``"not_determined"``) and per
///     fitted joint under ``"joints"`` its ``"grade"``, ``"reasons"`` and
///     ``"advice"``; the ``verdict`` object of calibration.json.
#[pyclass(frozen, module = "bodycal", name = "Calibration")]
pub struct PyCalibration {
    pub inner: Calibration,
}

/// One joint of a calibration (the proximal joint of ``child_segment``).
///
/// Vectors are in metres, in the sensor frames (``in_parent_sensor`` is the
/// seed's ``c_i``, ``in_child_sensor`` its ``l_j``; for an unsensored chain
/// segment, its own frame with the proximal joint at the origin).
///
/// Attributes
/// ----------
/// name : str
///     H-Anim joint name.
/// parent_segment, child_segment : str
/// kind : {"ball", "hinge", "fixed"}
///     How the relative rotation was classified; chain joints are ``"ball"``.
/// placement : str
///     How the centre was placed (least squares, hinge plane rule, prior, ...).
/// rule : str
///     The rule that placed it, one of ``"data"``, ``"plane_proximal"``,
///     ``"plane_distal"``, ``"plane_both"``, ``"twist_mirror"``,
///     ``"twist_measured"``, ``"twist_prior"``, ``"twist_bounded"``,
///     ``"twist_sensor"``, ``"twist_child"``, ``"hinge_prior"``,
///     ``"fixed_prior"``, ``"fixed_mirror"``, ``"fixed_line"``,
///     ``"fixed_measured"``, ``"fixed_between"``, ``"fixed_extended"``,
///     ``"fixed_anchored"``, ``"chain"`` (``rule`` of calibration.json,
///     docs/formats.md).
/// in_parent_sensor : numpy.ndarray, shape (3,)
/// in_child_sensor : numpy.ndarray, shape (3,)
/// axis : numpy.ndarray, shape (3,), or None
///     Hinge axis (unit) in the parent frame; hinges only.
/// axis_in_child_sensor : numpy.ndarray, shape (3,), or None
/// singular_values : numpy.ndarray, shape (6,), or None
///     Singular values of ``Q`` (seed eq. 6), ascending; joints between two
///     sensored segments only (as the remaining statistics).
/// angles_deg : numpy.ndarray, shape (6,), or None
///     The rms rotation each eigen-direction has seen (degrees).
/// rom_deg, noise_deg, threshold_deg : float or None
///     Range of motion, white rotation noise and the classification threshold
///     (degrees).
/// frames_used : int or None
/// rms_gap_ls : float or None
///     Rms distance between the two sensors' estimates of the centre after
///     step 1 (m).
/// centre_spread : float or None
///     Bootstrap spread of the centre (m), one of the verdict's figures
///     (docs/verdict.md).
/// centre_radius95 : float or None
///     The stated 95 % radius of the centre (m): the bootstrap's 95 % radius
///     with the joint's gap as a bias and what its placement rule leaves
///     open, added in quadrature (``centre_radius95`` of calibration.json,
///     docs/formats.md); None for joints not fitted and in subject files
///     written before it.
#[pyclass(frozen, module = "bodycal", name = "Joint")]
pub struct PyJoint {
    j: JointCal,
    r: JointReport,
    parent_segment: String,
    child_segment: String,
}

fn v3(py: Python<'_>, v: bodycal_core::maths::Vec3) -> Bound<'_, PyAny> {
    small(py, &[v.x, v.y, v.z])
}

#[pymethods]
impl PyJoint {
    #[getter]
    fn name(&self) -> String {
        self.j.name.clone()
    }
    #[getter]
    fn parent_segment(&self) -> String {
        self.parent_segment.clone()
    }
    #[getter]
    fn child_segment(&self) -> String {
        self.child_segment.clone()
    }
    #[getter]
    fn kind(&self) -> &'static str {
        self.j.kind.name()
    }
    #[getter]
    fn placement(&self) -> String {
        self.j.placement.clone()
    }
    #[getter]
    fn rule(&self) -> &'static str {
        use bodycal_core::options::Choice;
        self.j.rule.name()
    }
    #[getter]
    fn in_parent_sensor<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        v3(py, self.j.in_parent)
    }
    #[getter]
    fn in_child_sensor<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        v3(py, self.j.in_child)
    }
    #[getter]
    fn axis<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyAny>> {
        self.j.axis.map(|(a, _)| v3(py, a))
    }
    #[getter]
    fn axis_in_child_sensor<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyAny>> {
        self.j.axis.map(|(_, a)| v3(py, a))
    }
    #[getter]
    fn singular_values<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyAny>> {
        self.r.fit.as_ref().map(|f| small(py, &f.singular_values))
    }
    #[getter]
    fn angles_deg<'py>(&self, py: Python<'py>) -> Option<Bound<'py, PyAny>> {
        self.r.fit.as_ref().map(|f| small(py, &f.angles_deg))
    }
    #[getter]
    fn rom_deg(&self) -> Option<f64> {
        self.r.fit.as_ref().map(|f| f.rom_deg)
    }
    #[getter]
    fn noise_deg(&self) -> Option<f64> {
        self.r.fit.as_ref().map(|f| f.noise_deg)
    }
    #[getter]
    fn threshold_deg(&self) -> Option<f64> {
        self.r.fit.as_ref().map(|f| f.threshold_deg)
    }
    #[getter]
    fn frames_used(&self) -> Option<usize> {
        self.r.fit.as_ref().map(|f| f.frames_used)
    }
    #[getter]
    fn rms_gap_ls(&self) -> Option<f64> {
        self.r.rms_gap_ls
    }
    #[getter]
    fn centre_spread(&self) -> Option<f64> {
        self.r.centre_spread
    }
    #[getter]
    fn centre_radius95(&self) -> Option<f64> {
        self.r.centre_radius95
    }
    fn __repr__(&self) -> String {
        format!(
            "Joint(name={:?}, kind={:?}, parent_segment={:?}, child_segment={:?})",
            self.j.name,
            self.j.kind.name(),
            self.parent_segment,
            self.child_segment
        )
    }
}

#[pymethods]
impl PyCalibration {
    #[getter]
    fn template(&self) -> PyTemplate {
        PyTemplate::new(self.inner.subject.template.clone())
    }
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        bodycal_core::export::arrays::joint_names(&self.inner.subject)
    }
    #[getter]
    fn segment_names(&self) -> Vec<String> {
        self.inner.subject.segments.iter().map(|s| s.name.clone()).collect()
    }
    #[getter]
    fn joints<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        let segs = &self.inner.subject.segments;
        for j in self.inner.subject.joint_list() {
            let pj = PyJoint {
                j: j.clone(),
                r: self.inner.report.joint(j.child).clone(),
                parent_segment: segs[j.parent].name.clone(),
                child_segment: segs[j.child].name.clone(),
            };
            d.set_item(&j.name, Py::new(py, pj)?)?;
        }
        Ok(d)
    }
    #[getter]
    fn bone_lengths<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for s in &self.inner.subject.segments {
            d.set_item(&s.name, s.length)?;
        }
        Ok(d)
    }
    #[getter]
    fn length_interval95<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (k, s) in self.inner.subject.segments.iter().enumerate() {
            d.set_item(&s.name, self.inner.report.bone(k).and_then(|b| b.interval95))?;
        }
        Ok(d)
    }
    #[getter]
    fn length_from<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py);
        for (k, s) in self.inner.subject.segments.iter().enumerate() {
            d.set_item(&s.name, self.inner.report.bone(k).map(|b| b.from.name()))?;
        }
        Ok(d)
    }
    #[getter]
    fn chain_bone_lengths(&self) -> Vec<f64> {
        self.inner.subject.chain_bone_lengths.clone()
    }
    #[getter]
    fn reference_frame(&self) -> usize {
        self.inner.report.reference_frame
    }
    #[getter]
    fn prior_scale(&self) -> f64 {
        self.inner.subject.prior_scale
    }
    #[getter]
    fn up<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        v3(py, self.inner.subject.up)
    }
    #[getter]
    fn frames(&self) -> usize {
        self.inner.report.frames
    }
    #[getter]
    fn fps(&self) -> f64 {
        self.inner.report.fps
    }
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.inner.report.warnings.iter().map(|w| spell(&w.message, Caller::Python)).collect()
    }

    /// Joint centres from the fixed joint vectors of step 1 alone, before
    /// any relaxation.
    ///
    /// For a joint between two sensored segments, the midpoint of the two
    /// sensors' estimates ``p_i + R_i c_i`` and ``p_j + R_j l_j``; for a joint
    /// with one sensored side (the ends of the unsensored chains), that side's
    /// estimate; for the root, its sensor's estimate of the root point.
    ///
    /// Parameters
    /// ----------
    /// take : Take
    ///     Any take holding the template's sensors (columns are matched by
    ///     label).
    /// threads : int, optional
    ///     Worker threads (``--threads``); default: all cores; at most 4 per core.
    ///
    /// Returns
    /// -------
    /// numpy.ndarray, shape (frames, joints, 3)
    ///     World positions (m), joints as :attr:`joint_names`; NaN inside the
    ///     unsensored chains and where a needed sample is missing.
    #[pyo3(signature = (take, *, threads=None))]
    fn fixed_joint_positions<'py>(
        &self,
        py: Python<'py>,
        take: PyRef<'py, PyTake>,
        threads: Option<i64>,
    ) -> PyResult<Bound<'py, PyAny>> {
        let (cal, t) = (&self.inner.subject, &take.inner);
        let data = crate::run(py, options::threads(threads)?, || {
            let bound = bodycal_core::subject::bind::Binding::for_template(&cal.template, t)?;
            let t = bound.apply(t.clone());
            Ok(arrays::vec3s(&bodycal_core::export::arrays::fixed_joint_positions(cal, &t)))
        })?;
        arrays::output(py, &[t.frames, cal.segments.len(), 3], data)
    }

    /// Writes the subject file (the same JSON as ``bodycal-rs calibrate
    /// --out``), atomically.
    ///
    /// Parameters
    /// ----------
    /// path : str or os.PathLike
    fn to_json(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        let cal = &self.inner;
        crate::run(py, None, || {
            cal.subject.check_finite()?;
            write_json(&subject_json(cal), &path)
        })
    }

    #[getter]
    fn verdict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        arrays::json_to_py(py, &bodycal_core::export::calibration_json::verdict_json(&self.inner.verdict()))
    }

    /// The subject file's content (see :meth:`to_json`) as a dict.
    ///
    /// Returns
    /// -------
    /// dict
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        arrays::json_to_py(py, &subject_json(&self.inner))
    }

    fn __repr__(slf: &Bound<'_, Self>) -> PyResult<String> {
        crate::display(slf, "calibration_repr")
    }

    fn _repr_html_(slf: &Bound<'_, Self>) -> PyResult<String> {
        crate::display(slf, "calibration_html")
    }
}

/// A subject calibrated before, from its file: ``bodycal-rs calibrate
/// --out SUBJECT.json``, :meth:`Calibration.to_json`, or a solve's
/// ``calibration.json`` (docs/formats.md).
///
/// The same object :func:`bodycal.calibrate` returns: pass it to
/// :func:`bodycal.solve` as ``calibration=`` (exactly ``subject=PATH``) or
/// to :class:`bodycal.Session`.
///
/// Parameters
/// ----------
/// path : str or os.PathLike
///
/// Returns
/// -------
/// Calibration
///
/// Raises
/// ------
/// FileNotFoundError
///     (as :class:`bodycal.MissingFileError`) when the file does not exist.
/// bodycal.InvalidInputError
///     When it is not a subject file; the message names the file.
#[pyfunction]
pub fn load_subject(py: Python<'_>, path: PathBuf) -> PyResult<PyCalibration> {
    let (subject, report) = crate::run(py, None, || bodycal_core::subject::file::read(&path))?;
    Ok(PyCalibration { inner: Calibration { subject, report } })
}

/// Pretty JSON written atomically, creating the parent directory (as the CLI).
pub fn write_json(v: &serde_json::Value, path: &std::path::Path) -> bodycal_core::Result<()> {
    let text = serde_json::to_string_pretty(v).map_err(|e| bodycal_core::Error::Internal(e.to_string()))?;
    if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).map_err(|e| bodycal_core::Error::io(dir, e))?;
    }
    bodycal_core::io::fs::write_atomic(path, text.as_bytes())
}

pub fn warn_calibration(py: Python<'_>, warnings: &[bodycal_core::error::Warning]) -> PyResult<()> {
    for w in warnings {
        warn(py, w)?;
    }
    Ok(())
}

/// Step 1 (seed eqs. 1-7): the subject's joint vectors, joint kinds, bone
/// lengths and rest pose from a take.
///
/// For every joint between two sensored segments the normal equations of
/// eq. (6) are summed over all frames where both sensors are present and
/// solved through the SVD of ``Q``; hinge axes and fixed joints are
/// detected from its singular values and placed by the documented rules
/// (docs/method.md). Same options as
/// ``bodycal-rs calibrate``.
///
/// Parameters
/// ----------
/// take : Take
/// template : Template or str or os.PathLike, optional
///     ``--template``: a Template, a TOML file, or TOML text; default: the
///     built-in 17-sensor template.
/// up : {"auto", "+y", "-y", "+x", "-x", "+z", "-z"}, default "auto"
///     ``--up``: which axis of the input points up; ``"auto"`` finds the
///     axis along which the upper sensors (head, chest) sit above the lower
///     ones (feet, pelvis) in most frames (+y when the take does not tell).
///     An explicit axis the take disagrees with raises
///     :class:`bodycal.InvalidInputError` (see ``accept``).
/// accept : list of {"units", "up"}, optional
///     ``--accept``: checks to override: ``"units"`` (a body spanning less
///     than 0.5 m or more than 3 m), ``"up"`` (an explicit ``up`` the take
///     disagrees with).
/// threads : int, optional
///     ``--threads``: worker threads; default: all cores; at most 4 per core
///     (``RAYON_NUM_THREADS`` is respected).
/// stride : int, default 1
///     ``--stride``: step 1 uses every N-th frame; 1 = all frames.
/// min_rotation : float, default 0.0
///     ``--min-rotation``: step 1 skips frames whose relative rotation at a
///     joint moved less than this (degrees) since the last frame used;
///     0 = off.
/// tpose_frame : int, optional
///     ``--tpose-frame``: the frame whose pose defines the rest T-pose;
///     default: the frame closest to a T-pose.
/// no_soft_tissue : bool, default False
///     ``--no-soft-tissue``: take every sensor as rigid on its bone (no
///     soft-tissue refit of step 1). The refit is kept only when it closes
///     the gaps without opening another joint's; a leaf joint cannot tell a
///     sliding sensor from a shifted centre, so for a three-segment arm this
///     is the safer choice.
/// joint_fit : {"lengths", "squares"}, default "lengths"
///     ``--joint-fit``: what step 1's joint fit minimises over the frames:
///     the joint gaps' lengths (robust to sensors sliding on the skin in
///     extreme postures; used when no soft-tissue model is kept, since kept
///     models are refitted by least squares) or their squares throughout
///     (the seed's eq. (6)).
/// offsets : {"auto", "on", "off"}, default "auto"
///     ``--offsets``: whether step 1 first fits each joint a slow offset of
///     its sensors (a tracker's drift, smooth over 2 s) and takes it out of
///     the positions: ``"auto"`` unless the take is optical (a C3D's
///     marker clusters, a column map with ``drift = false``, an NPZ or a
///     take CSV marked ``drift_free``: optical positions do not drift),
///     ``"on"`` always,
///     ``"off"`` never (the positions as recorded).
/// bone_lengths : dict of str to float, optional
///     ``--bone-lengths``: bone lengths measured on the subject (m), by
///     segment (``{"l_forearm": 0.252}``: the bone from the segment's
///     proximal joint to its distal joint, elbow to wrist), for bones the
///     take cannot measure: a hand that only twists (holding a prop) or is
///     held still has its wrist put at this length from the elbow instead of
///     the prior's, and a hip, a shoulder or a sternoclavicular joint held
///     still goes at it from the knee, the elbow or the shoulder
///     (:attr:`Calibration.length_from` ``"measured"``, its interval the
///     length +- 10 mm); a bone the take measures keeps the take's length,
///     and a warning names a measurement more than 20 mm from it; one with a
///     joint placed otherwise (a knee held bent, at its prior) keeps that
///     placement, with a warning. An unknown segment raises
///     :class:`bodycal.InvalidInputError`.
/// start, end : int or float or str, optional
///     ``--start``/``--end``: calibrate on the frames ``start <= frame <
///     end`` only (an int a frame, a float seconds on :attr:`Take.time`, a
///     str as the CLI's ``"2.5s"``), as in :func:`bodycal.solve`.
/// progress : bool or callable, optional
///     As in :func:`bodycal.solve` (step 1 is one stage).
///
/// Returns
/// -------
/// Calibration
///
/// Raises
/// ------
/// bodycal.InvalidTakeError
///     The take lacks a sensor of the template, has an unknown label, a
///     sensor missing in every frame, or too few frames for a joint.
/// bodycal.InvalidInputError
///     An option out of range.
///
/// Warns
/// -----
/// bodycal.BodycalWarning
///     Joints placed by rules rather than data (fixed joints, ...).
///
/// Notes
/// -----
/// The work runs with the GIL released; results are bitwise the same for
/// any ``threads``.
#[pyfunction]
#[pyo3(signature = (take, template=None, *, up="auto", accept=None, threads=None, stride=1, min_rotation=0.0, tpose_frame=None, no_soft_tissue=false, joint_fit="lengths", offsets="auto", bone_lengths=None, start=None, end=None, progress=None))]
#[allow(clippy::too_many_arguments)]
pub fn calibrate(
    py: Python<'_>,
    take: PyRef<'_, PyTake>,
    template: Option<&Bound<'_, PyAny>>,
    up: &str,
    accept: Option<Vec<String>>,
    threads: Option<i64>,
    stride: i64,
    min_rotation: f64,
    tpose_frame: Option<i64>,
    no_soft_tissue: bool,
    joint_fit: &str,
    offsets: &str,
    bone_lengths: Option<std::collections::BTreeMap<String, f64>>,
    start: Option<&Bound<'_, PyAny>>,
    end: Option<&Bound<'_, PyAny>>,
    progress: Option<&Bound<'_, PyAny>>,
) -> PyResult<PyCalibration> {
    let range = options::frame_range(start, end)?;
    let progress = crate::progress::resolve(py, progress)?;
    let template = template::resolve(template)?;
    let step1 = Step1 {
        up: up.to_string(),
        stride,
        min_rotation,
        tpose_frame,
        no_soft_tissue,
        joint_fit: joint_fit.to_string(),
        offsets: offsets.to_string(),
        bone_lengths: bone_lengths.unwrap_or_default(),
    };
    let mut opts = step1.to_core()?;
    let selected;
    let t = if range.is_all() {
        &take.inner
    } else {
        selected = take.inner.clone().select(&range).map_err(crate::errors::to_py)?;
        &selected
    };
    opts.up = options::check_take(t, &template, take.units, up, &options::accept(accept)?)?;
    let cal = crate::run_watched(py, options::threads(threads)?, progress.as_ref(), |p| {
        // step 1 as one stage (as `solve` reports it)
        p.begin("step 1: joint vectors", t.frames as u64);
        let cal = bodycal_core::calibrate::calibrate(t, &template, &opts)?;
        p.advance(t.frames as u64);
        p.end();
        Ok(cal)
    })?;
    warn_calibration(py, &cal.report.warnings)?;
    Ok(PyCalibration { inner: cal })
}

/// Seed eq. (6) alone for sensor pairs (private: for the benchmark beside a
/// numpy implementation). Returns, per `(parent column, child column)` pair,
/// `(l_j, c_i, singular values of Q ascending)`: the full least-squares
/// solution over all frames where both sensors are present.
#[pyfunction]
#[pyo3(signature = (take, pairs, *, threads=None))]
#[allow(clippy::type_complexity)]
pub fn _eq6<'py>(
    py: Python<'py>,
    take: PyRef<'py, PyTake>,
    pairs: Vec<(usize, usize)>,
    threads: Option<i64>,
) -> PyResult<Vec<(Bound<'py, PyAny>, Bound<'py, PyAny>, Bound<'py, PyAny>)>> {
    use bodycal_core::calibrate::lstsq::{accumulate, split, FrameSelection, Spectrum};
    let t = &take.inner;
    if let Some(&(i, j)) = pairs.iter().find(|&&(i, j)| i >= t.n_sensors() || j >= t.n_sensors()) {
        return Err(crate::errors::invalid(format!("pair ({i}, {j}): the take has {} sensors", t.n_sensors())));
    }
    let sel = FrameSelection { stride: 1, ..Default::default() };
    let solved = crate::run(py, options::threads(threads)?, || {
        Ok(accumulate(t, &pairs, &sel)
            .iter()
            .map(|ne| {
                let sp = Spectrum::of(ne);
                let (l, c) = split(&sp.solve(&ne.rhs(), 0));
                (l, c, sp.singular_values())
            })
            .collect::<Vec<_>>())
    })?;
    Ok(solved.into_iter().map(|(l, c, s)| (v3(py, l), v3(py, c), small(py, &s))).collect())
}
