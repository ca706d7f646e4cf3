//! Outliers in step 1: iteratively reweighted least squares with Tukey's
//! biweight on the joint gaps, and the sensor samples to ignore.
//!
//! A glitch (a sensor sample that jumped) opens a large gap at every joint
//! of that sensor at once, while its neighbours stay consistent at their
//! other joints. So, after the reweighted fit of every joint, a sample
//! `(frame, sensor)` is an outlier when all the sensor's fitted joints have
//! weight zero at that frame (for a sensor with one fitted joint: when the
//! sensor across it is consistent at its own other joints). Outlier samples
//! are treated as missing from then on: skipped in step 1, filled from
//! neighbouring frames for the relaxation, and listed in the output.

use crate::calibrate::lstsq::{self, FrameSelection, Pair, Spectrum};
use crate::maths::Vec3;
use crate::take::Take;
use rayon::prelude::*;

/// Tukey's biweight constant (95 % efficiency for normal residuals).
pub const TUKEY_C: f64 = 4.685;

#[derive(Clone, Debug)]
pub struct RobustOptions {
    pub iterations: usize,
    /// Tukey constant in units of the robust per-axis scale of the gaps.
    pub c: f64,
    /// Gaps below this (m) are never outliers, whatever the scale.
    pub min_cutoff: f64,
}

impl Default for RobustOptions {
    fn default() -> Self {
        RobustOptions { iterations: 4, c: TUKEY_C, min_cutoff: 0.01 }
    }
}

/// Weights of the last iteration, per pair and frame (0 = ignored).
pub struct Reweighted {
    pub weights: Vec<Vec<f64>>,
    /// Per pair: frames with weight zero.
    pub rejected: Vec<usize>,
}

/// Tukey weights of gap magnitudes `g` (NaN = frame unused).
pub fn tukey(g: &[f64], opts: &RobustOptions) -> Vec<f64> {
    let mut v: Vec<f64> = g.iter().copied().filter(|x| x.is_finite()).collect();
    let med = crate::maths::stats::quantile(&mut v, 0.5);
    // per-axis scale of an isotropic 3-D normal: median |g| = 1.538 σ
    let sigma = med / 1.538;
    let cut = (opts.c * sigma).max(opts.min_cutoff);
    g.iter()
        .map(|&x| {
            if !x.is_finite() {
                0.0
            } else {
                let u = x / cut;
                if u >= 1.0 {
                    0.0
                } else {
                    (1.0 - u * u).powi(2)
                }
            }
        })
        .collect()
}

/// Gap magnitude at frame `f` of a pair for the solution `u = [l_j; c_i]`
/// (NaN where a sensor is missing).
#[inline]
fn gap(take: &Take, f: usize, (i, j): Pair, l: Vec3, c: Vec3) -> f64 {
    if take.is_valid(f, i) && take.is_valid(f, j) {
        let a = take.position(f, i) + take.rotation(f, i) * c;
        let b = take.position(f, j) + take.rotation(f, j) * l;
        (a - b).length()
    } else {
        f64::NAN
    }
}

/// Frames per block of [`all_gaps`].
const GAP_BLOCK: usize = 1024;

/// [`gap`] of every pair at every frame, `[f * pairs + k]`: one pass over the
/// take's rows in parallel blocks (each row read once for all pairs).
fn all_gaps(take: &Take, pairs: &[Pair], sols: &[(Vec3, Vec3)]) -> Vec<f64> {
    let np = pairs.len().max(1);
    let mut flat = vec![0.0; take.frames * pairs.len()];
    flat.par_chunks_mut(GAP_BLOCK * np).enumerate().for_each(|(b, rows)| {
        crate::cancel::check();
        for (k, row) in rows.chunks_mut(np).enumerate() {
            let f = b * GAP_BLOCK + k;
            for ((g, &pair), &(l, c)) in row.iter_mut().zip(pairs).zip(sols) {
                *g = gap(take, f, pair, l, c);
            }
        }
    });
    flat
}

/// IRLS of every pair: `drops[k]` is the number of undetermined directions
/// of pair `k` (0 ball, 1 hinge, 3 fixed).
pub fn reweight(take: &Take, pairs: &[Pair], drops: &[usize], opts: &RobustOptions) -> Reweighted {
    let mut sel = FrameSelection::default();
    let mut weights: Vec<Vec<f64>> = vec![vec![1.0; take.frames]; pairs.len()];
    for _ in 0..opts.iterations.max(1) {
        let normal = lstsq::accumulate(take, pairs, &sel);
        let sols: Vec<(Vec3, Vec3)> = normal
            .par_iter()
            .zip(drops)
            .map(|(ne, &drop)| lstsq::split(&Spectrum::of(ne).solve(&ne.rhs(), drop)))
            .collect();
        let flat = all_gaps(take, pairs, &sols);
        let np = pairs.len();
        weights = (0..np)
            .into_par_iter()
            .map(|k| {
                let g: Vec<f64> = (0..take.frames).map(|f| flat[f * np + k]).collect();
                tukey(&g, opts)
            })
            .collect();
        sel.weights = Some(weights.clone());
    }
    let rejected = weights.iter().map(|w| w.iter().filter(|&&x| x == 0.0).count()).collect();
    Reweighted { weights, rejected }
}

/// Outlier samples `(frame, sensor)` from the final weights (see the module
/// documentation), sorted.
// frames and sensors index the take, the weights and the pairs alike
#[allow(clippy::needless_range_loop)]
pub fn outlier_samples(take: &Take, pairs: &[Pair], weights: &[Vec<f64>]) -> Vec<(usize, usize)> {
    let ns = take.n_sensors();
    let mut of_sensor: Vec<Vec<usize>> = vec![Vec::new(); ns];
    for (k, &(i, j)) in pairs.iter().enumerate() {
        of_sensor[i].push(k);
        of_sensor[j].push(k);
    }
    // blocks of frames in parallel, concatenated in frame order
    const BLOCK: usize = 1024;
    let block = |b: usize| -> Vec<(usize, usize)> {
        let mut out = Vec::new();
        for f in b * BLOCK..((b + 1) * BLOCK).min(take.frames) {
            for s in 0..ns {
                // (the weights first: most samples are kept, and the take's
                // rows are far larger than the weights)
                let bad = |k: usize| weights[k][f] == 0.0;
                if of_sensor[s].is_empty() || !of_sensor[s].iter().all(|&k| bad(k)) || !take.is_valid(f, s) {
                    continue;
                }
                if of_sensor[s].len() == 1 {
                    // one fitted joint: blame this sensor only if the other side is
                    // consistent at its other joints (or has none)
                    let k = of_sensor[s][0];
                    let (i, j) = pairs[k];
                    let other = if i == s { j } else { i };
                    let others: Vec<usize> = of_sensor[other].iter().copied().filter(|&q| q != k).collect();
                    if !others.is_empty() && others.iter().all(|&q| bad(q)) {
                        continue;
                    }
                }
                out.push((f, s));
            }
        }
        out
    };
    (0..take.frames.div_ceil(BLOCK)).into_par_iter().map(block).collect::<Vec<_>>().concat()
}

/// Marks the given samples missing, in place.
pub fn mark_missing(take: &mut Take, samples: &[(usize, usize)]) {
    for &(f, s) in samples {
        let i = take.idx(f, s);
        take.positions[i] = Vec3::NAN;
        take.quats[i] = crate::maths::Quat::NAN;
    }
}

/// How far (frames) [`off_line`] looks for a present neighbour on each side.
const NEIGHBOUR_REACH: usize = 3;

/// The distance of the sensor's position at `f` from the line between its
/// nearest present neighbours (within [`NEIGHBOUR_REACH`] frames on each
/// side, interpolated by frame), leaving out the frame `skip`; NaN where the
/// sample or a neighbour is missing.
fn off_line(take: &Take, sensor: usize, f: usize, skip: Option<usize>) -> f64 {
    if !take.is_valid(f, sensor) {
        return f64::NAN;
    }
    let (Some(a), Some(b)) = (present_near(take, sensor, f, -1, skip), present_near(take, sensor, f, 1, skip)) else {
        return f64::NAN;
    };
    let (pa, pb) = (take.position(a, sensor), take.position(b, sensor));
    let mid = pa + (pb - pa) * ((f - a) as f64 / (b - a) as f64);
    (take.position(f, sensor) - mid).length()
}

/// Frames where a sensor jumps, split into single-frame jumps (glitches:
/// without the sample its neighbours lie on a smooth path) and steps (the
/// sensor jumps and stays there: a cut in the take, a re-synchronisation,
/// a slipped sensor), against a cut-off from the take's typical (median)
/// distance of a sample from the line between its neighbours.
pub fn jumps_and_steps(take: &Take, sensor: usize, opts: &RobustOptions) -> (Vec<usize>, Vec<usize>) {
    let n = take.frames;
    let d: Vec<f64> = (0..n).map(|f| off_line(take, sensor, f, None)).collect();
    let mut v: Vec<f64> = d.iter().copied().filter(|x| x.is_finite()).collect();
    if v.len() < 10 {
        return (Vec::new(), Vec::new());
    }
    let med = crate::maths::stats::quantile(&mut v, 0.5);
    // a jump of size J at frame f shows as J at f and J/2 at its neighbours
    let cut = (4.0 * opts.c * med / 1.538).max(2.0 * opts.min_cutoff);
    let (mut glitches, mut steps) = (Vec::new(), Vec::new());
    for f in 0..n {
        // the largest within reach: a jump also moves the line of the
        // frames whose neighbour it is
        let window = f.saturating_sub(NEIGHBOUR_REACH)..(f + NEIGHBOUR_REACH + 1).min(n);
        if !(d[f] > cut) || d[window].iter().any(|&x| x > d[f]) {
            continue;
        }
        // without f, do the frames around it lie on their line?
        let smooth = [-1, 1]
            .into_iter()
            .filter_map(|step| present_near(take, sensor, f, step, None))
            .all(|g| !(off_line(take, sensor, g, Some(f)) > cut));
        if smooth {
            glitches.push(f);
        } else if steps.last().is_none_or(|&l| l + NEIGHBOUR_REACH < f) {
            steps.push(f);
        }
    }
    (glitches, steps)
}

/// The nearest frame before (`step` -1) or after (+1) `f`, within
/// [`NEIGHBOUR_REACH`], where the sensor is present, other than `skip`.
fn present_near(take: &Take, sensor: usize, f: usize, step: isize, skip: Option<usize>) -> Option<usize> {
    (1..=NEIGHBOUR_REACH as isize)
        .map(|k| f as isize + k * step)
        .take_while(|&g| g >= 0 && (g as usize) < take.frames)
        .map(|g| g as usize)
        .find(|&g| Some(g) != skip && take.is_valid(g, sensor))
}

/// Single-frame jumps of a sensor without fitted joints (e.g. the head,
/// whose joint leads to an unsensored chain): a sample is an outlier when it
/// lies far from the line between its neighbouring frames, compared with
/// the take's typical (median) such distance. Steps (the sensor jumps and
/// stays) are not outliers: no single sample is wrong.
pub fn jumps(take: &Take, sensor: usize, opts: &RobustOptions) -> Vec<usize> {
    jumps_and_steps(take, sensor, opts).0
}

/// The outliers of a take from the final weights of its fitted joints
/// ([`outlier_samples`]) and, for the sensors without a fitted joint (the
/// head), their single-frame jumps ([`jumps`]); sorted. The one rule of
/// step 1 and of a subject applied to a new take.
pub fn outliers(take: &Take, pairs: &[Pair], weights: &[Vec<f64>], opts: &RobustOptions) -> Vec<(usize, usize)> {
    let mut out = outlier_samples(take, pairs, weights);
    for s in 0..take.n_sensors() {
        if !pairs.iter().any(|&(i, j)| i == s || j == s) {
            out.extend(jumps(take, s, opts).into_iter().map(|f| (f, s)));
        }
    }
    out.sort_unstable();
    out
}
