//! The block bootstrap of step 1 and the stated 95 % intervals: frames
//! resampled in blocks of one second (neighbouring frames are strongly
//! correlated), each replicate summing the per-block normal equations of
//! seed eq. (6) for every fitted joint and solving them with the joint's
//! kind (what the calibration left undetermined keeps its calibrated
//! value). On these replicates, once per calibration
//! ([`state_intervals`]): the joint centres' spread of the verdict
//! ([`crate::calibrate::verdict`]), the stated 95 % radius of every fitted
//! joint's centre ([`centre_radius`]) and the stated 95 % interval of every
//! bone's length ([`length_interval`], or the prior's spread), which the
//! calibration report keeps and `eval`, calibration.json and the subject
//! file state.

use crate::calibrate::lstsq::{self, NormalEquations, Spectrum};
use crate::maths::stats::quantile;
use crate::maths::Vec3;
use crate::subject::report::{BoneReport, CalibrationReport, CentreTerms, FitStats, LengthFrom, LengthTerms};
use crate::subject::{JointCal, JointKind, Rule, Subject};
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
    let drops: Vec<usize> = fitted.iter().map(|j| j.kind.undetermined()).collect();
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
    spread_of(cal, replicates(cal, take).as_ref())
}

/// [`centre_spread`] on replicates in one-second blocks.
fn spread_of(cal: &Subject, reps: Option<&Replicates>) -> Vec<Option<f64>> {
    let mut out = vec![None; cal.segments.len()];
    let Some(reps) = reps else { return out };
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

/// Spread of a bone's length (eq. 7) over the bootstrap replicates.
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

impl BoneSpread {
    /// The spread widened by `f` (a bootstrap in blocks shorter than the
    /// errors' correlation, [`block_factor`]): the standard deviation times
    /// `f`, the 2.5 % and 97.5 % quantiles `f` times as far from their
    /// midpoint.
    pub fn scaled(&self, f: f64) -> BoneSpread {
        let mid = 0.5 * (self.lo + self.hi);
        BoneSpread {
            segment: self.segment,
            length: self.length,
            std: f * self.std,
            lo: mid - f * (mid - self.lo),
            hi: mid + f * (self.hi - mid),
        }
    }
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
    /// How much the bootstrap understates the spread for its block length
    /// ([`block_factor`]; 1 for blocks of a second or more).
    pub understated: f64,
}

/// The bones between two fitted joints, neither of them fixed (a fixed
/// joint sits at a prior, whose spread the data cannot tell): `(segment,
/// proximal joint, distal joint)`, the joints as indices into `fitted`
/// ([`Subject::fitted_joints`] order).
fn measured_bones(cal: &Subject, fitted: &[&JointCal]) -> Vec<(usize, usize, usize)> {
    (0..cal.segments.len())
        .filter_map(|s| {
            let prox = fitted.iter().position(|j| j.child == s)?;
            let d = cal.segments[s].primary?;
            let dist = fitted.iter().position(|j| j.child == d)?;
            (fitted[prox].kind != JointKind::Fixed && fitted[dist].kind != JointKind::Fixed).then_some((s, prox, dist))
        })
        .collect()
}

/// The bootstrap's block: one second of frames (at least one frame).
fn one_second(take: &Take) -> usize {
    (take.fps.round() as usize).max(1)
}

/// The block of the joint centres' bootstrap: one second, or for a take
/// under four seconds an eighth of the take (eight shorter blocks: their
/// frames are more alike than a second's, so the spread is understated
/// there, by [`block_factor`]).
fn centre_block(take: &Take) -> usize {
    if take.frames >= 4 * one_second(take) {
        one_second(take)
    } else {
        take.frames.div_ceil(8).max(1)
    }
}

/// Bootstrap spread of every bone measured between two fitted, non-fixed
/// joints: in one-second blocks, or for a take under four seconds in the
/// eight shorter blocks of its centres ([`centre_block`]), widened by
/// [`block_factor`] ([`BoneSpread::scaled`]).
pub fn bone_lengths(cal: &Subject, take: &Take) -> Vec<BoneSpread> {
    let (second, block) = (one_second(take), centre_block(take));
    if block == second {
        replicates(cal, take).map_or_else(Vec::new, |r| bones_of(cal, &r))
    } else {
        replicates_in_blocks(cal, take, block).map_or_else(Vec::new, |r| bones_in_short_blocks(cal, &r, block, second))
    }
}

/// [`bones_of`] on replicates in blocks of `block` frames shorter than
/// `second`, widened by their [`block_factor`].
fn bones_in_short_blocks(cal: &Subject, reps: &Replicates, block: usize, second: usize) -> Vec<BoneSpread> {
    let f = block_factor(block, second);
    bones_of(cal, reps).iter().map(|b| b.scaled(f)).collect()
}

/// The bones' spread on `reps` as they are.
fn bones_of(cal: &Subject, reps: &Replicates) -> Vec<BoneSpread> {
    let bones = measured_bones(cal, &reps.fitted);
    // eq. (7) on every replicate's vectors
    let lengths: Vec<Vec<f64>> = reps
        .vectors
        .iter()
        .map(|v| bones.iter().map(|&(_, p, d)| lstsq::bone_length(v[p].0, v[d].1)).collect())
        .collect();
    bones
        .iter()
        .enumerate()
        .map(|(k, &(s, _, _))| {
            let mut v: Vec<f64> = lengths.iter().map(|r| r[k]).collect();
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

/// How much a block bootstrap in blocks of `block` frames understates the
/// spread when the errors stay correlated over `second` frames (one
/// second, the bootstrap's own block): resampling blocks shorter than the
/// correlation time treats `second / block` correlated blocks as
/// independent, which divides the variance of the sums of eq. (6) by about
/// that ratio, so the spread is scaled by `sqrt(second / block)` (at least
/// 1). On the 300-frame takes of the accuracy suite (eight blocks of 38
/// frames at 120 Hz) the factor is 1.78.
pub fn block_factor(block: usize, second: usize) -> f64 {
    (second as f64 / block.max(1) as f64).max(1.0).sqrt()
}

/// Bootstrap spread of every fitted joint's centre (the parent-side vector
/// `c_i` of eq. 5, in the parent sensor's frame), from the same replicates
/// as [`bone_lengths`]; directions the calibration left undetermined keep
/// its placement in every replicate, so they add no spread. A take under
/// four seconds is resampled in eight blocks instead of one-second ones,
/// which understates the spread by [`JointSpread::understated`].
pub fn joint_centres(cal: &Subject, take: &Take) -> Vec<JointSpread> {
    let block = centre_block(take);
    replicates_in_blocks(cal, take, block).map_or_else(Vec::new, |r| centres_of(&r, block, one_second(take)))
}

/// [`joint_centres`] on replicates in blocks of `block` frames.
fn centres_of(reps: &Replicates, block: usize, second: usize) -> Vec<JointSpread> {
    let understated = block_factor(block, second);
    let vectors = &reps.vectors;
    reps.fitted
        .iter()
        .enumerate()
        .map(|(k, j)| {
            let n = vectors.len() as f64;
            let mean = vectors.iter().map(|v| v[k].1).sum::<Vec3>() / n;
            let mut d: Vec<f64> = vectors.iter().map(|v| (v[k].1 - mean).length()).collect();
            let rms = (d.iter().map(|x| x * x).sum::<f64>() / n).sqrt();
            JointSpread { segment: j.child, rms, r95: quantile(&mut d, 0.95), understated }
        })
        .collect()
}

/// The block bootstrap of a calibration, once: fills `report`'s centre
/// spreads (the verdict's), every fitted joint's stated 95 % centre radius
/// and every bone's stated length interval, on `take` (the calibration
/// take as step 2 sees it, bound to `cal`). One bootstrap in one-second
/// blocks serves all three when the take is four seconds or longer; a
/// shorter take has its centres and bones resampled in eight blocks
/// ([`joint_centres`]; both spreads widened by [`block_factor`]), a second
/// bootstrap when it has the four one-second blocks the verdict's spreads
/// need too. Needs the report's gaps and fits (the placement rules' terms).
pub fn state_intervals(cal: &Subject, report: &mut CalibrationReport, take: &Take) {
    let second = one_second(take);
    let block = centre_block(take);
    let by_second = replicates(cal, take);
    let short = if block == second { None } else { replicates_in_blocks(cal, take, block) };
    let centre_reps = if block == second { by_second.as_ref() } else { short.as_ref() };
    let centres = centre_reps.map_or_else(Vec::new, |r| centres_of(r, block, second));
    // a take under four seconds: its bones from the centres' eight blocks,
    // widened as their centres are (the blocks understate the spread)
    let bones = match (by_second.as_ref(), short.as_ref()) {
        (_, Some(r)) => bones_in_short_blocks(cal, r, block, second),
        (Some(r), None) => bones_of(cal, r),
        (None, None) => Vec::new(),
    };
    let spread = spread_of(cal, by_second.as_ref());
    // the placement rules' terms read the report's fits and gaps as they are;
    // a fixed joint states none: its centre is the template's prior, which
    // no resampling of the take measures (the clavicles' prior lengths are
    // 60-90 mm off the CMU skeletons', docs/accuracy.md, while the bootstrap
    // radius of their joints said 12-15 mm)
    let radii: Vec<(usize, f64, CentreTerms)> = centres
        .iter()
        .filter(|c| cal.joints[c.segment].as_ref().is_some_and(|j| j.kind != JointKind::Fixed))
        .map(|c| {
            let gap = report.joint(c.segment).rms_gap_ls.unwrap_or(0.0);
            let (rule, _) = rule_spread(cal, report, c.segment);
            let gap_factor = joint_gap_factor(cal, report, c.segment, take);
            let terms = CentreTerms { rms: c.rms, r95: c.r95, understated: c.understated, gap, gap_factor, rule };
            (c.segment, centre_radius(c, gap, gap_factor, rule), terms)
        })
        .collect();
    let attenuation = attenuation(cal, report, take);
    let stated: Vec<Option<BoneReport>> = (0..cal.segments.len())
        .map(|s| {
            let from = length_from(cal, s)?;
            let length = cal.segments[s].length;
            let bone = match (from, bones.iter().find(|b| b.segment == s)) {
                // the subject's measurement, as stated with it
                (LengthFrom::Measured, _) => {
                    let half = crate::calibrate::placement::MEASURED_HALF95;
                    BoneReport { from, interval95: Some((length - half, length + half)), terms: None }
                }
                (LengthFrom::Data | LengthFrom::Rule | LengthFrom::Prior, Some(b)) => {
                    let (gaps, gap_factors) = (bone_gaps(cal, report, s), bone_gap_factors(cal, report, s, take));
                    let rule = bone_rule(cal, report, s);
                    let att = attenuation[s].unwrap_or(0.0);
                    let terms =
                        LengthTerms { std: b.std, lo: b.lo, hi: b.hi, gaps, gap_factors, rule, attenuation: att };
                    let interval = length_interval(b, scaled_gaps(gaps, gap_factors), rule, att);
                    BoneReport { from, interval95: Some(interval), terms: Some(terms) }
                }
                // a fixed joint at a limb's end on the line to its child's
                // sensor: the prior bounded by the sensors along that line,
                // which is the bone's length, with its half-width
                (LengthFrom::Prior, None) if fixed_line_half(cal, s).is_some() => {
                    let half = fixed_line_half(cal, s).unwrap();
                    BoneReport { from, interval95: Some((length - half, length + half)), terms: None }
                }
                // a fixed joint at an end: its centre is the template's prior
                // centre, not a proportion of the subject's limbs, and the
                // development skeletons' clavicles are 50-90 % longer than
                // their H-Anim priors (docs/accuracy.md): no interval, as the
                // joint states no centre radius
                (LengthFrom::Prior, None) if !is_measured(cal, s) && ends_at_fixed(cal, s) => {
                    BoneReport { from, interval95: None, terms: None }
                }
                (LengthFrom::Prior, None) if !is_measured(cal, s) => {
                    // a chain's bone: the prior's spread, eq. (7) on it
                    let half = Z95 * PRIOR_SPREAD * length;
                    BoneReport { from, interval95: Some((length - half, length + half)), terms: None }
                }
                // a bone from the data on a take too short for the
                // bootstrap's four blocks; an End Site; the root
                _ => BoneReport { from, interval95: None, terms: None },
            };
            Some(bone)
        })
        .collect();
    for (r, s) in report.joints.iter_mut().zip(spread) {
        if let Some(r) = r {
            r.centre_spread = s;
        }
    }
    for (s, radius, terms) in radii {
        if let Some(r) = report.joints[s].as_mut() {
            r.centre_radius95 = Some(radius);
            r.centre_terms = Some(terms);
        }
    }
    report.bones = stated;
}

/// The half-width (m) along its line of bone `s`'s distal joint where it is
/// a fixed joint placed by the prior bounded by the sensors on the line to
/// its child's sensor (`Rule::FixedLine`): the bone's length runs along it.
fn fixed_line_half(cal: &Subject, s: usize) -> Option<f64> {
    let d = cal.segments[s].primary?;
    cal.joints[d].as_ref().filter(|j| j.rule == Rule::FixedLine).and_then(|j| j.rule_half95)
}

/// Whether bone `s` has a fixed joint at either end (its proximal joint or
/// its primary child's).
fn ends_at_fixed(cal: &Subject, s: usize) -> bool {
    let fixed = |x: usize| cal.joints[x].as_ref().is_some_and(|j| j.kind == JointKind::Fixed);
    fixed(s) || cal.segments[s].primary.is_some_and(fixed)
}

/// Whether bone `s` runs between two fitted, non-fixed joints (the
/// bootstrap measures it).
fn is_measured(cal: &Subject, s: usize) -> bool {
    let fitted: Vec<&JointCal> = cal.fitted_joints().collect();
    measured_bones(cal, &fitted).iter().any(|b| b.0 == s)
}

/// Where the length of bone `s` came from; `None` for a bone of length 0.
/// Between two fitted, non-fixed joints: the data, or a rule when a joint
/// of the bone is a twist-only hinge placed along the bone (a prior when
/// that hinge sits at the prior bone length), the measurement when the
/// distal joint was placed at a length measured on the subject; an unsensored chain's bone,
/// or one with a fixed or chain joint at an end: a prior; a leaf: its End
/// Site; the root: the root point.
pub fn length_from(cal: &Subject, s: usize) -> Option<LengthFrom> {
    let seg = cal.segments.get(s)?;
    if !(seg.length > 0.0) {
        return None;
    }
    if cal.template.segments[s].chain.is_some() {
        return Some(LengthFrom::Prior);
    }
    if s == 0 {
        return Some(LengthFrom::Root);
    }
    let Some(d) = seg.primary else { return Some(LengthFrom::EndSite) };
    let rules: Vec<Rule> = [s, d].iter().filter_map(|&x| cal.joints[x].as_ref()).map(|j| j.rule).collect();
    // the distal joint at the length measured on the subject, or the
    // proximal one from it (a fixed hip placed from its knee)
    if cal.joints[d].as_ref().is_some_and(|j| j.rule.is_measured())
        || cal.joints[s].as_ref().is_some_and(JointCal::measured_from_distal)
    {
        return Some(LengthFrom::Measured);
    }
    if !is_measured(cal, s) {
        return Some(LengthFrom::Prior);
    }
    let own_twist = cal.joints[s].as_ref().is_some_and(|j| j.rule == Rule::TwistChild);
    Some(if own_twist || rules.iter().any(|r| matches!(r, Rule::TwistPrior | Rule::TwistBounded)) {
        LengthFrom::Prior
    } else if rules.iter().any(|r| r.is_twist()) {
        LengthFrom::Rule
    } else {
        LengthFrom::Data
    })
}

/// Multiple of a bone's joint gaps taken as the bias of its length (see
/// [`length_interval`]); chosen on the development part of the accuracy
/// suite (docs/accuracy.md), its short and long takes at realistic and
/// hard noise together (bones with a joint placed by a prior left out):
/// the smallest multiple whose intervals hold the true length for 95 % of
/// their bones is 0.71 (0.59 and 0.55 for the long takes alone, 0.91 and
/// 0.87 for the short ones, whose bootstrap in sub-second blocks is
/// widened by [`block_factor`]); rounded up to 0.75. It was 0.5, chosen
/// on the long takes alone when short takes stated no bone interval: then
/// 91-92 % of the long takes' bones and 79 % of a 25-second take's (the
/// CMU 131 walks, seeds 1-6) were held.
pub const GAP_BIAS: f64 = 0.75;

/// A 95 % interval of a bone's length that allows for a bias as well as the
/// spread. The block bootstrap resamples frames: it sees the noise, not a
/// soft-tissue artefact that shifts every frame's joint the same way (an
/// unmodelled sliding biases eq. 6 and so eq. 7). What the models leave
/// unexplained shows in the joint gaps after step 1, so the bias is taken
/// as [`GAP_BIAS`] times `g = sqrt(gap_p^2 + gap_d^2)` (the rms gaps of the
/// bone's proximal and distal joints, m, each times its factor: a short
/// take's barely seen direction, [`bone_gap_terms`]) and added in quadrature to the
/// bootstrap's half-width about the calibrated length,
/// `half = sqrt(((hi - lo) / 2)^2 + (GAP_BIAS g)^2 + rule^2)`, where
/// `rule` (m) is what a placement rule leaves open along the bone
/// ([`bone_rule`]; 0 when both joints were placed by the data).
///
/// `attenuation` (m) is how much longer the bone comes out once eq. (6) is
/// corrected for the rotations' white noise ([`attenuation`]): the interval
/// reaches that much further on that side (the bootstrap resamples the
/// noisy rotations, not the bias they give).
pub fn length_interval(b: &BoneSpread, gaps: (f64, f64), rule: f64, attenuation: f64) -> (f64, f64) {
    let g = (gaps.0 * gaps.0 + gaps.1 * gaps.1).sqrt();
    let h = 0.5 * (b.hi - b.lo);
    let half = (h * h + (GAP_BIAS * g).powi(2) + rule * rule).sqrt();
    (b.length - half + attenuation.min(0.0), b.length + half + attenuation.max(0.0))
}

/// The change of eq. (6)'s solution (`[l_j; c_i]`, the `drop` least-seen
/// directions left out) when corrected for a relative rotation's white
/// noise of variance `var` per axis ([`attenuation`]).
pub fn noise_shift(ne: &NormalEquations, var: f64, drop: usize) -> nalgebra::Vector6<f64> {
    let sp = Spectrum::of(ne);
    let rhs = ne.rhs();
    let mut du = nalgebra::Vector6::<f64>::zeros();
    for k in drop..6 {
        let (l, v) = (sp.eigenvalues[k], sp.eigenvectors[k]);
        let lc = l - ne.n * var;
        if l > 0.0 && lc > 0.5 * l {
            du += v * (v.dot(&rhs) * (1.0 / lc - 1.0 / l));
        }
    }
    du
}

/// The white noise of a relative rotation shrinks eq. (6)'s solution
/// towards the two sensors: with `R' = R exp([e]x)`, `e` of variance `s^2`
/// per axis and sensor, the expected normal matrix of eq. (5) gains
/// `s^2 [I, S; S^T, I]` per frame where the truth's normal equations hold,
/// so the consistent solution is that of `Q^T Q - n s_r^2 I` (to first order,
/// `s_r^2 = 2 s^2` the relative rotation's variance per axis, which step 1
/// estimates from second differences: `FitStats::noise_deg`). Each
/// eigen-direction of eq. (6) that the joint's kind keeps is divided by
/// `lambda - n s_r^2` instead of `lambda` (left as it is where that would
/// more than double it). Per segment, the length of its bone (between its
/// proximal and its primary distal joint, both fitted) so corrected minus
/// the calibrated length (m); `None` where a joint is not fitted. Computed
/// once on the whole take for the stated interval ([`length_interval`]);
/// the centres are not moved (the correction amplifies the drift and the
/// soft tissue along the weakly seen directions: docs/accuracy.md).
pub fn attenuation(cal: &Subject, report: &CalibrationReport, take: &Take) -> Vec<Option<f64>> {
    let (pairs, drops) = cal.sensor_pairs();
    let sums = lstsq::accumulate(take, &pairs, &lstsq::FrameSelection::default());
    // per segment: the shift of (in_child, in_parent) of its joint
    let mut shift: Vec<Option<(Vec3, Vec3)>> = vec![None; cal.segments.len()];
    for ((j, ne), &drop) in cal.fitted_joints().zip(&sums).zip(&drops) {
        let Some(fit) = report.joint(j.child).fit.as_ref() else { continue };
        if ne.n < 10.0 {
            continue;
        }
        let var = fit.noise_deg.to_radians().powi(2);
        shift[j.child] = Some(lstsq::split(&noise_shift(ne, var, drop)));
    }
    (0..cal.segments.len())
        .map(|s| {
            let d = cal.segments[s].primary?;
            let (jp, jd) = (cal.joints[s].as_ref()?, cal.joints[d].as_ref()?);
            let ((dp, _), (_, dd)) = (shift[s]?, shift[d]?);
            let bone = jd.in_parent - jp.in_child;
            (bone.length() > 0.0).then(|| bone.normalize().dot(dd - dp))
        })
        .collect()
}

/// The rms gaps after step 1 (m) of the proximal and distal joints of bone
/// `segment` (0 where not measured).
pub fn bone_gaps(cal: &Subject, report: &CalibrationReport, segment: usize) -> (f64, f64) {
    let gap = |s: usize| report.joint(s).rms_gap_ls.unwrap_or(0.0);
    (gap(segment), cal.segments[segment].primary.map_or(0.0, gap))
}

/// How much more than its gap each joint of bone `segment` (proximal,
/// distal) may be off on `take`: its centre's gap multiple
/// ([`joint_gap_factor`]: a short take's barely seen direction) over
/// [`CENTRE_GAP_BIAS`], at least 1 (a long take's bones keep the bias
/// [`GAP_BIAS`] states: the multiple's fall to [`CENTRE_GAP_FLOOR`] is
/// the centres'), times a short take's [`short_bone_factor`].
pub fn bone_gap_factors(cal: &Subject, report: &CalibrationReport, segment: usize, take: &Take) -> (f64, f64) {
    let short = short_bone_factor(take.frames as f64 / take.fps);
    let f = |s: usize| (joint_gap_factor(cal, report, s, take) / CENTRE_GAP_BIAS).max(1.0) * short;
    (f(segment), cal.segments[segment].primary.map_or(short, f))
}

/// How much more of its joints' gaps a short take's bone is off by than a
/// long take's: [`SHORT_BONE_GAP_FACTOR`] on a take of up to
/// [`OFFSET_SECONDS`], falling as `(OFFSET_SECONDS / seconds)^`
/// [`BONE_OFFSET_EXPONENT`] to 1 (past 92 s).
pub fn short_bone_factor(seconds: f64) -> f64 {
    (SHORT_BONE_GAP_FACTOR * (OFFSET_SECONDS / seconds).min(1.0).powf(BONE_OFFSET_EXPONENT)).max(1.0)
}

/// How slowly [`short_bone_factor`] falls with the take's duration: the
/// bias a bone needs, in multiples of its joints' gaps, for 95 % of the
/// development part's bones from the data to lie in their interval (seeds
/// 1-19, from `eval --json`'s terms): 1.15 at 2.5 s, 0.9 at 10 s (1 200
/// frames) and at 28 s (the CMU 131 walks as bundled), 0.5 at 100 s (the
/// suite's long takes, the clips repeated). Much of a bone's bias outlasts
/// a few seconds (the soft tissue's shift with the angles, a drift of
/// several seconds), so it does not average as the root of the duration
/// (with the root, 91 % at 10 s and 92 % at 28 s); with this 96.7-97.2 % at
/// 10 s (`benchmarks/seed_scan.py --seeds 1-9 --frames 1200`), 97.1-97.5 %
/// at 28 s (`--sets cmu131-walks --frames 3343 --seeds 1-16`), 99 % at 100
/// s ([`GAP_BIAS`] is the floor).
pub const BONE_OFFSET_EXPONENT: f64 = 0.15;

pub const SHORT_BONE_GAP_FACTOR: f64 = 1.6;

/// The gaps of bone `segment` as [`length_interval`] takes them: each
/// joint's rms gap ([`bone_gaps`]) times its factor ([`bone_gap_factors`]).
pub fn bone_gap_terms(cal: &Subject, report: &CalibrationReport, segment: usize, take: &Take) -> (f64, f64) {
    scaled_gaps(bone_gaps(cal, report, segment), bone_gap_factors(cal, report, segment, take))
}

/// `(gap_p f_p, gap_d f_d)`: [`bone_gap_terms`] from its two parts.
fn scaled_gaps((g0, g1): (f64, f64), (f0, f1): (f64, f64)) -> (f64, f64) {
    (g0 * f0, g1 * f1)
}

/// Multiple of a joint's rms gap taken as the bias of its centre on a take
/// of up to [`OFFSET_SECONDS`] (see [`centre_radius`]); over a longer take
/// the part of the bias that a sensor's offset over the take makes (drift,
/// the soft tissue's mean shift) averages, and the multiple falls as
/// `sqrt(OFFSET_SECONDS / T)` to [`CENTRE_GAP_FLOOR`]
/// ([`centre_gap_factor`]). Chosen on the development part of the accuracy
/// suite (docs/accuracy.md): with the bootstrap alone the long takes'
/// scored joints needed 2.9 at realistic and 1.8 at hard noise for 95 % of
/// their median errors to lie within the radius, the joints a rule placed
/// along a hinge axis the largest need; with the rule's term and the short
/// blocks' factor of [`centre_radius`], 3.0 holds 95 % and 97 % of the
/// short takes' joints (realistic, hard; 2.5 would hold 92 % and 94 %).
pub const CENTRE_GAP_BIAS: f64 = 3.0;

/// The least multiple of a joint's rms gap in its radius, what a long
/// take's centre keeps of the soft tissue's shift however long the take
/// (the shift that follows the joint's angles does not average):
/// [`centre_gap_factor`] falls to it past 36 s. Chosen on the development
/// part of the accuracy suite, long takes (`accuracy_suite.py --part dev
/// --seed N`, seeds 2-5, 1 600 scored joints at realistic and hard noise):
/// with [`CENTRE_GAP_BIAS`] kept there 100 % of them lay within their
/// radius (median radius 27.5 mm, the median error 4.7), 5 times the error,
/// no statement of a 95 % region; with 1, 97.6 % (95-100 % per set, per
/// soft-tissue model and per ball or hinge), median radius 10.6 mm; 0.75
/// would hold 95.6 %, 0.5 92.3 %.
pub const CENTRE_GAP_FLOOR: f64 = 1.0;

/// The gap's bias along a barely seen direction (rad): a sensor's offset
/// that stays put over the take (drift over a few seconds, the soft
/// tissue's mean shift) moves eq. (6)'s centre along a direction the joint
/// turned `a` rms about by about the offset over `a`, which neither the
/// bootstrap (it resamples the offset with the frames) nor a fixed multiple
/// of the gap states. A joint's gap multiple is at least this over the
/// least-seen angle of its determined directions ([`centre_gap_factor`]).
/// Chosen on the development part of the accuracy suite (`accuracy_suite.py
/// --part dev --seed N`, seeds 2-11, short takes): the 95th percentile of
/// a ball centre's error times that angle over its gap, 29.5 deg over 2 284
/// joints (30.5 at seeds 12-19); the balls beyond their radius 84 -> 11 of
/// 2 284 (seeds 12-19: 32 -> 10 of 1 827), 76 of the 84 turned under 8 deg
/// about their least-seen direction, their median radius 18.9 -> 22.8 mm.
pub const CENTRE_OFFSET_ANGLE: f64 = 30.0 * std::f64::consts::PI / 180.0;

/// Duration (s) over which an offset counts as constant in
/// [`centre_gap_factor`]: a longer take averages the drift's offsets, the
/// term falls as `sqrt(OFFSET_SECONDS / T)` (a take of `T` seconds). The
/// four seconds of the short blocks ([`centre_block`]): over them the
/// simulation's drift (three-second correlation) barely changes. On the
/// long takes (100 s) the offset's term, `6 deg / a`, passes
/// [`CENTRE_GAP_FLOOR`] for least-seen angles under 6 deg.
pub const OFFSET_SECONDS: f64 = 4.0;

/// The multiple of a joint's rms gap in its radius ([`centre_radius`]):
/// [`CENTRE_GAP_BIAS`], or more along a barely seen direction,
/// [`CENTRE_OFFSET_ANGLE`] over `least_seen` (rad, rms: the smallest angle
/// among the joint's determined directions, `FitStats::angles_deg` past the
/// undetermined ones), both for a sensor's offset that stays put over a
/// take of up to [`OFFSET_SECONDS`]; on a longer take of `seconds` that
/// part falls as `sqrt(OFFSET_SECONDS / seconds)`, to no less than
/// [`CENTRE_GAP_FLOOR`]:
/// `max(FLOOR, max(BIAS, ANGLE / least_seen) sqrt(min(1, OFFSET_SECONDS / seconds)))`.
pub fn centre_gap_factor(least_seen: f64, seconds: f64) -> f64 {
    let averaged = (OFFSET_SECONDS / seconds).min(1.0).sqrt();
    let offset = CENTRE_OFFSET_ANGLE / least_seen;
    let offset = if offset.is_finite() { CENTRE_GAP_BIAS.max(offset) } else { CENTRE_GAP_BIAS };
    CENTRE_GAP_FLOOR.max(offset * averaged)
}

/// The radius (m) of a stated 95 % region of a joint centre: three terms
/// added in quadrature, as [`length_interval`] does for a bone,
/// `sqrt((f r95)^2 + (factor gap)^2 + rule^2)`:
/// - the bootstrap's 95 % radius `r95`, scaled by `f` =
///   [`JointSpread::understated`] where its blocks are under a second (a
///   take under four seconds);
/// - a bias of `factor` ([`centre_gap_factor`]: [`CENTRE_GAP_BIAS`] on a
///   short take, more along a barely seen direction, falling to
///   [`CENTRE_GAP_FLOOR`] on a long one) times the joint's rms gap
///   after step 1 (`gap`, m): the bootstrap sees the noise, not the soft
///   tissue's shift of the centre or a sensor's offset that stays put over
///   the take, which show in the gap;
/// - `rule` (m, [`rule_spread`]): what the placement rule that put the
///   centre along a direction the take left open may be off by; every
///   replicate keeps the rule's placement there, so the bootstrap cannot
///   see it.
pub fn centre_radius(j: &JointSpread, gap: f64, factor: f64, rule: f64) -> f64 {
    ((j.understated * j.r95).powi(2) + (factor * gap).powi(2) + rule * rule).sqrt()
}

/// [`centre_gap_factor`] of the joint that ends at `segment` on `take`
/// (the calibration take), from its step-1 fit; [`CENTRE_GAP_BIAS`]
/// without one.
pub fn joint_gap_factor(cal: &Subject, report: &CalibrationReport, segment: usize, take: &Take) -> f64 {
    let (Some(j), Some(fit)) = (cal.joints[segment].as_ref(), report.joint(segment).fit.as_ref()) else {
        return CENTRE_GAP_BIAS;
    };
    let least_seen = fit.angles_deg[j.kind.undetermined().min(5)].to_radians();
    centre_gap_factor(least_seen, take.frames as f64 / take.fps)
}

/// The two-sided 95 % point of a normal distribution.
const Z95: f64 = 1.96;

/// Spread of a limb bone's length about the template's prior scaled to the
/// subject (relative, 1 standard deviation; defined with the rule that uses
/// it, `calibrate::placement`).
pub use crate::calibrate::PRIOR_SPREAD;

/// Fraction of the distance from the child's sensor to the centre taken as
/// the 95 % error of the rule that puts a centre at the point of its axis
/// nearest to that sensor ([`rule_spread`]): the centre lies on the axis,
/// so the sensor's foot is no farther from it than the sensor is, and 1 is
/// a bound. It was 0.5 of the child segment's length, which for a foot or a
/// hand (a leaf, whose bone ends at its sensor) is half that bound: on the
/// development part at seeds 1 and 11-22 (`accuracy_suite.py --part dev
/// --seed N`) 14 of the 96 joints so placed were beyond it (the CMU jumps'
/// short hard right ankles, up to 58 mm against 34), none now (the median
/// radius of the 96 124 -> 107 mm: a knee's sensor sits mid-calf, nearer
/// than half the calf's length).
pub const SENSOR_FOOT_FRACTION: f64 = 1.0;

/// Spread of a hinge axis's tilt from the normal of the plane through its
/// neighbouring centres (rms of `sin`, 1 standard deviation; about 1.6
/// degrees): a real knee or elbow does not turn about an axis exactly
/// across its bones (the carrying angle, the knee's varus or valgus), and
/// no take shows it, since it is the direction a hinge leaves open. Measured
/// on the development part of the accuracy suite: on its clean takes, where
/// eq. (6) is exact wherever the least-seen direction turned at all, the
/// plane rule's error over its lever ([`rule_spread`]) for every knee and
/// elbow it placed, rms 0.037 on the Xia et al. skeleton (18 hinges of four
/// clips), 0.041 on the CMU 60 salsa dancer (4), 0 on the CMU 131 and 01
/// subjects (whose BVH hinges turn about axes across the bones): 0.028 as
/// the rms over the four skeletons (0.029 over the 39 hinges).
pub const HINGE_TILT_SPREAD: f64 = 0.028;

/// [`HINGE_TILT_SPREAD`] for a hinge placed on the plane through one
/// neighbour only (a hip through its knee, a knee through its ankle): the
/// tilt of one bone from the axis's normal, which the mean of two planes
/// partly cancels (a knee's femur and tibia lean opposite ways) and one
/// plane does not. Measured on the development part's clean takes
/// (`scripts/hinge_tilt.py`: per lever, the true neighbour's offset along
/// the joint's dominant rotation axis over its distance, for every hip, knee
/// and elbow whose second axis turned under 6 degrees rms): rms 0 on the CMU
/// 131 walks (24 levers), 0.064 on the CMU 01 jumps (10: the hips 0.13-0.16),
/// 0.186 on the Xia et al. style walks (36: the knees 0.22-0.30 per lever),
/// 0.030 on the CMU 60 salsa (8); 0.099 as the rms over the four skeletons
/// (0.129 over the levers). The CMU jumps' short hard takes place hips and
/// knees so: at seeds 1 and 11-22 of the development part 12 of their 165
/// such hinges were off by more than the radius stated with
/// [`HINGE_TILT_SPREAD`] (hips up to 84 mm against 62-70), none with this
/// (median radius 40 -> 89 mm, median error 16.7 mm).
pub const SINGLE_PLANE_TILT_SPREAD: f64 = 0.099;

/// What a placement rule leaves open at the joint of segment `segment`
/// (m, a 95 % half-width along the hinge axis), and whether that axis runs
/// along the bone (a twist-only hinge, whose error is the bone length's).
/// Step 1 places a hinge's centre along its axis, the least-seen direction
/// of eq. (6) that the data leave open, by a rule (calibrate/placement.rs);
/// other joints get 0:
/// - the plane rule (the axis meets the plane through a neighbouring
///   centre): an axis tilted by `d` moves the plane's foot by `L tan d`,
///   `L` the neighbour's distance from the centre. The axis may tilt by
///   the rotation about the other axes that the hinge leaves unexplained
///   over the flexion seen, `tan d = a_0 / a_1` (the rms angles of eq. 6's
///   two least-seen directions, `FitStats::angles_deg`). With a
///   neighbour on either side (`L_1` proximal, `L_2` distal) a tilt moves
///   the two feet in opposite directions and the rule's mean by
///   `|L_1 - L_2| / 2 tan d`. Added in quadrature: the axis's tilt in the
///   subject's anatomy, which no take shows ([`HINGE_TILT_SPREAD`]), over
///   the lever `L` of one neighbour or `sqrt(L_1^2 + L_2^2) / 2` of two
///   (the mean of two feet that tilt independently), at 95 %;
/// - the point of a twist axis from the prior bone length bounded by the
///   two sensors: the 95 % half-width of the truncated prior that the
///   placement states (`JointCal::rule_half95`); a placement at the
///   prior bone length that states none (a tilted twist axis of
///   `place_along_bone` whose sensors' bounds leave the prior no mass, or
///   a subject file written before such axes were bounded):
///   the prior's spread along the axis, `1.96 PRIOR_SPREAD L^2 / s`
///   ([`PRIOR_SPREAD`]; `s` the centre's distance along the axis from the
///   foot of the perpendicular from the proximal joint: a bone longer by
///   `dL` moves the centre by `L / s dL` along an axis tilted from it, as
///   the bounded prior's spread; `L / s` at most 2);
/// - the point of a twist axis nearest to the child's sensor:
///   [`SENSOR_FOOT_FRACTION`] of the distance from that sensor to the centre;
/// - any other hinge placement: the plane rule's term from the farther
///   neighbour.
///
/// A plane through a neighbour that is itself a hinge carries that
/// neighbour's own rule term: moving it by `e` along its axis moves the
/// plane's foot on this axis by `e cos g`, `g` the angle between the two
/// axes (a hip placed through a knee placed through the ankle; half of it
/// each for the mean of two planes), added in quadrature; a hinge the take
/// moved `k` of the way to its own centre (`placement::weigh_with_the_take`)
/// carries `1 - k` of it (`JointCal::carried_share`), the weighted planes
/// none (their half-width holds it).
pub fn rule_spread(cal: &Subject, report: &CalibrationReport, segment: usize) -> (f64, bool) {
    rule_spread_at(cal, report, segment, 0)
}

/// [`rule_spread`] at depth `depth` of the neighbours it carries (each
/// placed before the hinge whose plane went through it, so the chain ends;
/// bounded all the same).
fn rule_spread_at(cal: &Subject, report: &CalibrationReport, segment: usize, depth: usize) -> (f64, bool) {
    let Some(j) = cal.joints.get(segment).and_then(|j| j.as_ref()) else { return (0.0, false) };
    if j.kind != JointKind::Hinge {
        return (0.0, false);
    }
    // the neighbours: the parent's proximal joint (in the parent's frame)
    // and the child's primary distal joint (in the child's frame)
    let prox = cal.joints[j.parent].as_ref().map(|jp| (jp.in_child - j.in_parent).length());
    let dist = cal.segments[segment]
        .primary
        .and_then(|d| cal.joints[d].as_ref())
        .map(|jd| (jd.in_parent - j.in_child).length());
    if j.rule.is_twist() {
        let parent = cal.joints[j.parent].as_ref();
        return (twist_rule_half(j, parent, cal.segments[j.parent].length), true);
    }
    // a placement that states its own half-width (the weighted planes, a
    // hinge weighed with the take), with the share of its neighbours' terms
    // that is not in it (`JointCal::carried_share`)
    let own = match j.rule_half95 {
        Some(h) => h,
        None => plane_rule_spread(j.rule, prox, dist, report.joint(segment).fit.as_ref().map_or(1.0, axis_tilt)),
    };
    if !(j.carried_share > 0.0) {
        return (own, false);
    }
    // the hinges the plane went through, each with its axis and this
    // joint's in the frame they share
    let (by_prox, by_dist) = j.rule.planes().unwrap_or((false, false));
    let (ap, ac) = j.axis.unwrap_or((Vec3::ZERO, Vec3::ZERO));
    let through = [
        (by_prox && cal.template.segments[j.parent].parent.is_some()).then_some(j.parent).and_then(|n| {
            let jn = cal.joints[n].as_ref()?;
            Some((n, jn.axis?.1.dot(ap).abs()))
        }),
        cal.segments[segment].primary.filter(|_| by_dist).and_then(|n| {
            let jn = cal.joints[n].as_ref()?;
            Some((n, jn.axis?.0.dot(ac).abs()))
        }),
    ];
    let share = 1.0 / [by_prox, by_dist].iter().filter(|&&b| b).count().max(1) as f64;
    let carried = if depth < cal.joints.len() {
        through
            .iter()
            .flatten()
            .map(|&(n, cos)| (j.carried_share * share * cos * rule_spread_at(cal, report, n, depth + 1).0).powi(2))
            .sum::<f64>()
            .sqrt()
    } else {
        0.0
    };
    (own.hypot(carried), false)
}

/// The tilt `tan d` a fitted hinge axis may have: eq. (6)'s two least-seen
/// directions' rms angles `a_0 / a_1`, at most 1 (45 degrees).
pub(crate) fn axis_tilt(fit: &FitStats) -> f64 {
    if fit.angles_deg[1] > 0.0 {
        (fit.angles_deg[0] / fit.angles_deg[1]).min(1.0)
    } else {
        1.0
    }
}

/// The plane rule's term of [`rule_spread`]: `tilt` times the lever of the
/// neighbours that `rule` placed the centre by (their distances `prox` and
/// `dist` from it).
pub(crate) fn plane_rule_spread(rule: Rule, prox: Option<f64>, dist: Option<f64>, tilt: f64) -> f64 {
    let (by_prox, by_dist) = rule.planes().unwrap_or((false, false));
    // (lever of the fitted axis's tilt, lever of the anatomy's)
    let (lever, anatomy) = match (prox.filter(|_| by_prox), dist.filter(|_| by_dist)) {
        (Some(a), Some(b)) => (0.5 * (a - b).abs(), HINGE_TILT_SPREAD * 0.5 * a.hypot(b)),
        (Some(a), None) | (None, Some(a)) => (a, SINGLE_PLANE_TILT_SPREAD * a),
        // not the plane rule: the farther neighbour
        (None, None) => (prox.unwrap_or(0.0).max(dist.unwrap_or(0.0)), 0.0),
    };
    (lever * tilt).hypot(Z95 * anatomy)
}

/// What placement rules leave open along bone `segment` (m): the
/// [`rule_spread`] of its proximal and distal joints where their axis runs
/// along the bone (twist-only hinges), added in quadrature. A plane-rule
/// hinge's axis is across the bone, and moving along it changes the length
/// only to second order.
pub fn bone_rule(cal: &Subject, report: &CalibrationReport, segment: usize) -> f64 {
    // a twist rule's term is along its axis: what a move that far does to
    // the bone's length
    let twists = [Some(segment), cal.segments[segment].primary]
        .into_iter()
        .flatten()
        .map(|s| (rule_spread(cal, report, s), s))
        .filter(|(r, _)| r.1)
        .map(|(r, s)| length_move(cal, s, r.0).powi(2))
        .sum::<f64>();
    // the bone's own proximal joint turning along it (`Rule::TwistChild`):
    // its move along the axis against the bone from it to the distal joint
    let own = cal.joints[segment]
        .as_ref()
        .filter(|j| j.rule == Rule::TwistChild)
        .and_then(|j| {
            let (_, ac) = j.axis?;
            let jd = cal.joints[cal.segments[segment].primary?].as_ref()?;
            Some(moved_length(jd.in_parent - j.in_child, ac, j.rule_half95?))
        })
        .unwrap_or(0.0);
    (twists + own * own).sqrt()
}

/// How far the length of the bone that ends at hinge `segment` (from the
/// parent's proximal joint) moves when the centre moves by `h` either way
/// along its axis, the larger of the two (eq. 7: the length `sqrt(d^2 + (s
/// -+ h)^2)`, `s` the proximal joint's offset along the axis from the centre
/// and `d` its distance from the axis): `h` for an axis along the bone, about
/// `s / L h` for a tilted one. `h` without a parent joint or an axis.
pub fn length_move(cal: &Subject, segment: usize, h: f64) -> f64 {
    let Some(j) = cal.joints.get(segment).and_then(|j| j.as_ref()) else { return h };
    let (Some(jp), Some((ap, _))) = (cal.joints[j.parent].as_ref(), j.axis) else { return h };
    moved_length(jp.in_child - j.in_parent, ap, h)
}

/// [`length_move`] of a bone `v` (from the centre to the proximal joint)
/// whose centre moves by `h` either way along the unit `axis`.
fn moved_length(v: Vec3, axis: Vec3, h: f64) -> f64 {
    let (s, len) = (axis.dot(v), v.length());
    let d2 = (v.length_squared() - s * s).max(0.0);
    let at = |t: f64| (d2 + (s - t) * (s - t)).sqrt() - len;
    at(h).abs().max(at(-h).abs())
}

/// For the hinge that ends at `segment`, how much of a move along its axis
/// its bone's length takes: `s / L`, `s` the centre's distance along the
/// axis from the foot of the perpendicular from the parent's proximal joint
/// and `L` the bone's length (eq. 7: `L^2 = d^2 + s^2`, so `dL = s / L ds`);
/// 1 for an axis along the bone, at least 0.5 (an axis 60 degrees from it:
/// the twist rules place theirs within 45, a twist through the proximal
/// joint along the bone, unless that joint moved since). 1 without a parent
/// joint or an axis. (For a bone's length, [`length_move`] takes the move
/// exactly.)
pub fn axial_ratio(cal: &Subject, segment: usize) -> f64 {
    let Some(j) = cal.joints.get(segment).and_then(|j| j.as_ref()) else { return 1.0 };
    axial_ratio_of(j, cal.joints[j.parent].as_ref())
}

/// [`axial_ratio`] of hinge `j` whose parent segment's proximal joint is
/// `parent`.
fn axial_ratio_of(j: &JointCal, parent: Option<&JointCal>) -> f64 {
    let (Some(jp), Some((ap, _))) = (parent, j.axis) else { return 1.0 };
    let v = jp.in_child - j.in_parent;
    let len = v.length();
    if !(len > 0.0) {
        return 1.0;
    }
    (ap.dot(v).abs() / len).clamp(0.5, 1.0)
}

/// The 95 % half-width along its axis of a twist-only hinge `j`'s rule
/// ([`rule_spread`]), `parent` the joint at its parent segment's proximal
/// end and `parent_length` that segment's length (where that joint is not
/// placed): the prior bounded by the sensors states its own; the prior
/// length `1.96 PRIOR_SPREAD L` over the [`axial_ratio`]; the point nearest
/// to the child's sensor (or the other side's length) [`SENSOR_FOOT_FRACTION`]
/// of the sensor's distance from the centre.
pub fn twist_rule_half(j: &JointCal, parent: Option<&JointCal>, parent_length: f64) -> f64 {
    if let Some(h) = j.rule_half95 {
        h
    } else if j.rule == Rule::TwistPrior {
        let len = parent.map_or(parent_length, |jp| (jp.in_child - j.in_parent).length());
        Z95 * PRIOR_SPREAD * len / axial_ratio_of(j, parent)
    } else {
        SENSOR_FOOT_FRACTION * j.in_child.length()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_length_interval_adds_the_gap_bias_and_the_rule_in_quadrature() {
        let b = BoneSpread { segment: 1, length: 0.40, std: 0.001, lo: 0.398, hi: 0.4016 };
        // the rotations' attenuation reaches further on its own side only
        let (lo0, hi0) = length_interval(&b, (0.003, 0.004), 0.0, 0.0);
        let (lo, hi) = length_interval(&b, (0.003, 0.004), 0.0, 0.002);
        assert!(lo == lo0 && (hi - hi0 - 0.002).abs() < 1e-15);
        let (lo, hi) = length_interval(&b, (0.003, 0.004), 0.0, -0.001);
        assert!((lo0 - lo - 0.001).abs() < 1e-15 && hi == hi0);
        let (lo, hi) = length_interval(&b, (0.0, 0.0), 0.0, 0.0);
        // no gap: the bootstrap's half-width about the calibrated length
        assert!((hi - lo - 0.0036).abs() < 1e-12 && ((lo + hi) / 2.0 - 0.40).abs() < 1e-12);
        let (lo, hi) = length_interval(&b, (0.003, 0.004), 0.0, 0.0);
        let half = (0.0018f64.powi(2) + (GAP_BIAS * 0.005).powi(2)).sqrt();
        assert!((hi - 0.40 - half).abs() < 1e-12 && (0.40 - lo - half).abs() < 1e-12);
        let (lo, hi) = length_interval(&b, (0.003, 0.004), 0.02, 0.0);
        let half = (0.0018f64.powi(2) + (GAP_BIAS * 0.005).powi(2) + 0.02f64.powi(2)).sqrt();
        assert!((hi - 0.40 - half).abs() < 1e-12 && (0.40 - lo - half).abs() < 1e-12);
    }

    /// A ball joint turning 8 degrees rms about each axis, both sensors'
    /// rotations with 1 degree of white noise per axis (positions exact):
    /// eq. (6) comes out shrunk towards the sensors (1.8 mm), and the
    /// correction for the relative rotation's noise (`2 x 1` deg^2 per axis)
    /// takes most of it back (0.25 mm left).
    #[test]
    fn the_rotations_noise_shift_undoes_eq_6s_attenuation() {
        use crate::maths::{quat_from_rotvec, Mat3};
        let (c, l) = (Vec3::new(0.05, -0.15, 0.02), Vec3::new(-0.02, 0.2, 0.03));
        let sigma = 1f64.to_radians();
        let mut rng = crate::maths::rng::Rng::new(7);
        let noisy = |r: Mat3, rng: &mut crate::maths::rng::Rng| {
            r * Mat3::from_quat(quat_from_rotvec(Vec3::new(rng.normal(), rng.normal(), rng.normal()) * sigma))
        };
        let mut ne = NormalEquations::ZERO;
        for k in 0..20_000 {
            let t = k as f64 * 0.01;
            let ri = Mat3::from_quat(quat_from_rotvec(Vec3::new(0.3 * t.sin(), 0.2 * (0.7 * t).cos(), t)));
            let a = 8f64.to_radians() * 2f64.sqrt();
            let rel = quat_from_rotvec(Vec3::new((1.3 * t).sin(), (0.9 * t).cos(), (2.1 * t).sin()) * a);
            let rj = ri * Mat3::from_quat(rel);
            let pi = Vec3::new(t.sin(), 1.0, 0.5 * t.cos());
            let pj = pi + ri * c - rj * l;
            let (ri_n, rj_n) = (noisy(ri, &mut rng), noisy(rj, &mut rng));
            ne.add(1.0, &ri_n, pi, &rj_n, pj);
        }
        let u = Spectrum::of(&ne).solve(&ne.rhs(), 0);
        let truth = lstsq::join(l, c);
        let raw = (u - truth).norm();
        let fixed = (u + noise_shift(&ne, 2.0 * sigma * sigma, 0) - truth).norm();
        assert!(raw > 0.001 && fixed < 0.3 * raw, "raw {:.2} mm, corrected {:.2} mm", raw * 1e3, fixed * 1e3);
        // without noise nothing moves
        assert_eq!(noise_shift(&ne, 0.0, 0), nalgebra::Vector6::zeros());
    }

    #[test]
    fn the_centre_radius_scales_the_bootstrap_and_adds_the_bias_and_the_rule() {
        let j = JointSpread { segment: 2, rms: 0.001, r95: 0.002, understated: 1.0 };
        assert!((centre_radius(&j, 0.0, CENTRE_GAP_BIAS, 0.0) - 0.002).abs() < 1e-15);
        let r = centre_radius(&j, 0.003, CENTRE_GAP_BIAS, 0.0);
        assert!((r * r - (0.002f64.powi(2) + (CENTRE_GAP_BIAS * 0.003).powi(2))).abs() < 1e-15);
        let short = JointSpread { understated: 2.0, ..j };
        let r = centre_radius(&short, 0.003, 5.0, 0.01);
        assert!((r * r - (0.004f64.powi(2) + (5.0 * 0.003f64).powi(2) + 1e-4)).abs() < 1e-15);
    }

    #[test]
    fn a_barely_seen_direction_of_a_short_take_multiplies_the_gap() {
        let deg = |d: f64| d.to_radians();
        // well seen: the gap's multiple; a long take's falls to the floor
        assert_eq!(centre_gap_factor(deg(20.0), 2.5), CENTRE_GAP_BIAS);
        assert_eq!(centre_gap_factor(deg(20.0), 100.0), CENTRE_GAP_FLOOR);
        // 9 s: 3 x sqrt(4 / 9); a long take's barely seen direction: 30 / 4 x sqrt(4 / 100)
        assert!((centre_gap_factor(deg(20.0), 9.0) - 2.0).abs() < 1e-12);
        assert!((centre_gap_factor(deg(4.0), 100.0) - 1.5).abs() < 1e-12);
        // a short take's joint that turned 5 deg: 30 / 5
        assert!((centre_gap_factor(deg(5.0), 2.5) - 6.0).abs() < 1e-12);
        // takes up to OFFSET_SECONDS alike, then the offset averages as sqrt(4 / T)
        assert_eq!(centre_gap_factor(deg(5.0), 4.0), centre_gap_factor(deg(5.0), 1.0));
        assert!((centre_gap_factor(deg(1.0), 16.0) - 15.0).abs() < 1e-12);
        // no angle to divide by (no fit): the gap's multiple, not infinity or NaN
        assert_eq!(centre_gap_factor(0.0, 2.5), CENTRE_GAP_BIAS);
        assert_eq!(centre_gap_factor(f64::NAN, 2.5), CENTRE_GAP_BIAS);
        assert_eq!(centre_gap_factor(0.0, 1000.0), CENTRE_GAP_FLOOR);
    }

    #[test]
    fn a_move_along_a_tilted_axis_moves_the_length_less() {
        let v = Vec3::new(0.0, 0.25, 0.0);
        // along the bone: all of it; across: the second order only; 60 deg: about half
        assert!((moved_length(v, Vec3::Y, 0.03) - 0.03).abs() < 1e-15);
        assert!((moved_length(v, Vec3::X, 0.03) - ((0.25f64 * 0.25 + 0.03 * 0.03).sqrt() - 0.25)).abs() < 1e-15);
        let tilted = Vec3::new(3f64.sqrt() / 2.0, 0.5, 0.0);
        let m = moved_length(v, tilted, 0.01);
        assert!(m > 0.5 * 0.01 && m < 0.55 * 0.01, "{m}");
    }

    #[test]
    fn a_short_take_counts_its_bones_gaps_more() {
        assert_eq!(short_bone_factor(2.5), SHORT_BONE_GAP_FACTOR);
        assert_eq!(short_bone_factor(OFFSET_SECONDS), SHORT_BONE_GAP_FACTOR);
        // 8 s: 1.6 x (4 / 8)^0.15; past 92 s none
        assert!((short_bone_factor(8.0) - SHORT_BONE_GAP_FACTOR * 0.5f64.powf(0.15)).abs() < 1e-12);
        assert!(short_bone_factor(28.0) > 1.15 && short_bone_factor(80.0) > 1.0);
        assert_eq!(short_bone_factor(100.0), 1.0);
    }

    #[test]
    fn a_bone_spread_is_widened_about_its_quantiles_midpoint() {
        let b = BoneSpread { segment: 3, length: 0.40, std: 0.002, lo: 0.395, hi: 0.403 };
        let w = b.scaled(1.5);
        assert_eq!((w.segment, w.length), (3, 0.40));
        assert!((w.std - 0.003).abs() < 1e-15);
        // midpoint 0.399 kept, each quantile 1.5 times as far from it
        assert!((w.lo - (0.399 - 1.5 * 0.004)).abs() < 1e-15 && (w.hi - (0.399 + 1.5 * 0.004)).abs() < 1e-15);
        let same = b.scaled(1.0);
        assert_eq!((same.std, same.lo, same.hi), (b.std, b.lo, b.hi));
    }

    #[test]
    fn blocks_shorter_than_a_second_understate_by_the_root_of_their_ratio() {
        assert_eq!(block_factor(120, 120), 1.0);
        // longer blocks are not credited
        assert_eq!(block_factor(240, 120), 1.0);
        // a 300-frame take at 120 Hz: eight blocks of 38 frames
        assert!((block_factor(38, 120) - (120.0f64 / 38.0).sqrt()).abs() < 1e-12);
        assert!(block_factor(0, 120).is_finite());
    }

    #[test]
    fn the_plane_rule_term_is_the_tilt_times_the_lever_of_the_neighbours_named() {
        let (hip, ankle) = (Some(0.40), Some(0.36));
        let anatomy = |lever: f64| Z95 * HINGE_TILT_SPREAD * lever;
        let close = |a: f64, b: f64| (a - b).abs() < 1e-15;
        let both = Rule::PlaneBoth;
        // a neighbour on either side: a fitted tilt moves the two feet apart,
        // the mean by half the difference; the anatomy's tilts of the two
        // feet are independent, the mean's lever sqrt(L1^2 + L2^2) / 2
        let lever2 = 0.5 * (0.40f64 * 0.40 + 0.36 * 0.36).sqrt();
        assert!(close(plane_rule_spread(both, hip, ankle, 0.05), (0.05f64 * 0.02).hypot(anatomy(lever2))));
        // with no fitted tilt the anatomy's term is left
        assert!(close(plane_rule_spread(both, hip, ankle, 0.0), anatomy(lever2)));
        // one neighbour: its whole distance, for both terms, with one bone's
        // tilt, which no second plane halves
        let single = |lever: f64| Z95 * SINGLE_PLANE_TILT_SPREAD * lever;
        let one = Rule::PlaneProximal;
        assert!(close(plane_rule_spread(one, hip, ankle, 0.05), (0.05f64 * 0.40).hypot(single(0.40))));
        let one = Rule::PlaneDistal;
        assert!(close(plane_rule_spread(one, hip, ankle, 0.05), (0.05f64 * 0.36).hypot(single(0.36))));
        assert!(single(0.40) > 3.0 * anatomy(0.40));
        // a knee 0.4 m from its hip: about 2 cm
        assert!((0.021..0.023).contains(&anatomy(0.40)));
        // another placement: the farther neighbour, no anatomy term
        assert!(close(plane_rule_spread(Rule::Data, hip, ankle, 0.1), 0.04));
        assert_eq!(plane_rule_spread(both, None, None, 0.1), 0.0);
    }
}
