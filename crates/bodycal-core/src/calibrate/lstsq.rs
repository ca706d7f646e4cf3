//! Step 1: sensor-to-joint vectors by least squares (seed section 3.1,
//! eqs. 1-7).
//!
//! For the joint between the parent-side sensor `i` and the child-side
//! sensor `j`, every frame `k` gives three equations (seed eqs. 1-5)
//!
//! ```text
//! d_ijk = p_jk - p_ik = Q_ijk u_ij,   Q_ijk = [-R_jk  R_ik],   u_ij = [l_j; c_i]
//! ```
//!
//! and eq. (6) solves the stacked system in the least-squares sense. We never
//! form the `3n x 6` matrix: the normal equations `QᵀQ u = Qᵀd` need only
//! `n`, `M = Σ R_jᵀ R_i`, `Σ R_jᵀ d`, `Σ R_iᵀ d` (and `Σ|d|²` for the
//! residual), summed over frame chunks in parallel and reduced in chunk
//! order, so the result is bitwise the same for any thread count.

use crate::maths::{to_na3, Mat3, Vec3};
use crate::take::Take;
use nalgebra::{Matrix6, SymmetricEigen, Vector6};
use rayon::prelude::*;

/// Frames per chunk of the parallel sums. Fixed (never derived from the
/// thread count) so that the reduction order, and hence every bit of the
/// result, does not depend on the machine.
pub const CHUNK: usize = 1024;

/// The sums of the normal equations of one joint (seed eq. 6).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NormalEquations {
    /// Total weight (number of frames used when unweighted).
    pub n: f64,
    /// `Σ w R_jᵀ R_i`: the off-diagonal block of `QᵀQ` (negated).
    pub m: Mat3,
    /// `Σ w (-R_jᵀ d)`: the `l_j` rows of `Qᵀd`.
    pub b_child: Vec3,
    /// `Σ w R_iᵀ d`: the `c_i` rows of `Qᵀd`.
    pub b_parent: Vec3,
    /// `Σ w |d|²`.
    pub dd: f64,
}

impl NormalEquations {
    pub const ZERO: NormalEquations =
        NormalEquations { n: 0.0, m: Mat3::ZERO, b_child: Vec3::ZERO, b_parent: Vec3::ZERO, dd: 0.0 };

    /// Adds one frame with weight `w` (seed eqs. 1-4).
    #[inline]
    pub fn add(&mut self, w: f64, ri: &Mat3, pi: Vec3, rj: &Mat3, pj: Vec3) {
        let d = pj - pi; // eq. (1)
        let rjt = rj.transpose();
        self.n += w;
        if w == 1.0 {
            // the same sums without the products by 1 (exact either way)
            self.m += rjt * *ri;
            self.b_child -= rjt * d;
            self.b_parent += ri.transpose() * d;
            self.dd += d.length_squared();
        } else {
            self.m += (rjt * *ri) * w;
            self.b_child -= (rjt * d) * w;
            self.b_parent += (ri.transpose() * d) * w;
            self.dd += d.length_squared() * w;
        }
    }

    pub fn merge(&mut self, o: &NormalEquations) {
        self.n += o.n;
        self.m += o.m;
        self.b_child += o.b_child;
        self.b_parent += o.b_parent;
        self.dd += o.dd;
    }

    /// `QᵀQ` (6x6) with the unknown ordered `[l_j; c_i]` (seed eq. 5).
    /// The diagonal blocks are `n I` because every rotation is orthonormal.
    pub fn matrix(&self) -> Matrix6<f64> {
        let m = to_na3(&self.m);
        let mut a = Matrix6::<f64>::identity() * self.n;
        a.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-m));
        a.fixed_view_mut::<3, 3>(3, 0).copy_from(&(-m.transpose()));
        a
    }

    pub fn rhs(&self) -> Vector6<f64> {
        Vector6::new(self.b_child.x, self.b_child.y, self.b_child.z, self.b_parent.x, self.b_parent.y, self.b_parent.z)
    }

    /// Sum of squared residuals `|Q u - d|²` for a solution `u`.
    pub fn residual(&self, u: &Vector6<f64>) -> f64 {
        let a = self.matrix();
        ((u.transpose() * a * u)[0] - 2.0 * u.dot(&self.rhs()) + self.dd).max(0.0)
    }
}

/// One sensor pair: (parent-side sensor, child-side sensor) indices in the take.
pub type Pair = (usize, usize);

/// Which frames a joint's sums use.
#[derive(Clone, Debug, Default)]
pub struct FrameSelection {
    /// Use every `stride`-th frame (1 = all; 0 is treated as 1).
    pub stride: usize,
    /// Per-pair frame masks (true = use), e.g. from near-duplicate skipping;
    /// `None` = all frames where both sensors are valid.
    pub masks: Option<Vec<Vec<bool>>>,
    /// Per-pair, per-frame weights (robust refits); `None` = 1.
    pub weights: Option<Vec<Vec<f64>>>,
}

/// Accumulates the normal equations of every pair over all frames where both
/// sensors are present, in parallel over fixed chunks of [`CHUNK`] frames,
/// reduced in chunk order.
pub fn accumulate(take: &Take, pairs: &[Pair], sel: &FrameSelection) -> Vec<NormalEquations> {
    accumulate_with(take, pairs, sel, |pi, f, _, _| sel.weights.as_ref().map_or(1.0, |w| w[pi][f]))
}

/// Floor of the gap length (m) in the weights of [`accumulate_least_gap`]:
/// gaps below it count as this long, so that a frame that happens to close
/// a joint exactly cannot take all the weight.
pub const GAP_FLOOR: f64 = 1e-4;

/// One reweighting step of the least-gap fit: the normal equations of every
/// pair with each frame weighted by `1 / max(|gap|, GAP_FLOOR)`, the gap of
/// eq. (1)-(5) at the current solution `sols[k] = (l_j, c_i)`. Solving them
/// and repeating minimises `Σ_k |Q_ijk u_ij - d_ijk|` (the sum of the gap
/// lengths instead of eq. (6)'s sum of their squares): iteratively reweighted
/// least squares, each step a weighted eq. (6). Frame selection (stride,
/// masks) as [`accumulate`]; its weights are ignored.
pub fn accumulate_least_gap(
    take: &Take,
    pairs: &[Pair],
    sel: &FrameSelection,
    sols: &[(Vec3, Vec3)],
) -> Vec<NormalEquations> {
    accumulate_with(take, pairs, sel, |pi, f, (i, j), rot| {
        let (l, c) = sols[pi];
        let (a, b) = (take.idx(f, i), take.idx(f, j));
        let gap = take.positions[a] + rot[i] * c - take.positions[b] - rot[j] * l;
        1.0 / gap.length().max(GAP_FLOOR)
    })
}

/// Reweighting steps of [`least_gap`] at most.
pub const LEAST_GAP_STEPS: usize = 30;
/// [`least_gap`] stops when no joint vector moved more than this in a step (m).
pub const LEAST_GAP_TOL: f64 = 1e-5;

/// What [`least_gap`] found, per pair.
pub struct LeastGap {
    /// `(l_j, c_i)`.
    pub solutions: Vec<(Vec3, Vec3)>,
    /// The last step's weighted normal equations and their spectra.
    pub normal: Vec<NormalEquations>,
    pub spectra: Vec<Spectrum>,
    /// Reweighting steps taken (by the slowest pair).
    pub steps: usize,
}

/// The joint vectors that minimise the sum of the gap lengths
/// `Σ_k |Q_ijk u_ij - d_ijk|` instead of eq. (6)'s sum of their squares:
/// from `start`, weighted eqs. (1)-(6) with the weights of the previous
/// solution ([`accumulate_least_gap`]), solved with `drops[k]` undetermined
/// directions as [`Spectrum::solve`]. A pair stops once its vectors moved
/// less than [`LEAST_GAP_TOL`] in a step (at most [`LEAST_GAP_STEPS`]
/// steps); the others go on. Which pairs step depends on the data alone, so
/// the result does not depend on the thread count.
pub fn least_gap(
    take: &Take,
    pairs: &[Pair],
    sel: &FrameSelection,
    drops: &[usize],
    start: Vec<(Vec3, Vec3)>,
) -> LeastGap {
    let n = pairs.len();
    let mut solutions = start;
    let mut normal = vec![NormalEquations::ZERO; n];
    let mut spectra: Vec<Option<Spectrum>> = vec![None; n];
    let mut active: Vec<usize> = (0..n).collect();
    let mut steps = 0;
    while !active.is_empty() && steps < LEAST_GAP_STEPS {
        let sub_pairs: Vec<Pair> = active.iter().map(|&k| pairs[k]).collect();
        let sub_sols: Vec<(Vec3, Vec3)> = active.iter().map(|&k| solutions[k]).collect();
        let sub_sel = FrameSelection {
            stride: sel.stride,
            masks: sel.masks.as_ref().map(|m| active.iter().map(|&k| m[k].clone()).collect()),
            weights: None,
        };
        let sums = accumulate_least_gap(take, &sub_pairs, &sub_sel, &sub_sols);
        let solved: Vec<(Spectrum, (Vec3, Vec3))> = sums
            .par_iter()
            .zip(&active)
            .map(|(ne, &k)| {
                let sp = Spectrum::of(ne);
                let u = split(&sp.solve(&ne.rhs(), drops[k]));
                (sp, u)
            })
            .collect();
        steps += 1;
        let mut still = Vec::with_capacity(active.len());
        for ((&k, ne), (sp, (l, c))) in active.iter().zip(sums).zip(solved) {
            let (l0, c0) = solutions[k];
            let moved = (l - l0).length().max((c - c0).length());
            (solutions[k], normal[k], spectra[k]) = ((l, c), ne, Some(sp));
            if moved > LEAST_GAP_TOL {
                still.push(k);
            }
        }
        active = still;
    }
    let spectra = spectra.into_iter().map(|s| s.expect("every pair steps once")).collect();
    LeastGap { solutions, normal, spectra, steps }
}

/// [`accumulate`] with the weight of pair `pi` at frame `f` from `weight`
/// (0 = skipped; given the frame's rotation matrices by sensor), called only
/// where both sensors are present.
fn accumulate_with<W>(take: &Take, pairs: &[Pair], sel: &FrameSelection, weight: W) -> Vec<NormalEquations>
where
    W: Fn(usize, usize, Pair, &[Mat3]) -> f64 + Sync,
{
    let stride = sel.stride.max(1);
    let n_chunks = take.frames.div_ceil(CHUNK);
    // the sensors of the pairs: their rotation matrices made once a frame
    let mut used: Vec<usize> = pairs.iter().flat_map(|&(i, j)| [i, j]).collect();
    used.sort_unstable();
    used.dedup();
    let partials: Vec<Vec<NormalEquations>> = (0..n_chunks)
        .into_par_iter()
        .map(|c| {
            crate::cancel::check();
            let start = c * CHUNK;
            let end = (start + CHUNK).min(take.frames);
            let mut acc = vec![NormalEquations::ZERO; pairs.len()];
            let mut rot = vec![Mat3::NAN; take.n_sensors()];
            // frame after frame, every pair at each (one pass over the
            // chunk's rows); each pair's sum still runs in frame order
            for f in (start..end).filter(|f| f % stride == 0) {
                for &s in &used {
                    rot[s] = take.rotation(f, s);
                }
                for (pi, (&(i, j), e)) in pairs.iter().zip(acc.iter_mut()).enumerate() {
                    if !take.is_valid(f, i) || !take.is_valid(f, j) {
                        continue;
                    }
                    if sel.masks.as_ref().is_some_and(|m| !m[pi][f]) {
                        continue;
                    }
                    let w = weight(pi, f, (i, j), &rot);
                    if w == 0.0 {
                        continue;
                    }
                    let a = take.idx(f, i);
                    let b = take.idx(f, j);
                    e.add(w, &rot[i], take.positions[a], &rot[j], take.positions[b]);
                }
            }
            acc
        })
        .collect();
    let mut total = vec![NormalEquations::ZERO; pairs.len()];
    for p in &partials {
        for (t, e) in total.iter_mut().zip(p) {
            t.merge(e);
        }
    }
    total
}

/// The eigen-decomposition of `QᵀQ`, smallest eigenvalue first. The
/// singular values of `Q` are the square roots of the eigenvalues.
#[derive(Clone, Debug)]
pub struct Spectrum {
    pub eigenvalues: [f64; 6],
    pub eigenvectors: [Vector6<f64>; 6],
}

impl Spectrum {
    pub fn of(ne: &NormalEquations) -> Spectrum {
        let eig = SymmetricEigen::new(ne.matrix());
        let mut order: Vec<usize> = (0..6).collect();
        order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
        let mut eigenvalues = [0.0; 6];
        let mut eigenvectors = [Vector6::zeros(); 6];
        for (k, &o) in order.iter().enumerate() {
            eigenvalues[k] = eig.eigenvalues[o].max(0.0);
            let mut v: Vector6<f64> = eig.eigenvectors.column(o).into();
            // deterministic sign: largest-magnitude component positive
            let imax = v.iamax();
            if v[imax] < 0.0 {
                v = -v;
            }
            eigenvectors[k] = v;
        }
        Spectrum { eigenvalues, eigenvectors }
    }

    /// Singular values of `Q` (seed eq. 6's pseudo-inverse), ascending.
    pub fn singular_values(&self) -> [f64; 6] {
        self.eigenvalues.map(f64::sqrt)
    }

    /// `rms` rotation angle (radians) that each eigen-direction has seen:
    /// for a direction `[a; b]`, `|Q v|² / n ≈ θ⊥² / 2` where `θ⊥` is the
    /// relative rotation perpendicular to the axis `a ≈ b`, so
    /// `θ = sqrt(2 λ / n)`. A hinge has one direction with `θ ≈ 0` (its
    /// axis), a fixed joint three.
    pub fn angles(&self, n: f64) -> [f64; 6] {
        self.eigenvalues.map(|l| (2.0 * l / n.max(1e-300)).sqrt())
    }

    /// The pseudo-inverse solution of eq. (6) with the first `drop`
    /// (smallest) eigen-directions treated as zero: "any singular value
    /// below the threshold is assumed to be zero", so the solution has no
    /// component along those directions (minimum norm there).
    pub fn solve(&self, rhs: &Vector6<f64>, drop: usize) -> Vector6<f64> {
        let top = self.eigenvalues[5].max(1e-300);
        let mut u = Vector6::zeros();
        for k in drop..6 {
            let l = self.eigenvalues[k];
            // NOTE: a numerical floor on top of the classification: directions
            // with λ below 1e-12 of the largest carry no information at all.
            if l > top * 1e-12 {
                u += self.eigenvectors[k] * (self.eigenvectors[k].dot(rhs) / l);
            }
        }
        u
    }
}

/// Splits `u = [l_j; c_i]` into (in_child_sensor `l_j`, in_parent_sensor `c_i`).
pub fn split(u: &Vector6<f64>) -> (Vec3, Vec3) {
    (Vec3::new(u[0], u[1], u[2]), Vec3::new(u[3], u[4], u[5]))
}

pub fn join(l_child: Vec3, c_parent: Vec3) -> Vector6<f64> {
    Vector6::new(l_child.x, l_child.y, l_child.z, c_parent.x, c_parent.y, c_parent.z)
}

/// Bone length of a segment from its two joint vectors in its own sensor
/// frame (seed eq. 7): `x = sqrt(l² + c² - 2 (l, c)) = |c - l|`.
pub fn bone_length(proximal: Vec3, distal: Vec3) -> f64 {
    (distal - proximal).length()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::maths::quat_from_rotvec;

    /// A synthetic ball joint: parent sensor at the origin-ish, joint fixed in
    /// both frames.
    fn ball_take(frames: usize, hinge: bool) -> (Take, Vec3, Vec3) {
        let c = Vec3::new(0.02, -0.2, 0.05); // joint in parent sensor frame
        let l = Vec3::new(-0.03, 0.15, 0.01); // joint in child sensor frame
        let mut pos = Vec::new();
        let mut rot = Vec::new();
        for k in 0..frames {
            let t = k as f64 * 0.01;
            let ri = Mat3::from_quat(quat_from_rotvec(Vec3::new(0.3 * t.sin(), 0.2 * (0.7 * t).cos(), 0.1 * t)));
            let rel = if hinge {
                quat_from_rotvec(Vec3::new(0.0, 0.0, 1.0) * (1.2 * (1.3 * t).sin()))
            } else {
                quat_from_rotvec(Vec3::new(0.8 * (1.3 * t).sin(), 0.6 * (0.9 * t).cos(), 0.5 * (2.1 * t).sin()))
            };
            let rj = ri * Mat3::from_quat(rel);
            let pi = Vec3::new(t, 1.0, -0.5 * t);
            let joint = pi + ri * c;
            let pj = joint - rj * l;
            pos.extend([pi, pj]);
            rot.extend([ri, rj]);
        }
        (Take::new(vec!["a".into(), "b".into()], 100.0, pos, rot, "synthetic").unwrap(), c, l)
    }

    #[test]
    fn recovers_an_exact_ball_joint() {
        let (take, c, l) = ball_take(3000, false);
        let ne = accumulate(&take, &[(0, 1)], &FrameSelection::default())[0];
        assert_eq!(ne.n, 3000.0);
        let sp = Spectrum::of(&ne);
        let (lj, ci) = split(&sp.solve(&ne.rhs(), 0));
        assert!((lj - l).length() < 1e-9, "{lj:?}");
        assert!((ci - c).length() < 1e-9, "{ci:?}");
        assert!(ne.residual(&sp.solve(&ne.rhs(), 0)) < 1e-12);
    }

    #[test]
    fn a_hinge_leaves_one_direction_along_its_axis() {
        let (take, c, l) = ball_take(3000, true);
        let ne = accumulate(&take, &[(0, 1)], &FrameSelection::default())[0];
        let sp = Spectrum::of(&ne);
        let ang = sp.angles(ne.n);
        assert!(ang[0] < 1e-6, "{ang:?}");
        assert!(ang[1] > 0.1, "{ang:?}");
        // null direction = [axis_child; axis_parent] / sqrt 2, axis = z in both
        let v = sp.eigenvectors[0];
        assert!((v[2].abs() - 0.5f64.sqrt()).abs() < 1e-6 && (v[5].abs() - 0.5f64.sqrt()).abs() < 1e-6);
        // the truncated solution is the true one up to a shift along the axis
        let (lj, ci) = split(&sp.solve(&ne.rhs(), 1));
        let dl = lj - l;
        let dc = ci - c;
        assert!(dl.truncate().length() < 1e-9 && dc.truncate().length() < 1e-9);
        assert!((dl.z - dc.z).abs() < 1e-9);
    }

    #[test]
    fn least_gap_weights_are_one_over_the_gap() {
        let (take, c, l) = ball_take(2 * CHUNK + 5, false);
        let pairs = [(0, 1)];
        // a solution off the true one by 1-4 cm: every frame has its own gap
        let sols = [(l + Vec3::new(0.01, -0.02, 0.005), c + Vec3::new(-0.03, 0.0, 0.02))];
        let w: Vec<f64> = (0..take.frames)
            .map(|f| {
                let g = take.position(f, 0) + take.rotation(f, 0) * sols[0].1
                    - take.position(f, 1)
                    - take.rotation(f, 1) * sols[0].0;
                1.0 / g.length().max(GAP_FLOOR)
            })
            .collect();
        let explicit = accumulate(&take, &pairs, &FrameSelection { weights: Some(vec![w]), ..Default::default() });
        assert_eq!(accumulate_least_gap(&take, &pairs, &FrameSelection::default(), &sols), explicit);
        // at the exact solution every gap is below the floor: equal weights
        let exact = accumulate_least_gap(&take, &pairs, &FrameSelection::default(), &[(l, c)])[0];
        assert!((exact.n - take.frames as f64 / GAP_FLOOR).abs() < 1e-6 * exact.n);
    }

    /// A child sensor that slides by 2-3 cm in the 15 % most flexed frames
    /// (skin in extreme postures): the squares of eq. (6) follow it, the sum
    /// of the gap lengths much less.
    #[test]
    fn least_gap_resists_a_sensor_sliding_in_extreme_postures() {
        let (mut take, c, l) = ball_take(4000, false);
        let rel = |f: usize| {
            crate::maths::rotvec(crate::maths::quat_from_mat(&(take.rotation(f, 0).transpose() * take.rotation(f, 1))))
                .length()
        };
        let mut angles: Vec<f64> = (0..take.frames).map(rel).collect();
        let cut = crate::maths::stats::quantile(&mut angles.clone(), 0.85);
        for (f, a) in angles.iter_mut().enumerate() {
            if *a > cut {
                let k = take.idx(f, 1);
                let slide = take.rotation_at(k) * Vec3::new(0.02 + 0.01 * (f as f64 * 0.37).sin(), 0.0, 0.01);
                take.positions[k] += slide;
            }
        }
        let pairs = [(0, 1)];
        let sel = FrameSelection::default();
        let ne = accumulate(&take, &pairs, &sel)[0];
        let sq = split(&Spectrum::of(&ne).solve(&ne.rhs(), 0));
        let fit = least_gap(&take, &pairs, &sel, &[0], vec![sq]);
        let (ll, lc) = fit.solutions[0];
        let err_sq = (sq.1 - c).length().max((sq.0 - l).length());
        let err_len = (lc - c).length().max((ll - l).length());
        assert!(fit.steps > 2 && fit.steps < LEAST_GAP_STEPS, "{} steps", fit.steps);
        assert!(err_sq > 2e-3, "squares: {err_sq} m");
        eprintln!(
            "sliding sensor: squares {:.2} mm, lengths {:.2} mm, {} steps",
            err_sq * 1e3,
            err_len * 1e3,
            fit.steps
        );
        assert!(err_len < 0.25 * err_sq, "lengths {err_len} m vs squares {err_sq} m");
        // the same result on one thread
        let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        let f1 = one.install(|| least_gap(&take, &pairs, &sel, &[0], vec![sq]));
        assert_eq!(f1.solutions, fit.solutions);
    }

    /// Pairs stop one by one; each pair's result is what it gets alone,
    /// with its own frame mask (the masks follow the pairs still stepping).
    #[test]
    fn least_gap_pairs_step_independently_with_their_masks() {
        let (mut take, _, _) = ball_take(3000, false);
        for f in (0..take.frames).step_by(7) {
            let k = take.idx(f, 1);
            let d = take.rotation_at(k) * Vec3::new(0.02, 0.01, -0.015);
            take.positions[k] += d;
        }
        let pairs = [(0, 1), (1, 0)];
        let masks: Vec<Vec<bool>> = vec![(0..take.frames).map(|f| f % 3 != 0).collect(), vec![true; take.frames]];
        let sel = FrameSelection { stride: 2, masks: Some(masks.clone()), weights: None };
        // pair 0 from eq. (6)'s solution, pair 1 from 10 cm off: it steps longer
        let start = |k: usize| {
            let one = FrameSelection { stride: 2, masks: Some(vec![masks[k].clone()]), weights: None };
            let ne = accumulate(&take, &pairs[k..k + 1], &one)[0];
            let (l, c) = split(&Spectrum::of(&ne).solve(&ne.rhs(), 0));
            let off = Vec3::new(0.1, 0.0, 0.0) * k as f64;
            (one, (l + off, c - off))
        };
        let both = least_gap(&take, &pairs, &sel, &[0, 0], vec![start(0).1, start(1).1]);
        let mut steps = Vec::new();
        for k in 0..2 {
            let (one, s) = start(k);
            let alone = least_gap(&take, &pairs[k..k + 1], &one, &[0], vec![s]);
            assert_eq!(alone.solutions[0], both.solutions[k], "pair {k}");
            assert_eq!(alone.normal[0], both.normal[k], "pair {k}");
            steps.push(alone.steps);
        }
        assert!(steps[0] < steps[1], "{steps:?}: pair 0 stops first");
        assert_eq!(both.steps, steps[1]);
    }

    #[test]
    fn chunked_sums_do_not_depend_on_the_thread_count() {
        let (take, _, _) = ball_take(3 * CHUNK + 17, false);
        let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().unwrap();
        let two = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
        let a = one.install(|| accumulate(&take, &[(0, 1), (1, 0)], &FrameSelection::default()));
        let b = two.install(|| accumulate(&take, &[(0, 1), (1, 0)], &FrameSelection::default()));
        assert_eq!(a, b);
    }

    #[test]
    fn stride_and_missing_frames_are_skipped() {
        let (mut take, _, _) = ball_take(100, false);
        let i = take.idx(4, 1);
        take.positions[i] = Vec3::NAN;
        take.mark_missing();
        let sel = FrameSelection { stride: 2, ..Default::default() };
        let ne = accumulate(&take, &[(0, 1)], &sel)[0];
        assert_eq!(ne.n, 49.0);
    }
}
