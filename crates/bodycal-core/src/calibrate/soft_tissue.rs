//! The soft-tissue refit of step 1: the models of
//! [`crate::subject::soft_tissue`] fitted together with every joint's vectors
//! (seed eqs. (1)-(6) with extra columns).
//!
//! NOTE: the sums use about 30 frames per second (`stride`): neighbouring
//! frames carry nearly the same information (seed 3.1), and the model has
//! only 27 parameters per model (two models on a sensor at most).

use crate::calibrate::lstsq::Spectrum;
use crate::maths::{quat_from_mat, Vec3};
use crate::subject::soft_tissue::{raw_features, SensorModel, M};
use crate::subject::{JointCal, JointKind};
use crate::take::Take;
use nalgebra::{DMatrix, DVector};
use rayon::prelude::*;

/// One joint of the refit: its sensors and step-1 solution.
pub struct JointInput<'a> {
    pub joint: &'a JointCal,
    pub parent_sensor: usize,
    pub child_sensor: usize,
    /// Step-1 spectrum (to keep the undetermined directions).
    pub spectrum: &'a Spectrum,
    /// Number of directions step 1 left undetermined.
    pub undetermined: usize,
}

/// The ridge of a distal model's offsets, relative to the proximal models':
/// a distal model is kept small unless the data insist (the artefact of
/// the data contract follows the proximal joint alone).
///
/// NOTE: chosen on the development part of the accuracy suite
/// (`benchmarks/accuracy_suite.py --part dev`, 96 combinations): without
/// distal models the long takes' mean median was 4.51 mm realistic, 8.34 hard
/// (short takes 7.54 / 14.18); with them at x1e4 3.99 / 7.59 (7.41 / 13.37),
/// the proximal walks within 0.1 mm realistic (0.3 hard) and the distal
/// walks 3.7 -> 3.0 mm; at x1e3 the long takes gained 0.05-0.2 mm more but
/// the short ones lost 0.3-0.4 mm and one target; at x1 (CMU 131 walks,
/// `eval --repeat 6`) the proximal walks lost 0.3 mm. With the good-fit
/// condition of [`models_for`] (no distal model where the proximal joint's
/// rigid gap is over 8 mm, which at hard noise is nearly everywhere): long
/// takes 4.00 realistic, hard unchanged at 8.34; short takes 7.41 / 13.84.
const DISTAL_RIDGE: f64 = 1e4;

/// The rows per joint (30 a second: `stride`) beyond which the ridge of a
/// distal model driven by a hinge stops growing with the take
/// ([`ridge_weight`]).
///
/// NOTE: chosen on the development part of the accuracy suite (`--part
/// dev`): with every ridge growing with the take, the long takes' mean
/// median was 3.58 mm realistic, 6.84 hard (by soft-tissue model,
/// realistic: proximal 3.38, distal 4.15, both 3.12, literature 3.67); with
/// the hinge-driven models' ridge fixed beyond 300 rows (10 s) 3.34 / 6.61
/// (3.50, 3.62, 3.10, 3.15). Fixing every distal model's beyond 300 rows gave
/// 3.23 / 6.52, but the calves' ankle-driven models took up a misplaced
/// ankle: on the CMU 131 walks' long take (the contract's model) the left
/// calf came out 3.4 mm short (`several_minute_takes_meet_the_accuracy_targets`);
/// the ball-driven ones alone 3.49 / 6.75. Beyond 600 rows (all models) 3.27
/// / 6.59; fixed at 75 rows for every take (a prior independent of the
/// take, equal to the growing one at the suite's short takes) 3.27 / 6.53,
/// the proximal model losing most (3.58 realistic, 6.90 hard). The short
/// takes (75 rows) are the same under each. A choice per model by two-fold
/// cross-validation of the gaps (alternate 2 s or 8 s blocks) between the
/// growing and the fixed ridge did no better than fixing it (3.31 / 6.59):
/// a distal model that moves a centre predicts the other fold's gaps as
/// well as the centre itself would.
const DISTAL_RIDGE_ROWS: f64 = 300.0;

/// The ridge of a distal model driven by a hinge (a thigh's by its knee, an
/// upper arm's by its elbow) relative to [`DISTAL_RIDGE`].
///
/// NOTE: chosen on the development part of the accuracy suite (`--part dev
/// --seed N`): the mean over its combinations of the median (mm) at 1 / 0.3,
/// short takes at seeds 1-8 realistic 6.42 / 6.33, hard 12.14 / 11.92, long
/// takes at seeds 1-4 realistic 3.19 / 3.19, hard 6.31 / 6.18; targets met at
/// seeds 1-8 in 323 / 330 of 768 combinations (none fewer at any seed); the
/// joints within their stated radius unchanged. Weakening every distal
/// model's ridge so (a ridge of 3e3) gave the long takes' realistic 3.15
/// too, but the ball-driven ones (a calf's by its ankle) took up a misplaced
/// ankle again: the CMU 131 walks' long take's left calf 3.1 mm short
/// (`several_minute_takes_meet_the_accuracy_targets`), as at the fixed ridge
/// of [`DISTAL_RIDGE_ROWS`].
const HINGE_DISTAL_FACTOR: f64 = 0.3;

/// Most models on one sensor (one driven by its proximal joint, one by
/// its distal joint), and the longest `ψ = [1, φ_1, φ_2]` of a sensor.
const MODELS_PER_SENSOR: usize = 2;
const P: usize = 1 + MODELS_PER_SENSOR * M;

/// Per-joint sums: ψ = [1, φ...] for each side.
struct Sums {
    n: f64,
    gii: [[f64; P]; P],
    gjj: [[f64; P]; P],
    /// Σ ψ_i ψ_jᵀ ⊗ S, S = R_iᵀ R_j
    h: Vec<crate::maths::Mat3>,
    gi: [Vec3; P],
    gj: [Vec3; P],
    dd: f64,
}

/// What [`fit`] gives: each joint's vectors `(in parent, in child)` and the
/// rms joint gap before and after the refit (m).
pub type Refitted = (Vec<(Vec3, Vec3)>, f64, f64);

/// Fits the soft-tissue models of `models` (initialised: segment, sensors,
/// mean, feature_mean; `b` zero) together with the joint vectors, and
/// updates `joints` in place. Returns the rms gaps before and after.
///
/// A sensor with two models (driven by its proximal and by its distal
/// joint) has the offset `D = Σ_m B_1,m φ_1,m + Σ_m B_2,m φ_2,m`: eq. (6)'s
/// sensor-to-joint vector `l + D(k)` with the columns of both.
// the normal equations' index loops read as the sums they are
#[allow(clippy::needless_range_loop)]
pub fn fit(
    take: &Take,
    inputs: &[JointInput],
    models: &mut [SensorModel],
    ridge: f64,
    stride: usize,
) -> Option<Refitted> {
    // the models of a sensor, in model order
    let models_of = |sensor: usize| -> Vec<usize> {
        let v: Vec<usize> = (0..models.len()).filter(|&k| models[k].sensor == sensor).collect();
        debug_assert!(v.len() <= MODELS_PER_SENSOR);
        v
    };
    let nj = inputs.len();
    let n_params = 6 * nj + 3 * M * models.len();
    // per-joint sums, each over its frames in order (deterministic)
    let sums: Vec<Sums> = inputs
        .par_iter()
        .map(|ji| {
            let (i, j) = (ji.parent_sensor, ji.child_sensor);
            let (mi, mj) = (models_of(i), models_of(j));
            let mut s = Sums {
                n: 0.0,
                gii: [[0.0; P]; P],
                gjj: [[0.0; P]; P],
                h: vec![crate::maths::Mat3::ZERO; P * P],
                gi: [Vec3::ZERO; P],
                gj: [Vec3::ZERO; P],
                dd: 0.0,
            };
            // ψ = [1, φ_1, φ_2]; where a model's other sensor is missing the
            // compensation leaves the sensor where it is, and the fit sees
            // the same: φ = 0
            let psi = |ms: &[usize], f: usize| -> ([f64; P], usize) {
                let mut out = [0.0; P];
                out[0] = 1.0;
                for (n, &k) in ms.iter().enumerate() {
                    let m = &models[k];
                    if take.is_valid(f, m.sensor) && take.is_valid(f, m.across) {
                        let q = quat_from_mat(&(take.rotation(f, m.across).transpose() * take.rotation(f, m.sensor)));
                        out[1 + n * M..1 + (n + 1) * M].copy_from_slice(&m.features(q));
                    }
                }
                (out, 1 + ms.len() * M)
            };
            for f in (0..take.frames).step_by(stride.max(1)) {
                if !(take.is_valid(f, i) && take.is_valid(f, j)) {
                    continue;
                }
                let ((pi, ni), (pj, nj)) = (psi(&mi, f), psi(&mj, f));
                let (ri, rj) = (take.rotation(f, i), take.rotation(f, j));
                let d = take.position(f, j) - take.position(f, i);
                let sij = ri.transpose() * rj;
                let (rid, rjd) = (ri.transpose() * d, rj.transpose() * d);
                s.n += 1.0;
                s.dd += d.length_squared();
                for a in 0..ni {
                    s.gi[a] += rid * pi[a];
                    for b in 0..ni {
                        s.gii[a][b] += pi[a] * pi[b];
                    }
                    for b in 0..nj {
                        s.h[a * P + b] += sij * (pi[a] * pj[b]);
                    }
                }
                for a in 0..nj {
                    s.gj[a] += rjd * pj[a];
                    for b in 0..nj {
                        s.gjj[a][b] += pj[a] * pj[b];
                    }
                }
            }
            s
        })
        .collect();
    // global normal equations
    let mut a = DMatrix::<f64>::zeros(n_params, n_params);
    let mut rhs = DVector::<f64>::zeros(n_params);
    let base = |m: usize| 6 * nj + 3 * M * m;
    let mut dd_total = 0.0;
    let mut n_total = 0.0;
    for (k, (ji, s)) in inputs.iter().zip(&sums).enumerate() {
        let (mi, mj) = (models_of(ji.parent_sensor), models_of(ji.child_sensor));
        // ψ's entry `sl` (0: the joint vector) -> its first unknown
        let slot = |ms: &[usize], own: usize, sl: usize| {
            if sl == 0 {
                own
            } else {
                base(ms[(sl - 1) / M]) + 3 * ((sl - 1) % M)
            }
        };
        let slot_i = |sl: usize| slot(&mi, 6 * k + 3, sl);
        let slot_j = |sl: usize| slot(&mj, 6 * k, sl);
        let (ni, nj_) = (1 + mi.len() * M, 1 + mj.len() * M);
        for x in 0..ni {
            for y in 0..ni {
                for d in 0..3 {
                    a[(slot_i(x) + d, slot_i(y) + d)] += s.gii[x][y];
                }
            }
            for y in 0..nj_ {
                let h = s.h[x * P + y];
                for r in 0..3 {
                    for c in 0..3 {
                        let v = h.col(c)[r];
                        a[(slot_i(x) + r, slot_j(y) + c)] -= v;
                        a[(slot_j(y) + c, slot_i(x) + r)] -= v;
                    }
                }
            }
            for d in 0..3 {
                rhs[slot_i(x) + d] += s.gi[x][d];
            }
        }
        for x in 0..nj_ {
            for y in 0..nj_ {
                for d in 0..3 {
                    a[(slot_j(x) + d, slot_j(y) + d)] += s.gjj[x][y];
                }
            }
            for d in 0..3 {
                rhs[slot_j(x) + d] -= s.gj[x][d];
            }
        }
        dd_total += s.dd;
        n_total += s.n;
        // keep what step 1 left undetermined where the placement rules put it:
        // a stiff spring along each truncated eigen-direction of QᵀQ
        let u0 = crate::calibrate::lstsq::join(ji.joint.in_child, ji.joint.in_parent);
        for v in ji.spectrum.eigenvectors.iter().take(ji.undetermined) {
            let w = s.n;
            let target = v.dot(&u0);
            for p in 0..6 {
                for q in 0..6 {
                    a[(6 * k + p, 6 * k + q)] += w * v[p] * v[q];
                }
                rhs[6 * k + p] += w * v[p] * target;
            }
        }
        // a tiny ridge towards step 1 everywhere (numerical safety)
        for p in 0..6 {
            a[(6 * k + p, 6 * k + p)] += 1e-9 * s.n;
            rhs[6 * k + p] += 1e-9 * s.n * u0[p];
        }
    }
    for (m, model) in models.iter().enumerate() {
        // a distal model driven by a hinge (a thigh's knee, an upper arm's elbow)
        let by_hinge = model.distal
            && inputs.iter().any(|ji| {
                (ji.parent_sensor, ji.child_sensor) == (model.sensor, model.across) && ji.joint.kind == JointKind::Hinge
            });
        let w = ridge_weight(model.distal, by_hinge, ridge, n_total / nj.max(1) as f64);
        for p in 0..3 * M {
            a[(base(m) + p, base(m) + p)] += w;
        }
    }
    let u0: DVector<f64> = DVector::from_iterator(
        n_params,
        inputs
            .iter()
            .flat_map(|ji| {
                let (l, c) = (ji.joint.in_child, ji.joint.in_parent);
                [l.x, l.y, l.z, c.x, c.y, c.z]
            })
            .chain(std::iter::repeat_n(0.0, 3 * M * models.len())),
    );
    let chol = a.clone().cholesky()?;
    let x = chol.solve(&rhs);
    // rms gaps: |Qθ - d|² = θᵀ A θ - 2 θᵀ b + Σ|d|² (A, b without the priors is
    // close enough for a report; both use the same matrix)
    let sse = |t: &DVector<f64>| ((t.transpose() * &a * t)[0] - 2.0 * t.dot(&rhs) + dd_total).max(0.0);
    let before = (sse(&u0) / n_total.max(1.0)).sqrt();
    let after = (sse(&x) / n_total.max(1.0)).sqrt();
    for (mi, m) in models.iter_mut().enumerate() {
        for col in 0..M {
            let o = base(mi) + 3 * col;
            m.b[col] = Vec3::new(x[o], x[o + 1], x[o + 2]);
        }
    }
    let vectors = (0..nj)
        .map(|k| (Vec3::new(x[6 * k + 3], x[6 * k + 4], x[6 * k + 5]), Vec3::new(x[6 * k], x[6 * k + 1], x[6 * k + 2])))
        .collect();
    Some((vectors, before, after))
}

/// A model's ridge weight (per coefficient) at `per` rows per joint: the
/// proximal models' `ridge` per row; a distal model's [`DISTAL_RIDGE`]
/// times that, and for one driven by a hinge per row up to
/// [`DISTAL_RIDGE_ROWS`] rows and fixed beyond (a prior on the offsets that
/// a long take's data outweigh).
///
/// NOTE: a misplaced distal centre leaves a gap that is linear in the
/// distal joint's rotation vector, which a distal model's linear terms can
/// take up: through all three of its components for a ball joint (an
/// ankle, a wrist), through the one about the axis for a hinge (a knee, an
/// elbow), whose rotation has little else.
fn ridge_weight(distal: bool, by_hinge: bool, ridge: f64, per: f64) -> f64 {
    match (distal, by_hinge) {
        (true, true) => HINGE_DISTAL_FACTOR * DISTAL_RIDGE * ridge * per.min(DISTAL_RIDGE_ROWS),
        (true, false) => DISTAL_RIDGE * ridge * per,
        _ => ridge * per,
    }
}

/// The sensors to model: every sensored segment whose proximal joint joins
/// two sensors and is not fixed, and which has a fitted joint beyond it;
/// its offset driven by that proximal joint's rotation and, when exactly
/// one fitted joint lies beyond it (a thigh's knee, an upper arm's elbow),
/// by that distal joint's rotation too (a second model on the same sensor:
/// muscles spanning the distal joint move the skin under it as well).
/// Returns initialised models (`b` zero), the proximal ones first.
///
/// NOTE: a sensor's offset as a function of one joint's rotation can mimic
/// a misplaced centre of that joint (the residual of a wrong centre is
/// itself a smooth function of the joint rotation), so it can only be told
/// apart where the same sensor also predicts another joint: end segments
/// (hands, feet, head) are not modelled, and a distal model is told from
/// the distal joint's centre by the proximal joint that the sensor also
/// predicts.
///
/// NOTE: that proximal joint must fit well (`proximal_gap`, its rms gap
/// with rigid sensors, within `gap_limit`: [`distal_gap_limit`]): on the
/// kineticstoolkit racing arm, whose shoulder misfits by 16.9 mm (a scapula
/// cluster), the upper arm's elbow-driven model bought the shoulder a
/// smaller gap (8.8 mm) by moving the elbow 8.5 mm away from the epicondyles'
/// midpoint (`bodycal-rs landmarks`: 11.7 -> 20.2 mm).
pub fn models_for(
    take: &Take,
    joints: &[Option<JointCal>],
    sensor: &[Option<usize>],
    proximal_gap: &dyn Fn(usize) -> Option<f64>,
    gap_limit: f64,
    stride: usize,
) -> Vec<SensorModel> {
    // fitted by step 1: a joint between two sensored segments
    let fitted = |j: &JointCal| sensor[j.parent].is_some() && sensor[j.child].is_some();
    let children = |s: usize| joints.iter().flatten().filter(move |j| j.parent == s && fitted(j));
    let proximal: Vec<SensorModel> = joints
        .iter()
        .flatten()
        .filter(|j| fitted(j) && j.kind != JointKind::Fixed && children(j.child).next().is_some())
        .filter_map(|j| model(take, j.child, sensor[j.child]?, sensor[j.parent]?, false, stride))
        .collect();
    let distal: Vec<SensorModel> = proximal
        .iter()
        .filter_map(|m| {
            (proximal_gap(m.segment)? <= gap_limit).then_some(())?;
            let mut beyond = children(m.segment);
            let (k, None) = (beyond.next()?, beyond.next()) else { return None };
            (k.kind != JointKind::Fixed).then_some(())?;
            model(take, m.segment, m.sensor, sensor[k.child]?, true, stride)
        })
        .collect();
    proximal.into_iter().chain(distal).collect()
}

/// A model of sensor `cs` (on `segment`) driven by its rotation relative to
/// sensor `other` (across its distal joint if `distal`; `b` zero): the mean relative rotation and the features'
/// means over the take.
fn model(take: &Take, segment: usize, cs: usize, other: usize, distal: bool, stride: usize) -> Option<SensorModel> {
    let mut sum = crate::maths::Mat3::ZERO;
    let mut rels = Vec::new();
    for f in (0..take.frames).step_by(stride.max(1)) {
        if take.is_valid(f, other) && take.is_valid(f, cs) {
            let s = take.rotation(f, other).transpose() * take.rotation(f, cs);
            sum += s;
            rels.push(quat_from_mat(&s));
        }
    }
    if rels.is_empty() {
        return None;
    }
    let mean = quat_from_mat(&crate::maths::geometry::polar(&sum));
    let mut fm = [0.0; M];
    for q in &rels {
        for (a, b) in fm.iter_mut().zip(raw_features(mean.conjugate() * *q)) {
            *a += b;
        }
    }
    fm.iter_mut().for_each(|x| *x /= rels.len() as f64);
    Some(SensorModel {
        segment,
        sensor: cs,
        across: other,
        distal,
        mean,
        feature_mean: fm,
        b: [Vec3::ZERO; M],
        rms: 0.0,
    })
}

/// The largest rigid gap (m) of a proximal joint whose segment may take a
/// distal model: the verdict's good gap, or [`MISFIT_OVER_MEDIAN`] times
/// the take's median joint gap when every joint's gap is larger (a noisy
/// take: its gaps measure the noise, not a misfit of one joint).
pub fn distal_gap_limit(gaps: &[f64]) -> f64 {
    let mut g: Vec<f64> = gaps.iter().copied().filter(|x| x.is_finite()).collect();
    let median = if g.is_empty() { 0.0 } else { crate::maths::stats::quantile(&mut g, 0.5) };
    crate::calibrate::verdict::limits::GAP.0.max(MISFIT_OVER_MEDIAN * median)
}

/// A joint whose rigid gap exceeds the take's median by more than this
/// factor misfits (a loose or non-rigid cluster): the kineticstoolkit racing
/// arm's shoulder, 16.9 mm against a median of 7.4 mm (2.3 times).
///
/// NOTE: with the verdict's good gap (8 mm) alone as the limit, a hard-noise
/// take (every joint's gap over 8 mm) had no distal model at all; on the
/// development part's long hard takes the mean median was 7.42 mm (distal
/// model 9.50), with this limit 6.84 (8.15), the contract's proximal model
/// unchanged (6.20 -> 6.22); the short hard takes 12.60 -> 12.32. The
/// realistic takes' gaps are under 8 mm: unchanged. A factor of 2 gives the
/// same development part, 1.25 long hard 6.67 instead of 6.61 mm.
const MISFIT_OVER_MEDIAN: f64 = 1.5;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_joint_is_a_misfit_by_the_good_gap_or_against_the_takes_median() {
        let good = crate::calibrate::verdict::limits::GAP.0;
        // quiet take: the verdict's good gap
        assert_eq!(distal_gap_limit(&[0.002, 0.003, 0.004]), good);
        // the racing arm (shoulder, elbow, wrist): its shoulder stays out
        let racing = [0.0169, 0.0074, 0.0032];
        assert_eq!(distal_gap_limit(&racing), good.max(1.5 * 0.0074));
        assert!(racing[0] > distal_gap_limit(&racing));
        // a noisy take, every joint over 8 mm: 1.5 times its median
        let noisy = [0.010, 0.012, 0.011, 0.020, 0.013];
        assert!((distal_gap_limit(&noisy) - 1.5 * 0.012).abs() < 1e-12);
        assert!(noisy.iter().filter(|&&g| g <= distal_gap_limit(&noisy)).count() == 4);
        // no finite gap: the good gap
        assert_eq!(distal_gap_limit(&[f64::NAN]), good);
        assert_eq!(distal_gap_limit(&[]), good);
    }

    #[test]
    fn only_a_hinge_driven_distal_ridge_stops_growing_with_the_take() {
        let r = 1e-5;
        let hinge = HINGE_DISTAL_FACTOR * DISTAL_RIDGE;
        assert!(hinge < DISTAL_RIDGE);
        for per in [10.0, 75.0, DISTAL_RIDGE_ROWS] {
            assert_eq!(ridge_weight(false, false, r, per), r * per);
            assert_eq!(ridge_weight(true, false, r, per), DISTAL_RIDGE * r * per);
            assert_eq!(ridge_weight(true, true, r, per), hinge * r * per);
        }
        let long = 10.0 * DISTAL_RIDGE_ROWS;
        assert_eq!(ridge_weight(true, true, r, long), hinge * r * DISTAL_RIDGE_ROWS);
        assert_eq!(ridge_weight(true, false, r, long), DISTAL_RIDGE * r * long);
        assert_eq!(ridge_weight(false, false, r, long), r * long);
    }
}
