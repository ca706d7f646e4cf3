//! The stated 95 % intervals (docs/formats.md, "Stated 95 % intervals"): computed once by the
//! calibration's bootstrap, the same numbers as the bootstrap's functions give, written to
//! calibration.json and the subject file and read back, said by the verdict without changing
//! its grades, and holding the simulation's truth for most bones.

mod common;

use bodycal_core::analysis::bootstrap::{
    attenuation, bone_gap_factors, bone_gap_terms, bone_gaps, bone_lengths, bone_rule, centre_radius, joint_centres,
    joint_gap_factor, length_interval, rule_spread, short_bone_factor, CENTRE_GAP_BIAS, CENTRE_GAP_FLOOR,
    OFFSET_SECONDS, PRIOR_SPREAD, SHORT_BONE_GAP_FACTOR,
};
use bodycal_core::analysis::score;
use bodycal_core::analysis::simulate::NoiseLevel;
use bodycal_core::calibrate::{calibrate_owned, verdict, CalibrateOptions, Calibration};
use bodycal_core::export::calibration_json::{calibration_json, subject_json};
use bodycal_core::solve::{self, NoProgress, SolveOptions};
use bodycal_core::subject::report::LengthFrom;
use bodycal_core::subject::template::Template;
use bodycal_core::subject::JointKind;
use bodycal_core::take::Take;
use serde_json::Value;

const CLIPS: [&str; 3] = ["131_01", "131_02", "131_03"];

fn calibrated(take: &Take) -> (Calibration, Take) {
    calibrate_owned(take.clone(), &Template::default_template(), &CalibrateOptions::default()).unwrap()
}

/// Whether bone `s` has a fixed joint at an end (its own joint or its primary child's).
fn ends_at_fixed(subject: &bodycal_core::subject::Subject, s: usize) -> bool {
    let fixed = |x: usize| subject.joints[x].as_ref().is_some_and(|j| j.kind == JointKind::Fixed);
    fixed(s) || subject.segments[s].primary.is_some_and(fixed)
}

/// calibration.json's 9-decimal rounding.
fn r9(x: f64) -> f64 {
    (x * 1e9).round() / 1e9
}

/// Every fitted joint's radius and every measured bone's interval are the bootstrap functions'
/// on the take step 2 sees, bit for bit: one computation, in the calibration.
#[test]
fn the_calibration_states_what_the_bootstrap_gives() {
    let (take, _) = common::take(&CLIPS[..1], NoiseLevel::Hard, 2);
    for frames in [take.frames, 300, 420] {
        let (cal, prepared) = calibrated(&take.slice(0, frames));
        let (subject, report) = (&cal.subject, &cal.report);
        let centres = joint_centres(subject, &prepared);
        assert_eq!(centres.len(), subject.fitted_joints().count(), "{frames} frames");
        let mut factors = Vec::new();
        for c in &centres {
            if subject.joints[c.segment].as_ref().unwrap().kind == JointKind::Fixed {
                // placed by the prior: no stated radius
                assert_eq!(report.joint(c.segment).centre_radius95, None, "{frames} frames");
                continue;
            }
            let gap = report.joint(c.segment).rms_gap_ls.unwrap_or(0.0);
            let factor = joint_gap_factor(subject, report, c.segment, &prepared);
            let radius = centre_radius(c, gap, factor, rule_spread(subject, report, c.segment).0);
            assert_eq!(report.joint(c.segment).centre_radius95, Some(radius), "{frames} frames");
            assert!(radius > 0.0);
            factors.push(factor);
        }
        // the 2.5 s take has joints that barely turned about a determined direction, whose
        // gap counts more (a sensor's offset over the take); the 8.3 s take's offsets average,
        // its well-seen joints' multiple `CENTRE_GAP_BIAS sqrt(4 s / T)`, above the floor
        let most = factors.iter().copied().fold(0.0, f64::max);
        let least = factors.iter().copied().fold(f64::INFINITY, f64::min);
        let seconds = prepared.frames as f64 / prepared.fps;
        let base = CENTRE_GAP_BIAS * (OFFSET_SECONDS / seconds).min(1.0).sqrt();
        assert!(base > CENTRE_GAP_FLOOR, "{frames} frames: {base}");
        assert!((least - base).abs() < 1e-12, "{frames} frames: {factors:?}, {base}");
        if frames == 300 {
            assert_eq!(base, CENTRE_GAP_BIAS);
            assert!(most > CENTRE_GAP_BIAS, "300 frames: {factors:?}");
        } else if frames == take.frames {
            assert!(base < 0.75 * CENTRE_GAP_BIAS, "{frames} frames: {base}");
        }
        let bones = bone_lengths(subject, &prepared);
        let att = attenuation(subject, report, &prepared);
        // hard noise shrinks eq. (6): every measured limb bone comes out longer corrected, by
        // less than a centimetre
        let limbs: Vec<f64> = ["l_thigh", "r_thigh", "l_calf", "r_calf", "l_upperarm", "r_upperarm"]
            .iter()
            .filter_map(|n| att[subject.template.segment_index(n).unwrap()])
            .collect();
        assert_eq!(limbs.len(), 6, "{frames} frames");
        assert!(limbs.iter().all(|&a| a > 0.0 && a < 0.01), "{frames} frames: {limbs:?}");
        // the 8.3 s take has the bones' one-second blocks; 300 and 420 frames (2.5, 3.5 s) have
        // their centres and bones resampled in eight blocks, widened
        assert!(!bones.is_empty(), "{frames} frames");
        for b in &bones {
            let s = b.segment;
            let stated = report.bone(s).unwrap();
            let (gaps, rule) = (bone_gaps(subject, report, s), bone_rule(subject, report, s));
            let factors = bone_gap_factors(subject, report, s, &prepared);
            let a = att[s].unwrap_or(0.0);
            let terms = bone_gap_terms(subject, report, s, &prepared);
            assert_eq!(terms, (gaps.0 * factors.0, gaps.1 * factors.1));
            // a short take's bones count their joints' gaps more (a sensor's offset biases both)
            let least = short_bone_factor(seconds);
            assert!(factors.0 >= least && factors.1 >= least, "{frames} frames: {factors:?}");
            if frames <= 420 {
                assert_eq!(least, SHORT_BONE_GAP_FACTOR);
            } else if frames == take.frames {
                // 8.3 s: falling, not yet 1
                assert!(1.0 < least && least < 0.95 * SHORT_BONE_GAP_FACTOR, "{frames} frames: {least}");
            }
            assert_eq!(stated.interval95, Some(length_interval(b, terms, rule, a)));
            assert!(matches!(stated.from, LengthFrom::Data | LengthFrom::Rule | LengthFrom::Prior));
            let t = stated.terms.as_ref().unwrap();
            assert_eq!(
                (t.std, t.lo, t.hi, t.gaps, t.gap_factors, t.rule, t.attenuation),
                (b.std, b.lo, b.hi, gaps, factors, rule, a)
            );
        }
        for (s, seg) in subject.segments.iter().enumerate() {
            let Some(b) = report.bone(s) else {
                assert!(seg.length <= 0.0, "{}", seg.name);
                continue;
            };
            let measured = bones.iter().any(|m| m.segment == s);
            match b.from {
                LengthFrom::EndSite | LengthFrom::Root => assert_eq!(b.interval95, None, "{}", seg.name),
                // a bone from the data without the bootstrap states nothing
                LengthFrom::Data | LengthFrom::Rule => assert_eq!(b.interval95.is_some(), measured, "{}", seg.name),
                LengthFrom::Prior if !measured && ends_at_fixed(subject, s) => {
                    // a fixed joint's centre is the template's prior: no interval
                    assert_eq!(b.interval95, None, "{}", seg.name);
                }
                LengthFrom::Prior if !measured => {
                    // a chain: the prior's spread about the length
                    let (lo, hi) = b.interval95.unwrap();
                    let half = 1.96 * PRIOR_SPREAD * seg.length;
                    assert!((hi - seg.length - half).abs() < 1e-12 && (seg.length - lo - half).abs() < 1e-12);
                }
                LengthFrom::Prior => assert!(b.interval95.is_some()),
                // the measurement's half-width about it
                LengthFrom::Measured => {
                    let (lo, hi) = b.interval95.unwrap();
                    let half = bodycal_core::calibrate::MEASURED_HALF95;
                    assert!((hi - seg.length - half).abs() < 1e-12 && (seg.length - lo - half).abs() < 1e-12);
                }
            }
        }
        // the CMU clavicles never move: their sternoclavicular joints are fixed, at the prior,
        // and their length states no interval
        let clavicle = subject.template.segment_index("l_clavicle").unwrap();
        assert_eq!(report.bone(clavicle).unwrap().from, LengthFrom::Prior);
        assert_eq!(report.bone(clavicle).unwrap().interval95, None);
        let thigh = subject.template.segment_index("l_thigh").unwrap();
        assert_eq!(report.bone(thigh).unwrap().from, LengthFrom::Data);
        let hand = subject.template.segment_index("l_hand").unwrap();
        assert_eq!(report.bone(hand).unwrap().from, LengthFrom::EndSite);
    }
}

fn num(v: &Value) -> Option<f64> {
    v.as_f64()
}

fn pair(v: &Value) -> Option<(f64, f64)> {
    let a = v.as_array()?;
    Some((a[0].as_f64()?, a[1].as_f64()?))
}

/// calibration.json (of a solve) and the subject file (of `calibrate`) carry the report's
/// numbers; the subject file gives them back at full precision, and the verdict says them.
#[test]
fn calibration_json_and_the_subject_file_carry_the_stated_intervals() {
    let (take, _) = common::take(&CLIPS[..1], NoiseLevel::Realistic, 1);
    let sol = solve::solve(&take, &Template::default_template(), &SolveOptions::default(), &NoProgress).unwrap();
    let (subject, report) = (&sol.subject, &sol.calibration);
    let cal = Calibration { subject: subject.clone(), report: report.clone() };
    let json = calibration_json(&sol);
    let file = subject_json(&cal);
    for doc in [&json, &file] {
        for j in subject.joint_list() {
            let r = report.joint(j.child);
            assert_eq!(num(&doc["joints"][&j.name]["centre_radius95"]), r.centre_radius95.map(r9), "{}", j.name);
            let stated = subject.joint_sensors(j).is_some() && j.kind != JointKind::Fixed;
            assert_eq!(r.centre_radius95.is_some(), stated, "{}", j.name);
        }
        for (s, seg) in subject.segments.iter().enumerate() {
            let b = report.bone(s);
            let o = &doc["segments"][&seg.name];
            assert_eq!(o["length_from"].as_str(), b.map(|b| b.from.name()), "{}", seg.name);
            let want = b.and_then(|b| b.interval95).map(|(lo, hi)| (r9(lo), r9(hi)));
            assert_eq!(pair(&o["length_interval95"]), want, "{}", seg.name);
        }
        // the verdict says both beside the spread it grades
        let knee = &doc["verdict"]["joints"]["l_knee"];
        let k = subject.template.joint_index("l_knee").unwrap();
        let calf = subject.template.segment_index("l_calf").unwrap();
        assert_eq!(num(&knee["centre_radius95"]), report.joint(k).centre_radius95.map(r9));
        let (lo, hi) = report.bone(calf).unwrap().interval95.unwrap();
        assert_eq!(num(&knee["length_half95"]), Some(r9(0.5 * (hi - lo))));
        let spread = knee["reasons"].as_array().unwrap().iter().find(|r| r["criterion"] == "centre_spread").unwrap();
        let text = spread["text"].as_str().unwrap();
        let radius = format!("centre within {:.1} mm", report.joint(k).centre_radius95.unwrap() * 1e3);
        assert!(text.contains(&radius) && text.contains("l_calf length ±"), "{text}");
    }
    // the subject file read back: the same numbers, bit for bit
    let text = bodycal_core::export::calibration_json::subject_text(&cal).unwrap();
    let dir = std::env::temp_dir().join(format!("bodycal-intervals-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("subject.json");
    std::fs::write(&path, &text).unwrap();
    let (back_subject, back) = bodycal_core::subject::file::read(&path).unwrap();
    for j in subject.joint_list() {
        assert_eq!(back.joint(j.child).centre_radius95, report.joint(j.child).centre_radius95, "{}", j.name);
        assert_eq!(back.joint(j.child).centre_spread, report.joint(j.child).centre_spread, "{}", j.name);
    }
    for s in 0..subject.segments.len() {
        let (a, b) = (back.bone(s), report.bone(s));
        assert_eq!(a.map(|a| (a.from, a.interval95)), b.map(|b| (b.from, b.interval95)), "{s}");
    }
    // and a subject solved from the file states its calibration take's numbers again
    let with = solve::solve_with_subject(&take, back_subject, back, &SolveOptions::default(), &NoProgress).unwrap();
    let w = calibration_json(&with);
    assert_eq!(w["joints"]["l_knee"]["centre_radius95"], json["joints"]["l_knee"]["centre_radius95"]);
    assert_eq!(w["segments"]["l_thigh"]["length_interval95"], json["segments"]["l_thigh"]["length_interval95"]);
    assert!(w["subject_calibration"]["figures"].as_str().unwrap().contains("length_interval95"));
    std::fs::remove_dir_all(&dir).ok();
}

/// A subject file written before the stated intervals (no `centre_radius95`, `length_from`,
/// `length_interval95` anywhere) loads with them absent, solves, and is graded as before; a
/// wrong value is an error naming the key.
#[test]
fn an_old_subject_file_without_the_intervals_loads() {
    let (take, _) = common::take(&CLIPS[..1], NoiseLevel::Realistic, 1);
    let (cal, _) = calibrated(&take);
    let mut doc = subject_json(&cal);
    let strip = |v: &mut Value, keys: &[&str]| {
        let items: Vec<&mut Value> = match v {
            Value::Array(a) => a.iter_mut().collect(),
            Value::Object(o) => o.values_mut().collect(),
            _ => Vec::new(),
        };
        for x in items {
            for k in keys {
                x.as_object_mut().unwrap().remove(*k);
            }
        }
    };
    strip(&mut doc["model"]["joints"], &["centre_radius95"]);
    strip(&mut doc["model"]["segments"], &["length_from", "length_interval95"]);
    strip(&mut doc["joints"], &["centre_radius95"]);
    strip(&mut doc["segments"], &["length_from", "length_interval95"]);
    strip(&mut doc["verdict"]["joints"], &["centre_radius95", "length_half95"]);
    let text = serde_json::to_string(&doc).unwrap();
    assert!(!text.contains("centre_radius95") && !text.contains("length_interval95") && !text.contains("length_from"));
    let (subject, report) = bodycal_core::subject::file::from_json(&doc, "old.json").unwrap();
    for j in subject.joint_list() {
        assert_eq!(report.joint(j.child).centre_radius95, None, "{}", j.name);
        assert_eq!(report.joint(j.child).centre_spread, cal.report.joint(j.child).centre_spread, "{}", j.name);
    }
    assert!((0..subject.segments.len()).all(|s| report.bone(s).is_none()));
    let old = verdict::judge(&subject, &report, None);
    let new = cal.verdict();
    let grades = |v: &verdict::Verdict| v.joints.iter().map(|j| (j.joint.clone(), j.grade)).collect::<Vec<_>>();
    assert_eq!(grades(&old), grades(&new));
    assert!(old.joints.iter().all(|j| j.centre_radius95.is_none() && j.length_half95.is_none()));
    let sol = solve::solve_with_subject(&take, subject, report, &SolveOptions::default(), &NoProgress).unwrap();
    let json = calibration_json(&sol);
    assert!(json["joints"]["l_knee"]["centre_radius95"].is_null());
    assert!(json["segments"]["l_thigh"]["length_interval95"].is_null());
    // null reads as absent; a value that is no length or interval is an error naming its key
    let mut nulls = subject_json(&cal);
    nulls["model"]["joints"][3]["centre_radius95"] = Value::Null;
    nulls["model"]["segments"][1]["length_interval95"] = Value::Null;
    let (_, r) = bodycal_core::subject::file::from_json(&nulls, "n.json").unwrap();
    let fourth = cal.subject.joint_list().nth(3).unwrap().child;
    assert!(cal.report.joint(fourth).centre_radius95.is_some());
    assert_eq!(r.joint(fourth).centre_radius95, None);
    assert_eq!(r.bone(1).unwrap().interval95, None);
    for (path, bad, key) in [
        (("joints", 3, "centre_radius95"), serde_json::json!(-0.01), "centre_radius95"),
        (("segments", 1, "length_interval95"), serde_json::json!([0.5, 0.4]), "length_interval95"),
        (("segments", 1, "length_interval95"), serde_json::json!([0.4]), "expected 2 numbers"),
        (("segments", 1, "length_from"), serde_json::json!("guess"), "length_from"),
    ] {
        let mut d = subject_json(&cal);
        d["model"][path.0][path.1][path.2] = bad;
        let e = bodycal_core::subject::file::from_json(&d, "bad.json").map(|_| ()).unwrap_err().to_string();
        assert!(e.contains("bad.json") && e.contains(key), "{e}");
    }
}

/// The verdict grades what it graded before: the stated radius and interval are said, not
/// graded (the same calibration without them gives the same grades and reasons' values).
#[test]
fn the_stated_intervals_do_not_change_the_grades() {
    for (noise, frames) in [(NoiseLevel::Realistic, 0), (NoiseLevel::Hard, 0), (NoiseLevel::Hard, 300)] {
        let (take, _) = common::take(&CLIPS[..1], noise, 3);
        let take = if frames > 0 { take.slice(0, frames) } else { take };
        let (cal, _) = calibrated(&take);
        let mut without = cal.report.clone();
        without.bones.clear();
        for r in without.joints.iter_mut().flatten() {
            r.centre_radius95 = None;
        }
        let (a, b) = (cal.verdict(), verdict::judge(&cal.subject, &without, None));
        assert_eq!(a.overall, b.overall);
        for (x, y) in a.joints.iter().zip(&b.joints) {
            assert_eq!((x.grade, &x.advice), (y.grade, &y.advice), "{}", x.joint);
            let values = |j: &verdict::JointVerdict| {
                j.reasons.iter().map(|r| (r.criterion, r.grade, r.value.to_bits())).collect::<Vec<_>>()
            };
            assert_eq!(values(x), values(y), "{}", x.joint);
        }
    }
}

/// On simulated takes with known truth, the stated intervals hold the true bone lengths for
/// most bones (three in four of the limb bones over both noise levels) and the stated radii
/// the final centres' median errors for most joints (three in four). The CMU 131 walks hold
/// 12-16 of their 16 bones (88 of 96) and 143 of 144 joints over seeds 1-6 (`bodycal-rs eval
/// --json --noise realistic,hard --seed N data/cmu/131_0[123].bvh`); this test's seed 4
/// holds 14.
#[test]
fn the_stated_intervals_hold_the_truth_for_most_bones_and_joints() {
    let (mut held, mut bones, mut within, mut joints) = (0, 0, 0, 0);
    for noise in [NoiseLevel::Realistic, NoiseLevel::Hard] {
        let (take, truth) = common::take(&CLIPS, noise, 4);
        let sol = solve::solve(&take, &Template::default_template(), &SolveOptions::default(), &NoProgress).unwrap();
        let (cal, report) = (&sol.subject, &sol.calibration);
        let (mut inside, mut n) = (Vec::new(), 0);
        for (s, seg) in cal.segments.iter().enumerate() {
            let Some((b, t)) = report.bone(s).zip(truth.bone_lengths.get(&seg.name)) else { continue };
            let (Some((lo, hi)), LengthFrom::Data) = (b.interval95, b.from) else { continue };
            n += 1;
            if lo <= *t && *t <= hi {
                inside.push(seg.name.as_str());
            }
        }
        // the eight limb bones from the data, at least
        assert!(n >= 8, "{noise:?}: {n} bones with a stated interval");
        let fin = score::score_solution(&sol, &truth);
        let (mut w, mut m) = (0, 0);
        for j in fin.joints.iter().filter(|j| j.scored) {
            let Some(r) = cal.template.joint_index(&j.name).and_then(|s| report.joint(s).centre_radius95) else {
                continue;
            };
            m += 1;
            w += usize::from(j.median <= r);
        }
        assert!(m >= 10, "{noise:?}: {m} scored joints with a radius");
        // (`cargo test --release -p bodycal-core --test intervals -- --nocapture` prints them)
        eprintln!(
            "{noise:?}: {} of {n} bones in their interval {inside:?}, {w} of {m} joints within their radius",
            inside.len()
        );
        (held, bones, within, joints) = (held + inside.len(), bones + n, within + w, joints + m);
    }
    assert!(4 * held >= 3 * bones, "{held} of {bones} bones hold the truth");
    assert!(4 * within >= 3 * joints, "{within} of {joints} joints within their radius");
}

/// A plane-rule hinge states the share of its hinge neighbour's own rule term that its centre
/// still carries: all of it at the rule's point, `1 - k` once the take moved it `k` of the way
/// to its own centre, none where its half-width already holds it (the weighted planes).
#[test]
fn a_hinge_weighed_with_the_take_keeps_its_share_of_a_hinge_neighbours_term() {
    use bodycal_core::subject::Rule;
    let (take, _) = common::take(&CLIPS[..1], NoiseLevel::Realistic, 1);
    let (cal, _) = calibrated(&take);
    let (mut subject, report) = (cal.subject.clone(), &cal.report);
    let t = &subject.template;
    let (knee, ankle) = (t.joint_index("l_knee").unwrap(), t.joint_index("l_ankle").unwrap());
    let k = subject.joints[knee].as_ref().unwrap();
    assert_eq!(k.kind, JointKind::Hinge, "{}", k.placement);
    let axis = k.axis.unwrap();
    // the knee between the planes through the hip and an ankle made a twist-only hinge, its
    // rule's point nearest to the foot's sensor, its axis along the knee's (in the calf's
    // frame, the knee's child frame and the ankle's parent frame)
    {
        let k = subject.joints[knee].as_mut().unwrap();
        (k.rule, k.rule_half95, k.carried_share) = (Rule::PlaneBoth, None, 1.0);
        let a = subject.joints[ankle].as_mut().unwrap();
        (a.kind, a.rule, a.rule_half95, a.axis) =
            (JointKind::Hinge, Rule::TwistSensor, Some(0.04), Some((axis.1, axis.1)));
    }
    let own = {
        let k = subject.joints[knee].as_mut().unwrap();
        k.carried_share = 0.0;
        rule_spread(&subject, report, knee).0
    };
    let spread = |subject: &mut bodycal_core::subject::Subject, share: f64, half: Option<f64>| {
        let k = subject.joints[knee].as_mut().unwrap();
        (k.carried_share, k.rule_half95) = (share, half);
        rule_spread(subject, report, knee).0
    };
    // the ankle's 4 cm, half of it through the mean of two planes, along an axis parallel to
    // the knee's
    let cos = subject.joints[ankle].as_ref().unwrap().axis.unwrap().0.dot(axis.1).abs();
    assert!((cos - 1.0).abs() < 1e-12);
    let all = spread(&mut subject, 1.0, None);
    assert!((all - own.hypot(0.5 * 0.04)).abs() < 1e-12, "{all} vs {own}");
    // weighed with the take: its own half-width and 1 - k of the ankle's
    let weighed = spread(&mut subject, 0.25, Some(0.5 * own));
    assert!((weighed - (0.5 * own).hypot(0.25 * 0.5 * 0.04)).abs() < 1e-12, "{weighed}");
    // the weighted planes' half-width holds the neighbour's term already
    assert_eq!(spread(&mut subject, 0.0, Some(0.5 * own)), 0.5 * own);
}
