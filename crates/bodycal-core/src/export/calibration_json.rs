//! `calibration.json` of a solve and the subject file of `calibrate`
//! (docs/formats.md, "calibration.json" and "The subject file").

use crate::calibrate::verdict::Verdict;
use crate::calibrate::Calibration;
use crate::error::{spell, Caller, Error, Result, Warning};
use crate::export::{Context, ExportOptions, Exporter, Needs};
use crate::maths::{round, Quat, Vec3};
use crate::options::Choice;
use crate::solve::{EndErrors, Solution};
use crate::subject::report::CalibrationReport;
use crate::subject::Subject;
use serde_json::{json, Map, Value};
use std::path::Path;

/// `DIR/calibration.json`: the calibration, the relaxation's figures, and the
/// character's size ratios when a character is written.
pub struct CalibrationJson;

impl Exporter for CalibrationJson {
    fn name(&self) -> &'static str {
        "calibration"
    }
    fn description(&self) -> &'static str {
        "calibration.json: bones, joint vectors and kinds, gaps, warnings; usable as a subject file"
    }
    fn default_on(&self) -> bool {
        true
    }
    fn files(&self, _: &ExportOptions) -> Vec<&'static str> {
        vec!["calibration.json"]
    }
    fn needs(&self) -> Needs {
        Needs { character: true, figures: false }
    }
    fn write(&self, ctx: &Context, dir: &Path) -> Result<()> {
        let mut json = calibration_json(ctx.sol);
        if let Some(c) = ctx.character() {
            json.as_object_mut().expect("object").insert("character".into(), c.report.to_json());
        }
        let text = serde_json::to_string_pretty(&json).map_err(|e| Error::Internal(e.to_string()))?;
        crate::io::fs::write_atomic(&dir.join("calibration.json"), text.as_bytes())
    }
}

/// `{sensor: [frame, ...]}` (or `[[first, last], ...]` runs when `runs`).
fn frames_by_sensor(cal: &Subject, samples: &[(usize, usize)], runs: bool) -> Value {
    let mut m = Map::new();
    for seg in &cal.segments {
        let Some(i) = seg.sensor else { continue };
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
        m.insert(sensor_label(cal, seg), v);
    }
    Value::Object(m)
}

/// The label of `seg`'s sensor as the template names it (the segment's
/// name if the template has none).
fn sensor_label(cal: &Subject, seg: &crate::subject::SegmentCal) -> String {
    let label = cal.template.segments.iter().find_map(|s| (s.name == seg.name).then(|| s.sensor.clone())).flatten();
    label.unwrap_or_else(|| seg.name.clone())
}

fn v3(v: Vec3) -> Value {
    json!([round(v.x, 9), round(v.y, 9), round(v.z, 9)])
}

fn q4(q: Quat) -> Value {
    json!([round(q.w, 9), round(q.x, 9), round(q.y, 9), round(q.z, 9)])
}

/// `calibration.json` (docs/formats.md) of a solved take; its `model`
/// section makes it usable as a subject file too.
pub fn calibration_json(sol: &Solution) -> Value {
    let take = TakeFigures { frames: sol.frames, fps: sol.fps, outliers: &sol.outliers, warnings: &sol.warnings };
    let mut v = to_json(&sol.subject, &sol.calibration, &take, Some(sol), &sol.verdict);
    v.as_object_mut()
        .expect("object")
        .insert("model".into(), crate::subject::file::model_json(&sol.subject, &sol.calibration));
    v
}

/// The subject file's text (pretty JSON), its numbers checked first
/// ([`crate::subject::Subject::check_finite`]).
pub fn subject_text(cal: &Calibration) -> Result<String> {
    cal.subject.check_finite()?;
    serde_json::to_string_pretty(&subject_json(cal)).map_err(|e| Error::Internal(e.to_string()))
}

/// The subject file of `calibrate` (step 1 only): the same layout without the
/// relaxation's figures, plus the `model` that `solve --subject` reads.
pub fn subject_json(cal: &Calibration) -> Value {
    let r = &cal.report;
    let take = TakeFigures { frames: r.frames, fps: r.fps, outliers: &r.outliers, warnings: &r.warnings };
    let mut v = to_json(&cal.subject, r, &take, None, &cal.verdict());
    let o = v.as_object_mut().expect("object");
    o.insert("format".into(), json!(crate::subject::file::FORMAT));
    o.insert("model".into(), crate::subject::file::model_json(&cal.subject, r));
    v
}

/// What the JSON says about the take it describes.
struct TakeFigures<'a> {
    frames: usize,
    fps: f64,
    outliers: &'a [(usize, usize)],
    warnings: &'a [Warning],
}

fn to_json(
    cal: &Subject,
    report: &CalibrationReport,
    take: &TakeFigures,
    sol: Option<&Solution>,
    verdict: &Verdict,
) -> Value {
    let t = &cal.template;
    let with_subject = verdict.with_subject;
    let mut segments = Map::new();
    for (s, seg) in cal.segments.iter().enumerate() {
        let b = report.bone(s);
        segments.insert(
            seg.name.clone(),
            json!({
                "sensor": t.segments[s].sensor,
                "parent": t.segments[s].parent.map(|p| t.segments[p].name.clone()),
                "length": round(seg.length, 9),
                "length_from": b.map(|b| b.from.name()),
                "length_interval95": b.and_then(|b| b.interval95).map(|(lo, hi)| json!([round(lo, 9), round(hi, 9)])),
                "rest_rotation_wxyz": q4(seg.rest),
            }),
        );
    }
    let mut joints = Map::new();
    for j in cal.joint_list() {
        let r = report.joint(j.child);
        let mut o = Map::new();
        o.insert("parent_segment".into(), json!(t.segments[j.parent].name));
        o.insert("child_segment".into(), json!(t.segments[j.child].name));
        o.insert("in_parent_sensor".into(), v3(j.in_parent));
        o.insert("in_child_sensor".into(), v3(j.in_child));
        o.insert("kind".into(), json!(j.kind.name()));
        o.insert("axis".into(), j.axis.map_or(Value::Null, |(a, _)| v3(a)));
        o.insert("axis_in_child_sensor".into(), j.axis.map_or(Value::Null, |(_, a)| v3(a)));
        o.insert("placement".into(), json!(j.placement));
        o.insert("rule".into(), json!(j.rule.name()));
        o.insert("advice".into(), json!(r.advice));
        o.insert("rom_deg".into(), r.fit.as_ref().map_or(Value::Null, |f| json!(round(f.rom_deg, 3))));
        // this take's gap (a solve's take; the subject file's calibration take)
        let gap = sol.map_or(r.rms_gap_ls, |s| s.rms_gap_ls[j.child]);
        o.insert("rms_gap_ls".into(), gap.map_or(Value::Null, |g| json!(round(g, 9))));
        if with_subject {
            // the subject's calibration take's gap, and this take's over it
            o.insert("subject_rms_gap_ls".into(), r.rms_gap_ls.map_or(Value::Null, |g| json!(round(g, 9))));
            let ratio = match (gap, r.rms_gap_ls) {
                (Some(g), Some(c)) if c > 0.0 => json!(round(g / c, 6)),
                _ => Value::Null,
            };
            o.insert("gap_ratio".into(), ratio);
        }
        o.insert(
            "rms_gap_relaxed".into(),
            sol.and_then(|s| s.report.rms_gap_relaxed[j.child]).map_or(Value::Null, |g| json!(round(g, 9))),
        );
        if let Some(f) = &r.fit {
            o.insert("frames_used".into(), json!(f.frames_used));
            o.insert("singular_values".into(), json!(f.singular_values.map(|x| round(x, 6))));
            o.insert("angles_deg".into(), json!(f.angles_deg.map(|x| round(x, 4))));
            o.insert("noise_deg".into(), json!(round(f.noise_deg, 4)));
            o.insert("threshold_deg".into(), json!(round(f.threshold_deg, 4)));
        }
        o.insert("centre_spread".into(), r.centre_spread.map_or(Value::Null, |x| json!(round(x, 9))));
        o.insert("centre_radius95".into(), r.centre_radius95.map_or(Value::Null, |x| json!(round(x, 9))));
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
        "frames": take.frames,
        "fps": round(take.fps, 9),
        "template": t.name,
        "reference_frame": report.reference_frame,
        "prior_scale": round(cal.prior_scale, 6),
        "segments": segments,
        "joints": joints,
        "chains": chains,
        "warnings": take.warnings.iter().map(|w| spell(&w.message, Caller::Cli)).collect::<Vec<_>>(),
        "warning_details": take.warnings.iter().map(|w| json!({
            "kind": w.kind.name(), "joint": w.joint, "sensor": w.sensor,
        })).collect::<Vec<_>>(),
    });
    let o = out.as_object_mut().expect("object");
    o.insert("outliers".into(), frames_by_sensor(cal, take.outliers, false));
    o.insert("verdict".into(), verdict_json(verdict));
    if let Some(off) = report.offsets.as_ref().filter(|_| !with_subject) {
        // the slow offsets step 1 took out of this take's positions
        let rms = off.rms();
        let mut m = Map::new();
        for seg in &cal.segments {
            let Some(i) = seg.sensor else { continue };
            m.insert(sensor_label(cal, seg), json!(round(rms[i], 9)));
        }
        o.insert(
            "offsets".into(),
            json!({ "knot_interval_s": round(off.knot_frames / report.fps, 6), "rms": Value::Object(m) }),
        );
    }
    if with_subject {
        o.insert(
            "subject_calibration".into(),
            json!({
                "frames": report.frames, "fps": round(report.fps, 9),
                "figures": "each joint's rom_deg, frames_used, singular_values, angles_deg, noise_deg, threshold_deg, advice, centre_spread, centre_radius95 and subject_rms_gap_ls, and each segment's length_interval95, are the subject's calibration take's; rms_gap_ls and gap_ratio are this take's",
            }),
        );
    }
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

/// The `verdict` object (docs/formats.md, docs/verdict.md): the overall
/// grade and every fitted joint's grade with its reasons.
pub fn verdict_json(v: &Verdict) -> Value {
    let mut joints = Map::new();
    for j in &v.joints {
        let reasons: Vec<Value> = j
            .reasons
            .iter()
            .map(|r| {
                json!({
                    "criterion": r.criterion.name(), "grade": r.grade.name(), "value": round(r.value, 9),
                    "unit": r.criterion.unit(), "good": r.good, "poor": r.poor, "text": r.text,
                })
            })
            .collect();
        let m = |x: Option<f64>| x.map_or(Value::Null, |x| json!(round(x, 9)));
        joints.insert(
            j.joint.clone(),
            json!({"grade": j.grade.name(), "reasons": reasons, "advice": j.advice,
                "centre_radius95": m(j.centre_radius95), "length_half95": m(j.length_half95)}),
        );
    }
    let worst: Vec<&str> = v.worst(3).iter().map(|j| j.joint.as_str()).collect();
    json!({
        "overall": v.overall.name(),
        "with_subject": v.with_subject,
        "graded": v.joints.len() - v.count(crate::calibrate::verdict::Grade::NotDetermined),
        "worst": worst,
        "joints": joints,
    })
}
