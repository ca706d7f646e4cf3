//! Glitches rejected frame by frame: the causal form of the outlier rule of
//! step 1 and of a reused subject ([`crate::calibrate::robust::outliers`]).
//!
//! The take's rule weighs every joint gap against the take's median gap
//! (Tukey's biweight, weight zero at `c σ`, `σ = median / 1.538`, never
//! below 1 cm) and blames a sensor when all its fitted joints are at weight
//! zero. Live, the median of the frames seen so far stands in for the
//! take's: tracked per joint by the sign rule `m ← m (1 ± 1/256)` (it rises
//! while more gaps lie above it than below, so it settles on the median and
//! follows it over a few hundred frames), started from the calibration
//! take's rms gap (`median = 1.538 σ`, `rms = √3 σ` for an isotropic
//! normal). A sensor without a fitted joint (the head) is tested for
//! single-frame jumps as the take's rule does, against the line through its
//! last two accepted samples instead of the line between both neighbours;
//! a jump that stays (a step) is accepted from its second frame.

use crate::maths::{Mat3, Vec3};
use crate::subject::report::CalibrationReport;
use crate::subject::Subject;

/// Tukey's constant of the jump rule (`RobustOptions::default().c`).
const JUMP_C: f64 = crate::calibrate::robust::TUKEY_C;
/// Gaps below this (m) are never outliers (`RobustOptions::min_cutoff`).
const MIN_CUTOFF: f64 = 0.01;
/// Relative step of the running medians.
const MEDIAN_STEP: f64 = 1.0 / 256.0;
/// Frames a jump test looks back for an accepted sample (as the take's
/// rule looks for neighbours).
const REACH: usize = 3;

/// A running median by the sign rule; `NaN` until the first value.
#[derive(Clone, Copy, Debug)]
struct RunningMedian(f64);

impl RunningMedian {
    fn update(&mut self, x: f64) {
        if !x.is_finite() {
            return;
        }
        if !(self.0 > 0.0) {
            // the first value, or a median that fell to zero
            self.0 = x.max(1e-9);
        } else if x > self.0 {
            self.0 *= 1.0 + MEDIAN_STEP;
        } else if x < self.0 {
            self.0 *= 1.0 - MEDIAN_STEP;
        }
    }
}

/// A sensor without a fitted joint, tested for jumps.
#[derive(Clone, Debug)]
struct Jumper {
    sensor: usize,
    /// The last two accepted samples: (frame, position), the older first.
    last: [Option<(usize, Vec3)>; 2],
    median: RunningMedian,
    rejected_before: bool,
}

/// The per-frame rejection of a session.
#[derive(Clone, Debug)]
pub struct Rejector {
    /// Fitted joints: (parent sensor, child sensor), their joint vectors
    /// (`c_i` in the parent sensor, `l_j` in the child).
    pairs: Vec<(usize, usize)>,
    vectors: Vec<(Vec3, Vec3)>,
    medians: Vec<RunningMedian>,
    /// Tukey's constant of the joint gaps (step 1's `robust_c`).
    c: f64,
    of_sensor: Vec<Vec<usize>>,
    jumpers: Vec<Jumper>,
    bad: Vec<bool>,
}

impl Rejector {
    pub fn new(subject: &Subject, calibration: &CalibrationReport, c: f64) -> Rejector {
        let n = subject.sensors().len();
        let (pairs, _) = subject.sensor_pairs();
        let fitted: Vec<_> = subject.fitted_joints().collect();
        let vectors = fitted.iter().map(|j| (j.in_parent, j.in_child)).collect();
        let medians = fitted
            .iter()
            .map(|j| {
                let rms = calibration.joint(j.child).rms_gap_ls.unwrap_or(f64::NAN);
                RunningMedian(rms * 1.538 / 3f64.sqrt())
            })
            .collect();
        let mut of_sensor = vec![Vec::new(); n];
        for (k, &(i, j)) in pairs.iter().enumerate() {
            of_sensor[i].push(k);
            of_sensor[j].push(k);
        }
        let jumpers = (0..n)
            .filter(|&s| of_sensor[s].is_empty())
            .map(|sensor| Jumper {
                sensor,
                last: [None, None],
                median: RunningMedian(f64::NAN),
                rejected_before: false,
            })
            .collect();
        let bad = vec![false; pairs.len()];
        Rejector { pairs, vectors, medians, c, of_sensor, jumpers, bad }
    }

    /// The samples of frame `f` to reject, into `out` (subject sensors,
    /// ascending): `pos`/`rot` the frame as received (NaN = missing),
    /// `compensated` its positions with the soft tissue compensated.
    pub fn reject(&mut self, f: usize, pos: &[Vec3], rot: &[Mat3], compensated: &[Vec3], out: &mut Vec<usize>) {
        out.clear();
        let present = |i: usize| !pos[i].x.is_nan() && !rot[i].x_axis.x.is_nan();
        for (k, &(i, j)) in self.pairs.iter().enumerate() {
            self.bad[k] = false;
            if !(present(i) && present(j)) {
                continue;
            }
            let (c, l) = self.vectors[k];
            let g = ((compensated[i] + rot[i] * c) - (compensated[j] + rot[j] * l)).length();
            let m = &mut self.medians[k];
            // the scale of the frames before this one (causal), then this gap joins it
            let cut = if m.0 > 0.0 { (self.c * m.0 / 1.538).max(MIN_CUTOFF) } else { f64::INFINITY };
            self.bad[k] = g >= cut;
            m.update(g);
        }
        let bad = &self.bad;
        for (s, joints) in self.of_sensor.iter().enumerate() {
            if joints.is_empty() || !present(s) || !joints.iter().all(|&k| bad[k]) {
                continue;
            }
            if joints.len() == 1 {
                // one fitted joint: blame this sensor only if the other side
                // is consistent at its other joints (or has none)
                let k = joints[0];
                let (i, j) = self.pairs[k];
                let other = if i == s { j } else { i };
                let mut others = self.of_sensor[other].iter().filter(|&&q| q != k).peekable();
                if others.peek().is_some() && others.all(|&q| bad[q]) {
                    continue;
                }
            }
            out.push(s);
        }
        for jm in &mut self.jumpers {
            let s = jm.sensor;
            if !present(s) {
                continue;
            }
            let p = pos[s];
            if jm.last[1].is_some_and(|(b, _)| f - b > REACH) {
                // too long without a sample: no line to test against
                jm.last = [None, None];
            }
            let residual = match jm.last {
                [Some((a, pa)), Some((b, pb))] => {
                    let pred = pb + (pb - pa) * ((f - b) as f64 / (b - a) as f64);
                    (p - pred).length()
                }
                _ => f64::NAN,
            };
            let m = jm.median.0;
            let cut = if m > 0.0 { (4.0 * JUMP_C * m / 1.538).max(2.0 * MIN_CUTOFF) } else { f64::INFINITY };
            jm.median.update(residual);
            if residual > cut && !jm.rejected_before {
                jm.rejected_before = true;
                out.push(s);
                continue;
            }
            if residual > cut {
                // far again: a step, not a glitch; the line starts anew here
                jm.last = [None, None];
            }
            jm.rejected_before = false;
            jm.last = [jm.last[1], Some((f, p))];
        }
        out.sort_unstable();
    }
}
