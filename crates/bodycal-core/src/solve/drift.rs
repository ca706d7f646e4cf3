//! The sensors' relative drift taken out of their positions before step 2
//! (beyond the seed: its spring model assumes the positions carry no slow
//! error).
//!
//! A tracker's positions wander slowly (a magnetic field's distortion as
//! the subject moves through it, an optical cluster's skin): each sensor by
//! its own offset `δ_i(t)`. At a joint between sensors `i` (parent side)
//! and `k` the gap of seed eqs. (1)-(5), `g = p_i + R_i c_i - p_k - R_k l_k`,
//! then carries `δ_i - δ_k`, which step 2 closes by turning the bones
//! (eqs. 8-19 act on the bones' end points); the sensors' rotations carry no
//! such error, so the turn is an error of its own. Here each fitted joint's
//! gap is filtered over time, causally (an exponential average of time
//! constant [`DRIFT_SECONDS`]), and every sensor is moved so that the
//! filtered gaps close by translation: along the tree of fitted joints from
//! each group's first sensor, `D_child = D_parent - ḡ`, then the group's mean
//! of `D` removed (what every sensor of a group shares is not seen in any
//! gap, and is left as measured), and `p ← p - D`. What the filter does not
//! follow (the gaps' fast part) is left to step 2.
//!
//! NOTE: causal, frame by frame, so that a live session
//! ([`crate::live::Session`]) does the same to each frame as it arrives and
//! stays the take's solve bit for bit.

use crate::maths::{Mat3, Quat, Vec3};
use crate::subject::Subject;
use crate::take::Take;

/// Time constant (s) of the filter of the joint gaps.
///
/// NOTE: chosen on the development part of the accuracy suite (`--part
/// dev`, seed 1, long takes, mean over the combinations of the median):
/// without the filter 3.46 mm realistic, 6.54 hard; at 0.1 s 3.20 / 6.04; at
/// 0.3 s 3.21 / 6.05; the short takes (seeds 1-2) 6.20 / 12.18 without,
/// 6.19 / 12.17 at 0.1 s. On the CMU 131 walks (`eval --repeat 6`) hard
/// noise: 5.0 mm without, 4.5 at 0.03-0.3 s, 4.6-4.8 at 1-3 s, 5.5 with no
/// averaging at all (each frame's gaps closed by translation: their white
/// noise moves the sensors). Since step 1 fits the slow offsets too, the
/// development part at seed 1 (long takes, realistic / hard) is flat in it:
/// 2.76 / 5.69 mm at 0.1 s, 2.77 / 5.68 at 0.2 s, 2.78 / 5.72 at 0.4 s.
pub const DRIFT_SECONDS: f64 = 0.1;

/// One fitted joint: its child segment, its parent's segment (sensored),
/// its two sensors and vectors.
#[derive(Clone, Debug)]
struct Joint {
    parent_segment: usize,
    child_segment: usize,
    parent_sensor: usize,
    child_sensor: usize,
    in_parent: Vec3,
    in_child: Vec3,
}

/// The filter's state across frames.
#[derive(Clone, Debug)]
pub struct DriftFilter {
    joints: Vec<Joint>,
    /// Per segment: its sensor, and the fitted joint (index into `joints`)
    /// to its parent where there is one; segments in template order
    /// (parents first).
    segments: Vec<Option<(usize, Option<usize>)>>,
    /// The weight of a new gap, `1 - exp(-1 / (T fps))`.
    alpha: f64,
    /// Each joint's filtered gap (`None` before its first frame with both
    /// sensors).
    filtered: Vec<Option<Vec3>>,
    /// The groups of two or more sensored segments joined by fitted joints,
    /// each in segment order.
    groups: Vec<Vec<usize>>,
    /// Work: `D` per segment.
    shift: Vec<Vec3>,
}

impl DriftFilter {
    /// The filter of `cal`'s fitted joints at `fps` frames a second: the
    /// rate of the subject's calibration take (`CalibrationReport::fps`), which
    /// a take's solve and a live session share (a session's own rate, given
    /// or read from its frames' times, need not be the take's to the last
    /// digit), to a thousandth of a frame a second; a take at another rate
    /// has the time constant in that ratio (the figures below hardly move
    /// between 0.03 and 0.3 s).
    pub fn new(cal: &Subject, fps: f64) -> DriftFilter {
        let ns = cal.segments.len();
        let joints: Vec<Joint> = cal
            .fitted_joints()
            .map(|j| {
                let (i, k) = cal.joint_sensors(j).expect("a fitted joint joins two sensors");
                Joint {
                    parent_segment: j.parent,
                    child_segment: j.child,
                    parent_sensor: i,
                    child_sensor: k,
                    in_parent: j.in_parent,
                    in_child: j.in_child,
                }
            })
            .collect();
        let segments: Vec<Option<(usize, Option<usize>)>> = (0..ns)
            .map(|s| cal.segments[s].sensor.map(|i| (i, joints.iter().position(|j| j.child_segment == s))))
            .collect();
        // the groups: segments in template order, parents first
        let mut group = vec![usize::MAX; ns];
        for s in 0..ns {
            if let Some((_, joint)) = segments[s] {
                group[s] = joint.map_or(s, |q| group[joints[q].parent_segment]);
            }
        }
        let groups = (0..ns)
            .map(|g| (0..ns).filter(|&s| segments[s].is_some() && group[s] == g).collect::<Vec<usize>>())
            .filter(|m| m.len() >= 2)
            .collect();
        // to a thousandth of a frame a second: the same filter from a subject
        // in memory and from its file (which keeps the rate to 1e-9)
        let fps = if fps.is_finite() && fps > 0.0 { ((fps * 1e3).round() / 1e3).max(1e-3) } else { 120.0 };
        let alpha = 1.0 - (-1.0 / (DRIFT_SECONDS * fps)).exp();
        DriftFilter { filtered: vec![None; joints.len()], joints, segments, alpha, groups, shift: vec![Vec3::ZERO; ns] }
    }

    /// Filters one frame's gaps and moves its sensors: `positions` and
    /// `quats` one frame's samples in the subject's sensor order, `filled(i)`
    /// whether sensor `i`'s sample was filled (missing or an outlier; a take's
    /// fill and a session's hold differ, so the filters see only what was
    /// measured: a joint with a filled sensor holds its filter). A missing
    /// sample (NaN) is not moved.
    pub fn apply(&mut self, positions: &mut [Vec3], quats: &[Quat], filled: impl Fn(usize) -> bool) {
        for (j, f) in self.joints.iter().zip(self.filtered.iter_mut()) {
            let (i, k) = (j.parent_sensor, j.child_sensor);
            if filled(i) || filled(k) || !(present(positions, quats, i) && present(positions, quats, k)) {
                continue;
            }
            let (ri, rk) = (Mat3::from_quat(quats[i]), Mat3::from_quat(quats[k]));
            // the gap of seed eqs. (1)-(5) with the subject's vectors
            let g = positions[i] + ri * j.in_parent - positions[k] - rk * j.in_child;
            if !g.is_finite() {
                continue;
            }
            *f = Some(match *f {
                None => g,
                Some(x) => x + (g - x) * self.alpha,
            });
        }
        // D along the tree (parents first), then each group's mean removed
        for s in 0..self.segments.len() {
            if let Some((_, joint)) = self.segments[s] {
                self.shift[s] = match joint {
                    Some(q) => self.shift[self.joints[q].parent_segment] - self.filtered[q].unwrap_or(Vec3::ZERO),
                    None => Vec3::ZERO,
                };
            }
        }
        for members in &self.groups {
            let mean = members.iter().fold(Vec3::ZERO, |a, &s| a + self.shift[s]) / members.len() as f64;
            for &s in members {
                let i = self.segments[s].expect("a group's segments carry sensors").0;
                if present(positions, quats, i) {
                    positions[i] -= self.shift[s] - mean;
                }
            }
        }
    }
}

/// The filter over a whole take in place (`filled`: the samples the take's
/// fill made, `(frame, sensor)`).
pub fn take_out(cal: &Subject, take: &mut Take, filled: &[(usize, usize)], fps: f64) {
    let n = take.n_sensors().max(1);
    let mut was_filled = vec![false; take.positions.len()];
    for &(f, i) in filled {
        was_filled[take.idx(f, i)] = true;
    }
    let mut filter = DriftFilter::new(cal, fps);
    for ((p, q), w) in take.positions.chunks_mut(n).zip(take.quats.chunks(n)).zip(was_filled.chunks(n)) {
        filter.apply(p, q, |i| w[i]);
    }
}

/// Frames `frames` of a solution's take (its `prepared` take, `filled` the
/// samples its fill made) as the relaxation saw them, for the report's
/// figures, which redraw steps 2-3: the filter run over every frame up to
/// the last of them; a take of those frames, in that order.
pub fn frames_as_relaxed(cal: &Subject, take: &Take, filled: &[(usize, usize)], frames: &[usize], fps: f64) -> Take {
    let n = take.n_sensors();
    let last = frames.iter().map(|&f| f + 1).max().unwrap_or(0).min(take.frames);
    let mut was_filled = vec![false; last * n];
    for &(f, i) in filled.iter().filter(|&&(f, _)| f < last) {
        was_filled[f * n + i] = true;
    }
    let mut filter = DriftFilter::new(cal, fps);
    let mut rows = std::collections::BTreeMap::new();
    let mut row = vec![Vec3::ZERO; n];
    for f in 0..last {
        row.copy_from_slice(&take.positions[f * n..(f + 1) * n]);
        filter.apply(&mut row, &take.quats[f * n..(f + 1) * n], |i| was_filled[f * n + i]);
        if frames.contains(&f) {
            rows.insert(f, row.clone());
        }
    }
    let kept: Vec<usize> = frames.iter().copied().filter(|f| rows.contains_key(f)).collect();
    let positions = kept.iter().flat_map(|f| rows[f].iter().copied()).collect();
    let quats = kept.iter().flat_map(|&f| take.quats[f * n..(f + 1) * n].iter().copied()).collect();
    take.with_samples(take.sensors.clone(), kept.len(), positions, quats)
}

/// Whether sensor `i` is present in a frame's samples (no NaN).
fn present(positions: &[Vec3], quats: &[Quat], i: usize) -> bool {
    !positions[i].x.is_nan() && !quats[i].x.is_nan()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The default subject's sensors at rest on a clean take, calibrated.
    fn subject_and_take() -> (Subject, Take) {
        let motion = crate::analysis::simulate::read_motions(&[std::path::PathBuf::from(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../data/cmu/131_01.bvh"
        ))])
        .unwrap();
        let opts = crate::analysis::simulate::SimulateOptions {
            noise: crate::analysis::simulate::NoiseLevel::Clean,
            seed: 2,
            ..Default::default()
        };
        let (take, _) = crate::analysis::simulate::simulate(&motion, &opts).unwrap();
        let template = crate::Template::default_template();
        let cal = crate::calibrate(&take, &template, &Default::default()).unwrap();
        let binding = crate::subject::bind::Binding::for_template(&cal.subject.template, &take).unwrap();
        (cal.subject, binding.apply(take))
    }

    #[test]
    fn a_sensors_slow_offset_is_shared_out_and_a_clean_take_stays() {
        let (subject, take) = subject_and_take();
        let n = take.n_sensors();
        let frames = take.frames.min(600);
        let row = |f: usize| take.positions[f * n..(f + 1) * n].to_vec();
        let quats = |f: usize| &take.quats[f * n..(f + 1) * n];
        // a clean take's gaps are closed already: every sensor stays (to rounding)
        let mut filter = DriftFilter::new(&subject, take.fps);
        for f in 0..frames {
            let mut p = row(f);
            filter.apply(&mut p, quats(f), |_| false);
            let moved = p.iter().zip(row(f)).map(|(a, b)| (*a - b).length()).fold(0.0, f64::max);
            assert!(moved < 1e-9, "frame {f}: {moved} m");
        }
        // one sensor (the left forearm's) 6 mm off from the start: it is moved
        // back by 6 (m - 1) / m mm and every other sensor of its group of m by
        // 6 / m mm, so that all of them end 6 / m mm off (the group's mean of
        // the offsets, which no gap shows, is kept)
        let k = take.sensor_index("l_forearm").unwrap();
        let off = Vec3::new(0.006, 0.0, 0.0);
        let mut filter = DriftFilter::new(&subject, take.fps);
        let mut last = Vec::new();
        for f in 0..frames {
            let mut p = row(f);
            p[k] += off;
            filter.apply(&mut p, quats(f), |_| false);
            last = p.iter().zip(row(f)).map(|(a, b)| *a - b).collect();
        }
        let seg = |i: usize| subject.segments.iter().position(|g| g.sensor == Some(i)).unwrap();
        let members = filter.groups.iter().find(|m| m.contains(&seg(k))).expect("the forearm's group");
        let group: Vec<usize> = (0..n).filter(|&i| members.contains(&seg(i))).collect();
        let m = group.len() as f64;
        assert!(m >= 5.0, "{group:?}");
        for &i in &group {
            assert!((last[i] - off / m).length() < 1e-6, "sensor {i}: {:?} vs {:?}", last[i], off / m);
        }
        // a sensor outside the group is not moved
        let other = (0..n).find(|i| !group.contains(i)).expect("the legs' group");
        assert!(last[other].length() < 1e-9);
    }

    #[test]
    fn the_frames_the_figures_redraw_are_the_takes_as_the_relaxation_saw_them() {
        let (subject, mut take) = subject_and_take();
        // a slow offset on two sensors, and one filled sample the filters skip
        let n = take.n_sensors();
        for f in 0..take.frames {
            let t = f as f64 / take.fps;
            take.positions[f * n + 3] += Vec3::new(0.004 * (t / 3.0).sin(), 0.0, 0.002);
            take.positions[f * n + 9] += Vec3::new(0.0, 0.003 * (t / 2.0).cos(), 0.0);
        }
        let filled = vec![(40, 9)];
        let mut whole = take.clone();
        take_out(&subject, &mut whole, &filled, take.fps);
        assert_ne!(whole.positions, take.positions);
        let frames = [0, 7, 399, 400, 7];
        let some = frames_as_relaxed(&subject, &take, &filled, &frames, take.fps);
        assert_eq!(some.frames, frames.len());
        for (r, &f) in frames.iter().enumerate() {
            for i in 0..n {
                assert_eq!(
                    some.position(r, i).to_array().map(f64::to_bits),
                    whole.position(f, i).to_array().map(f64::to_bits)
                );
                assert_eq!(some.quats[r * n + i], take.quats[f * n + i]);
            }
        }
    }
}
