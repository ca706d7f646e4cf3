//! `Take` (sensor poses per frame) and `read_take`.

use crate::arrays::{self, cached, expect_shape, Cached};
use crate::errors::{invalid_take, warn};
use crate::options;
use bodycal_core::io::c3d::MarkerRecording;
use bodycal_core::io::ReadOptions;
use bodycal_core::maths::{Mat3, Vec3};
use bodycal_core::take::{mat_to_wxyz, Take, Units};
use pyo3::prelude::*;
use std::path::PathBuf;
use std::sync::Arc;

/// A take: the 6-DOF pose of every sensor in every frame.
///
/// ``Take(positions, rotations=None, quaternions=None, *, sensors, fps, units="m", quaternion_order=None, drift_free=False)``
///
/// Parameters
/// ----------
/// positions : array_like, shape (frames, sensors, 3)
///     Sensor origins in world axes, in ``units``.
/// rotations : array_like, shape (frames, sensors, 3, 3), optional
///     Sensor orientations as rotation matrices mapping sensor-local vectors
///     to world, ``x_world = p + R @ x_local``. Matrices that are not
///     rotations (``max |RᵀR - I| > 0.1`` or ``det < 0``) become missing
///     samples, with a warning.
/// quaternions : array_like, shape (frames, sensors, 4), optional
///     The same orientations as unit quaternions, scalar first
///     ``(w, x, y, z)``. Exactly one of ``rotations`` and ``quaternions``.
///     Quaternions with a norm outside 0.9..1.1 become missing samples, with
///     a warning.
/// quaternion_order : {"wxyz", "xyzw"}, optional
///     ``--quaternion-order``: the order of ``quaternions``' components;
///     ``"xyzw"`` is scalar last (scipy's ``Rotation.as_quat()``). Not
///     given: scalar first, and quaternions whose rotations fit the joints
///     far better scalar last raise :class:`bodycal.InvalidTakeError` saying
///     so.
/// sensors : sequence of str
///     One label per sensor (the template's labels: ``"pelvis"``,
///     ``"l_thigh"``, ...).
/// fps : float
///     Frames per second.
/// units : {"m", "cm", "mm", "in"}, default "m"
///     Units of ``positions``; stored in metres.
/// drift_free : bool, default False
///     True for positions of a system that does not drift (optical markers
///     or clusters): ``calibrate(offsets="auto")`` then fits no slow
///     offsets, and ``Take.write`` keeps the mark (to ``.npz`` or ``.csv``).
///
/// Notes
/// -----
/// A NaN in any component makes that (frame, sensor) sample missing (NaN in
/// every component, as in the data contract). Arrays of any memory layout
/// and any real dtype (float64, float32, integers) are accepted and copied
/// once into float64; booleans, complex numbers and objects raise
/// :class:`bodycal.InvalidTakeError`, as do wrong shapes, mismatched sizes,
/// empty or repeated labels and a frame rate that is not a positive number.
/// A take is immutable; each access of an array attribute returns a new
/// writable float64 copy of the array it keeps (bind it once rather than
/// indexing the attribute in a loop). ``take[a:b]`` is the frames ``a <= frame < b`` as a new
/// take (negative numbers count from the end, as for a list).
///
/// Attributes
/// ----------
/// positions : numpy.ndarray, shape (frames, sensors, 3)
///     Sensor positions (m), NaN where missing.
/// rotations : numpy.ndarray, shape (frames, sensors, 3, 3)
///     Rotation matrices (exactly orthonormal), NaN where missing.
/// quaternions : numpy.ndarray, shape (frames, sensors, 4)
///     The rotations as ``(w, x, y, z)`` with ``w >= 0``, NaN where missing.
/// valid : numpy.ndarray of bool, shape (frames, sensors)
///     True where the sample is present.
/// time : numpy.ndarray, shape (frames,)
///     The time of each frame (s): the first frame's time from the file's
///     time column (0 without one, and for a take made from arrays), then
///     ``1 / fps`` per frame. ``take[a:b].time`` is ``take.time[a:b]``.
/// sensors : list of str
/// fps : float
/// frames : int
/// origin : str
///     Where the take came from (file name, ``"arrays"``, ``"simulated ..."``).
/// warnings : list of str
///     What reading found (also issued as :class:`bodycal.BodycalWarning`).
#[pyclass(frozen, module = "bodycal", name = "Take")]
pub struct PyTake {
    pub inner: Take,
    /// The length units of the positions it was made from (the virtual
    /// marker files are written in them).
    pub units: Units,
    /// A C3D recording's markers (kept in `markers.c3d`).
    pub markers: Option<Arc<MarkerRecording>>,
    positions: Cached,
    rotations: Cached,
    quaternions: Cached,
    valid: Cached,
    time: Cached,
}

impl PyTake {
    pub fn wrap(inner: Take) -> Self {
        PyTake::with_source(inner, Units::M, None)
    }

    pub fn with_source(inner: Take, units: Units, markers: Option<Arc<MarkerRecording>>) -> Self {
        PyTake {
            inner,
            units,
            markers,
            positions: Cached::new(),
            rotations: Cached::new(),
            quaternions: Cached::new(),
            valid: Cached::new(),
            time: Cached::new(),
        }
    }
}

/// The warnings of a freshly read take, issued in Python: the reader's own
/// findings (as the CLI prints them). A size that is not a body's in the
/// take's units is refused by `calibrate` and `solve`.
pub fn warn_take(py: Python<'_>, take: &Take) -> PyResult<()> {
    for w in &take.warnings {
        warn(py, w)?;
    }
    Ok(())
}

fn labels(obj: &Bound<'_, PyAny>) -> PyResult<Vec<String>> {
    if obj.is_instance_of::<pyo3::types::PyString>() {
        return Err(invalid_take("sensors: expected a sequence of labels, got a single str"));
    }
    let items: Vec<Bound<'_, PyAny>> = obj
        .try_iter()
        .map_err(|_| invalid_take("sensors: expected a sequence of str labels"))?
        .collect::<PyResult<_>>()?;
    items
        .iter()
        .map(|x| x.extract::<String>().map_err(|_| invalid_take(format!("sensors: label {x} is not a str"))))
        .collect()
}

#[pymethods]
impl PyTake {
    #[new]
    #[pyo3(signature = (positions, rotations=None, quaternions=None, *, sensors, fps, units="m", quaternion_order=None, drift_free=false))]
    #[allow(clippy::too_many_arguments)]
    fn py_new(
        py: Python<'_>,
        positions: &Bound<'_, PyAny>,
        rotations: Option<&Bound<'_, PyAny>>,
        quaternions: Option<&Bound<'_, PyAny>>,
        sensors: &Bound<'_, PyAny>,
        fps: f64,
        units: &str,
        quaternion_order: Option<&str>,
        drift_free: bool,
    ) -> PyResult<PyTake> {
        let units = options::choice::<bodycal_core::take::Units>(units)?;
        let order = quaternion_order.map(options::choice::<bodycal_core::options::QuaternionOrder>).transpose()?;
        let scale = units.scale();
        if !(fps.is_finite() && fps > 0.0) {
            return Err(invalid_take(format!("fps: expected a positive number of frames per second, got {fps}")));
        }
        let sensors = labels(sensors)?;
        let p = arrays::read(py, "positions", positions)?;
        expect_shape("positions", &p.shape, &["frames", "sensors", "3"], &[None, None, Some(3)])?;
        let (frames, n) = (p.shape[0], p.shape[1]);
        if sensors.len() != n {
            return Err(invalid_take(format!(
                "sensors: {} labels for the {n} sensors of positions (shape {})",
                sensors.len(),
                arrays::shape_str(&p.shape)
            )));
        }
        let pos: Vec<Vec3> = p.data.chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2]) * scale).collect();
        let origin = "arrays";
        let mut take = match (rotations.filter(|r| !r.is_none()), quaternions.filter(|q| !q.is_none())) {
            (Some(_), Some(_)) => return Err(invalid_take("give either rotations or quaternions, not both")),
            (None, None) => {
                return Err(invalid_take("give rotations (frames, sensors, 3, 3) or quaternions (frames, sensors, 4)"))
            }
            (Some(r), None) => {
                let r = arrays::read(py, "rotations", r)?;
                let names = ["frames", "sensors", "3", "3"];
                expect_shape("rotations", &r.shape, &names, &[Some(frames), Some(n), Some(3), Some(3)])?;
                let mats: Vec<Mat3> = r.data.chunks_exact(9).map(|c| Mat3::from_cols_slice(c).transpose()).collect();
                crate::run(py, None, move || {
                    bodycal_core::io::arrays::take_from_rotations(sensors, fps, pos, mats, origin)
                })?
            }
            (None, Some(q)) => {
                let q = arrays::read(py, "quaternions", q)?;
                expect_shape("quaternions", &q.shape, &["frames", "sensors", "4"], &[Some(frames), Some(n), Some(4)])?;
                let quats: Vec<[f64; 4]> = q.data.chunks_exact(4).map(|c| [c[0], c[1], c[2], c[3]]).collect();
                let read = ReadOptions { quaternion_order: order, ..Default::default() };
                crate::run(py, None, move || {
                    let t = bodycal_core::io::csv::from_quaternions_in_order(sensors, fps, pos, quats, origin, &read)?;
                    bodycal_core::calibrate::checks::check_quaternion_order(&t, order)?;
                    Ok(t)
                })?
            }
        };
        take.drift_free = drift_free;
        warn_take(py, &take)?;
        Ok(PyTake::with_source(take, units, None))
    }

    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let t = &self.inner;
        cached(py, &self.positions, || {
            let data = crate::run_quick(py, || Ok(arrays::vec3s(&t.positions)))?;
            arrays::output(py, &[t.frames, t.n_sensors(), 3], data)
        })
    }

    #[getter]
    fn rotations<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let t = &self.inner;
        cached(py, &self.rotations, || {
            let data = crate::run_quick(py, || Ok(arrays::mats_row_major(&t.rotation_matrices())))?;
            arrays::output(py, &[t.frames, t.n_sensors(), 3, 3], data)
        })
    }

    #[getter]
    fn quaternions<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let t = &self.inner;
        cached(py, &self.quaternions, || {
            let q = crate::run_quick(py, || {
                Ok(t.rotation_matrices()
                    .iter()
                    .flat_map(|m| if m.is_nan() { [f64::NAN; 4] } else { mat_to_wxyz(m) })
                    .collect())
            })?;
            arrays::output(py, &[t.frames, t.n_sensors(), 4], q)
        })
    }

    #[getter]
    fn valid<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let t = &self.inner;
        cached(py, &self.valid, || {
            let v: Vec<bool> = crate::run_quick(py, || {
                Ok((0..t.frames).flat_map(|f| (0..t.n_sensors()).map(move |s| t.is_valid(f, s))).collect())
            })?;
            let a = numpy::ndarray::Array2::from_shape_vec((t.frames, t.n_sensors()), v)
                .map_err(|e| crate::errors::InternalError::new_err(e.to_string()))?;
            let arr = numpy::IntoPyArray::into_pyarray(a, py).into_any();
            arrays::readonly(&arr)?;
            Ok(arr)
        })
    }

    #[getter]
    fn time<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let t = &self.inner;
        cached(py, &self.time, || arrays::output(py, &[t.frames], (0..t.frames).map(|f| t.time(f)).collect()))
    }

    #[getter]
    fn sensors(&self) -> Vec<String> {
        self.inner.sensors.clone()
    }

    /// Missing samples (NaN) over all samples, 0 to 1.
    #[getter]
    fn missing_fraction(&self) -> f64 {
        let t = &self.inner;
        let n = t.frames * t.n_sensors();
        let missing = (0..t.frames).map(|f| (0..t.n_sensors()).filter(|&s| !t.is_valid(f, s)).count()).sum::<usize>();
        missing as f64 / n.max(1) as f64
    }

    /// ``take[a:b]``: the frames ``a <= frame < b`` as a new take, the
    /// sensors, the frame rate and the time axis kept (``take[a:b].time ==
    /// take.time[a:b]``). Negative numbers count from the end; a step other
    /// than 1 and a single frame number are refused (a take is frames at one
    /// rate; ``stride=`` thins step 1's frames).
    fn __getitem__(&self, index: &Bound<'_, PyAny>) -> PyResult<PyTake> {
        use pyo3::types::PySlice;
        let Ok(sl) = index.cast::<PySlice>() else {
            return Err(pyo3::exceptions::PyTypeError::new_err(format!(
                "take[{}]: a take is indexed by a slice of frames, take[a:b] (one frame: take[i:i+1])",
                index.repr()?
            )));
        };
        let frames = self.inner.frames;
        let ind = sl.indices(frames as isize)?;
        if ind.step != 1 {
            return Err(pyo3::exceptions::PyValueError::new_err(format!(
                "take[::{}]: a take keeps every frame at its rate; a step other than 1 is not offered (slice with take[a:b]; calibrate's stride= uses every N-th frame in step 1)",
                ind.step
            )));
        }
        let (a, b) = (ind.start.max(0) as usize, ind.stop.max(ind.start).max(0) as usize);
        if a >= b {
            return Err(invalid_take(format!(
                "take[{}:{}] of a take of {frames} frames holds no frame",
                sl.getattr("start")?.repr()?,
                sl.getattr("stop")?.repr()?
            )));
        }
        self.slice(a, Some(b))
    }

    #[getter]
    fn fps(&self) -> f64 {
        self.inner.fps
    }

    /// Whether the positions come from a system that does not drift (an
    /// optical one: a C3D's marker clusters, a column map with ``drift =
    /// false``, an NPZ or a take CSV marked ``drift_free``, or ``Take(...,
    /// drift_free=True)``);
    /// ``calibrate(offsets="auto")`` then fits no slow offsets.
    #[getter]
    fn drift_free(&self) -> bool {
        self.inner.drift_free
    }

    #[getter]
    fn frames(&self) -> usize {
        self.inner.frames
    }

    #[getter]
    fn origin(&self) -> String {
        self.inner.origin.clone()
    }

    #[getter]
    fn warnings(&self) -> Vec<String> {
        use bodycal_core::error::{spell, Caller};
        self.inner.warnings.iter().map(|w| spell(&w.message, Caller::Python)).collect()
    }

    /// The frames ``start <= frame < stop`` as a new take.
    ///
    /// Parameters
    /// ----------
    /// start : int
    /// stop : int, optional
    ///     Default: the end of the take. Both are clipped to the take.
    ///
    /// Returns
    /// -------
    /// Take
    #[pyo3(signature = (start, stop=None))]
    fn slice(&self, start: usize, stop: Option<usize>) -> PyResult<PyTake> {
        let stop = stop.unwrap_or(self.inner.frames);
        let t = self.inner.slice(start, stop);
        if t.frames == 0 {
            return Err(invalid_take(format!(
                "slice({start}, {stop}) of a take of {} frames is empty",
                self.inner.frames
            )));
        }
        let markers = self.markers.as_ref().map(|m| Arc::new(m.slice(start, stop)));
        Ok(PyTake::with_source(t, self.units, markers))
    }

    /// Writes the take as CSV or NPZ (by the file's extension; docs/formats.md),
    /// positions in metres, atomically.
    ///
    /// Parameters
    /// ----------
    /// path : str or os.PathLike
    ///     A ``.csv`` or ``.npz`` file name.
    fn write(&self, py: Python<'_>, path: PathBuf) -> PyResult<()> {
        let t = &self.inner;
        crate::run(py, None, || bodycal_core::io::write_take(t, &path))
    }

    fn __len__(&self) -> usize {
        self.inner.frames
    }

    fn __repr__(slf: &Bound<'_, Self>) -> PyResult<String> {
        crate::display(slf, "take_repr")
    }

    fn _repr_html_(slf: &Bound<'_, Self>) -> PyResult<String> {
        crate::display(slf, "take_html")
    }
}

/// Reads a take from a file (docs/formats.md): a long CSV
/// (``frame,time,sensor,x,y,z,qw,qx,qy,qz``) or an NPZ (``positions``,
/// ``rotations`` or ``quaternions``, ``sensors``, ``fps``), by extension.
///
/// Parameters
/// ----------
/// path : str or os.PathLike
///     A ``.csv`` or ``.npz`` take, a ``.c3d`` marker file (with a
///     ``template`` naming each segment's marker cluster), or a wide tracker
///     CSV (with ``column_map``).
/// units : {"m", "cm", "mm", "in"}, default "m"
///     Units of the file's positions (``--units``); the take is in metres.
/// fps : float, optional
///     Frame rate overriding the file's (``--fps``).
/// template : Template or str or path, optional
///     ``--template``: the clusters that turn a C3D's markers into sensors.
/// column_map : str or path, optional
///     ``--column-map``: a column map (TOML file) of a tracker CSV, or a
///     preset name such as ``"vr-trackers"``.
/// quaternion_order : {"wxyz", "xyzw"}, optional
///     ``--quaternion-order``: the order of a CSV or NPZ take's quaternion
///     components (``"xyzw"``: scalar last). Not given: scalar first, and a
///     take whose rotations fit the joints far better scalar last raises
///     :class:`bodycal.InvalidTakeError`.
///
/// Returns
/// -------
/// Take
///     Positions ``(frames, sensors, 3)`` in metres, rotations
///     ``(frames, sensors, 3, 3)``, quaternions ``(frames, sensors, 4)`` as
///     ``(w, x, y, z)``.
///
/// Raises
/// ------
/// FileNotFoundError
///     (as :class:`bodycal.MissingFileError`) when the file does not exist.
/// bodycal.InvalidTakeError
///     When the file is not a valid take; the message names ``file:line``.
///     A C3D without ``template``: the message says how to list its markers
///     (:func:`bodycal.read_markers`) and propose a template
///     (:func:`bodycal.propose_template`).
///
/// Warns
/// -----
/// bodycal.BodycalWarning
///     Quaternions far from unit norm (treated as missing).
#[pyfunction]
#[pyo3(signature = (path, units="m", fps=None, template=None, column_map=None, quaternion_order=None))]
pub fn read_take(
    py: Python<'_>,
    path: PathBuf,
    units: &str,
    fps: Option<f64>,
    template: Option<&Bound<'_, PyAny>>,
    column_map: Option<PathBuf>,
    quaternion_order: Option<&str>,
) -> PyResult<PyTake> {
    let opts = ReadOptions {
        units: options::choice::<bodycal_core::take::Units>(units)?,
        fps: options::fps(fps)?,
        quaternion_order: quaternion_order.map(options::choice).transpose()?,
    };
    let template = crate::template::resolve(template)?;
    let (take, info) = crate::run(py, None, || {
        bodycal_core::calibrate::checks::read_checked(&path, &opts, &template, column_map.as_deref())
    })?;
    warn_take(py, &take)?;
    Ok(PyTake::with_source(take, info.units, info.markers.map(Arc::new)))
}

/// The markers of a C3D recording, without a template (``bodycal-rs info
/// REC.c3d``).
///
/// Parameters
/// ----------
/// path : str or os.PathLike
///     A ``.c3d`` file.
/// units : {"m", "cm", "mm", "in"}, default "m"
///     As in :func:`bodycal.read_take` (the file's ``POINT:UNITS`` wins; a
///     different explicit value is an error).
/// fps : float, optional
///     Frame rate overriding ``POINT:RATE``.
///
/// Returns
/// -------
/// dict
///     ``labels`` (list of str), ``descriptions``, ``rate`` (Hz), ``frames``,
///     ``first_frame``, ``units`` (the file's), ``positions``
///     (numpy.ndarray, (frames, markers, 3), metres, NaN where missing) and
///     ``gaps``: per label a dict of ``missing`` (frames), ``gaps`` (runs of
///     missing frames) and ``longest`` (frames).
#[pyfunction]
#[pyo3(signature = (path, units="m", fps=None))]
pub fn read_markers<'py>(
    py: Python<'py>,
    path: PathBuf,
    units: &str,
    fps: Option<f64>,
) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
    use pyo3::types::PyDict;
    let opts = ReadOptions { units: options::choice::<Units>(units)?, fps: options::fps(fps)?, ..Default::default() };
    let rec = crate::run(py, None, || {
        bodycal_core::io::c3d::read_c3d(&path, &bodycal_core::io::c3d::C3dOptions::from(&opts))
    })?;
    for w in &rec.warnings {
        warn(py, w)?;
    }
    let d = PyDict::new(py);
    d.set_item("labels", rec.labels.clone())?;
    d.set_item("descriptions", rec.descriptions.clone())?;
    d.set_item("rate", rec.rate)?;
    d.set_item("frames", rec.frames)?;
    d.set_item("first_frame", rec.first_frame)?;
    d.set_item("units", rec.units().name())?;
    d.set_item("positions", arrays::output(py, &[rec.frames, rec.n_markers(), 3], arrays::vec3s(&rec.points))?)?;
    let gaps = PyDict::new(py);
    for (i, l) in rec.labels.iter().enumerate() {
        let g = rec.gaps(i);
        let e = PyDict::new(py);
        e.set_item("missing", g.missing)?;
        e.set_item("gaps", g.gaps)?;
        e.set_item("longest", g.longest)?;
        gaps.set_item(l, e)?;
    }
    d.set_item("gaps", gaps)?;
    Ok(d)
}

/// A template proposed for a C3D marker recording (``bodycal-rs template
/// --from REC.c3d``): markers grouped into rigid clusters by their labels'
/// prefixes and by keeping their distances, the clusters joined into a tree
/// by the automatic topology.
///
/// Parameters
/// ----------
/// path : str or os.PathLike
///     A ``.c3d`` file.
/// up : {"auto", "+y", "-y", "+x", "-x", "+z", "-z"}, default "auto"
///     The up axis of the rest directions (``"auto"``: +y, as a marker
///     recording does not say).
/// units, fps
///     As in :func:`bodycal.read_markers`.
///
/// Returns
/// -------
/// Template
///     Its :meth:`Template.to_toml` is the editable text whose comments say
///     what was guessed.
#[pyfunction]
#[pyo3(signature = (path, up="auto", units="m", fps=None))]
pub fn propose_template(
    py: Python<'_>,
    path: PathBuf,
    up: &str,
    units: &str,
    fps: Option<f64>,
) -> PyResult<crate::template::PyTemplate> {
    use bodycal_core::options::Up;
    let opts = ReadOptions { units: options::choice::<Units>(units)?, fps: options::fps(fps)?, ..Default::default() };
    let up = options::choice::<Up>(up)?;
    let (axis, note) = match up {
        Up::Auto => (Up::PosY.vector(), "up +y (the default: a marker recording does not say; pass up=)".to_string()),
        given => (given.vector(), format!("up {given} (given)")),
    };
    let p = crate::run(py, None, || {
        let rec = bodycal_core::io::c3d::read_c3d(&path, &bodycal_core::io::c3d::C3dOptions::from(&opts))?;
        bodycal_core::calibrate::propose::propose(&rec, axis, &note)
    })?;
    Ok(crate::template::PyTemplate::with_text(p.template, p.text))
}
