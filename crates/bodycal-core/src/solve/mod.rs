//! The whole-take solve: a take in, the calibrated and joined motion and
//! its figures out. Step 1 ([`crate::calibrate`]) when no subject is
//! given, the missing samples filled ([`fill`]), step 2 ([`crate::relax`])
//! and the joining of seed 3.2.4 ([`join`]) frame by frame.

pub mod drift;
pub mod fill;
pub mod join;

use crate::calibrate::{calibrate_owned, CalibrateOptions, Calibration};
use crate::error::Result;
use crate::maths::{Pose, Vec3};
use crate::relax::{Model, RelaxOptions};
use crate::subject::bind::Binding;
use crate::subject::report::CalibrationReport;
use crate::subject::template::Template;
use crate::subject::Subject;
use crate::take::Take;
use rayon::prelude::*;

/// Progress of the long stages, reported to a front end (bars, JSON lines).
pub trait Progress: Sync {
    fn begin(&self, _stage: &str, _total: u64) {}
    fn advance(&self, _n: u64) {}
    fn end(&self) {}
}

/// Reports nothing.
pub struct NoProgress;
impl Progress for NoProgress {}

/// Options of a solve: step 1's (unused with a subject, except its
/// outlier rule's constant) and step 2's.
#[derive(Clone, Debug, Default)]
pub struct SolveOptions {
    pub calibrate: CalibrateOptions,
    pub relax: RelaxOptions,
}

/// End errors of the seed's Fig. 5: distance between a leaf's End Site in
/// the joined skeleton and its sensor (m), per leaf.
#[derive(Clone, Debug)]
pub struct EndErrors {
    /// (leaf segment, mean, max)
    pub per_end: Vec<(usize, f64, f64)>,
}

impl EndErrors {
    pub fn mean(&self) -> f64 {
        self.per_end.iter().map(|e| e.1).sum::<f64>() / self.per_end.len().max(1) as f64
    }
}

/// Figures of a solved take.
#[derive(Clone, Debug)]
pub struct SolveReport {
    /// Rms gap of each joint (by child segment) between the relaxed bones,
    /// before the final joining (m).
    pub rms_gap_relaxed: Vec<Option<f64>>,
    /// Largest relaxed gap at any chain joint over the take (m).
    pub chain_gap_max: f64,
    /// Fig. 5c: joined from the root without relaxation.
    pub ends_unrelaxed: EndErrors,
    /// Fig. 5e: relaxed, then joined.
    pub ends_relaxed: EndErrors,
    pub steps_mean: f64,
    pub steps_max: u32,
    /// The chains' steps per frame (the iterations of the solver that
    /// finished them: Newton's, or the seed's integrator's after it).
    pub chain_steps_mean: f64,
    pub chain_steps_max: u32,
    pub energy_mean: f64,
    /// Samples filled from neighbouring frames before relaxing: (frame, sensor).
    pub filled: Vec<(usize, usize)>,
    /// Per frame: rms gap over the sensored joints at the fixed-joint-vector
    /// positions (after step 1), and over all joints after relaxation (m).
    pub frame_gap_fixed: Vec<f64>,
    pub frame_gap_relaxed: Vec<f64>,
    /// Per frame: mean end error joined without / with relaxation (m).
    pub frame_ends_unrelaxed: Vec<f64>,
    pub frame_ends_relaxed: Vec<f64>,
}

/// A solved take.
pub struct Solution {
    /// The subject the take was solved with.
    pub subject: Subject,
    /// The subject's calibration: what step 1 found on its calibration take
    /// (this take, when it was calibrated in the same solve).
    pub calibration: CalibrationReport,
    /// This take's samples ignored as outliers: `(frame, subject sensor)`.
    pub outliers: Vec<(usize, usize)>,
    /// Per joint (by segment): this take's rms gap after step 1, with the
    /// subject's joint vectors (m), over the frames with both sensors, the
    /// outliers left out (for a take calibrated in the same solve, the
    /// calibration's `rms_gap_ls`).
    pub rms_gap_ls: Vec<Option<f64>>,
    /// Whether the calibration can be used, from the figures of step 1
    /// ([`crate::calibrate::verdict`]): with a subject solved before, graded
    /// on this take's gaps and the subject's other figures.
    pub verdict: crate::calibrate::verdict::Verdict,
    /// Warnings of this take: its binding to the subject, step 1's when it
    /// ran here, or how the take fits the subject.
    pub warnings: Vec<crate::error::Warning>,
    /// The relaxation of every frame (steps, energy).
    pub stats: Vec<crate::relax::FrameStats>,
    /// Gap (m) at every joint of the relaxed bones before the final joining,
    /// `frame * segments + segment` (0 for the root).
    pub gaps: Vec<f64>,
    /// Joined segment poses, `frame * segments + segment`.
    pub joined: Vec<Pose>,
    pub report: SolveReport,
    pub fps: f64,
    pub frames: usize,
    pub model_dt: f64,
    pub options: SolveOptions,
    /// The take as the relaxation saw it: bound to the subject's sensors,
    /// outliers removed, soft tissue compensated, missing samples filled
    /// (the relaxation's copy had the sensors' relative drift taken out of
    /// its positions too, [`drift`]; this one has them as they were).
    pub prepared: Take,
}

impl Solution {
    /// The last line of defence before any output is written: every number
    /// the outputs are made of (the frame rate, the subject's geometry, the
    /// joined poses) is finite. The inputs are checked where they are read,
    /// so a failure here is a bug: an internal error naming the field.
    pub fn check_finite(&self) -> Result<()> {
        let bad = |what: String| {
            Err(crate::error::Error::Internal(format!("a non-finite number in {what}; no output was written")))
        };
        if !(self.fps.is_finite() && self.fps > 0.0) {
            return bad(format!("the frame rate ({})", self.fps));
        }
        let sub = &self.subject;
        sub.check_finite()?;
        let n = self.segments().max(1);
        let first = self.joined.par_iter().position_first(|p| !(p.r.is_finite() && p.t.is_finite()));
        if let Some(i) = first {
            return bad(format!("the pose of segment {:?} in frame {}", sub.segments[i % n].name, i / n));
        }
        Ok(())
    }

    pub fn segments(&self) -> usize {
        self.subject.segments.len()
    }
    pub fn joined_frame(&self, f: usize) -> &[Pose] {
        let n = self.segments();
        &self.joined[f * n..(f + 1) * n]
    }
    /// World joint centres of frame `f`, by segment (proximal joints; the root
    /// point for the root).
    pub fn joint_positions(&self, f: usize) -> Vec<Vec3> {
        let mut out = Vec::new();
        join::joint_positions(&self.subject, self.joined_frame(f), &mut out);
        out
    }
}

/// Steps 1-3 on a take.
pub fn solve(take: &Take, template: &Template, opts: &SolveOptions, progress: &dyn Progress) -> Result<Solution> {
    solve_owned(take.clone(), template, opts, progress)
}

/// [`solve`] taking the take: its memory becomes the prepared take of the
/// solution (no copy).
pub fn solve_owned(take: Take, template: &Template, opts: &SolveOptions, progress: &dyn Progress) -> Result<Solution> {
    opts.relax.validate()?;
    let frames = take.frames as u64;
    progress.begin("step 1: joint vectors", frames);
    let (cal, prepared) = calibrate_owned(take, template, &opts.calibrate)?;
    progress.advance(frames);
    progress.end();
    let Calibration { subject, report } = cal;
    let rms_gap_ls = report.joints.iter().map(|j| j.as_ref().and_then(|j| j.rms_gap_ls)).collect();
    let (outliers, warnings) = (report.outliers.clone(), report.warnings.clone());
    solve_prepared(prepared, subject, report, outliers, rms_gap_ls, warnings, false, opts, progress)
}

/// Steps 2-3 with a subject calibrated before, on a take of the same person
/// (see [`solve_with_subject_owned`]).
pub fn solve_with_subject(
    take: &Take,
    subject: Subject,
    calibration: CalibrationReport,
    opts: &SolveOptions,
    progress: &dyn Progress,
) -> Result<Solution> {
    solve_with_subject_owned(take.clone(), subject, calibration, opts, progress)
}

/// [`solve_with_subject`] taking the take: bound to the subject's sensors
/// ([`Binding`]), its outliers found with the subject's joint vectors
/// ([`crate::calibrate::apply::fit_take`]), and prepared in place.
pub fn solve_with_subject_owned(
    take: Take,
    subject: Subject,
    mut calibration: CalibrationReport,
    opts: &SolveOptions,
    progress: &dyn Progress,
) -> Result<Solution> {
    opts.relax.validate()?;
    // the calibration take's slow offsets are that take's: this one is
    // solved as recorded (step 2's filter follows its drift)
    calibration.offsets = None;
    let binding = Binding::for_template(&subject.template, &take)?;
    let mut warnings: Vec<crate::error::Warning> = binding.warning(&take).into_iter().collect();
    let mut take = binding.apply(take);
    let fit = crate::calibrate::apply::fit_take(&subject, &calibration, &take, opts.calibrate.robust_c);
    warnings.extend(fit.warnings);
    crate::calibrate::robust::mark_missing(&mut take, &fit.outliers);
    subject.soft_tissue.compensate_in_place(&mut take);
    // this take's gaps with the subject's vectors, as step 1 measures them
    let rms_gap = crate::calibrate::apply::take_gaps(&subject, &take);
    solve_prepared(take, subject, calibration, fit.outliers, rms_gap, warnings, true, opts, progress)
}

/// Steps 2-3 on a take prepared for `cal`: bound to its sensors, outliers
/// marked missing, soft tissue compensated.
#[allow(clippy::too_many_arguments)]
fn solve_prepared(
    mut take: Take,
    cal: Subject,
    calibration: CalibrationReport,
    outliers: Vec<(usize, usize)>,
    rms_gap_ls: Vec<Option<f64>>,
    warnings: Vec<crate::error::Warning>,
    with_subject: bool,
    opts: &SolveOptions,
    progress: &dyn Progress,
) -> Result<Solution> {
    // the verdict, from step 1's figures (once per solve)
    let verdict = crate::calibrate::verdict::judge(&cal, &calibration, with_subject.then_some(&rms_gap_ls[..]));
    let filled = fill::fill_missing_in_place(&mut take, &cal);
    // the sensors' relative drift out of their positions, frame by frame
    // (causal, as a live session does it), for steps 2-3; the solution keeps
    // the positions as they were
    let recorded = take.positions.clone();
    drift::take_out(&cal, &mut take, &filled, calibration.fps);
    let model = Model::new(&cal, &opts.relax);
    // steps 2 and 3 frame by frame in one pass: each chunk of frames relaxed
    // in order (warm within it) and every frame joined as soon as it is
    // relaxed, into preallocated rows: joined poses, relaxed gaps, end
    // errors joined without and with relaxation, step-1 gap
    progress.begin("steps 2-3: relaxation and joining", take.frames as u64);
    let ns = cal.segments.len();
    let frames = take.frames;
    let leaves: Vec<usize> = (0..ns).filter(|&s| cal.segments[s].end.is_some()).collect();
    let fitted: Vec<&crate::subject::JointCal> = cal.fitted_joints().collect();
    // (filled in parallel: 56 bytes a segment-frame, new memory)
    let mut joined = Vec::with_capacity(frames * ns);
    joined.par_extend(rayon::iter::repeat_n(Pose::IDENTITY, frames * ns));
    let mut gaps = vec![0.0; frames * ns];
    // (one slot a frame at least: the rows of every array run in step)
    let nl = leaves.len().max(1);
    let mut ends_fixed = vec![0.0; frames * nl];
    let mut ends_relaxed = vec![0.0; frames * nl];
    let mut fg_fixed = vec![0.0; frames];
    // steps 2 and 3: every frame relaxed into `joined` (body frames), then
    // in place joined, frame by frame in parallel blocks
    let stats = model.relax_all(&take, &mut joined, &|n| progress.advance(n as u64));
    {
        let block = model.chunk_frames();
        let take = &take;
        joined
            .par_chunks_mut(block * ns)
            .zip(gaps.par_chunks_mut(block * ns))
            .zip(ends_fixed.par_chunks_mut(block * nl).zip(ends_relaxed.par_chunks_mut(block * nl)))
            .zip(fg_fixed.par_chunks_mut(block))
            .enumerate()
            .for_each(|(c, (((joined_c, gaps_c), (eu_c, er_c)), gf_c))| {
                crate::cancel::check();
                let start = c * block;
                let mut work = vec![Pose::IDENTITY; ns];
                let mut relaxed_f = vec![Pose::IDENTITY; ns];
                let mut body = vec![Pose::IDENTITY; ns];
                let (mut fixed, mut joined_fixed) = (vec![Pose::IDENTITY; ns], vec![Pose::IDENTITY; ns]);
                for (k, joined_f) in joined_c.chunks_mut(ns).enumerate() {
                    let f = start + k;
                    // the relaxed segment poses (chains closed), then the joined ones in their place
                    relaxed_f.copy_from_slice(joined_f);
                    model.closed_segments(&mut relaxed_f, &mut work);
                    join::join(&cal, &relaxed_f, joined_f);
                    for (s, g) in gaps_c[k * ns..(k + 1) * ns].iter_mut().enumerate() {
                        if let Some(j) = &cal.joints[s] {
                            *g = (relaxed_f[j.parent].apply(j.in_parent)
                                - relaxed_f[s].apply(cal.segments[s].proximal))
                            .length();
                        }
                    }
                    // fixed-joint-vector pose (chains placed between their ends)
                    model.fixed_state(take, f, &mut body);
                    model.segment_poses(&body, &mut fixed);
                    join::join(&cal, &fixed, &mut joined_fixed);
                    let (eu, er) = (&mut eu_c[k * nl..(k + 1) * nl], &mut er_c[k * nl..(k + 1) * nl]);
                    for (q, &s) in leaves.iter().enumerate() {
                        let (e, i) =
                            (cal.segments[s].end.expect("leaf"), cal.segments[s].sensor.expect("leaves carry sensors"));
                        let p = take.position(f, i);
                        eu[q] = (joined_fixed[s].apply(e) - p).length();
                        er[q] = (joined_f[s].apply(e) - p).length();
                    }
                    let g2: f64 = fitted
                        .iter()
                        .map(|j| {
                            (fixed[j.parent].apply(j.in_parent) - fixed[j.child].apply(cal.segments[j.child].proximal))
                                .length_squared()
                        })
                        .sum();
                    gf_c[k] = (g2 / fitted.len().max(1) as f64).sqrt();
                }
            });
    }
    progress.end();
    // sums in frame order (deterministic)
    let n_leaves = leaves.len();
    let mut gap_sum = vec![0.0; ns];
    let mut ends_u = vec![(0.0, 0.0f64); n_leaves];
    let mut ends_r = vec![(0.0, 0.0f64); n_leaves];
    let mut chain_gap_max: f64 = 0.0;
    let n_joints = cal.joints.iter().filter(|j| j.is_some()).count().max(1);
    let is_chain_joint: Vec<bool> =
        (0..ns).map(|s| cal.joints[s].as_ref().is_some_and(|jc| cal.is_chain(s) || cal.is_chain(jc.parent))).collect();
    let mut fg_relaxed = Vec::with_capacity(frames);
    let (mut fe_u, mut fe_r) = (Vec::with_capacity(frames), Vec::with_capacity(frames));
    for f in 0..frames {
        let g = &gaps[f * ns..(f + 1) * ns];
        let mut sq = 0.0;
        for s in 0..ns {
            gap_sum[s] += g[s] * g[s];
            sq += g[s] * g[s];
            if is_chain_joint[s] {
                chain_gap_max = chain_gap_max.max(g[s]);
            }
        }
        fg_relaxed.push((sq / n_joints as f64).sqrt());
        let row = f * nl..f * nl + n_leaves;
        let (eu, er) = (&ends_fixed[row.clone()], &ends_relaxed[row]);
        for k in 0..n_leaves {
            ends_u[k].0 += eu[k];
            ends_u[k].1 = ends_u[k].1.max(eu[k]);
            ends_r[k].0 += er[k];
            ends_r[k].1 = ends_r[k].1.max(er[k]);
        }
        fe_u.push(eu.iter().sum::<f64>() / n_leaves.max(1) as f64);
        fe_r.push(er.iter().sum::<f64>() / n_leaves.max(1) as f64);
    }
    let n = frames.max(1) as f64;
    let mk = |e: &[(f64, f64)]| EndErrors {
        per_end: leaves.iter().zip(e).map(|(&s, &(sum, max))| (s, sum / n, max)).collect(),
    };
    let steps: Vec<u32> = stats.iter().map(|s| s.steps).collect();
    let report = SolveReport {
        rms_gap_relaxed: (0..ns).map(|s| cal.joints[s].as_ref().map(|_| (gap_sum[s] / n).sqrt())).collect(),
        chain_gap_max,
        ends_unrelaxed: mk(&ends_u),
        ends_relaxed: mk(&ends_r),
        steps_mean: steps.iter().map(|&s| s as f64).sum::<f64>() / n,
        steps_max: steps.iter().copied().max().unwrap_or(0),
        chain_steps_mean: stats.iter().map(|s| s.chain_steps as f64).sum::<f64>() / n,
        chain_steps_max: stats.iter().map(|s| s.chain_steps).max().unwrap_or(0),
        energy_mean: stats.iter().map(|s| s.energy).sum::<f64>() / n,
        filled,
        frame_gap_fixed: fg_fixed,
        frame_gap_relaxed: fg_relaxed,
        frame_ends_unrelaxed: fe_u,
        frame_ends_relaxed: fe_r,
    };
    Ok(Solution {
        subject: cal,
        calibration,
        outliers,
        rms_gap_ls,
        verdict,
        warnings,
        stats,
        gaps,
        joined,
        report,
        fps: take.fps,
        frames,
        model_dt: model.dt,
        options: opts.clone(),
        prepared: Take { positions: recorded, ..take },
    })
}
