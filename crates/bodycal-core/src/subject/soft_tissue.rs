//! Soft-tissue models of the limb sensors, and the compensation that moves
//! each modelled sensor back onto its bone (fitted by
//! [`crate::calibrate::soft_tissue`]): a refinement of step 1 beyond the seed.
//!
//! The seed's eq. (5) assumes each sensor is rigidly fixed to its bone. Skin
//! and muscle slide under a sensor as the joints bend, so the sensor-to-joint
//! vectors change with the joint angles. We model each limb sensor's offset
//! from its bone as a smooth function of its proximal joint's rotation,
//!
//! ```text
//! D_s(k) = Σ_m B_s,m φ_m(r_k),   r_k = log(S̄ᵀ S_k)  (S_k = R_parentᵀ R_s)
//! φ = (r_x, r_y, r_z, r_x², r_y², r_z², r_x r_y, r_x r_z, r_y r_z) - mean,
//! ```
//!
//! plus, on a segment with one joint beyond it (a thigh, an upper arm), the
//! same function of that distal joint's rotation (`S_k = R_childᵀ R_s`, a
//! second model of the sensor, `distal`): the muscles that span the distal
//! joint slide the skin under the sensor too.
//!
//! and refit eq. (6) for all joints at once with the sensor-to-joint vectors
//! `c_i + D_i(k)`, `l_j + D_j(k)` (still linear least squares: seed eqs.
//! (1)-(6) with extra columns). The directions that step 1 left
//! undetermined (hinge axes, fixed joints) stay where the placement rules put
//! them. The compensated take moves each sensor by `R_s D_s(k)`.
//!
//! NOTE: the sums use about 30 frames per second (`stride`): neighbouring
//! frames carry nearly the same information (seed 3.1), and the model has
//! only 27 parameters per model (two models on a sensor at most).

use crate::maths::{quat_from_mat, rotvec, Mat3, Quat, Vec3};
use crate::take::Take;
use rayon::prelude::*;

/// Number of features per modelled sensor.
pub const M: usize = 9;

/// The soft-tissue model of one sensor.
#[derive(Clone, Debug)]
pub struct SensorModel {
    /// Segment carrying the sensor.
    pub segment: usize,
    /// Sensor column, and the column of the sensor across the joint whose
    /// rotation drives the offset: the parent's across the proximal joint,
    /// or (`distal`) the child's across the one joint beyond the segment.
    pub sensor: usize,
    pub across: usize,
    pub distal: bool,
    /// Mean relative rotation `S̄` of that joint (`R_acrossᵀ R_s`).
    pub mean: Quat,
    pub feature_mean: [f64; M],
    /// Offset per feature (sensor frame, m per feature unit).
    pub b: [Vec3; M],
    /// Rms of the offset over the take it was fitted on (m).
    pub rms: f64,
}

impl SensorModel {
    /// The features of a relative rotation `S = R_parentᵀ R_s`.
    pub(crate) fn features(&self, s: Quat) -> [f64; M] {
        let mut f = raw_features(self.mean.conjugate() * s);
        for (x, m) in f.iter_mut().zip(&self.feature_mean) {
            *x -= m;
        }
        f
    }
    /// The sensor's offset from its bone at frame `f` (sensor frame), if both
    /// sensors are present.
    pub fn offset(&self, take: &Take, f: usize) -> Option<Vec3> {
        let ns = take.n_sensors();
        self.offset_in(&take.positions[f * ns..(f + 1) * ns], &take.quats[f * ns..(f + 1) * ns])
    }

    /// [`SensorModel::offset`] from one frame's samples (NaN = missing).
    pub fn offset_at(&self, pos: &[Vec3], rot: &[Mat3]) -> Option<Vec3> {
        self.offset_of(pos, &rot[self.across], &rot[self.sensor])
    }

    /// [`SensorModel::offset_at`] of a take's frame, rotations as its quaternions.
    pub fn offset_in(&self, pos: &[Vec3], quats: &[Quat]) -> Option<Vec3> {
        self.offset_of(pos, &Mat3::from_quat(quats[self.across]), &Mat3::from_quat(quats[self.sensor]))
    }

    /// The offset from the frame's positions and the rotations of the parent
    /// sensor (`rp`) and of this one (`rs`).
    fn offset_of(&self, pos: &[Vec3], rp: &Mat3, rs: &Mat3) -> Option<Vec3> {
        let present = |i: usize, r: &Mat3| !pos[i].x.is_nan() && !r.x_axis.x.is_nan();
        if !(present(self.sensor, rs) && present(self.across, rp)) {
            return None;
        }
        let s = quat_from_mat(&(rp.transpose() * *rs));
        let phi = self.features(s);
        Some(self.b.iter().zip(&phi).map(|(b, p)| *b * *p).sum())
    }
}

pub(crate) fn raw_features(q: Quat) -> [f64; M] {
    let r = rotvec(q);
    [r.x, r.y, r.z, r.x * r.x, r.y * r.y, r.z * r.z, r.x * r.y, r.x * r.z, r.y * r.z]
}

/// The fitted models and how much they explained.
#[derive(Clone, Debug, Default)]
pub struct SoftTissue {
    pub sensors: Vec<SensorModel>,
    /// Rms joint gap of step 1 before and after the refit (m).
    pub rms_gap_before: f64,
    pub rms_gap_after: f64,
}

impl SoftTissue {
    /// The take with every modelled sensor moved onto its bone.
    pub fn compensate(&self, take: &Take) -> Take {
        let mut out = take.clone();
        self.compensate_in_place(&mut out);
        out
    }

    /// The same, in place (the offsets depend on the rotations only, which
    /// stay as they are); parallel over fixed blocks of frames. Returns each
    /// model's rms offset over the frames where it applies (sums per block,
    /// added in block order: thread-independent).
    pub fn compensate_in_place(&self, take: &mut Take) -> Vec<f64> {
        if self.sensors.is_empty() {
            return Vec::new();
        }
        let ns = take.n_sensors().max(1);
        let quats = &take.quats;
        let blocks: Vec<Vec<(f64, usize)>> = take
            .positions
            .par_chunks_mut(COMPENSATE_BLOCK * ns)
            .enumerate()
            .map(|(b, rows)| {
                let mut acc = vec![(0.0, 0usize); self.sensors.len()];
                for (k, row) in rows.chunks_mut(ns).enumerate() {
                    let f = b * COMPENSATE_BLOCK + k;
                    let rot = &quats[f * ns..(f + 1) * ns];
                    for (a, m) in acc.iter_mut().zip(&self.sensors) {
                        if let Some(d) = m.offset_in(row, rot) {
                            row[m.sensor] += Mat3::from_quat(rot[m.sensor]) * d;
                            a.0 += d.length_squared();
                            a.1 += 1;
                        }
                    }
                }
                acc
            })
            .collect();
        rms_of_blocks(&blocks, self.sensors.len())
    }

    /// Sensor `s`'s position at frame `f` as [`SoftTissue::compensate_in_place`]
    /// leaves it (the same arithmetic, in the same model order).
    pub fn compensated_position(&self, take: &Take, f: usize, s: usize) -> Vec3 {
        let ns = take.n_sensors();
        let (pos, rot) = (&take.positions[f * ns..(f + 1) * ns], &take.quats[f * ns..(f + 1) * ns]);
        let mut p = pos[s];
        for m in self.sensors.iter().filter(|m| m.sensor == s) {
            if let Some(d) = m.offset_in(pos, rot) {
                p += Mat3::from_quat(rot[s]) * d;
            }
        }
        p
    }

    /// Sets each model's rms offset (`SensorModel::rms`), in model order.
    pub fn set_rms(&mut self, rms: Vec<f64>) {
        for (m, r) in self.sensors.iter_mut().zip(rms) {
            m.rms = r;
        }
    }
}

/// Per model, the rms of the blocks' (sum of squares, count), added in block order.
fn rms_of_blocks(blocks: &[Vec<(f64, usize)>], models: usize) -> Vec<f64> {
    (0..models)
        .map(|k| {
            let (sum, n) = blocks.iter().fold((0.0, 0usize), |(s, n), b| (s + b[k].0, n + b[k].1));
            (sum / n.max(1) as f64).sqrt()
        })
        .collect()
}

/// Frames per block of the parallel compensation.
const COMPENSATE_BLOCK: usize = 1024;
