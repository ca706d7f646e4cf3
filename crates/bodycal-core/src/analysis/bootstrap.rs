//! Spread of the bone lengths: a block bootstrap over frames.
//!
//! Neighbouring frames are strongly correlated, so frames are resampled in
//! blocks of one second (at least). Each replicate sums the per-block normal
//! equations of seed eq. (6) for every joint, solves them with the joint's
//! kind (what the calibration left undetermined keeps its calibrated value)
//! and measures every bone with eq. (7).

use crate::calibrate::bootstrap::replicates;
use crate::calibrate::lstsq;
use crate::maths::stats::quantile;
use crate::subject::{JointKind, Subject};
use crate::take::Take;

/// Replicates of the bootstrap.
pub const REPLICATES: usize = crate::calibrate::bootstrap::REPLICATES;

#[derive(Clone, Debug)]
pub struct BoneSpread {
    pub segment: usize,
    /// Length of the calibration (m).
    pub length: f64,
    /// Standard deviation over the replicates (m).
    pub std: f64,
    /// 2.5 % and 97.5 % quantiles (m).
    pub lo: f64,
    pub hi: f64,
}

/// Bootstrap spread of every bone measured between two fitted, non-fixed
/// joints.
pub fn bone_lengths(cal: &Subject, take: &Take) -> Vec<BoneSpread> {
    let Some(reps) = replicates(cal, take) else { return Vec::new() };
    let fitted = &reps.fitted;
    // bones between two fitted joints, neither of them fixed (a fixed joint sits
    // at a prior, whose spread the data cannot tell): (segment, proximal joint
    // index, distal joint index) into `fitted`
    let bones: Vec<(usize, usize, usize)> = (0..cal.segments.len())
        .filter_map(|s| {
            let prox = fitted.iter().position(|j| j.child == s)?;
            let d = cal.segments[s].primary?;
            let dist = fitted.iter().position(|j| j.child == d)?;
            (fitted[prox].kind != JointKind::Fixed && fitted[dist].kind != JointKind::Fixed).then_some((s, prox, dist))
        })
        .collect();
    // eq. (7) on each replicate's vectors
    let reps: Vec<Vec<f64>> = reps
        .vectors
        .iter()
        .map(|vectors| bones.iter().map(|&(_, p, d)| lstsq::bone_length(vectors[p].0, vectors[d].1)).collect())
        .collect();
    bones
        .iter()
        .enumerate()
        .map(|(k, &(s, _, _))| {
            let mut v: Vec<f64> = reps.iter().map(|r| r[k]).collect();
            let mean = v.iter().sum::<f64>() / v.len() as f64;
            let std = (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (v.len() - 1) as f64).sqrt();
            BoneSpread {
                segment: s,
                length: cal.segments[s].length,
                std,
                lo: quantile(&mut v, 0.025),
                hi: quantile(&mut v, 0.975),
            }
        })
        .collect()
}
