//! Arrays for front ends (Python): per-frame joint positions, rotations and
//! gaps of a solved take, the fixed-joint-vector joint positions of a
//! calibration, and the checks an in-memory take or a reused calibration
//! needs. Everything is indexed `frame * joints + joint`, with one "joint"
//! per template segment (its proximal joint; the root point for the root),
//! in template order.

use crate::maths::{Quat, Vec3};
use crate::solve::Solution;
use crate::subject::Subject;
use crate::take::Take;
use rayon::prelude::*;

/// Frames per parallel work item (fixed, so results never depend on the
/// thread count; there is no reduction here anyway).
const CHUNK: usize = 1024;

/// Runs `per_frame(f, out)` for every frame in parallel over fixed chunks,
/// each call filling the `width` values of frame `f`.
fn per_frame<T: Copy + Send + Sync>(
    frames: usize,
    width: usize,
    fill: T,
    per_frame: impl Fn(usize, &mut [T]) + Sync,
) -> Vec<T> {
    let mut out = vec![fill; frames * width];
    if width == 0 {
        return out;
    }
    out.par_chunks_mut(CHUNK * width).enumerate().for_each(|(c, chunk)| {
        for (k, row) in chunk.chunks_mut(width).enumerate() {
            per_frame(c * CHUNK + k, row);
        }
    });
    out
}

/// The joint names of the arrays' joint axis: each segment's joint to its
/// parent (the root joint for the root), in template order.
pub fn joint_names(cal: &Subject) -> Vec<String> {
    cal.template.segments.iter().map(|s| s.joint.clone()).collect()
}

/// World joint centres of the joined motion (m), `frame * joints + joint`:
/// each segment's proximal joint, the root point for the root
/// ([`Solution::joint_positions`] for every frame).
pub fn joint_positions(sol: &Solution) -> Vec<Vec3> {
    let cal = &sol.subject;
    per_frame(sol.frames, cal.segments.len(), Vec3::ZERO, |f, row| {
        for ((o, s), p) in row.iter_mut().zip(&cal.segments).zip(sol.joined_frame(f)) {
            *o = p.apply(s.proximal);
        }
    })
}

/// BVH local rotation of every joint (rest -> current, relative to the
/// parent joint; world for the root), `frame * joints + joint`, as unit
/// quaternions: `parent⁻¹ · own` of [`crate::export::bvh::global_rotations`]. The
/// sign of each joint's quaternion is continuous over frames (the first frame
/// has `w >= 0`, every later one the sign closest to the frame before).
pub fn local_rotations(sol: &Solution) -> Vec<Quat> {
    let cal = &sol.subject;
    let ns = cal.segments.len();
    let mut out = per_frame(sol.frames, ns, Quat::IDENTITY, |f, row| {
        let g = crate::export::bvh::global_rotations(cal, sol.joined_frame(f));
        for (s, o) in row.iter_mut().enumerate() {
            let q = match cal.template.segments[s].parent {
                None => g[s],
                Some(p) => g[p].conjugate() * g[s],
            };
            *o = q.normalize();
        }
    });
    // NOTE: q and -q are the same rotation; a sign that follows the previous
    // frame keeps the quaternion curves continuous (for filtering, slerp).
    for s in 0..ns {
        let mut prev: Option<Quat> = None;
        for f in 0..sol.frames {
            let q = &mut out[f * ns + s];
            let flip = match prev {
                None => q.w < 0.0,
                Some(p) => p.dot(*q) < 0.0,
            };
            if flip {
                *q = -*q;
            }
            prev = Some(*q);
        }
    }
    out
}

/// Gap (m) at every joint of the relaxed bones, before the final joining,
/// `frame * joints + joint` (0 for the root): the distance between the
/// parent's and the child's end of the joint, the per-frame values whose rms
/// is `rms_gap_relaxed` in `calibration.json`.
pub fn relaxed_gaps(sol: &Solution) -> Vec<f64> {
    sol.gaps.clone()
}

/// Relaxation steps per frame: (sensored skeleton, chains).
pub fn steps(sol: &Solution) -> (Vec<u32>, Vec<u32>) {
    sol.stats.iter().map(|s| (s.steps, s.chain_steps)).unzip()
}

/// Joint centres from the fixed joint vectors of step 1 alone (m),
/// `frame * joints + joint`: for a joint between two sensored segments the
/// midpoint of the two sensors' estimates `p_i + R_i c_i` and
/// `p_j + R_j l_j`; for a joint with one sensored side (the ends of the
/// unsensored chains) that side's estimate; for the root its sensor's
/// estimate of the root point. NaN inside the chains (no sensor) and where a
/// needed sample is missing. `take` must hold the calibration's sensors in
/// the calibration's columns (see [`for_take`]).
pub fn fixed_joint_positions(cal: &Subject, take: &Take) -> Vec<Vec3> {
    let ns = cal.segments.len();
    let at = |f: usize, s: usize, x: Vec3| -> Option<Vec3> {
        let i = cal.segments[s].sensor?;
        take.is_valid(f, i).then(|| take.position(f, i) + take.rotation(f, i) * x)
    };
    per_frame(take.frames, ns, Vec3::NAN, |f, row| {
        for (s, o) in row.iter_mut().enumerate() {
            let est = match &cal.joints[s] {
                None => at(f, s, cal.segments[s].proximal),
                Some(j) => {
                    let parent_side = cal.segments[j.parent].sensor.map(|_| at(f, j.parent, j.in_parent));
                    let child_side = cal.segments[s].sensor.map(|_| at(f, s, j.in_child));
                    match (parent_side, child_side) {
                        (Some(Some(a)), Some(Some(b))) => Some((a + b) * 0.5),
                        (Some(a), None) => a,
                        (None, Some(b)) => b,
                        _ => None,
                    }
                }
            };
            *o = est.unwrap_or(Vec3::NAN);
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::simulate::{self, NoiseLevel, SimulateOptions};
    use crate::solve::{self, NoProgress, SolveOptions};
    use crate::subject::template::Template;

    fn solved(frames: usize) -> (Take, Solution) {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/cmu");
        let motion = simulate::read_motions(&[dir.join("131_01.bvh")]).unwrap();
        let opts = SimulateOptions { noise: NoiseLevel::Realistic, ..Default::default() };
        let (take, _) = simulate::simulate(&motion, &opts).unwrap();
        let take = take.slice(0, frames);
        let sol = solve::solve(&take, &Template::default_template(), &SolveOptions::default(), &NoProgress).unwrap();
        (take, sol)
    }

    #[test]
    fn arrays_agree_with_the_solution_and_its_report() {
        let (take, sol) = solved(600);
        let ns = sol.segments();
        let pos = joint_positions(&sol);
        assert_eq!(pos.len(), sol.frames * ns);
        for f in [0, 17, 599] {
            assert_eq!(&pos[f * ns..(f + 1) * ns], &sol.joint_positions(f)[..]);
        }
        // rms over frames of the per-frame gaps = the report's rms gaps
        let gaps = relaxed_gaps(&sol);
        for s in 0..ns {
            let rms = (0..sol.frames).map(|f| gaps[f * ns + s].powi(2)).sum::<f64>() / sol.frames as f64;
            match sol.report.rms_gap_relaxed[s] {
                Some(r) => assert!((rms.sqrt() - r).abs() < 1e-12, "{s}: {} vs {r}", rms.sqrt()),
                None => assert_eq!(rms, 0.0),
            }
        }
        // local rotations compose back to the global ones, signs continuous
        let local = local_rotations(&sol);
        for f in [0, 300] {
            let g = crate::export::bvh::global_rotations(&sol.subject, sol.joined_frame(f));
            let mut acc = vec![Quat::IDENTITY; ns];
            for s in 0..ns {
                let q = local[f * ns + s];
                acc[s] = match sol.subject.template.segments[s].parent {
                    None => q,
                    Some(p) => acc[p] * q,
                };
                assert!(acc[s].dot(g[s]).abs() > 1.0 - 1e-12);
            }
        }
        for f in 1..sol.frames {
            for s in 0..ns {
                assert!(local[f * ns + s].dot(local[(f - 1) * ns + s]) >= 0.0);
            }
        }
        // fixed-joint-vector positions: close to the joined ones on a ball joint
        let fixed = fixed_joint_positions(&sol.subject, &take);
        let hip = sol.subject.template.joint_index("l_hip").unwrap();
        let vl1 = sol.subject.template.joint_index("vl1").unwrap();
        assert!((fixed[10 * ns + hip] - pos[10 * ns + hip]).length() < 0.03);
        assert!(fixed[10 * ns + vl1].is_nan());
    }

    #[test]
    fn reused_calibration_follows_the_labels() {
        let (take, sol) = solved(300);
        let mut order: Vec<usize> = (0..take.n_sensors()).collect();
        order.reverse();
        let sensors = order.iter().map(|&i| take.sensors[i].clone()).collect();
        let mut pos = Vec::new();
        let mut rot = Vec::new();
        for f in 0..take.frames {
            for &i in &order {
                pos.push(take.position(f, i));
                rot.push(take.rotation(f, i));
            }
        }
        let shuffled = crate::io::arrays::take_from_rotations(sensors, take.fps, pos, rot, "shuffled").unwrap();
        let bound =
            crate::subject::bind::Binding::for_template(&sol.subject.template, &shuffled).unwrap().apply(shuffled);
        let a = fixed_joint_positions(&sol.subject, &take);
        let b = fixed_joint_positions(&sol.subject, &bound);
        for (x, y) in a.iter().zip(&b) {
            assert!((x.is_nan() && y.is_nan()) || (*x - *y).length() < 1e-12);
        }
    }
}
