//! The sensors' slow relative offsets over the calibration take, fitted
//! with eq. (6)'s vectors and taken out of the positions before step 1
//! (beyond the seed, whose eqs. (1)-(5) assume positions without slow
//! error).
//!
//! A tracker's positions wander slowly, each sensor by its own offset
//! `δ_i(t)` (a magnetic field's distortion, an optical cluster's skin). At
//! the joint between the parent-side sensor `i` and the child-side sensor
//! `j` eq. (1)'s difference then carries `δ_j - δ_i`, which eq. (6) takes
//! for the vectors wherever it correlates with the rotations: over a take
//! of a few seconds the offsets hardly average out. Here every joint's
//! equations get an offset of their own, smooth in time,
//!
//! ```text
//! d_ijk = p_jk - p_ik = -R_jk l_j + R_ik c_i + o_ij(t_k),   o_ij(t) = Σ_m h_m(t) o_ijm
//! ```
//!
//! (seed eqs. 1-5 with the offset's columns; `h_m` piecewise-linear hats on
//! knots that cut the take into equal intervals of at most
//! [`KNOT_SECONDS`]), solved by least squares with the ridge
//! `OFFSET_RIDGE × (frames per knot) × Σ_m |o_ijm|²`, which keeps an offset
//! at zero where the rotations cannot tell it from the vectors (a parent
//! that does not turn in the world). The vectors of this fit are not kept:
//! the offsets are taken out of the positions (along the tree of joints from
//! each group's first sensor, `D_j = D_i + o_ij`, the group's mean of `D`
//! left as measured, `p ← p - D`) and step 1 runs on that take as on any
//! other. Step 2 then sees the same positions (its own filter,
//! [`crate::solve::drift`], follows what changes faster).
//!
//! NOTE: chosen on the development part of the accuracy suite (seeds 1-2
//! short, seed 1 long; mean over the combinations of the median / of the
//! worst joint, mm). Without: short 6.18 / 15.0 realistic, 12.16 / 32.3
//! hard; long 3.20 / 8.79, 6.03 / 12.84. Knots every 2 s, ridge 0.5: short
//! 5.87 / 13.2, 11.58 / 29.0; long 2.91 / 8.84, 5.87 / 12.81. One offset for
//! the take (ridge 0.3): short 6.09 / 14.7; knots every 1 s: short 5.89 /
//! 12.8, long 2.98 / 9.12; every 0.5 s: long 3.41 / 9.54 (the offsets take
//! the motion's own slow part); ridge 0.1 at 2 s: long 3.09 / 8.98, 1:
//! 2.94 / 8.80; knots every 3 s, ridge 1: long 2.97 / 8.82, short 6.00 /
//! 14.0. Not used to choose: seeds 2-4 long 2.81 /
//! 8.93 -> 2.67 / 8.71 realistic, 5.43 / 12.98 -> 5.16 / 12.70 hard; seeds
//! 3-5 short 6.71 / 15.1 -> 6.05 / 13.5, 12.46 / 31.8 -> 11.02 / 29.5
//! (docs/accuracy.md).

use super::lstsq::Pair;
use crate::maths::{to_na3, Vec3};
use crate::subject::offsets::{hat, TakeOffsets};
use crate::take::Take;
use nalgebra::{Matrix3x6, Matrix6, Matrix6x3, Vector3, Vector6};
use rayon::prelude::*;

/// Spacing of the offsets' knots (s).
pub const KNOT_SECONDS: f64 = 2.0;
/// Ridge of each knot's offset, relative to the frames per knot.
pub const OFFSET_RIDGE: f64 = 0.5;
/// Ridge of the vectors in the offsets' fit, relative to the frames (a
/// hinge's axis direction is left at zero instead of undetermined).
const VECTOR_RIDGE: f64 = 1e-12;

/// The knots of a take of `frames` frames at `fps`: their number and the
/// frames between them (at least two knots).
fn knots(frames: usize, fps: f64) -> (usize, f64) {
    let span = frames.saturating_sub(1).max(1) as f64;
    let step = (KNOT_SECONDS * if fps.is_finite() && fps > 0.0 { fps } else { 120.0 }).max(1.0);
    let n = (span / step).ceil().max(1.0) as usize + 1;
    (n, span / (n - 1) as f64)
}

/// What the frames of one knot interval add to one joint's equations.
#[derive(Clone, Copy)]
struct Part {
    auu: Matrix6<f64>,
    bu: Vector6<f64>,
    /// The vectors' coupling to the offsets of the interval's two knots.
    b: [Matrix6x3<f64>; 2],
    bo: [Vector3<f64>; 2],
    /// `Σ h_k²`, `Σ h_{k+1}²`, `Σ h_k h_{k+1}`.
    hh: [f64; 3],
    n: f64,
}

impl Part {
    fn zero() -> Part {
        Part {
            auu: Matrix6::zeros(),
            bu: Vector6::zeros(),
            b: [Matrix6x3::zeros(); 2],
            bo: [Vector3::zeros(); 2],
            hh: [0.0; 3],
            n: 0.0,
        }
    }
}

/// The offsets of every joint `pairs` (parent-side, child-side sensor) on
/// `take`, as sensor shifts; `None` if no joint has the frames to fit them.
pub fn estimate(take: &Take, pairs: &[Pair]) -> Option<TakeOffsets> {
    let nf = take.frames;
    if nf < 2 || pairs.is_empty() {
        return None;
    }
    let (nk, h) = knots(nf, take.fps);
    // the first frame of each interval (frames in order, intervals in order)
    let mut starts = vec![nf; nk - 1];
    for f in (0..nf).rev() {
        starts[hat(f, nk, h).0] = f;
    }
    for k in (0..nk - 2).rev() {
        starts[k] = starts[k].min(starts[k + 1]);
    }
    let end = |k: usize| if k + 2 < nk { starts[k + 1] } else { nf };
    // each joint's sums per interval, in parallel over intervals; each
    // interval's frames in order, the intervals merged in order below
    let parts: Vec<Vec<Part>> = (0..nk - 1)
        .into_par_iter()
        .map(|k| {
            crate::cancel::check();
            let mut acc = vec![Part::zero(); pairs.len()];
            for f in starts[k]..end(k) {
                let (_, a) = hat(f, nk, h);
                let w = [1.0 - a, a];
                for (&(i, j), p) in pairs.iter().zip(acc.iter_mut()) {
                    if !take.is_valid(f, i) || !take.is_valid(f, j) {
                        continue;
                    }
                    let (ri, rj) = (to_na3(&take.rotation(f, i)), to_na3(&take.rotation(f, j)));
                    let d = take.position(f, j) - take.position(f, i); // eq. (1)
                    let d = Vector3::new(d.x, d.y, d.z);
                    // eq. (5)'s rows [-R_j, R_i] and the offset's h_k I, h_k+1 I
                    let mut q = Matrix3x6::<f64>::zeros();
                    q.fixed_view_mut::<3, 3>(0, 0).copy_from(&(-rj));
                    q.fixed_view_mut::<3, 3>(0, 3).copy_from(&ri);
                    let qt = q.transpose();
                    p.auu += qt * q;
                    p.bu += qt * d;
                    for ((b, bo), ws) in p.b.iter_mut().zip(p.bo.iter_mut()).zip(w) {
                        *b += qt * ws;
                        *bo += d * ws;
                    }
                    p.hh[0] += w[0] * w[0];
                    p.hh[1] += w[1] * w[1];
                    p.hh[2] += w[0] * w[1];
                    p.n += 1.0;
                }
            }
            acc
        })
        .collect();
    let offsets: Vec<Option<Vec<Vector3<f64>>>> =
        (0..pairs.len()).into_par_iter().map(|q| solve_joint(&parts, q, nk)).collect();
    if offsets.iter().all(Option::is_none) {
        return None;
    }
    // the shifts along the tree (pairs parents first), each group's mean removed
    let ns = take.n_sensors();
    let mut group: Vec<usize> = (0..ns).collect();
    for &(i, j) in pairs {
        group[j] = group[i];
    }
    let mut shifts = vec![vec![Vec3::ZERO; nk]; ns];
    for (&(i, j), o) in pairs.iter().zip(&offsets) {
        for k in 0..nk {
            let ok = o.as_ref().map_or(Vec3::ZERO, |o| Vec3::new(o[k].x, o[k].y, o[k].z));
            shifts[j][k] = shifts[i][k] + ok;
        }
    }
    for g in 0..ns {
        let members: Vec<usize> = (0..ns).filter(|&s| group[s] == g).collect();
        if members.len() < 2 {
            continue;
        }
        let means: Vec<Vec3> =
            (0..nk).map(|k| members.iter().fold(Vec3::ZERO, |a, &s| a + shifts[s][k]) / members.len() as f64).collect();
        for &s in &members {
            for (v, mean) in shifts[s].iter_mut().zip(&means) {
                *v -= *mean;
            }
        }
    }
    Some(TakeOffsets { frames: nf, knot_frames: h, shifts })
}

/// Joint `q`'s offsets at the knots: the vectors eliminated from the
/// ridged normal equations (the offsets' block is tridiagonal per axis).
fn solve_joint(parts: &[Vec<Part>], q: usize, nk: usize) -> Option<Vec<Vector3<f64>>> {
    let mut auu = Matrix6::<f64>::zeros();
    let mut bu = Vector6::<f64>::zeros();
    let mut b = vec![Matrix6x3::<f64>::zeros(); nk];
    let mut bo = vec![Vector3::<f64>::zeros(); nk];
    let (mut diag, mut off) = (vec![0.0; nk], vec![0.0; nk]);
    let mut n = 0.0;
    for (k, parts) in parts.iter().enumerate() {
        let p = &parts[q];
        auu += p.auu;
        bu += p.bu;
        for s in 0..2 {
            b[k + s] += p.b[s];
            bo[k + s] += p.bo[s];
        }
        diag[k] += p.hh[0];
        diag[k + 1] += p.hh[1];
        off[k] += p.hh[2];
        n += p.n;
    }
    if n < 10.0 {
        return None;
    }
    let ridge = OFFSET_RIDGE * n / nk as f64;
    for d in &mut diag {
        *d += ridge;
    }
    for r in 0..6 {
        auu[(r, r)] += VECTOR_RIDGE * n;
    }
    // T x = y for the offsets' tridiagonal block T (Thomas), y of m columns
    let solve_t = |y: &mut [Vec<f64>]| {
        let mut c = vec![0.0; nk];
        let mut piv = diag[0];
        c[0] = off[0] / piv;
        y[0].iter_mut().for_each(|v| *v /= piv);
        for k in 1..nk {
            piv = diag[k] - off[k - 1] * c[k - 1];
            if k + 1 < nk {
                c[k] = off[k] / piv;
            }
            let (prev, cur) = y.split_at_mut(k);
            for (v, p) in cur[0].iter_mut().zip(&prev[k - 1]) {
                *v = (*v - off[k - 1] * p) / piv;
            }
        }
        for k in (0..nk - 1).rev() {
            let (cur, next) = y.split_at_mut(k + 1);
            for (v, x) in cur[k].iter_mut().zip(&next[0]) {
                *v -= c[k] * x;
            }
        }
    };
    // the Schur complement of the offsets: S = A_uu - B T⁻¹ Bᵀ, per axis r
    let mut s = auu;
    let mut rhs = bu;
    for r in 0..3 {
        let mut y: Vec<Vec<f64>> = (0..nk).map(|k| (0..6).map(|c| b[k][(c, r)]).chain([bo[k][r]]).collect()).collect();
        solve_t(&mut y);
        for k in 0..nk {
            for a in 0..6 {
                for c in 0..6 {
                    s[(a, c)] -= b[k][(a, r)] * y[k][c];
                }
                rhs[a] -= b[k][(a, r)] * y[k][6];
            }
        }
    }
    let s = (s + s.transpose()) * 0.5;
    let u = s.cholesky()?.solve(&rhs);
    // the offsets given the vectors: T o = b_o - Bᵀ u
    let mut o = vec![Vector3::<f64>::zeros(); nk];
    for r in 0..3 {
        let mut y: Vec<Vec<f64>> = (0..nk).map(|k| vec![bo[k][r] - b[k].column(r).dot(&u)]).collect();
        solve_t(&mut y);
        for k in 0..nk {
            o[k][r] = y[k][0];
        }
    }
    o.iter().all(|v| v.iter().all(|x| x.is_finite())).then_some(o)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::analysis::simulate::{read_motions, simulate, NoiseLevel, SimulateOptions};

    /// A clean simulated take bound to the default template, and its pairs.
    fn clean_take(frames: usize) -> (Take, Vec<Pair>) {
        let motion = read_motions(&[std::path::PathBuf::from(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../data/cmu/131_01.bvh"
        ))])
        .unwrap();
        let mut motion = motion;
        motion.frames = frames;
        motion.data.truncate(frames * motion.channel_count);
        let opts = SimulateOptions { noise: NoiseLevel::Clean, seed: 3, ..Default::default() };
        let (take, _) = simulate(&motion, &opts).unwrap();
        let template = crate::Template::default_template();
        let take = crate::subject::bind::Binding::for_template(&template, &take).unwrap().apply(take);
        let pairs = super::super::fit::sensored_pairs(&take, &template).1;
        (take, pairs)
    }

    #[test]
    fn a_sensors_slow_offset_is_found_and_a_clean_take_has_none() {
        let (take, pairs) = clean_take(600);
        // a clean take: nothing to take out (the vectors' ridge alone)
        let clean = estimate(&take, &pairs).unwrap();
        assert_eq!(clean.frames, take.frames);
        let largest = clean.shifts.iter().flatten().map(|v| v.length()).fold(0.0, f64::max);
        assert!(largest < 1e-8, "{largest} m on a clean take");
        // the left forearm's sensor wanders by up to 6 mm over the 5 s
        let k = take.sensor_index("l_forearm").unwrap();
        let parent = pairs.iter().find(|p| p.1 == k).unwrap().0;
        let wander = |f: usize| {
            let t = f as f64 / take.fps;
            Vec3::new(0.006 * (t * 1.3).sin(), 0.004 * (t * 0.7).cos(), 0.003 * t / 5.0)
        };
        let mut drifted = take.clone();
        for f in 0..take.frames {
            let i = drifted.idx(f, k);
            drifted.positions[i] += wander(f);
        }
        let found = estimate(&drifted, &pairs).unwrap();
        // the forearm's shift against its parent's follows the wander
        let (mut err, mut size) = (0.0, 0.0);
        for f in 0..take.frames {
            let rel = found.shift(f, k) - found.shift(f, parent);
            err += (rel - wander(f)).length_squared();
            size += wander(f).length_squared();
        }
        let ratio = (err / size).sqrt();
        assert!(ratio < 0.55, "rms error {ratio} of the wander's");
        // taken out, the take's own offsets are smaller
        let mut out = drifted.clone();
        found.take_out(&mut out).unwrap();
        let again = estimate(&out, &pairs).unwrap();
        let (before, after) = (found.rms()[k], again.rms()[k]);
        assert!(after < 0.6 * before, "{after} m left of {before} m");
        // another take's: refused, naming the frames
        let (other, _) = clean_take(300);
        let err = found.take_out(&mut other.clone()).unwrap_err().to_string();
        assert!(err.contains("600 frames") && err.contains("300"), "{err}");
    }
}
