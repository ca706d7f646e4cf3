//! The block bootstrap of step 1: frames resampled in blocks of one second
//! (neighbouring frames are strongly correlated), each replicate summing the
//! per-block normal equations of seed eq. (6) for every fitted joint and
//! solving them with the joint's kind (what the calibration left
//! undetermined keeps its calibrated value). The bone lengths' spread
//! ([`crate::analysis::bootstrap`]) and the joint centres' spread of the
//! verdict ([`crate::calibrate::verdict`]) are both measured on these
//! replicates.

use crate::calibrate::lstsq::{self, NormalEquations, Spectrum};
use crate::maths::Vec3;
use crate::subject::{JointCal, JointKind, Subject};
use crate::take::Take;
use rayon::prelude::*;

/// Replicates of the bootstrap.
pub const REPLICATES: usize = 200;

/// The joint vectors of every replicate.
pub struct Replicates<'a> {
    /// The fitted joints, in [`Subject::fitted_joints`] order.
    pub fitted: Vec<&'a JointCal>,
    /// Per replicate, per fitted joint: `(in_child, in_parent)` (the seed's
    /// `l_j` and `c_i`, eq. 5).
    pub vectors: Vec<Vec<(Vec3, Vec3)>>,
}

/// The bootstrap replicates of `cal`'s fitted joints on `take` (bound to
/// `cal`, as step 2 sees it); `None` below four one-second blocks.
pub fn replicates<'a>(cal: &'a Subject, take: &Take) -> Option<Replicates<'a>> {
    replicates_in_blocks(cal, take, (take.fps.round() as usize).max(1))
}

/// [`replicates`] with blocks of `block` frames; `None` below four blocks.
pub fn replicates_in_blocks<'a>(cal: &'a Subject, take: &Take, block: usize) -> Option<Replicates<'a>> {
    let block = block.max(1);
    let fitted: Vec<&JointCal> = cal.fitted_joints().collect();
    let pairs: Vec<(usize, usize)> = fitted
        .iter()
        .map(|j| (cal.segments[j.parent].sensor.unwrap_or(0), cal.segments[j.child].sensor.unwrap_or(0)))
        .collect();
    let n_blocks = take.frames.div_ceil(block);
    if n_blocks < 4 {
        return None;
    }
    // per block, per joint: the normal equations of eq. (6) (blocks fixed by
    // the data, so the sums are the same for any thread count)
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
    let drops: Vec<usize> = fitted
        .iter()
        .map(|j| match j.kind {
            JointKind::Ball => 0,
            JointKind::Hinge => 1,
            JointKind::Fixed => 3,
        })
        .collect();
    let replicate = |r: usize| -> Vec<(Vec3, Vec3)> {
        let mut rng = crate::maths::rng::Rng::new(0xB0D1 + r as u64);
        let mut sum = vec![NormalEquations::ZERO; pairs.len()];
        for _ in 0..n_blocks {
            let b = (rng.uniform() * n_blocks as f64) as usize % n_blocks;
            for (s, e) in sum.iter_mut().zip(&blocks[b]) {
                s.merge(e);
            }
        }
        sum.iter()
            .zip(&fitted)
            .zip(&drops)
            .map(|((ne, j), &drop)| {
                if ne.n < 10.0 {
                    return (j.in_child, j.in_parent);
                }
                // eq. (6) by the spectrum, the `drop` least-seen directions left out
                let sp = Spectrum::of(ne);
                let mut u = sp.solve(&ne.rhs(), drop);
                // undetermined directions keep the calibration's placement
                let u_cal = lstsq::join(j.in_child, j.in_parent);
                for v in sp.eigenvectors.iter().take(drop) {
                    u += v * v.dot(&u_cal);
                }
                lstsq::split(&u)
            })
            .collect()
    };
    let vectors: Vec<Vec<(Vec3, Vec3)>> = (0..REPLICATES)
        .into_par_iter()
        .map(|r| {
            crate::cancel::check();
            replicate(r)
        })
        .collect();
    Some(Replicates { fitted, vectors })
}

/// Per segment (the child of each fitted joint): the bootstrap spread of
/// its joint's centre (m), the larger over the two sensors' frames of the
/// rms distance of the replicates' vector (`c_i`, `l_j` of eq. 5) from their
/// mean. `None` for joints not fitted, or when the take is shorter than four
/// one-second blocks.
pub fn centre_spread(cal: &Subject, take: &Take) -> Vec<Option<f64>> {
    let mut out = vec![None; cal.segments.len()];
    let Some(reps) = replicates(cal, take) else { return out };
    let n = reps.vectors.len() as f64;
    for (k, j) in reps.fitted.iter().enumerate() {
        let spread = |pick: &dyn Fn(&(Vec3, Vec3)) -> Vec3| -> f64 {
            let mean = reps.vectors.iter().map(|r| pick(&r[k])).fold(Vec3::ZERO, |a, b| a + b) / n;
            (reps.vectors.iter().map(|r| (pick(&r[k]) - mean).length_squared()).sum::<f64>() / (n - 1.0)).sqrt()
        };
        out[j.child] = Some(spread(&|v| v.0).max(spread(&|v| v.1)));
    }
    out
}
