//! `Motion` (a solved take) and `solve` (steps 1-3).

use crate::arrays::{self, cached, Cached};
use crate::calibration::{warn_calibration, write_json, PyCalibration};
use crate::errors::{invalid, warn_not_converged};
use crate::options::{self, Step1};
use crate::take::PyTake;
use crate::template;
use bodycal_core::calibrate::Calibration;
use bodycal_core::export::arrays as export;
use bodycal_core::export::calibration_json::calibration_json;
use bodycal_core::export::report::ReportOptions;
use bodycal_core::export::ExportOptions;
use bodycal_core::solve::{self as pipeline, Solution, SolveOptions};
use pyo3::prelude::*;
use std::path::PathBuf;

/// A solved take: the calibrated skeleton's motion with fixed bone lengths
/// (steps 1-3).
///
/// Returned by :func:`bodycal.solve`. Array attributes are float64 (steps
/// int64); each access returns a new writable copy of the array the motion
/// keeps (changing it changes nothing of the motion; bind it once,
/// ``jp = motion.joint_positions``, rather than indexing the attribute in a
/// loop); the joint axis ``J`` is
/// :attr:`joint_names` (each segment's proximal joint in template order, the
/// root first). Immutable.
///
/// Attributes
/// ----------
/// joint_names : list of str
///     H-Anim joint names, ``J`` of them.
/// joint_positions : numpy.ndarray, shape (frames, J, 3)
///     World joint centres of the joined skeleton (m): each segment's
///     proximal joint, the root point for the root; what forward kinematics
///     of the written BVH gives.
/// local_rotations : numpy.ndarray, shape (frames, J, 4)
///     BVH local rotation of each joint as a unit quaternion ``(w, x, y, z)``:
///     the change from the T-pose rest pose relative to the parent joint
///     (world for the root), ``parent⁻¹ · own``; the BVH's ZXY Euler
///     channels are this rotation. Signs are continuous over frames (the
///     first frame has ``w >= 0``).
/// root_translation : numpy.ndarray, shape (frames, 3)
///     The root point in world axes (m), the BVH's position channels.
/// gaps : numpy.ndarray, shape (frames, J)
///     Gap at each joint of the relaxed bones before the final joining (m),
///     0 for the root; its rms over frames is ``rms_gap_relaxed``.
/// time : numpy.ndarray, shape (frames,)
///     The time of each frame (s), the take's :attr:`Take.time` (with
///     ``start=``, from the range's first frame).
/// steps : numpy.ndarray of int64, shape (frames,)
///     Relaxation steps of the sensored skeleton per frame.
/// chain_steps : numpy.ndarray of int64, shape (frames,)
///     Relaxation steps of the unsensored chains per frame.
/// frames : int
/// fps : float
/// calibration : Calibration
///     The subject (step 1).
/// verdict : dict
///     Whether the calibration can be used for this take (docs/verdict.md):
///     the ``verdict`` object of calibration.json; with ``calibration=``, the
///     gaps graded are this take's.
/// end_errors : dict
///     The seed's Fig. 5c and 5e: for ``"joined_without_relaxation"`` and
///     ``"relaxed_and_joined"``, per leaf segment ``{"mean": m, "max": m}``
///     between its End Site and its sensor, and the overall ``"mean"``.
#[pyclass(frozen, module = "bodycal", name = "Motion")]
pub struct PyMotion {
    sol: Solution,
    export: ExportOptions,
    calibration: Py<PyCalibration>,
    joint_positions: Cached,
    local_rotations: Cached,
    root_translation: Cached,
    gaps: Cached,
    steps: Cached,
    chain_steps: Cached,
    time: Cached,
    /// The take's time axis: frame `f` is at `start_time + (first_frame + f) / fps`.
    start_time: f64,
    first_frame: usize,
}

impl PyMotion {
    fn width(&self) -> usize {
        self.sol.segments()
    }
}

fn int_array<'py>(py: Python<'py>, v: Vec<u32>) -> PyResult<Bound<'py, PyAny>> {
    let v: Vec<i64> = v.into_iter().map(i64::from).collect();
    let a = numpy::IntoPyArray::into_pyarray(v, py).into_any();
    arrays::readonly(&a)?;
    Ok(a)
}

#[pymethods]
impl PyMotion {
    #[getter]
    fn joint_names(&self) -> Vec<String> {
        export::joint_names(&self.sol.subject)
    }
    #[getter]
    fn frames(&self) -> usize {
        self.sol.frames
    }
    #[getter]
    fn fps(&self) -> f64 {
        self.sol.fps
    }
    #[getter]
    fn calibration(&self, py: Python<'_>) -> Py<PyCalibration> {
        self.calibration.clone_ref(py)
    }
    #[getter]
    fn time<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let (t0, first, fps, n) = (self.start_time, self.first_frame, self.sol.fps, self.sol.frames);
        cached(py, &self.time, || arrays::output(py, &[n], (0..n).map(|f| t0 + (first + f) as f64 / fps).collect()))
    }
    /// Per joint (:attr:`joint_names`), the rms over frames of the relaxed
    /// gap (m; ``None`` for the root), as the report's joint table.
    #[getter]
    fn rms_gaps(&self) -> Vec<Option<f64>> {
        self.sol.report.rms_gap_relaxed.clone()
    }

    /// The motion as a pandas DataFrame (pandas is needed only here).
    ///
    /// Parameters
    /// ----------
    /// layout : {"long", "wide"}, default "long"
    ///     ``"long"``: one row per frame and joint, columns ``frame``,
    ///     ``time`` (s), ``joint`` (categorical, in :attr:`joint_names`
    ///     order), ``x``, ``y``, ``z`` (the joint centre in world axes, m;
    ///     the root's is :attr:`root_translation`), ``qw``, ``qx``, ``qy``,
    ///     ``qz`` (the local rotation, :attr:`local_rotations`) and ``gap``
    ///     (m, :attr:`gaps`). ``"wide"``: one row per frame, the index
    ///     ``time`` (s), columns a MultiIndex ``(joint, field)`` with the
    ///     same fields (``df["l_knee"]``, ``df.xs("x", axis=1, level="field")``).
    ///
    /// Returns
    /// -------
    /// pandas.DataFrame
    ///
    /// Raises
    /// ------
    /// ImportError
    ///     Without pandas (``pip install pandas``).
    #[pyo3(signature = (layout="long"))]
    fn to_dataframe<'py>(slf: &Bound<'py, Self>, layout: &str) -> PyResult<Bound<'py, PyAny>> {
        slf.py().import("bodycal._frames")?.call_method1("motion_dataframe", (slf.as_any(), layout))
    }

    /// The motion as an xarray Dataset (xarray is needed only here):
    /// ``joint_positions`` (time, joint, axis), ``local_rotations`` (time,
    /// joint, component), ``root_translation`` (time, axis) and ``gaps``
    /// (time, joint), with the coordinates ``time`` (s), ``frame`` (along
    /// time), ``joint`` (:attr:`joint_names`), ``axis`` (``x``, ``y``,
    /// ``z``) and ``component`` (``w``, ``x``, ``y``, ``z``); the attributes
    /// ``fps`` and ``units`` (``"m"``).
    ///
    /// Returns
    /// -------
    /// xarray.Dataset
    ///
    /// Raises
    /// ------
    /// ImportError
    ///     Without xarray (``pip install xarray``).
    fn to_xarray<'py>(slf: &Bound<'py, Self>) -> PyResult<Bound<'py, PyAny>> {
        slf.py().import("bodycal._frames")?.call_method1("motion_xarray", (slf.as_any(),))
    }
    #[getter]
    fn joint_positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let sol = &self.sol;
        cached(py, &self.joint_positions, || {
            let data = crate::run_quick(py, || Ok(arrays::vec3s(&export::joint_positions(sol))))?;
            arrays::output(py, &[sol.frames, self.width(), 3], data)
        })
    }
    #[getter]
    fn local_rotations<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let sol = &self.sol;
        cached(py, &self.local_rotations, || {
            let data = crate::run_quick(py, || Ok(arrays::quats_wxyz(&export::local_rotations(sol))))?;
            arrays::output(py, &[sol.frames, self.width(), 4], data)
        })
    }
    #[getter]
    fn root_translation<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let sol = &self.sol;
        cached(py, &self.root_translation, || {
            let root = &sol.subject.segments[0];
            let data = crate::run_quick(py, || {
                Ok((0..sol.frames).flat_map(|f| sol.joined_frame(f)[0].apply(root.proximal).to_array()).collect())
            })?;
            arrays::output(py, &[sol.frames, 3], data)
        })
    }
    #[getter]
    fn gaps<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let sol = &self.sol;
        cached(py, &self.gaps, || {
            let data = crate::run_quick(py, || Ok(export::relaxed_gaps(sol)))?;
            arrays::output(py, &[sol.frames, self.width()], data)
        })
    }
    #[getter]
    fn steps<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        cached(py, &self.steps, || int_array(py, export::steps(&self.sol).0))
    }
    #[getter]
    fn chain_steps<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        cached(py, &self.chain_steps, || int_array(py, export::steps(&self.sol).1))
    }
    #[getter]
    fn verdict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        arrays::json_to_py(py, &bodycal_core::export::calibration_json::verdict_json(&self.sol.verdict))
    }
    #[getter]
    fn end_errors<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let v = calibration_json(&self.sol);
        arrays::json_to_py(py, &v["end_errors"])
    }

    /// Writes the motion as a BVH file (docs/formats.md, "motion.bvh"), atomically.
    ///
    /// Parameters
    /// ----------
    /// path : str or os.PathLike
    /// bvh_units : {"m", "cm"}, optional
    ///     ``--bvh-units``: lengths in metres or centimetres (MotionBuilder
    ///     reads BVH as cm); default: the ``bvh_units`` given to
    ///     :func:`bodycal.solve`.
    #[pyo3(signature = (path, bvh_units=None))]
    fn write_bvh(&self, py: Python<'_>, path: PathBuf, bvh_units: Option<&str>) -> PyResult<()> {
        let units = match bvh_units {
            Some(u) => options::choice(u)?,
            None => self.export.bvh_units,
        };
        let sol = &self.sol;
        crate::run(py, None, || bodycal_core::export::bvh::write(&sol.subject, &sol.joined, sol.fps, units, &path))
    }

    /// Writes the joint centres as virtual markers in OpenSim's TRC format
    /// (``--export trc``, docs/formats.md "markers.trc and markers.c3d"),
    /// atomically: one marker per joint (H-Anim names) and, with
    /// ``markers_sensors=True`` given to :func:`bodycal.solve`, one per
    /// sensor's origin; in the take's units and axes, at its rate; a missing
    /// marker is three empty fields.
    ///
    /// Parameters
    /// ----------
    /// path : str or os.PathLike
    fn write_trc(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        let (sol, export) = (&self.sol, &self.export);
        crate::run(py, None, || bodycal_core::export::trc::write(sol, export, &path))
    }

    /// Writes the virtual markers of :meth:`write_trc` as a C3D file
    /// (``--export c3d``), atomically: after a C3D input's own markers
    /// (unchanged) when the take was read from one, each with a
    /// ``POINT:DESCRIPTIONS`` entry; a missing marker has the format's
    /// invalid residual.
    ///
    /// Parameters
    /// ----------
    /// path : str or os.PathLike
    fn write_c3d(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        let (sol, export) = (&self.sol, &self.export);
        crate::run(py, None, || bodycal_core::export::c3d::write(sol, export, &path))
    }

    /// Writes the calibrated skeleton as an OpenSim model (``--export
    /// osim``, docs/formats.md "model.osim and motion.mot") and its coordinates per
    /// frame as an OpenSim motion (degrees) beside it, atomically.
    ///
    /// Parameters
    /// ----------
    /// path : str or os.PathLike
    ///     The model (``.osim``).
    /// motion : str or os.PathLike, optional
    ///     The motion; default: ``path`` with the suffix ``.mot``.
    #[pyo3(signature = (path, motion=None))]
    fn write_osim(&self, py: Python<'_>, path: PathBuf, motion: Option<PathBuf>) -> PyResult<()> {
        let (sol, export) = (&self.sol, &self.export);
        let motion = motion.unwrap_or_else(|| path.with_extension("mot"));
        crate::run(py, None, || bodycal_core::export::opensim::write(sol, export, &path, &motion))
    }

    /// Writes the character and its motion as USD (``--export usd``,
    /// docs/formats.md "character.usda"): a ``SkelRoot`` with the skeleton, its
    /// animation at the take's rate and the character's skinned meshes (the
    /// ``character`` given to :func:`bodycal.solve`), Y-up, metres; a text
    /// layer, atomically.
    ///
    /// Parameters
    /// ----------
    /// path : str or os.PathLike
    ///     The layer (``.usda``).
    fn write_usd(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        let (sol, export) = (&self.sol, &self.export);
        crate::run(py, None, || bodycal_core::export::usd::write(sol, export, &path))
    }

    /// Writes every output of ``bodycal-rs solve --out DIR`` into ``dir``
    /// (created if needed): ``motion.bvh`` and ``calibration.json``, the same
    /// bytes as the CLI for the same take and options. They replace the
    /// previous outputs in ``dir`` as one set, as the CLI's do
    /// (docs/formats.md, "The output set"): a failed call leaves the previous
    /// set, and files of the set not written now are removed.
    ///
    /// Parameters
    /// ----------
    /// dir : str or os.PathLike
    ///
    /// Returns
    /// -------
    /// list of str
    ///     The files written.
    fn write_outputs(&self, py: Python<'_>, dir: PathBuf) -> PyResult<Vec<String>> {
        let sol = &self.sol;
        let export = &self.export;
        let paths = crate::run(py, None, || bodycal_core::export::write_outputs(sol, export, &dir))?;
        Ok(paths.iter().map(|p| p.display().to_string()).collect())
    }

    /// Writes ``calibration.json`` (docs/formats.md) alone, atomically.
    ///
    /// Parameters
    /// ----------
    /// path : str or os.PathLike
    fn to_json(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        let sol = &self.sol;
        crate::run(py, None, || write_json(&calibration_json(sol), &path))
    }

    /// The content of ``calibration.json`` as a dict.
    ///
    /// Returns
    /// -------
    /// dict
    fn to_dict<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        arrays::json_to_py(py, &calibration_json(&self.sol))
    }

    fn __len__(&self) -> usize {
        self.sol.frames
    }

    fn __repr__(slf: &Bound<'_, Self>) -> PyResult<String> {
        crate::display(slf, "motion_repr")
    }

    fn _repr_html_(slf: &Bound<'_, Self>) -> PyResult<String> {
        crate::display(slf, "motion_html")
    }
}

/// All steps on a take (the work of ``bodycal-rs solve``): step 1 (joint
/// vectors, seed eqs. 1-7), the spring relaxation (eqs. 8-19) and joining
/// from the root (3.2.4).
///
/// Parameters
/// ----------
/// take : Take
/// template : Template or str or os.PathLike, optional
///     ``--template``: a Template, a TOML file, or TOML text; default: the
///     built-in 17-sensor template. Not with ``calibration`` or ``subject``.
/// calibration : Calibration, optional
///     A subject calibrated before (:func:`bodycal.calibrate`, or
///     :attr:`Motion.calibration`): step 1 is skipped and this subject's
///     bones and sensor offsets are used, exactly as ``--subject`` with its
///     subject file: the take's sensor columns are matched by label, its own
///     outlier samples are found with the subject's joint vectors, and joints
///     that fit the take much worse than the subject's take are warned about.
/// subject : str or os.PathLike, optional
///     ``--subject``: the same from a subject file (:meth:`Calibration.to_json`,
///     ``bodycal-rs calibrate --out``, or a solve's ``calibration.json``).
/// up, accept, threads, stride, min_rotation, tpose_frame, no_soft_tissue, joint_fit, offsets, bone_lengths
///     As in :func:`bodycal.calibrate` (``--up``, ``--accept``, ``--threads``,
///     ``--stride``, ``--min-rotation``, ``--tpose-frame``,
///     ``--no-soft-tissue``, ``--joint-fit``, ``--offsets``, ``--bone-lengths``); all but ``up``, ``accept`` and ``threads`` must keep their defaults when
///     ``calibration`` or ``subject`` is given (``up`` then only orients the
///     glTF character, as with the CLI; ``"auto"`` is the subject's axis).
/// steps : int, default 1000
///     ``--steps``: relaxation step cap per frame.
/// tolerance_mm : float, default 0.01
///     ``--tolerance-mm``: a frame stops once its end points are estimated
///     within this many millimetres of the minimum.
/// cold_start : bool, default False
///     ``--cold-start``: start every frame from its fixed-joint-vector pose
///     instead of the previous frame's correction.
/// solver : {"newton", "seed"}, default "newton"
///     ``--solver``: Gauss-Newton on the spring forces, or the seed's
///     first-order integrator (eqs. 14-19); both reach the same minimum.
/// spring : float, default 2.5
///     ``--spring``: joint spring constant ``k`` (seed Table 1).
/// anchor : float, default 0.6
///     ``--anchor``: anchor spring constant (seed Table 1).
/// bvh_units : {"m", "cm"}, default "m"
///     ``--bvh-units``: lengths of the BVH that :meth:`Motion.write_bvh` and
///     :meth:`Motion.write_outputs` write.
/// character : str or os.PathLike, default "default"
///     ``--character``: the character of ``character.glb`` that
///     :meth:`Motion.write_outputs` writes: ``"default"`` (a segmented body
///     sized from the bones), ``"none"``, or a glTF humanoid (``PATH.glb``).
/// map : str or os.PathLike, optional
///     ``--map``: bone-name map (TOML) for a character whose bones the
///     built-in table does not know.
/// report_frame : int, optional
///     ``--report-frame``: frame of the report's skeleton panels; default:
///     the frame with the largest gaps.
/// export : list of str, optional
///     ``--export``: more output formats for :meth:`Motion.write_outputs`
///     beside the default ones: ``"positions-csv"``, ``"trc"``, ``"c3d"``,
///     ``"osim"``, ``"usd"``.
/// markers_sensors : bool, default False
///     ``--markers-sensors``: the virtual marker files (``markers.trc``,
///     ``markers.c3d``, :meth:`Motion.write_trc`, :meth:`Motion.write_c3d`)
///     also carry each sensor's origin as a marker (``SENSOR_origin``).
/// start, end : int or float or str, optional
///     ``--start``/``--end``: solve the frames ``start <= frame < end`` only.
///     An int is a frame number (0 is the first), a float a time in seconds
///     on the take's time axis (:attr:`Take.time`), a str as the CLI spells
///     it (``"120"``, ``"2.5s"``). A range outside the take, empty or
///     reversed raises :class:`bodycal.InvalidInputError` naming the
///     keyword. ``tpose_frame`` and ``report_frame`` count from ``start``.
/// progress : bool or callable, optional
///     ``progress(done, total, stage)`` is called from this thread as the
///     stages go (``done`` frames of ``total``; every stage first with
///     ``done == 0``, last with ``done == total``); ``True``: a tqdm bar
///     (``pip install tqdm``). The results are the same with and without it.
///     An exception it raises stops the call and is raised by it.
///
/// Returns
/// -------
/// Motion
///     Joint positions ``(frames, J, 3)``, local rotations ``(frames, J, 4)``
///     as ``(w, x, y, z)``, root translation ``(frames, 3)``, gaps
///     ``(frames, J)`` and steps ``(frames,)``.
///
/// Raises
/// ------
/// bodycal.InvalidTakeError
///     The take does not fit the template (see :func:`bodycal.calibrate`).
/// bodycal.InvalidInputError
///     An option out of range, a subject file that does not fit the take, or
///     more than one of ``template``, ``calibration`` and ``subject``.
///
/// Warns
/// -----
/// bodycal.BodycalWarning
///     Joints placed by rules rather than data.
/// bodycal.NotConvergedWarning
///     Once, with the count, when frames reached the step cap before the
///     tolerance.
///
/// Notes
/// -----
/// The work runs with the GIL released; results are bitwise the same for
/// any ``threads``, and the same as the CLI's for the same take and options.
#[pyfunction]
#[pyo3(signature = (
    take, template=None, calibration=None, *, subject=None, up="auto", accept=None, threads=None, stride=1, min_rotation=0.0,
    tpose_frame=None, no_soft_tissue=false, joint_fit="lengths", offsets="auto", bone_lengths=None, steps=1000, tolerance_mm=0.01, cold_start=false, solver="newton", spring=2.5, anchor=0.6,
    bvh_units="m",
    character="default", map=None, report_frame=None, export=None, markers_sensors=false, start=None, end=None,
    progress=None
))]
#[allow(clippy::too_many_arguments)]
pub fn solve(
    py: Python<'_>,
    take: PyRef<'_, PyTake>,
    template: Option<&Bound<'_, PyAny>>,
    calibration: Option<PyRef<'_, PyCalibration>>,
    subject: Option<PathBuf>,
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
    steps: i64,
    tolerance_mm: f64,
    cold_start: bool,
    solver: &str,
    spring: f64,
    anchor: f64,
    bvh_units: &str,
    character: &str,
    map: Option<PathBuf>,
    report_frame: Option<i64>,
    export: Option<Vec<String>>,
    markers_sensors: bool,
    start: Option<&Bound<'_, PyAny>>,
    end: Option<&Bound<'_, PyAny>>,
    progress: Option<&Bound<'_, PyAny>>,
) -> PyResult<PyMotion> {
    let range = options::frame_range(start, end)?;
    let progress = crate::progress::resolve(py, progress)?;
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
    // NOTE: `..Default::default()` although every field is set today: the
    // core's option structs gain fields while the binding stays as it is.
    #[allow(clippy::needless_update)]
    let mut opts = SolveOptions {
        calibrate: step1.to_core()?,
        relax: options::relax(steps, tolerance_mm, cold_start, solver, spring, anchor)?,
        ..Default::default()
    };
    let accept = options::accept(accept)?;
    let mut export = ExportOptions {
        bvh_units: options::choice(bvh_units)?,
        character: options::character(character, map, &step1)?,
        report: ReportOptions {
            frame: report_frame.map(|f| options::count("report_frame", f, 0)).transpose()?,
            ..Default::default()
        },
        extra: export.unwrap_or_default(),
        markers: bodycal_core::export::markers::MarkerOptions {
            sensors: markers_sensors,
            units: take.units,
            input: take.markers.clone(),
        },
    };
    export.check().map_err(crate::errors::to_py)?;
    let threads = options::threads(threads)?;
    // `start=`/`end=`: the take's frames in the range (and a C3D's markers)
    let selected;
    let t = if range.is_all() {
        &take.inner
    } else {
        let (a, b) = range
            .resolve(take.inner.frames, take.inner.fps, take.inner.start_time, take.inner.first_frame)
            .map_err(crate::errors::to_py)?;
        export.markers.input = take.markers.as_ref().map(|m| std::sync::Arc::new(m.slice(a, b)));
        selected = take.inner.slice(a, b);
        &selected
    };
    let (start_time, first_frame) = (t.start_time, t.first_frame);
    let given = calibration.is_some() as u8 + subject.is_some() as u8;
    if given > 1 {
        return Err(invalid("give either calibration or subject, not both"));
    }
    if given == 1 && !step1.selection_is_default()? {
        return Err(invalid(
            "stride, min_rotation, tpose_frame, no_soft_tissue, joint_fit, offsets and bone_lengths are step-1 options: they cannot change a given calibration",
        ));
    }
    // a subject carries its template: another template is a mistake
    let given_template = template.filter(|t| !t.is_none()).map(|t| template::resolve(Some(t))).transpose()?;
    let check_template = |own: &bodycal_core::subject::template::Template| -> PyResult<()> {
        match &given_template {
            Some(t) if !t.same_skeleton(own) => Err(invalid(format!(
                "template with {}: the subject carries its own template ({}); leave template out",
                if subject.is_some() { "subject" } else { "calibration" },
                own.name
            ))),
            _ => Ok(()),
        }
    };
    // the checks before solving: units, and the up axis (`auto`, or a given
    // subject's own axis)
    let mut check = |template: &bodycal_core::subject::template::Template,
                     own_up: Option<bodycal_core::maths::Vec3>|
     -> PyResult<()> {
        let up = match own_up {
            Some(u) if step1.up_is_auto()? => {
                bodycal_core::calibrate::checks::check_units(t, template, take.units, &accept)
                    .map_err(crate::errors::to_py)?;
                u
            }
            _ => options::check_take(t, template, take.units, &step1.up, &accept)?,
        };
        opts.calibrate.up = up;
        export.character.up = up;
        Ok(())
    };
    let sol = match (calibration, subject.as_ref()) {
        (Some(cal), _) => {
            // exactly `bodycal-rs solve --subject` with this subject's file:
            // the take bound to the subject by sensor label, with its own
            // outliers and a warning for joints that misfit
            check_template(&cal.inner.subject.template)?;
            check(&cal.inner.subject.template, Some(cal.inner.subject.up))?;
            let (subject, report) = (cal.inner.subject.clone(), cal.inner.report.clone());
            crate::run_watched(py, threads, progress.as_ref(), |p| {
                pipeline::solve_with_subject(t, subject, report, &opts, p)
            })?
        }
        (None, Some(path)) => {
            let (subject, report) = crate::run(py, None, || bodycal_core::subject::file::read(path))?;
            check_template(&subject.template)?;
            check(&subject.template, Some(subject.up))?;
            crate::run_watched(py, threads, progress.as_ref(), |p| {
                pipeline::solve_with_subject(t, subject, report, &opts, p)
            })?
        }
        (None, None) => {
            let template = given_template.unwrap_or_else(bodycal_core::subject::template::Template::default_template);
            check(&template, None)?;
            crate::run_watched(py, threads, progress.as_ref(), |p| pipeline::solve(t, &template, &opts, p))?
        }
    };
    warn_calibration(py, &sol.warnings)?;
    let cap = opts.relax.steps as u32;
    // NOTE: only the sensored skeleton counts: the chains are closed exactly
    // after their relaxation, whatever their step count.
    let capped = sol.stats.iter().filter(|s| cap > 0 && s.steps >= cap).count();
    if capped > 0 {
        warn_not_converged(
            py,
            &format!(
                "{capped} of {} frames reached the step cap (steps={}) before the tolerance ({} mm)",
                sol.frames, opts.relax.steps, tolerance_mm
            ),
        )?;
    }
    let calibration = Calibration { subject: sol.subject.clone(), report: sol.calibration.clone() };
    let calibration = Py::new(py, PyCalibration { inner: calibration })?;
    Ok(PyMotion {
        sol,
        export,
        calibration,
        joint_positions: Cached::new(),
        local_rotations: Cached::new(),
        root_translation: Cached::new(),
        gaps: Cached::new(),
        steps: Cached::new(),
        chain_steps: Cached::new(),
        time: Cached::new(),
        start_time,
        first_frame,
    })
}
