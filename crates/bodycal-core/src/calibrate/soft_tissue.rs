//! The soft-tissue refit of step 1: the models of
//! [`crate::subject::soft_tissue`] fitted together with every joint's vectors
//! (seed eqs. (1)-(6) with extra columns).
//!
//! NOTE: the sums use about 30 frames per second (`stride`): neighbouring
//! frames carry nearly the same information (seed 3.1), and the model has
//! only 27 parameters per sensor.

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

/// Per-joint sums: ψ = [1, φ] for each side.
struct Sums {
    n: f64,
    gii: [[f64; M + 1]; M + 1],
    gjj: [[f64; M + 1]; M + 1],
    /// Σ ψ_i ψ_jᵀ ⊗ S, S = R_iᵀ R_j
    h: Vec<crate::maths::Mat3>,
    gi: [Vec3; M + 1],
    gj: [Vec3; M + 1],
    dd: f64,
}

/// What [`fit`] gives: each joint's vectors `(in parent, in child)` and the
/// rms joint gap before and after the refit (m).
pub type Refitted = (Vec<(Vec3, Vec3)>, f64, f64);

/// Fits the soft-tissue models of `models` (initialised: segment, sensors,
/// mean, feature_mean; `b` zero) together with the joint vectors, and
/// updates `joints` in place. Returns the rms gaps before and after.
// the normal equations' index loops read as the sums they are
#[allow(clippy::needless_range_loop)]
pub fn fit(
    take: &Take,
    inputs: &[JointInput],
    models: &mut [SensorModel],
    ridge: f64,
    stride: usize,
) -> Option<Refitted> {
    let model_of = |sensor: usize| models.iter().position(|m| m.sensor == sensor);
    let nj = inputs.len();
    let n_params = 6 * nj + 3 * M * models.len();
    // per-joint sums, each over its frames in order (deterministic)
    let sums: Vec<Sums> = inputs
        .par_iter()
        .map(|ji| {
            let (i, j) = (ji.parent_sensor, ji.child_sensor);
            let (mi, mj) = (model_of(i).map(|k| &models[k]), model_of(j).map(|k| &models[k]));
            let mut s = Sums {
                n: 0.0,
                gii: [[0.0; M + 1]; M + 1],
                gjj: [[0.0; M + 1]; M + 1],
                h: vec![crate::maths::Mat3::ZERO; (M + 1) * (M + 1)],
                gi: [Vec3::ZERO; M + 1],
                gj: [Vec3::ZERO; M + 1],
                dd: 0.0,
            };
            // ψ = [1, φ]; where the model's other sensor is missing the
            // compensation leaves the sensor where it is, and the fit sees
            // the same: φ = 0
            let psi = |m: Option<&SensorModel>, f: usize| -> ([f64; M + 1], usize) {
                let mut out = [0.0; M + 1];
                out[0] = 1.0;
                match m {
                    None => (out, 1),
                    Some(m) => {
                        if take.is_valid(f, m.sensor) && take.is_valid(f, m.parent_sensor) {
                            let q = quat_from_mat(
                                &(take.rotation(f, m.parent_sensor).transpose() * take.rotation(f, m.sensor)),
                            );
                            out[1..].copy_from_slice(&m.features(q));
                        }
                        (out, M + 1)
                    }
                }
            };
            for f in (0..take.frames).step_by(stride.max(1)) {
                if !(take.is_valid(f, i) && take.is_valid(f, j)) {
                    continue;
                }
                let ((pi, ni), (pj, nj)) = (psi(mi, f), psi(mj, f));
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
                        s.h[a * (M + 1) + b] += sij * (pi[a] * pj[b]);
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
        let mi = model_of(ji.parent_sensor);
        let mj = model_of(ji.child_sensor);
        let slot_i = |sl: usize| if sl == 0 { 6 * k + 3 } else { base(mi.unwrap()) + 3 * (sl - 1) };
        let slot_j = |sl: usize| if sl == 0 { 6 * k } else { base(mj.unwrap()) + 3 * (sl - 1) };
        let ni = if mi.is_some() { M + 1 } else { 1 };
        let nj_ = if mj.is_some() { M + 1 } else { 1 };
        for x in 0..ni {
            for y in 0..ni {
                for d in 0..3 {
                    a[(slot_i(x) + d, slot_i(y) + d)] += s.gii[x][y];
                }
            }
            for y in 0..nj_ {
                let h = s.h[x * (M + 1) + y];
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
    for m in 0..models.len() {
        for p in 0..3 * M {
            a[(base(m) + p, base(m) + p)] += ridge * n_total / nj.max(1) as f64;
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

/// The sensors to model: every sensored segment whose proximal joint joins
/// two sensors and is not fixed, and which has a fitted joint beyond it.
/// Returns initialised models (`b` zero).
///
/// NOTE: a sensor's offset as a function of its proximal joint's rotation
/// can mimic a misplaced centre of that joint (the residual of a wrong centre
/// is itself a smooth function of the joint rotation), so it can only be told
/// apart where the same sensor also predicts another joint: end segments
/// (hands, feet, head) are not modelled.
pub fn models_for(
    take: &Take,
    joints: &[Option<JointCal>],
    sensor: &[Option<usize>],
    stride: usize,
) -> Vec<SensorModel> {
    // fitted by step 1: a joint between two sensored segments
    let fitted = |j: &JointCal| sensor[j.parent].is_some() && sensor[j.child].is_some();
    let has_fitted_child = |s: usize| joints.iter().flatten().any(|j| j.parent == s && fitted(j));
    joints
        .iter()
        .flatten()
        .filter(|j| fitted(j) && j.kind != JointKind::Fixed && has_fitted_child(j.child))
        .filter_map(|j| {
            let (ps, cs) = (sensor[j.parent]?, sensor[j.child]?);
            let mut sum = crate::maths::Mat3::ZERO;
            let mut rels = Vec::new();
            for f in (0..take.frames).step_by(stride.max(1)) {
                if take.is_valid(f, ps) && take.is_valid(f, cs) {
                    let s = take.rotation(f, ps).transpose() * take.rotation(f, cs);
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
                segment: j.child,
                sensor: cs,
                parent_sensor: ps,
                mean,
                feature_mean: fm,
                b: [Vec3::ZERO; M],
                rms: 0.0,
            })
        })
        .collect()
}
