//! `Session` and `Pose`: a calibrated subject solved frame by frame
//! (`bodycal_core::live`), the numbers of `bodycal-rs stream`.

use crate::arrays::{self, output};
use crate::calibration::PyCalibration;
use crate::errors::{invalid, invalid_take};
use bodycal_core::live::{Pose, Session, SessionOptions};
use bodycal_core::maths::Vec3;
use pyo3::prelude::*;
use std::path::PathBuf;

/// A calibrated subject solved live, one frame at a time.
///
/// Each pushed frame is solved at once from it and the frames before (never
/// a later one): samples bound to the subject's sensors by label, glitches
/// rejected against the subject's joint vectors, soft tissue compensated,
/// missing or rejected samples held at their last pose relative to the
/// nearest present sensor, the relaxation warm from the frame before, and
/// the joining. On a complete take its poses are those of
/// :func:`bodycal.solve` with the same subject.
///
/// Parameters
/// ----------
/// subject : Calibration or path
///     A calibration (:func:`bodycal.calibrate`) or a subject file
///     (``bodycal-rs calibrate``, a solve's ``calibration.json``).
/// sensors : sequence of str
///     The labels of the incoming sensors, in the order of the arrays
///     pushed; every sensor of the subject must be among them, labels it
///     does not know are ignored (with a :class:`bodycal.BodycalWarning`).
/// fps : float
///     The frame rate: the time of a frame pushed without one.
///
/// Attributes
/// ----------
/// joint_names : list of str
///     The joint axis ``J`` of a pose's arrays.
/// sensors : list of str
///     The subject's sensors, the names of :attr:`Pose.filled`.
/// frames : int
///     Frames pushed so far.
#[pyclass(module = "bodycal", name = "Session")]
pub struct PySession {
    inner: Session,
    n: usize,
    labels: Vec<String>,
    joint_names: Vec<String>,
}

/// One solved frame of a :class:`Session`. Its arrays are its own (writable,
/// the same object on every access).
///
/// Attributes
/// ----------
/// frame : int
///     The frame's number in the session.
/// time : float
///     The time pushed with it, else ``frame / fps``.
/// solved : bool
///     False when nothing could be solved (no sensor present, none seen
///     before): the arrays are NaN.
/// joint_positions : numpy.ndarray, shape (J, 3)
///     World joint centres (m), as :attr:`Motion.joint_positions`.
/// local_rotations : numpy.ndarray, shape (J, 4)
///     BVH local rotations ``(w, x, y, z)``, as :attr:`Motion.local_rotations`,
///     signs continuous from the frame before.
/// root_translation : numpy.ndarray, shape (3,)
/// gaps : numpy.ndarray, shape (J,)
///     Relaxed gap per joint (m), 0 for the root.
/// steps, chain_steps : int
///     Relaxation steps of the sensored skeleton and of the chains.
/// filled : list of str
///     Sensors filled in this frame (missing, or rejected).
/// rejected : list of str
///     Sensors whose sample was rejected as a glitch.
/// not_converged : bool
///     The relaxation reached its step cap; this is its state there.
#[pyclass(frozen, module = "bodycal", name = "Pose")]
pub struct PyPose {
    #[pyo3(get)]
    frame: usize,
    #[pyo3(get)]
    time: f64,
    #[pyo3(get)]
    solved: bool,
    #[pyo3(get)]
    joint_positions: Py<PyAny>,
    #[pyo3(get)]
    local_rotations: Py<PyAny>,
    #[pyo3(get)]
    root_translation: Py<PyAny>,
    #[pyo3(get)]
    gaps: Py<PyAny>,
    #[pyo3(get)]
    steps: u32,
    #[pyo3(get)]
    chain_steps: u32,
    #[pyo3(get)]
    filled: Vec<String>,
    #[pyo3(get)]
    rejected: Vec<String>,
    #[pyo3(get)]
    not_converged: bool,
}

impl PyPose {
    fn new(py: Python<'_>, p: &Pose, labels: &[String]) -> PyResult<PyPose> {
        let j = p.joint_positions.len();
        let names = |v: &[usize]| v.iter().map(|&i| labels[i].clone()).collect();
        let r = p.root_translation;
        Ok(PyPose {
            frame: p.frame,
            time: p.time,
            solved: p.solved,
            joint_positions: output(py, &[j, 3], arrays::vec3s(&p.joint_positions))?.unbind(),
            local_rotations: output(py, &[j, 4], arrays::quats_wxyz(&p.local_rotations))?.unbind(),
            root_translation: output(py, &[3], vec![r.x, r.y, r.z])?.unbind(),
            gaps: output(py, &[j], p.gaps.clone())?.unbind(),
            steps: p.steps,
            chain_steps: p.chain_steps,
            filled: names(&p.filled),
            rejected: names(&p.rejected),
            not_converged: p.not_converged,
        })
    }
}

#[pymethods]
impl PyPose {
    fn __repr__(&self) -> String {
        format!(
            "Pose(frame={}, time={}, solved={}, filled={:?}, rejected={:?})",
            self.frame,
            self.time,
            if self.solved { "True" } else { "False" },
            self.filled,
            self.rejected
        )
    }
}

/// `(rows, sensors, width)` of `positions`/`quaternions` read as float64.
fn frames_of(
    py: Python<'_>,
    name: &str,
    obj: &Bound<'_, PyAny>,
    n: usize,
    width: usize,
    many: bool,
) -> PyResult<Vec<f64>> {
    let a = arrays::read(py, name, obj)?;
    let (names, expected): (&[&str], Vec<Option<usize>>) = if many {
        (&["frames", "sensors", "3"], vec![None, Some(n), Some(width)])
    } else {
        (&["sensors", "3"], vec![Some(n), Some(width)])
    };
    let names: Vec<&str> = names
        .iter()
        .map(|s| {
            if *s == "3" {
                if width == 3 {
                    "3"
                } else {
                    "4"
                }
            } else {
                s
            }
        })
        .collect();
    arrays::expect_shape(name, &a.shape, &names, &expected)?;
    Ok(a.data)
}

fn rows(pos: &[f64], quat: &[f64]) -> (Vec<Vec3>, Vec<[f64; 4]>) {
    let p = pos.chunks_exact(3).map(|c| Vec3::new(c[0], c[1], c[2])).collect();
    let q = quat.chunks_exact(4).map(|c| [c[0], c[1], c[2], c[3]]).collect();
    (p, q)
}

#[pymethods]
impl PySession {
    #[new]
    #[pyo3(signature = (subject, sensors, fps = 120.0))]
    fn new(py: Python<'_>, subject: &Bound<'_, PyAny>, sensors: Vec<String>, fps: f64) -> PyResult<PySession> {
        let (subject, report) = if let Ok(cal) = subject.cast::<PyCalibration>() {
            let c = &cal.get().inner;
            (c.subject.clone(), c.report.clone())
        } else {
            let path: PathBuf = subject.extract().map_err(|_| {
                invalid("subject: expected a Calibration or the path of a subject file (calibration.json)")
            })?;
            crate::run(py, None, || bodycal_core::subject::file::read(&path))?
        };
        let labels: Vec<String> = subject.sensors().iter().map(|s| s.to_string()).collect();
        let joint_names = bodycal_core::export::arrays::joint_names(&subject);
        let refs: Vec<&str> = sensors.iter().map(String::as_str).collect();
        let inner =
            Session::new(subject, &report, &refs, fps, &SessionOptions::default()).map_err(crate::errors::to_py)?;
        for w in inner.warnings() {
            crate::errors::warn(py, w)?;
        }
        Ok(PySession { inner, n: sensors.len(), labels, joint_names })
    }

    /// Solves the next frame: ``positions`` ``(S, 3)`` (m) and
    /// ``quaternions`` ``(S, 4)`` ``(w, x, y, z)`` in the order of
    /// ``sensors`` (NaN = missing; a quaternion whose norm is outside
    /// 0.9-1.1 is a missing sample), at ``time`` seconds (default
    /// ``frame / fps``). The work runs with the GIL released.
    #[pyo3(signature = (positions, quaternions, time = None))]
    fn push(
        &mut self,
        py: Python<'_>,
        positions: &Bound<'_, PyAny>,
        quaternions: &Bound<'_, PyAny>,
        time: Option<f64>,
    ) -> PyResult<PyPose> {
        let pos = frames_of(py, "positions", positions, self.n, 3, false)?;
        let quat = frames_of(py, "quaternions", quaternions, self.n, 4, false)?;
        let (p, q) = rows(&pos, &quat);
        let inner = &mut self.inner;
        let pose = crate::run_quick(py, move || inner.push_quaternions(&p, &q, time).cloned())?;
        PyPose::new(py, &pose, &self.labels)
    }

    /// :meth:`push` of every frame of ``positions`` ``(F, S, 3)`` and
    /// ``quaternions`` ``(F, S, 4)`` in order (``times``: ``(F,)`` seconds,
    /// or None), in one call with the GIL released; a list of poses.
    #[pyo3(signature = (positions, quaternions, times = None))]
    fn push_many(
        &mut self,
        py: Python<'_>,
        positions: &Bound<'_, PyAny>,
        quaternions: &Bound<'_, PyAny>,
        times: Option<&Bound<'_, PyAny>>,
    ) -> PyResult<Vec<PyPose>> {
        let pos = frames_of(py, "positions", positions, self.n, 3, true)?;
        let quat = frames_of(py, "quaternions", quaternions, self.n, 4, true)?;
        let frames = pos.len() / (3 * self.n.max(1));
        if quat.len() / (4 * self.n.max(1)) != frames {
            return Err(invalid_take(format!(
                "quaternions: {} frames for {frames} frames of positions",
                quat.len() / (4 * self.n.max(1))
            )));
        }
        let times = match times {
            None => None,
            Some(t) => {
                let a = arrays::read(py, "times", t)?;
                arrays::expect_shape("times", &a.shape, &["frames"], &[Some(frames)])?;
                Some(a.data)
            }
        };
        let (n, inner) = (self.n, &mut self.inner);
        let poses = crate::run(py, None, move || {
            let mut out = Vec::with_capacity(frames);
            for f in 0..frames {
                // Ctrl-C between frames: the session keeps the frames solved so far
                bodycal_core::cancel::check();
                let (p, q) = rows(&pos[f * n * 3..(f + 1) * n * 3], &quat[f * n * 4..(f + 1) * n * 4]);
                out.push(inner.push_quaternions(&p, &q, times.as_ref().map(|t| t[f]))?.clone());
            }
            Ok(out)
        })?;
        poses.iter().map(|p| PyPose::new(py, p, &self.labels)).collect()
    }

    /// Solves the last frame pushed again on a copy of the session's state
    /// and throws the result away: the session and its next poses are
    /// unchanged. Called shortly (a fraction of a millisecond) before the
    /// next frame is due, it brings the solver back into the processor's
    /// caches, which at 120 Hz are cold again by the next frame: that
    /// frame is then solved about as fast as frames pushed back to back.
    /// Costs about one push; the GIL is released.
    fn rehearse(&mut self, py: Python<'_>) -> PyResult<()> {
        let inner = &mut self.inner;
        crate::run_quick(py, move || {
            inner.rehearse();
            Ok(())
        })
    }

    #[getter]
    fn joint_names(&self) -> Vec<String> {
        self.joint_names.clone()
    }

    #[getter]
    fn sensors(&self) -> Vec<String> {
        self.labels.clone()
    }

    #[getter]
    fn frames(&self) -> usize {
        self.inner.frames()
    }

    fn __repr__(&self) -> String {
        format!("Session({} sensors, {} frames pushed)", self.labels.len(), self.inner.frames())
    }
}
