//! Spread of the bone lengths and joint centres, and the stated 95 %
//! intervals of `eval`, from the block bootstrap of step 1
//! ([`crate::calibrate::bootstrap`]).
//!
//! Neighbouring frames are strongly correlated, so frames are resampled in
//! blocks of one second (at least). Each replicate sums the per-block normal
//! equations of seed eq. (6) for every joint, solves them with the joint's
//! kind (what the calibration left undetermined keeps its calibrated value)
//! and measures every bone with eq. (7).

use crate::calibrate::lstsq;
use crate::maths::stats::quantile;
use crate::maths::Vec3;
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

/// Spread of a joint centre over the bootstrap replicates, in the frame of
/// the parent segment's sensor.
#[derive(Clone, Debug)]
pub struct JointSpread {
    /// The joint's child segment (its index in the subject).
    pub segment: usize,
    /// Root-mean-square distance of the replicates' centres from their mean
    /// (m): the 3-D standard deviation.
    pub rms: f64,
    /// 95 % quantile of the replicates' distances from their mean (m): the
    /// radius of a sphere holding 95 % of them.
    pub r95: f64,
}

/// The fitted joints, the bones between two non-fixed ones, and every
/// replicate's joint vectors `(in_child, in_parent)` per fitted joint (one
/// `Vec` per replicate, [`REPLICATES`] of them); `None` when the take has
/// fewer than four blocks.
type Replicates<'a> = (Vec<&'a crate::subject::JointCal>, Vec<(usize, usize, usize)>, Vec<Vec<(Vec3, Vec3)>>);

fn replicates<'a>(cal: &'a Subject, take: &Take, block: usize) -> Option<Replicates<'a>> {
    // the replicates are step 1's ([`crate::calibrate::bootstrap`], the
    // verdict's too)
    let reps = crate::calibrate::bootstrap::replicates_in_blocks(cal, take, block)?;
    let fitted = reps.fitted;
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
    Some((fitted, bones, reps.vectors))
}

/// The bootstrap's block: one second of frames (at least one frame).
fn one_second(take: &Take) -> usize {
    (take.fps.round() as usize).max(1)
}

/// Bootstrap spread of every bone measured between two fitted, non-fixed
/// joints.
pub fn bone_lengths(cal: &Subject, take: &Take) -> Vec<BoneSpread> {
    let Some((_, bones, vectors)) = replicates(cal, take, one_second(take)) else { return Vec::new() };
    // eq. (7) on every replicate's vectors
    let reps: Vec<Vec<f64>> =
        vectors.iter().map(|v| bones.iter().map(|&(_, p, d)| lstsq::bone_length(v[p].0, v[d].1)).collect()).collect();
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

/// Bootstrap spread of every fitted joint's centre (the parent-side vector
/// `c_i` of eq. 5, in the parent sensor's frame), from the same replicates
/// as [`bone_lengths`]; directions the calibration left undetermined keep
/// its placement in every replicate, so they add no spread. A take under
/// four seconds is resampled in eight blocks instead of one-second ones.
pub fn joint_centres(cal: &Subject, take: &Take) -> Vec<JointSpread> {
    // a take under four seconds: eight shorter blocks (their frames are
    // more alike than a second's, so the spread is understated there)
    let block = if take.frames >= 4 * one_second(take) { one_second(take) } else { take.frames.div_ceil(8).max(1) };
    let Some((fitted, _, vectors)) = replicates(cal, take, block) else { return Vec::new() };
    fitted
        .iter()
        .enumerate()
        .map(|(k, j)| {
            let n = vectors.len() as f64;
            let mean = vectors.iter().map(|v| v[k].1).sum::<Vec3>() / n;
            let mut d: Vec<f64> = vectors.iter().map(|v| (v[k].1 - mean).length()).collect();
            let rms = (d.iter().map(|x| x * x).sum::<f64>() / n).sqrt();
            JointSpread { segment: j.child, rms, r95: quantile(&mut d, 0.95) }
        })
        .collect()
}

/// Multiple of a bone's joint gaps taken as the bias of its length (see
/// [`length_interval`]); chosen on the development part of the accuracy
/// suite (docs/accuracy.md): the smallest multiple whose intervals hold the
/// true length for 95 % of the long takes' bones, 0.49 at realistic and
/// 0.46 at hard noise (bones with a joint placed by a prior left out).
pub const GAP_BIAS: f64 = 0.5;

/// A 95 % interval of a bone's length that allows for a bias as well as the
/// spread. The block bootstrap resamples frames: it sees the noise, not a
/// soft-tissue artefact that shifts every frame's joint the same way (an
/// unmodelled sliding biases eq. 6 and so eq. 7). What the models leave
/// unexplained shows in the joint gaps after step 1, so the bias is taken
/// as [`GAP_BIAS`] times `g = sqrt(gap_p^2 + gap_d^2)` (the rms gaps of the
/// bone's proximal and distal joints, m) and added in quadrature to the
/// bootstrap's half-width: centred on the calibrated length,
/// `half = sqrt(((hi - lo) / 2)^2 + (GAP_BIAS g)^2)`.
pub fn length_interval(b: &BoneSpread, gaps: (f64, f64)) -> (f64, f64) {
    let g = (gaps.0 * gaps.0 + gaps.1 * gaps.1).sqrt();
    let h = 0.5 * (b.hi - b.lo);
    let half = (h * h + (GAP_BIAS * g).powi(2)).sqrt();
    (b.length - half, b.length + half)
}

/// The rms gaps after step 1 (m) of the proximal and distal joints of bone
/// `segment`, as [`length_interval`] takes them (0 where not measured).
pub fn bone_gaps(cal: &Subject, report: &crate::subject::report::CalibrationReport, segment: usize) -> (f64, f64) {
    let gap = |s: usize| report.joint(s).rms_gap_ls.unwrap_or(0.0);
    (gap(segment), cal.segments[segment].primary.map_or(0.0, gap))
}

/// Multiple of a joint's rms gap taken as the bias of its centre (see
/// [`centre_radius`]); chosen on the development part of the accuracy
/// suite (docs/accuracy.md): the long takes' scored joints need 2.9 at
/// realistic and 1.8 at hard noise for 95 % of their median errors to lie
/// within the radius; the larger, rounded, is kept.
pub const CENTRE_GAP_BIAS: f64 = 3.0;

/// The radius (m) of a stated 95 % region of a joint centre: the
/// bootstrap's 95 % radius and a bias of [`CENTRE_GAP_BIAS`] times the
/// joint's rms gap after step 1 (`gap`, m) added in quadrature, as
/// [`length_interval`] does for a bone: the bootstrap sees the noise, not
/// the soft tissue's shift of the centre, which shows in the gap.
pub fn centre_radius(j: &JointSpread, gap: f64) -> f64 {
    (j.r95 * j.r95 + (CENTRE_GAP_BIAS * gap).powi(2)).sqrt()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_length_interval_adds_the_gap_bias_in_quadrature() {
        let b = BoneSpread { segment: 1, length: 0.40, std: 0.001, lo: 0.398, hi: 0.4016 };
        let (lo, hi) = length_interval(&b, (0.0, 0.0));
        // no gap: the bootstrap's half-width about the calibrated length
        assert!((hi - lo - 0.0036).abs() < 1e-12 && ((lo + hi) / 2.0 - 0.40).abs() < 1e-12);
        let (lo, hi) = length_interval(&b, (0.003, 0.004));
        let half = (0.0018f64.powi(2) + (GAP_BIAS * 0.005).powi(2)).sqrt();
        assert!((hi - 0.40 - half).abs() < 1e-12 && (0.40 - lo - half).abs() < 1e-12);
    }

    #[test]
    fn the_centre_radius_adds_the_gap_bias_in_quadrature() {
        let j = JointSpread { segment: 2, rms: 0.001, r95: 0.002 };
        assert!((centre_radius(&j, 0.0) - 0.002).abs() < 1e-15);
        let r = centre_radius(&j, 0.003);
        assert!((r * r - (0.002f64.powi(2) + (CENTRE_GAP_BIAS * 0.003).powi(2))).abs() < 1e-15);
    }
}
