//! Calibrate once, solve many takes: the subject file.
//!
//! `calibrate` writes `SUBJECT.json`: the fields of `calibration.json` plus a
//! `model` section holding everything needed to solve later takes of the
//! same person (template, segment geometry, joint vectors, chains, rest pose,
//! soft-tissue models) at full precision. `solve --subject` reads it back,
//! maps it onto the new take's sensor columns, finds that take's outliers
//! with the subject's joint vectors, and warns when the take does not fit.

use crate::calibrate::soft_tissue::{SensorModel, SoftTissue, M};
use crate::calibrate::{Calibration, FitStats, JointCal, JointKind, SegmentCal};
use crate::error::{Error, Result};
use crate::maths::{Quat, Vec3};
use crate::subject::template::Template;
use crate::take::Take;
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
pub fn model_json(cal: &Calibration) -> Value {
    let t = &cal.template;
    let name = |s: usize| t.segments[s].name.clone();
    let label = |i: usize| -> String {
        cal.segments
            .iter()
            .zip(&t.segments)
            .find(|(sc, _)| sc.sensor == Some(i))
            .and_then(|(_, ts)| ts.sensor.clone())
            .unwrap_or_default()
    };
    let segments: Vec<Value> = cal
        .segments
        .iter()
        .map(|s| {
            json!({
                "name": s.name,
                "proximal": v(s.proximal),
                "distal": s.distal.iter().map(|(c, p)| json!([name(*c), v(*p)])).collect::<Vec<_>>(),
                "end": s.end.map(v),
                "primary": s.primary.map(name),
                "length": s.length,
                "rest": q(s.rest),
            })
        })
        .collect();
    let joints: Vec<Value> = cal
        .joint_list()
        .map(|j| {
            json!({
                "name": j.name, "parent": name(j.parent), "child": name(j.child), "kind": j.kind.name(),
                "placement": j.placement, "in_parent": v(j.in_parent), "in_child": v(j.in_child),
                "axis": j.axis.map(|(a, b)| json!([v(a), v(b)])),
                "fit": j.fit.as_ref().map(|f| json!({
                    "frames_used": f.frames_used, "singular_values": f.singular_values, "angles_deg": f.angles_deg,
                    "rom_deg": f.rom_deg, "noise_deg": f.noise_deg, "threshold_deg": f.threshold_deg})),
                "rms_gap_ls": j.rms_gap_ls, "advice": j.advice,
            })
        })
        .collect();
    let sta: Vec<Value> = cal
        .soft_tissue
        .sensors
        .iter()
        .map(|m| {
            json!({"segment": name(m.segment), "sensor": label(m.sensor), "parent_sensor": label(m.parent_sensor),
                "mean": q(m.mean), "feature_mean": m.feature_mean, "b": m.b.iter().map(|b| v(*b)).collect::<Vec<_>>(), "rms": m.rms})
        })
        .collect();
    json!({
        "template_toml": t.source,
        "segments": segments,
        "joints": joints,
        "chain_bone_lengths": cal.chain_bone_lengths,
        "reference_frame": cal.reference_frame,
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
    fn v3(&self, x: &Value) -> Result<Vec3> {
        Ok(Vec3::from(self.nums::<3>(x)?))
    }
    fn quat(&self, x: &Value) -> Result<Quat> {
        let [w, a, b, c] = self.nums::<4>(x)?;
        Ok(Quat::from_xyzw(a, b, c, w).normalize())
    }
}

/// Reads a subject file (or a `calibration.json` of `solve`) and maps it
/// onto `take`: sensor columns, this take's outliers, frame count and rate.
pub fn read(path: &Path, take: &Take) -> Result<Calibration> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let place = path.display().to_string();
    let doc: Value =
        serde_json::from_str(&text).map_err(|e| Error::InvalidInput(format!("{place}:{}: {e}", e.line())))?;
    from_json(&doc, &place, take)
}

pub fn from_json(doc: &Value, place: &str, take: &Take) -> Result<Calibration> {
    let r = Reader { place };
    let m = r.get(doc, "model")?;
    let template = Template::from_toml_str(&r.s(m, "template_toml")?, &format!("{place} (template)"))?;
    take.check_sensors(&template.sensors(), &template.origin)?;
    let seg_index = |n: &str| template.segment_index(n).ok_or_else(|| r.err(&format!("unknown segment {n:?}")));
    let col = |label: &str| take.sensor_index(label).ok_or_else(|| r.err(&format!("sensor {label:?} not in the take")));
    let segs_v = r.get(m, "segments")?.as_array().ok_or_else(|| r.err("segments"))?;
    if segs_v.len() != template.segments.len() {
        return Err(r.err("segment count differs from its template"));
    }
    let mut segments = Vec::new();
    for (s, sv) in segs_v.iter().enumerate() {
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
    for jv in r.get(m, "joints")?.as_array().ok_or_else(|| r.err("joints"))? {
        let child = seg_index(&r.s(jv, "child")?)?;
        let kind = match r.s(jv, "kind")?.as_str() {
            "ball" => JointKind::Ball,
            "hinge" => JointKind::Hinge,
            "fixed" => JointKind::Fixed,
            k => return Err(r.err(&format!("joint kind {k:?}"))),
        };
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
        joints[child] = Some(JointCal {
            name: r.s(jv, "name")?,
            parent: seg_index(&r.s(jv, "parent")?)?,
            child,
            kind,
            placement: r.s(jv, "placement")?,
            in_parent: r.v3(r.get(jv, "in_parent")?)?,
            in_child: r.v3(r.get(jv, "in_child")?)?,
            axis,
            fit,
            rms_gap_ls: r.get(jv, "rms_gap_ls")?.as_f64(),
            advice: r.get(jv, "advice")?.as_str().map(String::from),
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
        sensors.push(SensorModel {
            segment: seg_index(&r.s(sv, "segment")?)?,
            sensor: col(&r.s(sv, "sensor")?)?,
            parent_sensor: col(&r.s(sv, "parent_sensor")?)?,
            mean: r.quat(r.get(sv, "mean")?)?,
            feature_mean: r.nums::<M>(r.get(sv, "feature_mean")?)?,
            b,
            rms: r.f(sv, "rms")?,
        });
    }
    let mut cal = Calibration {
        template,
        segments,
        joints,
        chain_bone_lengths,
        reference_frame: r.f(m, "reference_frame")? as usize,
        prior_scale: r.f(m, "prior_scale")?,
        up: r.v3(r.get(m, "up")?)?,
        frames: take.frames,
        fps: take.fps,
        warnings: Vec::new(),
        soft_tissue: SoftTissue {
            sensors,
            rms_gap_before: r.f(st, "rms_gap_before")?,
            rms_gap_after: r.f(st, "rms_gap_after")?,
        },
        outliers: Vec::new(),
    };
    fit_take(&mut cal, take);
    Ok(cal)
}

/// Finds the outliers of a new take with the subject's joint vectors and
/// warns about joints whose gaps are much larger than in the calibration
/// take (re-strapped sensors, another person).
fn fit_take(cal: &mut Calibration, take: &Take) {
    let (pairs, _) = cal.sensor_pairs();
    let compensated = cal.soft_tissue.compensate(take);
    let fitted: Vec<&JointCal> = cal.joint_list().filter(|j| j.fit.is_some()).collect();
    let gaps: Vec<Vec<f64>> = fitted
        .iter()
        .zip(&pairs)
        .map(|(j, &(i, k))| {
            (0..take.frames)
                .map(|f| {
                    if compensated.is_valid(f, i) && compensated.is_valid(f, k) {
                        let a = compensated.position(f, i) + compensated.rotation(f, i) * j.in_parent;
                        let b = compensated.position(f, k) + compensated.rotation(f, k) * j.in_child;
                        (a - b).length()
                    } else {
                        f64::NAN
                    }
                })
                .collect()
        })
        .collect();
    let ropts = crate::calibrate::robust::RobustOptions { c: 6.0, ..Default::default() };
    let weights: Vec<Vec<f64>> = gaps.iter().map(|g| crate::calibrate::robust::tukey(g, &ropts)).collect();
    let outliers = crate::calibrate::robust::outlier_samples(take, &pairs, &weights);
    let mut warnings = Vec::new();
    for (j, g) in fitted.iter().zip(&gaps) {
        let mut v: Vec<f64> = g.iter().copied().filter(|x| x.is_finite()).collect();
        if v.is_empty() {
            continue;
        }
        let rms = (v.iter().map(|x| x * x).sum::<f64>() / v.len() as f64).sqrt();
        let med = crate::maths::stats::quantile(&mut v, 0.5);
        let subject = j.rms_gap_ls.unwrap_or(0.0);
        if med > 2.0 * subject.max(0.005) {
            warnings.push(format!(
                "{}: the take does not fit the subject: median gap {:.1} mm (rms {:.1} mm) against {:.1} mm rms in the calibration take; were the sensors re-strapped, or is this another person?",
                j.name,
                med * 1e3,
                rms * 1e3,
                subject * 1e3
            ));
        }
    }
    cal.outliers = outliers;
    cal.warnings = warnings;
}
