//! Calibrate once, solve many takes: the subject file (docs/formats.md,
//! "The subject file").
//!
//! `calibrate` writes `SUBJECT.json`: the fields of `calibration.json` plus a
//! `model` section holding everything needed to solve later takes of the
//! same person (template, segment geometry, joint vectors, chains, rest pose,
//! soft-tissue models) at full precision, keyed by segment names and sensor
//! labels. Reading it needs no take: the [`Subject`] it gives is bound to a
//! take like any other ([`crate::subject::bind`]).

use crate::error::{Error, Result};
use crate::maths::{Quat, Vec3};
use crate::options::Choice;
use crate::subject::report::{BoneReport, CalibrationReport, FitStats, JointReport, LengthFrom};
use crate::subject::soft_tissue::{SensorModel, SoftTissue, M};
use crate::subject::template::Template;
use crate::subject::{JointCal, JointKind, Rule, SegmentCal, Subject};
use serde_json::{json, Value};
use std::path::Path;

pub const FORMAT: &str = "bodycal-subject/1";

fn v(x: Vec3) -> Value {
    json!([x.x, x.y, x.z])
}
fn q(x: Quat) -> Value {
    json!([x.w, x.x, x.y, x.z])
}

/// The `model` section of a subject file (full precision).
pub fn model_json(cal: &Subject, report: &CalibrationReport) -> Value {
    let t = &cal.template;
    let name = |s: usize| t.segments[s].name.clone();
    let labels = cal.sensors();
    let label = |i: usize| -> String { labels.get(i).map_or_else(String::new, |l| l.to_string()) };
    let segments: Vec<Value> = cal
        .segments
        .iter()
        .enumerate()
        .map(|(k, s)| {
            let b = report.bone(k);
            json!({
                "name": s.name,
                "proximal": v(s.proximal),
                "distal": s.distal.iter().map(|(c, p)| json!([name(*c), v(*p)])).collect::<Vec<_>>(),
                "end": s.end.map(v),
                "primary": s.primary.map(name),
                "length": s.length,
                "length_from": b.map(|b| b.from.name()),
                "length_interval95": b.and_then(|b| b.interval95).map(|(lo, hi)| json!([lo, hi])),
                "rest": q(s.rest),
            })
        })
        .collect();
    let joints: Vec<Value> = cal
        .joint_list()
        .map(|j| {
            let r = report.joint(j.child);
            json!({
                "name": j.name, "parent": name(j.parent), "child": name(j.child), "kind": j.kind.name(),
                "placement": j.placement, "rule": j.rule.name(), "in_parent": v(j.in_parent), "in_child": v(j.in_child),
                "axis": j.axis.map(|(a, b)| json!([v(a), v(b)])),
                "fit": r.fit.as_ref().map(|f| json!({
                    "frames_used": f.frames_used, "singular_values": f.singular_values, "angles_deg": f.angles_deg,
                    "rom_deg": f.rom_deg, "noise_deg": f.noise_deg, "threshold_deg": f.threshold_deg})),
                "rms_gap_ls": r.rms_gap_ls, "advice": r.advice, "centre_spread": r.centre_spread,
                "centre_radius95": r.centre_radius95,
            })
        })
        .collect();
    let sta: Vec<Value> = cal
        .soft_tissue
        .sensors
        .iter()
        .map(|m| {
            // the sensor across the driving joint: its parent's (proximal) or child's (distal)
            let across = if m.distal { "child_sensor" } else { "parent_sensor" };
            json!({"segment": name(m.segment), "sensor": label(m.sensor), across: label(m.across),
                "mean": q(m.mean), "feature_mean": m.feature_mean, "b": m.b.iter().map(|b| v(*b)).collect::<Vec<_>>(), "rms": m.rms})
        })
        .collect();
    json!({
        "template_toml": t.source,
        "segments": segments,
        "joints": joints,
        "chain_bone_lengths": cal.chain_bone_lengths,
        "reference_frame": report.reference_frame,
        "prior_scale": cal.prior_scale,
        "up": v(cal.up),
        "soft_tissue": {"sensors": sta, "rms_gap_before": cal.soft_tissue.rms_gap_before, "rms_gap_after": cal.soft_tissue.rms_gap_after},
    })
}

struct Reader<'a> {
    place: &'a str,
}

impl Reader<'_> {
    fn err(&self, what: &str) -> Error {
        Error::InvalidInput(format!("{}: not a bodycal subject file ({what})", self.place))
    }
    fn get<'v>(&self, o: &'v Value, k: &str) -> Result<&'v Value> {
        o.get(k).ok_or_else(|| self.err(&format!("missing {k:?}")))
    }
    fn f(&self, o: &Value, k: &str) -> Result<f64> {
        self.get(o, k)?.as_f64().ok_or_else(|| self.err(&format!("{k:?} is not a number")))
    }
    fn s(&self, o: &Value, k: &str) -> Result<String> {
        Ok(self.get(o, k)?.as_str().ok_or_else(|| self.err(&format!("{k:?} is not a string")))?.to_string())
    }
    fn nums<const N: usize>(&self, x: &Value) -> Result<[f64; N]> {
        let a = x.as_array().filter(|a| a.len() == N).ok_or_else(|| self.err(&format!("expected {N} numbers")))?;
        let mut out = [0.0; N];
        for (o, x) in out.iter_mut().zip(a) {
            *o = x.as_f64().ok_or_else(|| self.err("expected numbers"))?;
        }
        Ok(out)
    }
    /// An optional length `k` of `o` (m, finite, at least 0): absent or
    /// null in files written before it, read as `None`.
    fn length(&self, o: &Value, k: &str) -> Result<Option<f64>> {
        match o.get(k) {
            None | Some(Value::Null) => Ok(None),
            Some(x) => Ok(Some(
                x.as_f64()
                    .filter(|x| x.is_finite() && *x >= 0.0)
                    .ok_or_else(|| self.err(&format!("{k:?} is not a length")))?,
            )),
        }
    }
    /// A segment's stated length interval and where its length came from
    /// (absent or null in files written before them).
    fn bone(&self, sv: &Value) -> Result<Option<BoneReport>> {
        let from = match sv.get("length_from") {
            None | Some(Value::Null) => return Ok(None),
            Some(f) => f.as_str().and_then(LengthFrom::parse).ok_or_else(|| {
                self.err(&format!("\"length_from\" {f} is not one of data, rule, prior, end_site, root"))
            })?,
        };
        let interval95 = match sv.get("length_interval95") {
            None | Some(Value::Null) => None,
            Some(x) => {
                let [lo, hi] = self.nums::<2>(x)?;
                if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                    return Err(self.err("\"length_interval95\" is not an interval [lo, hi]"));
                }
                Some((lo, hi))
            }
        };
        Ok(Some(BoneReport { from, interval95, terms: None }))
    }
    fn v3(&self, x: &Value) -> Result<Vec3> {
        Ok(Vec3::from(self.nums::<3>(x)?))
    }
    /// A unit quaternion `(w, x, y, z)`: kept bit for bit when it is one
    /// (the file's own, so that a subject read back is the subject written),
    /// normalised when near one, refused otherwise.
    fn quat(&self, x: &Value) -> Result<Quat> {
        let [w, a, b, c] = self.nums::<4>(x)?;
        let q = Quat::from_xyzw(a, b, c, w);
        let n = q.length();
        if !(n.is_finite() && (n - 1.0).abs() < 1e-3) {
            return Err(self.err(&format!("quaternion {x} is not a rotation (norm {n})")));
        }
        Ok(if (n - 1.0).abs() <= 4.0 * f64::EPSILON { q } else { q.normalize() })
    }
}

/// Reads a subject file (or a `calibration.json` of `solve`): the subject
/// and the figures of the take it was calibrated on.
pub fn read(path: &Path) -> Result<(Subject, CalibrationReport)> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let place = path.display().to_string();
    let doc: Value =
        serde_json::from_str(&text).map_err(|e| Error::InvalidInput(format!("{place}:{}: {e}", e.line())))?;
    from_json(&doc, &place)
}

/// [`read`] from the parsed document; `place` names it in messages.
pub fn from_json(doc: &Value, place: &str) -> Result<(Subject, CalibrationReport)> {
    let r = Reader { place };
    let m = r.get(doc, "model")?;
    let template = Template::from_toml_str(&r.s(m, "template_toml")?, &format!("{place} (template)"))?;
    let seg_index = |n: &str| template.segment_index(n).ok_or_else(|| r.err(&format!("unknown segment {n:?}")));
    let labels = template.sensors();
    let col = |label: &str| {
        labels.iter().position(|l| *l == label).ok_or_else(|| r.err(&format!("sensor {label:?} not in its template")))
    };
    let segs_v = r.get(m, "segments")?.as_array().ok_or_else(|| r.err("segments"))?;
    if segs_v.len() != template.segments.len() {
        return Err(r.err("segment count differs from its template"));
    }
    let mut segments = Vec::new();
    let mut bones = Vec::new();
    for (s, sv) in segs_v.iter().enumerate() {
        bones.push(r.bone(sv)?);
        let mut distal = Vec::new();
        for d in r.get(sv, "distal")?.as_array().ok_or_else(|| r.err("distal"))? {
            let a = d.as_array().filter(|a| a.len() == 2).ok_or_else(|| r.err("distal"))?;
            distal.push((seg_index(a[0].as_str().ok_or_else(|| r.err("distal"))?)?, r.v3(&a[1])?));
        }
        let end = r.get(sv, "end")?;
        let primary = r.get(sv, "primary")?;
        segments.push(SegmentCal {
            name: r.s(sv, "name")?,
            sensor: template.segments[s].sensor.as_deref().map(col).transpose()?,
            proximal: r.v3(r.get(sv, "proximal")?)?,
            distal,
            end: if end.is_null() { None } else { Some(r.v3(end)?) },
            primary: if primary.is_null() {
                None
            } else {
                Some(seg_index(primary.as_str().ok_or_else(|| r.err("primary"))?)?)
            },
            length: r.f(sv, "length")?,
            rest: r.quat(r.get(sv, "rest")?)?,
        });
    }
    let mut joints: Vec<Option<JointCal>> = vec![None; template.segments.len()];
    let mut reports: Vec<Option<JointReport>> = vec![None; template.segments.len()];
    for jv in r.get(m, "joints")?.as_array().ok_or_else(|| r.err("joints"))? {
        let child = seg_index(&r.s(jv, "child")?)?;
        let kind = r.s(jv, "kind")?;
        let kind = JointKind::parse(&kind).ok_or_else(|| r.err(&format!("joint kind {kind:?}")))?;
        let axis = r.get(jv, "axis")?;
        let axis = if axis.is_null() {
            None
        } else {
            let a = axis.as_array().filter(|a| a.len() == 2).ok_or_else(|| r.err("axis"))?;
            Some((r.v3(&a[0])?, r.v3(&a[1])?))
        };
        let fit = r.get(jv, "fit")?;
        let fit = if fit.is_null() {
            None
        } else {
            Some(FitStats {
                frames_used: r.f(fit, "frames_used")? as usize,
                singular_values: r.nums::<6>(r.get(fit, "singular_values")?)?,
                angles_deg: r.nums::<6>(r.get(fit, "angles_deg")?)?,
                rom_deg: r.f(fit, "rom_deg")?,
                noise_deg: r.f(fit, "noise_deg")?,
                threshold_deg: r.f(fit, "threshold_deg")?,
            })
        };
        let (parent, placement) = (seg_index(&r.s(jv, "parent")?)?, r.s(jv, "placement")?);
        // (files written before the rule was: read from the placement's words)
        let rule = match jv.get("rule") {
            None | Some(Value::Null) => Rule::of_placement(&placement, &template.segments[parent].joint),
            Some(x) => x.as_str().and_then(|s| s.parse::<Rule>().ok()).ok_or_else(|| {
                let names: Vec<&str> = Rule::all().iter().map(|c| c.1).collect();
                r.err(&format!("\"rule\" {x} is not one of {}", names.join(", ")))
            })?,
        };
        joints[child] = Some(JointCal {
            rule_half95: None,
            carried_share: 1.0,
            name: r.s(jv, "name")?,
            parent,
            child,
            kind,
            placement,
            rule,
            in_parent: r.v3(r.get(jv, "in_parent")?)?,
            in_child: r.v3(r.get(jv, "in_child")?)?,
            axis,
        });
        reports[child] = Some(JointReport {
            fit,
            rms_gap_ls: r.get(jv, "rms_gap_ls")?.as_f64(),
            advice: r.get(jv, "advice")?.as_str().map(String::from),
            // (subject files written before the verdict have none)
            // (subject files written before the verdict have no spread,
            // those before the stated intervals no radius)
            centre_spread: r.length(jv, "centre_spread")?,
            centre_radius95: r.length(jv, "centre_radius95")?,
            centre_terms: None,
        });
    }
    if (1..template.segments.len()).any(|s| joints[s].is_none()) {
        return Err(r.err("a joint of the template is missing"));
    }
    let chain_bone_lengths: Vec<f64> = r
        .get(m, "chain_bone_lengths")?
        .as_array()
        .ok_or_else(|| r.err("chain_bone_lengths"))?
        .iter()
        .map(|x| x.as_f64().ok_or_else(|| r.err("chain_bone_lengths")))
        .collect::<Result<_>>()?;
    let st = r.get(m, "soft_tissue")?;
    let mut sensors = Vec::new();
    for sv in r.get(st, "sensors")?.as_array().ok_or_else(|| r.err("soft_tissue"))? {
        let bv = r.get(sv, "b")?.as_array().filter(|a| a.len() == M).ok_or_else(|| r.err("soft_tissue b"))?;
        let mut b = [Vec3::ZERO; M];
        for (o, x) in b.iter_mut().zip(bv) {
            *o = r.v3(x)?;
        }
        let distal = sv.get("child_sensor").is_some();
        sensors.push(SensorModel {
            segment: seg_index(&r.s(sv, "segment")?)?,
            sensor: col(&r.s(sv, "sensor")?)?,
            across: col(&r.s(sv, if distal { "child_sensor" } else { "parent_sensor" })?)?,
            distal,
            mean: r.quat(r.get(sv, "mean")?)?,
            feature_mean: r.nums::<M>(r.get(sv, "feature_mean")?)?,
            b,
            rms: r.f(sv, "rms")?,
        });
    }
    let subject = Subject {
        template,
        segments,
        joints,
        chain_bone_lengths,
        prior_scale: r.f(m, "prior_scale")?,
        up: r.v3(r.get(m, "up")?)?,
        soft_tissue: SoftTissue {
            sensors,
            rms_gap_before: r.f(st, "rms_gap_before")?,
            rms_gap_after: r.f(st, "rms_gap_after")?,
        },
    };
    let report = CalibrationReport {
        frames: doc.get("frames").and_then(Value::as_u64).unwrap_or(0) as usize,
        fps: doc.get("fps").and_then(Value::as_f64).unwrap_or(0.0),
        reference_frame: r.f(m, "reference_frame")? as usize,
        joints: reports,
        bones,
        outliers: Vec::new(),
        warnings: Vec::new(),
        offsets: None,
    };
    subject.check(place)?;
    Ok((subject, report))
}
