//! Spread of the bone lengths: a block bootstrap over frames.
//!
//! Neighbouring frames are strongly correlated, so frames are resampled in
//! blocks of one second (at least). Each replicate sums the per-block normal
//! equations of seed eq. (6) for every joint, solves them with the joint's
//! kind (what the calibration left undetermined keeps its calibrated value)
//! and measures every bone with eq. (7).

use crate::calibrate::lstsq::{self, NormalEquations, Spectrum};
use crate::maths::stats::quantile;
use crate::subject::{JointKind, Subject};
use crate::take::Take;
use rayon::prelude::*;

/// Replicates of the bootstrap.
pub const REPLICATES: usize = 200;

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
    let fitted: Vec<&crate::subject::JointCal> = cal.fitted_joints().collect();
    let pairs: Vec<(usize, usize)> = fitted
        .iter()
        .map(|j| (cal.segments[j.parent].sensor.unwrap_or(0), cal.segments[j.child].sensor.unwrap_or(0)))
        .collect();
    let block = (take.fps.round() as usize).max(1);
    let n_blocks = take.frames.div_ceil(block);
    if n_blocks < 4 {
        return Vec::new();
    }
    let blocks: Vec<Vec<NormalEquations>> = (0..n_blocks)
        .into_par_iter()
        .map(|b| {
            crate::cancel::check();
            let mut acc = vec![NormalEquations::ZERO; pairs.len()];
            for f in b * block..((b + 1) * block).min(take.frames) {
                for (k, &(i, j)) in pairs.iter().enumerate() {
                    if take.is_valid(f, i) && take.is_valid(f, j) {
                        let (a, c) = (take.idx(f, i), take.idx(f, j));
                        acc[k].add(
                            1.0,
                            &take.rotation_at(a),
                            take.positions[a],
                            &take.rotation_at(c),
                            take.positions[c],
                        );
                    }
                }
            }
            acc
        })
        .collect();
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
    let drops: Vec<usize> = fitted
        .iter()
        .map(|j| match j.kind {
            JointKind::Ball => 0,
            JointKind::Hinge => 1,
            JointKind::Fixed => 3,
        })
        .collect();
    let replicate = |r: usize| -> Vec<f64> {
        let mut rng = crate::maths::rng::Rng::new(0xB0D1 + r as u64);
        let mut sum = vec![NormalEquations::ZERO; pairs.len()];
        for _ in 0..n_blocks {
            let b = (rng.uniform() * n_blocks as f64) as usize % n_blocks;
            for (s, e) in sum.iter_mut().zip(&blocks[b]) {
                s.merge(e);
            }
        }
        let vectors: Vec<(crate::maths::Vec3, crate::maths::Vec3)> = sum
            .iter()
            .zip(&fitted)
            .zip(&drops)
            .map(|((ne, j), &drop)| {
                if ne.n < 10.0 {
                    return (j.in_child, j.in_parent);
                }
                let sp = Spectrum::of(ne);
                let mut u = sp.solve(&ne.rhs(), drop);
                // undetermined directions keep the calibration's placement
                let u_cal = lstsq::join(j.in_child, j.in_parent);
                for v in sp.eigenvectors.iter().take(drop) {
                    u += v * v.dot(&u_cal);
                }
                lstsq::split(&u)
            })
            .collect();
        bones.iter().map(|&(_, p, d)| lstsq::bone_length(vectors[p].0, vectors[d].1)).collect()
    };
    let reps: Vec<Vec<f64>> = (0..REPLICATES)
        .into_par_iter()
        .map(|r| {
            crate::cancel::check();
            replicate(r)
        })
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
