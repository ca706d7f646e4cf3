//! The whole job: a take and a template in, the calibrated and joined motion
//! and its figures out (steps 1-3), plus the output files of `solve`.

pub mod join;

use crate::calibrate::{calibrate_owned, CalibrateOptions, Calibration};
use crate::error::Result;
use crate::export::bvh::{self, BvhUnits};
use crate::maths::round;
use crate::maths::{Pose, Quat, Vec3};
use crate::relax::{Model, RelaxOptions};
use crate::solve::join as connect;
use crate::subject::template::Template;
use crate::take::Take;
use rayon::prelude::*;
use serde_json::{json, Map, Value};
use std::path::{Path, PathBuf};

/// Progress of the long stages, reported to a front end (bars, JSON lines).
pub trait Progress: Sync {
    fn begin(&self, _stage: &str, _total: u64) {}
    fn advance(&self, _n: u64) {}
    fn end(&self) {}
}

/// Reports nothing.
pub struct NoProgress;
impl Progress for NoProgress {}

#[derive(Clone, Debug, Default)]
pub struct SolveOptions {
    pub calibrate: CalibrateOptions,
    pub relax: RelaxOptions,
    pub bvh_units: BvhUnits,
    /// The glTF character (`DIR/character.glb`).
    pub character: crate::export::character::CharacterOptions,
    /// The HTML report (`DIR/report.html`).
    pub report: crate::export::report::ReportOptions,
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
    pub calibration: Calibration,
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
    /// The take as the relaxation saw it: outliers removed, soft tissue
    /// compensated, missing samples filled.
    pub prepared: Take,
}

impl Solution {
    pub fn segments(&self) -> usize {
        self.calibration.segments.len()
    }
    pub fn joined_frame(&self, f: usize) -> &[Pose] {
        let n = self.segments();
        &self.joined[f * n..(f + 1) * n]
    }
    /// World joint centres of frame `f`, by segment (proximal joints; the root
    /// point for the root).
    pub fn joint_positions(&self, f: usize) -> Vec<Vec3> {
        let mut out = Vec::new();
        connect::joint_positions(&self.calibration, self.joined_frame(f), &mut out);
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
    let frames = take.frames as u64;
    progress.begin("step 1: joint vectors", frames);
    let (cal, prepared) = calibrate_owned(take, template, &opts.calibrate)?;
    progress.advance(frames);
    progress.end();
    solve_prepared(prepared, cal, opts, progress)
}

/// Steps 2-3 with a given calibration (a subject calibrated before).
pub fn solve_calibrated(
    take: &Take,
    cal: Calibration,
    opts: &SolveOptions,
    progress: &dyn Progress,
) -> Result<Solution> {
    solve_calibrated_owned(take.clone(), cal, opts, progress)
}

/// [`solve_calibrated`] taking the take (prepared in place).
pub fn solve_calibrated_owned(
    mut take: Take,
    cal: Calibration,
    opts: &SolveOptions,
    progress: &dyn Progress,
) -> Result<Solution> {
    crate::calibrate::robust::mark_missing(&mut take, &cal.outliers);
    cal.soft_tissue.compensate_in_place(&mut take);
    solve_prepared(take, cal, opts, progress)
}

/// Steps 2-3 on a take prepared for `cal` ([`Calibration::prepare`]).
fn solve_prepared(mut take: Take, cal: Calibration, opts: &SolveOptions, progress: &dyn Progress) -> Result<Solution> {
    let filled = fill_missing_in_place(&mut take, &cal);
    let model = Model::new(&cal, &opts.relax);
    // steps 2 and 3 frame by frame in one pass: each chunk of frames relaxed
    // in order (warm within it) and every frame joined as soon as it is
    // relaxed, into preallocated rows: joined poses, relaxed gaps, end
    // errors joined without and with relaxation, step-1 gap
    progress.begin("steps 2-3: relaxation and joining", take.frames as u64);
    let ns = cal.segments.len();
    let frames = take.frames;
    let leaves: Vec<usize> = (0..ns).filter(|&s| cal.segments[s].end.is_some()).collect();
    let fitted: Vec<&crate::calibrate::JointCal> = cal.joint_list().filter(|j| j.fit.is_some()).collect();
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
                    connect::join(&cal, &relaxed_f, joined_f);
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
                    connect::join(&cal, &fixed, &mut joined_fixed);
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
        calibration: cal,
        stats,
        gaps,
        joined,
        report,
        fps: take.fps,
        frames,
        model_dt: model.dt,
        options: opts.clone(),
        prepared: take,
    })
}

/// The five states of the seed's Fig. 5 at one frame, as segment-frame world
/// poses: (b) bones at the fixed-joint-vector positions, (c) (b) joined from
/// the root, (d) relaxed, (e) relaxed and joined; (a) the sensors are the
/// prepared take's samples at that frame.
pub struct Stages {
    pub fixed: Vec<Pose>,
    pub fixed_joined: Vec<Pose>,
    pub relaxed: Vec<Pose>,
    pub joined: Vec<Pose>,
}

pub fn stages(sol: &Solution, frame: usize) -> Stages {
    let cal = &sol.calibration;
    let ns = cal.segments.len();
    let model = Model::new(cal, &sol.options.relax);
    let mut body = vec![Pose::IDENTITY; ns];
    model.fixed_state(&sol.prepared, frame, &mut body);
    let mut fixed = vec![Pose::IDENTITY; ns];
    model.segment_poses(&body, &mut fixed);
    let mut fixed_joined = vec![Pose::IDENTITY; ns];
    connect::join(cal, &fixed, &mut fixed_joined);
    // the relaxed state is not kept for every frame: relax this one again
    // (from its fixed-joint-vector pose: the same minimum within the tolerance)
    let mut state = body.clone();
    model.relax_frame(&body, &mut state, &mut model.scratch());
    let mut relaxed = vec![Pose::IDENTITY; ns];
    model.segment_poses(&state, &mut relaxed);
    Stages { fixed, fixed_joined, relaxed, joined: sol.joined_frame(frame).to_vec() }
}

/// Fills missing samples of the template's sensors from the neighbouring
/// frames: the sensor's pose relative to the nearest sensor of the skeleton
/// that is present at that frame (nearest along the tree; chains are
/// crossed) is interpolated between the nearest frames where both are
/// present (position linearly, rotation spherically) and carried by that
/// sensor's pose; with no such neighbour the world pose is interpolated.
/// The ends of the take hold the nearest valid sample.
pub fn fill_missing(take: &Take, cal: &Calibration) -> (Take, Vec<(usize, usize)>) {
    let mut out = take.clone();
    let filled = fill_missing_in_place(&mut out, cal);
    (out, filled)
}

/// [`fill_missing`] in place: every fill is computed from the samples as
/// they were before any fill, then written.
pub fn fill_missing_in_place(take: &mut Take, cal: &Calibration) -> Vec<(usize, usize)> {
    let fills = fills(take, cal);
    let mut filled = Vec::with_capacity(fills.len());
    for (f, i, world) in fills {
        let idx = take.idx(f, i);
        take.positions[idx] = world.t;
        take.rotations[idx] = crate::maths::Mat3::from_quat(world.r);
        filled.push((f, i));
    }
    filled.sort_unstable();
    filled
}

fn fills(take: &Take, cal: &Calibration) -> Vec<(usize, usize, Pose)> {
    let t = &cal.template;
    let ns = cal.segments.len();
    let pose = |f: usize, i: usize| Pose::new(crate::maths::quat_from_mat(&take.rotation(f, i)), take.position(f, i));
    let missing = take.missing_per_sensor();
    // each segment's fills, the segments in parallel, in segment order
    let of_segment = |s: usize| -> Vec<(usize, usize, Pose)> {
        let mut out = Vec::new();
        let Some(i) = cal.segments[s].sensor else { return out };
        if missing[i] == 0 {
            return out;
        }
        // the other sensors, nearest first along the tree
        let mut order = Vec::new();
        let mut seen = vec![false; ns];
        let mut queue = std::collections::VecDeque::from([s]);
        seen[s] = true;
        while let Some(x) = queue.pop_front() {
            if x != s {
                if let Some(k) = cal.segments[x].sensor {
                    order.push(k);
                }
            }
            let seg = &t.segments[x];
            for y in seg.parent.into_iter().chain(seg.children.iter().copied()) {
                if !seen[y] {
                    seen[y] = true;
                    queue.push_back(y);
                }
            }
        }
        for f in 0..take.frames {
            if take.is_valid(f, i) {
                continue;
            }
            let reference = order.iter().copied().find(|&k| take.is_valid(f, k));
            let both = |g: usize| take.is_valid(g, i) && reference.is_none_or(|k| take.is_valid(g, k));
            let a = (0..f).rev().find(|&g| both(g));
            let b = (f + 1..take.frames).find(|&g| both(g));
            let rel = |g: usize| match reference {
                Some(k) => pose(g, k).inverse().mul(&pose(g, i)),
                None => pose(g, i),
            };
            let r = match (a, b) {
                (Some(a), Some(b)) => {
                    let (ra, rb) = (rel(a), rel(b));
                    let w = (f - a) as f64 / (b - a) as f64;
                    Pose::new(ra.r.slerp(rb.r, w).normalize(), ra.t.lerp(rb.t, w))
                }
                (Some(a), None) => rel(a),
                (None, Some(b)) => rel(b),
                (None, None) => continue,
            };
            let world = match reference {
                Some(k) => pose(f, k).mul(&r),
                None => r,
            };
            out.push((f, i, world));
        }
        out
    };
    (0..ns).into_par_iter().map(of_segment).collect::<Vec<_>>().concat()
}

/// `{sensor: [frame, ...]}` (or `[[first, last], ...]` runs when `runs`).
fn frames_by_sensor(cal: &Calibration, samples: &[(usize, usize)], runs: bool) -> Value {
    let mut m = Map::new();
    for seg in &cal.segments {
        let Some(i) = seg.sensor else { continue };
        let label = cal.template.segments.iter().find_map(|s| (s.name == seg.name).then(|| s.sensor.clone())).flatten();
        let frames: Vec<usize> = samples.iter().filter(|s| s.1 == i).map(|s| s.0).collect();
        if frames.is_empty() {
            continue;
        }
        let v = if runs {
            let mut r: Vec<[usize; 2]> = Vec::new();
            for f in frames {
                match r.last_mut() {
                    Some(last) if last[1] + 1 == f => last[1] = f,
                    _ => r.push([f, f]),
                }
            }
            json!(r)
        } else {
            json!(frames)
        };
        m.insert(label.unwrap_or_else(|| seg.name.clone()), v);
    }
    Value::Object(m)
}

fn v3(v: Vec3) -> Value {
    json!([round(v.x, 9), round(v.y, 9), round(v.z, 9)])
}

fn q4(q: Quat) -> Value {
    json!([round(q.w, 9), round(q.x, 9), round(q.y, 9), round(q.z, 9)])
}

/// `calibration.json` (formats.md) of a solved take; its `model` section makes
/// it usable as a subject file too.
pub fn calibration_json(sol: &Solution) -> Value {
    let mut v = to_json(&sol.calibration, Some(sol));
    v.as_object_mut().expect("object").insert("model".into(), crate::subject::file::model_json(&sol.calibration));
    v
}

/// The subject file of `calibrate` (step 1 only): the same layout without the
/// relaxation's figures, plus the `model` that `solve --subject` reads.
pub fn subject_json(cal: &Calibration) -> Value {
    let mut v = to_json(cal, None);
    let o = v.as_object_mut().expect("object");
    o.insert("format".into(), json!(crate::subject::file::FORMAT));
    o.insert("model".into(), crate::subject::file::model_json(cal));
    v
}

fn to_json(cal: &Calibration, sol: Option<&Solution>) -> Value {
    let t = &cal.template;
    let mut segments = Map::new();
    for (s, seg) in cal.segments.iter().enumerate() {
        segments.insert(
            seg.name.clone(),
            json!({
                "sensor": t.segments[s].sensor,
                "parent": t.segments[s].parent.map(|p| t.segments[p].name.clone()),
                "length": round(seg.length, 9),
                "rest_rotation_wxyz": q4(seg.rest),
            }),
        );
    }
    let mut joints = Map::new();
    for j in cal.joint_list() {
        let mut o = Map::new();
        o.insert("parent_segment".into(), json!(t.segments[j.parent].name));
        o.insert("child_segment".into(), json!(t.segments[j.child].name));
        o.insert("in_parent_sensor".into(), v3(j.in_parent));
        o.insert("in_child_sensor".into(), v3(j.in_child));
        o.insert("kind".into(), json!(j.kind.name()));
        o.insert("axis".into(), j.axis.map_or(Value::Null, |(a, _)| v3(a)));
        o.insert("axis_in_child_sensor".into(), j.axis.map_or(Value::Null, |(_, a)| v3(a)));
        o.insert("placement".into(), json!(j.placement));
        o.insert("advice".into(), json!(j.advice));
        o.insert("rom_deg".into(), j.fit.as_ref().map_or(Value::Null, |f| json!(round(f.rom_deg, 3))));
        o.insert("rms_gap_ls".into(), j.rms_gap_ls.map_or(Value::Null, |g| json!(round(g, 9))));
        o.insert(
            "rms_gap_relaxed".into(),
            sol.and_then(|s| s.report.rms_gap_relaxed[j.child]).map_or(Value::Null, |g| json!(round(g, 9))),
        );
        if let Some(f) = &j.fit {
            o.insert("frames_used".into(), json!(f.frames_used));
            o.insert("singular_values".into(), json!(f.singular_values.map(|x| round(x, 6))));
            o.insert("angles_deg".into(), json!(f.angles_deg.map(|x| round(x, 4))));
            o.insert("noise_deg".into(), json!(round(f.noise_deg, 4)));
            o.insert("threshold_deg".into(), json!(round(f.threshold_deg, 4)));
        }
        joints.insert(j.name.clone(), Value::Object(o));
    }
    let chains: Vec<Value> = t
        .chains
        .iter()
        .zip(&cal.chain_bone_lengths)
        .map(|(c, l)| json!({"segments": c.segments.iter().map(|&s| t.segments[s].name.clone()).collect::<Vec<_>>(), "bone_length": round(*l, 9)}))
        .collect();
    let ends = |e: &EndErrors| -> Value {
        let mut m = Map::new();
        for &(s, mean, max) in &e.per_end {
            m.insert(cal.segments[s].name.clone(), json!({"mean": round(mean, 9), "max": round(max, 9)}));
        }
        m.insert("mean".into(), json!(round(e.mean(), 9)));
        Value::Object(m)
    };
    let mut out = json!({
        "format": "bodycal-calibration/1",
        "units": "m",
        "frames": cal.frames,
        "fps": round(cal.fps, 9),
        "template": t.name,
        "reference_frame": cal.reference_frame,
        "prior_scale": round(cal.prior_scale, 6),
        "segments": segments,
        "joints": joints,
        "chains": chains,
        "warnings": cal.warnings,
    });
    out.as_object_mut().expect("object").insert("outliers".into(), frames_by_sensor(cal, &cal.outliers, false));
    if let Some(sol) = sol {
        let r = &sol.options.relax;
        let rep = &sol.report;
        let o = out.as_object_mut().expect("object");
        o.insert(
            "relaxation".into(),
            json!({
                "spring": r.spring, "anchor": r.anchor, "tension": r.tension,
                "twist_offset": r.twist_offset, "density": r.density, "box_size": r.box_size,
                "dt": round(sol.model_dt, 9), "steps": r.steps, "tolerance": r.tolerance,
                "warm_start": r.warm_start, "chunk": r.chunk,
                "steps_mean": round(rep.steps_mean, 3), "steps_max": rep.steps_max,
                "chain_steps_mean": round(rep.chain_steps_mean, 3), "chain_steps_max": rep.chain_steps_max,
                "energy_mean": round(rep.energy_mean, 12),
                "chain_gap_max": round(rep.chain_gap_max, 9),
            }),
        );
        o.insert(
            "end_errors".into(),
            json!({
                "joined_without_relaxation": ends(&rep.ends_unrelaxed),
                "relaxed_and_joined": ends(&rep.ends_relaxed),
            }),
        );
        o.insert("filled_samples".into(), json!(rep.filled.len()));
        o.insert("filled".into(), frames_by_sensor(cal, &rep.filled, true));
    }
    out
}

/// Writes every output of `solve` into `dir` (created if needed): the BVH,
/// `calibration.json`, the character and the report. Each file is written
/// atomically.
pub fn write_outputs(sol: &Solution, dir: &Path) -> Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir).map_err(|e| crate::Error::io(dir, e))?;
    let bvh_path = dir.join("motion.bvh");
    let glb = dir.join("character.glb");
    let json_path = dir.join("calibration.json");
    let html = dir.join("report.html");
    // the BVH beside the other three (they do not depend on it)
    let (bvh, rest) = rayon::join(
        || bvh::write(&sol.calibration, &sol.joined, sol.fps, sol.options.bvh_units, &bvh_path),
        || -> Result<(bool, bool)> {
            // the character first: its size ratios go into calibration.json
            let character = crate::export::character::write_with_report(sol, &sol.options.character, &glb)?;
            let mut json = calibration_json(sol);
            if let Some(rep) = &character {
                json.as_object_mut().expect("object").insert("character".into(), rep.to_json());
            }
            let text = serde_json::to_string_pretty(&json).map_err(|e| crate::Error::Internal(e.to_string()))?;
            crate::io::fs::write_atomic(&json_path, text.as_bytes())?;
            Ok((character.is_some(), crate::export::report::write(sol, &sol.options.report, &html)?))
        },
    );
    bvh?;
    let (has_character, has_report) = rest?;
    let mut written = vec![bvh_path, json_path];
    if has_character {
        written.push(glb);
    }
    if has_report {
        written.push(html);
    }
    Ok(written)
}
