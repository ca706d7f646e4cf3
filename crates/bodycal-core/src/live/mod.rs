//! Live: a calibrated subject solved frame by frame as the samples arrive.
//!
//! A [`Session`] does to each frame what the whole-take solve
//! ([`crate::solve::solve_with_subject`]) does to a take, causally: nothing
//! is read from a later frame. Per frame: the samples put into the subject's
//! sensor order (unknown labels ignored), glitches rejected against the
//! subject's joint vectors ([`reject`]), the soft tissue compensated, the
//! missing and rejected samples held from the frames before ([`hold`]), the
//! sensors' relative drift taken out ([`crate::solve::drift`]), the
//! relaxation of step 2 warm from the frame before (seed 3.2.2, chains
//! included; [`crate::relax::Model::relax_next`]) and the joining of 3.2.4.
//!
//! NOTE: on a complete take, a session's frames are the take's solve bit
//! for bit: the relaxation's chunks restart cold at the same frames (see
//! [`crate::relax::Model::relax_next`]; warm at every frame instead, the
//! hands' and feet's free roll made them differ by up to 0.2 degrees on
//! the test take). Filled frames differ: the take's fill interpolates
//! towards the next frame present, a session can only hold the last (on
//! the test take with dropouts and glitches, up to 15 mm in the filled
//! frames, and 0.06 mm, 0.12 degrees in the others, whose warm starts
//! follow the filled frames' until the next chunk: most in the first frame
//! after a dropout). The drift filter ([`crate::solve::drift`]) sees only
//! measured samples, so its state is the take's in every frame.

pub mod hold;
pub mod pose;
pub mod reject;

pub use pose::Pose;

use crate::error::{Error, Result, Warning};
use crate::maths::{Mat3, Pose as Rigid, Quat, Vec3};
use crate::relax::{Live, Model, RelaxOptions};
use crate::subject::bind::Binding;
use crate::subject::report::CalibrationReport;
use crate::subject::Subject;
use crate::take::Take;

/// Options of a session: the relaxation's, and the joint gaps' Tukey
/// constant of the glitch test (step 1's `robust_c`).
#[derive(Clone, Debug)]
pub struct SessionOptions {
    pub relax: RelaxOptions,
    pub robust_c: f64,
}

impl Default for SessionOptions {
    fn default() -> Self {
        SessionOptions {
            relax: RelaxOptions::default(),
            robust_c: crate::calibrate::CalibrateOptions::default().robust_c,
        }
    }
}

/// A subject solved frame by frame (see the module documentation).
pub struct Session {
    subject: Subject,
    model: Model,
    /// Which input column holds each of the subject's sensors.
    binding: Binding,
    /// Input columns per frame.
    inputs: usize,
    warnings: Vec<Warning>,
    fps: f64,
    /// The last frame's samples in the subject's order as received: the
    /// positions, the rotations as a take holds them (quaternions) and
    /// their matrices.
    raw_pos: Vec<Vec3>,
    raw_quat: Vec<Quat>,
    raw_rot: Vec<Mat3>,
    /// The last frame's time as pushed.
    raw_time: Option<f64>,
    /// Everything a frame's solve changes.
    st: State,
}

/// What solving a frame reads from the frames before and writes: the
/// relaxation's warm start, the glitch test's and the hold's memories, the
/// joining's previous rotations, the work arrays and the pose.
#[derive(Clone)]
struct State {
    live: Live,
    /// One frame in the subject's order, as the relaxation reads it.
    frame: Take,
    /// The frame's rotation matrices after the glitch test.
    rot: Vec<Mat3>,
    compensated: Vec<Vec3>,
    reject: reject::Rejector,
    hold: hold::Hold,
    drift: crate::solve::drift::DriftFilter,
    rejected: Vec<usize>,
    state: Vec<Rigid>,
    work: Vec<Rigid>,
    global: Vec<Quat>,
    prev_local: Vec<Quat>,
    started: bool,
    frames: usize,
    pose: Pose,
}

impl Session {
    /// A session of `subject` (with the report of its calibration take,
    /// whose rms gaps start the glitch test's scales) on sensors that arrive
    /// labelled `sensors`, in that order; `fps` gives a frame's time when
    /// none is pushed with it. Every sensor of the subject must be among the
    /// labels (a missing one would be a sensor never measured); labels the
    /// subject does not know are ignored, with one warning.
    pub fn new(
        subject: Subject,
        calibration: &CalibrationReport,
        sensors: &[&str],
        fps: f64,
        opts: &SessionOptions,
    ) -> Result<Session> {
        if !(fps.is_finite() && fps > 0.0) {
            return Err(Error::InvalidInput(format!("frame rate {fps} is not a positive number")));
        }
        let own = subject.sensors();
        let binding =
            Binding::of_labels(&own, sensors, "live", |c| format!("live sensor {c}"), &subject.template.describe())?;
        let warnings: Vec<Warning> = binding.warning_for("live").into_iter().collect();
        let inputs = sensors.len();
        let n = own.len();
        let labels = own.iter().map(|s| s.to_string()).collect();
        let frame = Take::new(labels, fps, vec![Vec3::NAN; n], vec![Mat3::NAN; n], "live")?;
        let model = Model::new(&subject, &opts.relax);
        let ns = subject.segments.len();
        Ok(Session {
            st: State {
                live: model.live(),
                reject: reject::Rejector::new(&subject, calibration, opts.robust_c),
                hold: hold::Hold::new(&subject),
                drift: crate::solve::drift::DriftFilter::new(&subject, calibration.fps),
                frame,
                rot: vec![Mat3::NAN; n],
                compensated: vec![Vec3::NAN; n],
                rejected: Vec::new(),
                state: vec![Rigid::IDENTITY; ns.max(1)],
                work: vec![Rigid::IDENTITY; ns.max(1)],
                global: vec![Quat::IDENTITY; ns],
                prev_local: vec![Quat::NAN; ns],
                started: false,
                frames: 0,
                pose: Pose::new(ns),
            },
            model,
            binding,
            inputs,
            warnings,
            fps,
            raw_pos: vec![Vec3::NAN; n],
            raw_quat: vec![Quat::NAN; n],
            raw_rot: vec![Mat3::NAN; n],
            raw_time: None,
            subject,
        })
    }

    pub fn subject(&self) -> &Subject {
        &self.subject
    }

    /// The binding's warnings (ignored labels).
    pub fn warnings(&self) -> &[Warning] {
        &self.warnings
    }

    /// Frames pushed so far.
    pub fn frames(&self) -> usize {
        self.st.frames
    }

    pub fn fps(&self) -> f64 {
        self.fps
    }

    /// The last frame solved (or not), as [`Session::push`] returned it.
    pub fn last(&self) -> &Pose {
        &self.st.pose
    }

    /// Solves the next frame: one position and rotation matrix per input
    /// sensor, in the order of the session's labels (NaN = missing; a
    /// matrix that is no rotation must be made NaN by the caller, as the
    /// take's readers do).
    pub fn push(&mut self, positions: &[Vec3], rotations: &[Mat3], time: Option<f64>) -> Result<&Pose> {
        self.check_len(positions.len(), rotations.len())?;
        self.load(|c| {
            let (p, r) = (positions[c], rotations[c]);
            // made exactly orthonormal, as `Take::new` makes a take's
            (p.is_finite() && r.is_finite()).then(|| (p, crate::take::orthonormal_quat(&r)))
        });
        Ok(self.solve_frame(time))
    }

    /// [`Session::push`] with the rotations as a take holds them
    /// ([`Take::quats`]): a frame of a take pushed so is solved bit for bit
    /// as the take's solve solves it.
    pub fn push_take_quats(&mut self, positions: &[Vec3], quats: &[Quat], time: Option<f64>) -> Result<&Pose> {
        self.check_len(positions.len(), quats.len())?;
        self.load(|c| {
            let (p, q) = (positions[c], quats[c]);
            (p.is_finite() && q.is_finite()).then_some((p, q))
        });
        Ok(self.solve_frame(time))
    }

    /// [`Session::push`] with quaternions `(w, x, y, z)`, made into
    /// rotations as a take's are ([`crate::take::sample_from_wxyz`]: a norm
    /// outside 0.9-1.1 is a missing sample).
    pub fn push_quaternions(
        &mut self,
        positions: &[Vec3],
        quats_wxyz: &[[f64; 4]],
        time: Option<f64>,
    ) -> Result<&Pose> {
        self.check_len(positions.len(), quats_wxyz.len())?;
        self.load(|c| {
            let mut p = positions[c];
            let (q, _) = crate::take::sample_quat_from_wxyz(&mut p, &quats_wxyz[c]);
            (!p.x.is_nan()).then_some((p, q))
        });
        Ok(self.solve_frame(time))
    }

    /// Puts the frame's samples into `raw_*` in the subject's order: `sample`
    /// gives input column `c`'s position and rotation (as a take holds it),
    /// `None` when missing.
    fn load(&mut self, sample: impl Fn(usize) -> Option<(Vec3, Quat)>) {
        self.raw_pos.fill(Vec3::NAN);
        self.raw_quat.fill(Quat::NAN);
        self.raw_rot.fill(Mat3::NAN);
        for (k, &c) in self.binding.columns().iter().enumerate() {
            if let Some((p, q)) = sample(c) {
                self.raw_pos[k] = p;
                self.raw_quat[k] = q;
                self.raw_rot[k] = Mat3::from_quat(q);
            }
        }
    }

    fn check_len(&self, np: usize, nr: usize) -> Result<()> {
        let n = self.inputs;
        if np != n || nr != n {
            return Err(Error::InvalidInput(format!(
                "a frame of {np} positions and {nr} rotations for a session of {n} sensors"
            )));
        }
        Ok(())
    }

    /// The frame in `raw_pos`/`raw_rot` (subject order) solved into `pose`.
    fn solve_frame(&mut self, time: Option<f64>) -> &Pose {
        self.raw_time = time;
        let raw = (&self.raw_pos[..], &self.raw_quat[..], &self.raw_rot[..]);
        solve(&self.subject, &self.model, self.fps, raw, &mut self.st, time);
        &self.st.pose
    }

    /// Solves the last frame pushed again on a copy of the session's state
    /// and throws the result away: the session, its next poses and
    /// [`Session::last`] are unchanged bit for bit. What it is for is the
    /// processor's caches: at 120 Hz, other work that runs on the solving
    /// core between two frames evicts the solver's code and data, and the
    /// next frame is solved slower than one right after another; a caller
    /// that knows when the next frame is due rehearses shortly before it
    /// (`bodycal-rs stream` does, from the frames' intervals).
    /// Costs about one frame's solve; nothing before the first push.
    pub fn rehearse(&mut self) {
        if self.st.frames == 0 {
            return;
        }
        let mut spare = self.st.clone();
        // the last frame again, under its own number
        spare.frames -= 1;
        let raw = (&self.raw_pos[..], &self.raw_quat[..], &self.raw_rot[..]);
        solve(&self.subject, &self.model, self.fps, raw, &mut spare, self.raw_time);
        std::hint::black_box(&spare.pose);
    }
}

/// One frame's samples (`raw`: positions, take quaternions and matrices in
/// the subject's order) solved into `st.pose`, from and into the state of
/// the frames before.
fn solve(
    subject: &Subject,
    model: &Model,
    fps: f64,
    (raw_pos, raw_quat, raw_rot): (&[Vec3], &[Quat], &[Mat3]),
    st: &mut State,
    time: Option<f64>,
) {
    let f = st.frames;
    st.frames += 1;
    let n = raw_pos.len();
    let tissue = &subject.soft_tissue;
    // the glitch test sees the frame compensated as received (as the
    // take's outliers are found on the compensated take)
    st.compensated.copy_from_slice(raw_pos);
    compensate(tissue, &mut st.compensated, raw_rot);
    st.reject.reject(f, raw_pos, raw_rot, &st.compensated, &mut st.rejected);
    let (pos, quats, rot) = (&mut st.frame.positions[..n], &mut st.frame.quats[..n], &mut st.rot[..n]);
    pos.copy_from_slice(raw_pos);
    quats.copy_from_slice(raw_quat);
    rot.copy_from_slice(raw_rot);
    for &s in &st.rejected {
        pos[s] = Vec3::NAN;
        quats[s] = Quat::NAN;
        rot[s] = Mat3::NAN;
    }
    // then compensated without its rejected samples, and filled
    compensate(tissue, pos, rot);
    let pose = &mut st.pose;
    st.hold.fill(pos, quats, &mut pose.filled);
    pose.frame = f;
    pose.time = time.unwrap_or(f as f64 / fps);
    pose.rejected.clone_from(&st.rejected);
    if pos.iter().any(|p| p.x.is_nan()) {
        // nothing to hold a missing sensor by (no sensor present, none seen)
        pose.clear();
        return;
    }
    // the sensors' relative drift out of their positions, as the take's solve does
    let filled = &pose.filled;
    st.drift.apply(&mut st.frame.positions[..n], &st.frame.quats[..n], |i| filled.contains(&i));
    let stats = model.relax_next(&mut st.live, &st.frame, 0, &mut st.state);
    if !st.state.iter().all(|p| p.t.is_finite() && p.r.is_finite()) {
        // samples too far out for the arithmetic (finite, but beyond any
        // body): this frame is not solved, and the next starts afresh
        // rather than warm from it
        st.live = model.live();
        pose.clear();
        return;
    }
    let cap = model.step_cap();
    pose.steps = stats.steps;
    pose.chain_steps = stats.chain_steps;
    pose.not_converged = stats.steps >= cap || stats.chain_steps >= cap;
    // the relaxed segment poses (chains closed), their gaps, then joined
    model.closed_segments(&mut st.state, &mut st.work);
    let (cal, relaxed) = (subject, &st.state);
    for (s, g) in pose.gaps.iter_mut().enumerate() {
        *g = match &cal.joints[s] {
            Some(j) => (relaxed[j.parent].apply(j.in_parent) - relaxed[s].apply(cal.segments[s].proximal)).length(),
            None => 0.0,
        };
    }
    crate::solve::join::join(cal, relaxed, &mut pose.segments);
    let prev = st.started.then_some(&st.prev_local[..]);
    pose.derive(cal, prev, &mut st.global);
    pose.solved = true;
    st.prev_local.copy_from_slice(&pose.local_rotations);
    st.started = true;
}

/// The soft-tissue compensation of one frame in place, in the arithmetic
/// and model order of [`crate::subject::soft_tissue::SoftTissue::compensate_in_place`].
fn compensate(st: &crate::subject::soft_tissue::SoftTissue, pos: &mut [Vec3], rot: &[Mat3]) {
    for m in &st.sensors {
        if let Some(d) = m.offset_at(pos, rot) {
            pos[m.sensor] += rot[m.sensor] * d;
        }
    }
}
