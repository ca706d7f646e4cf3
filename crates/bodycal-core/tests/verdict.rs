//! The verdict (docs/verdict.md): good on a good take, a joint held still
//! not determined with the rest good, poor on mistakes that step 1 does not
//! refuse (a sensor sliding on its segment, heavy noise, too short a take),
//! and `solve --subject` grading the new take's own gaps.

mod common;

use bodycal_core::analysis::simulate::NoiseLevel;
use bodycal_core::calibrate::verdict::Grade;
use bodycal_core::calibrate::{calibrate, CalibrateOptions, Calibration};
use bodycal_core::solve::{self, NoProgress, SolveOptions};
use bodycal_core::subject::template::Template;
use bodycal_core::take::Take;

const CLIPS: [&str; 3] = ["131_01", "131_02", "131_03"];

fn cal(take: &Take) -> Calibration {
    calibrate(take, &Template::default_template(), &CalibrateOptions::default()).expect("calibrate")
}

fn grades(c: &Calibration) -> Vec<(String, Grade)> {
    let v = c.verdict();
    for j in v.worst(3) {
        eprintln!("{} {}: {}", j.joint, j.grade.label(), j.worst().map_or("", |r| r.text.as_str()));
    }
    v.joints.iter().map(|j| (j.joint.clone(), j.grade)).collect()
}

#[test]
fn a_good_take_is_good_and_the_clavicles_are_not_determined() {
    let (take, _) = common::take(&CLIPS, NoiseLevel::Realistic, 1);
    let c = cal(&take);
    let v = c.verdict();
    assert_eq!(v.overall, Grade::Good, "{:?}", grades(&c));
    // CMU's clavicles never move: fixed at the prior, not determined, not poor
    for j in &v.joints {
        let expect = if j.joint.ends_with("sternoclavicular") { Grade::NotDetermined } else { Grade::Good };
        assert_eq!(j.grade, expect, "{}: {:?}", j.joint, j.reasons);
    }
    // every graded joint carries its four figures, each with its thresholds
    let knee = v.joint("l_knee").expect("l_knee");
    let names: Vec<&str> = knee.reasons.iter().map(|r| r.criterion.name()).collect();
    assert_eq!(names, ["gap", "range_of_motion", "least_seen_axis", "centre_spread"]);
    assert!(knee.reasons.iter().all(|r| r.value.is_finite() && r.text.contains("good")));
    assert!(knee.advice.is_none());
}

/// Frame `f`'s samples of the sensors `moved` taken by the rigid motion
/// `x -> tr x + tt`.
fn move_rigidly(
    take: &mut Take,
    f: usize,
    moved: &[usize],
    tr: bodycal_core::maths::Mat3,
    tt: bodycal_core::maths::Vec3,
) {
    for &s in moved {
        if take.is_valid(f, s) {
            let i = take.idx(f, s);
            take.positions[i] = tr * take.positions[i] + tt;
            take.quats[i] = bodycal_core::take::orthonormal_quat(&(tr * take.rotation_at(i)));
        }
    }
}

/// The take with `child`'s segment (and the segments below it, whose
/// sensors are `below`) held at its frame-0 pose relative to `parent`: the
/// joint between them never moves.
fn freeze(take: &mut Take, parent: &str, child: &str, below: &[&str]) {
    let (p, c) = (take.sensor_index(parent).unwrap(), take.sensor_index(child).unwrap());
    let moved: Vec<usize> = std::iter::once(c).chain(below.iter().map(|s| take.sensor_index(s).unwrap())).collect();
    let (rp0, pp0, rc0, pc0) = (take.rotation(0, p), take.position(0, p), take.rotation(0, c), take.position(0, c));
    let (r_rel, t_rel) = (rp0.transpose() * rc0, rp0.transpose() * (pc0 - pp0));
    for f in 0..take.frames {
        if !(take.is_valid(f, p) && take.is_valid(f, c)) {
            continue;
        }
        let (rp, pp, rc, pc) = (take.rotation(f, p), take.position(f, p), take.rotation(f, c), take.position(f, c));
        // the rigid motion that takes the child to its frozen pose
        let r_new = rp * r_rel;
        let t_new = pp + rp * t_rel;
        let tr = r_new * rc.transpose();
        let tt = t_new - tr * pc;
        move_rigidly(take, f, &moved, tr, tt);
    }
}

#[test]
fn a_joint_held_still_is_not_determined_and_the_rest_stays_good() {
    let (mut take, _) = common::take(&CLIPS, NoiseLevel::Realistic, 1);
    freeze(&mut take, "r_upperarm", "r_forearm", &["r_hand"]);
    let c = cal(&take);
    let v = c.verdict();
    eprintln!("{:?}", grades(&c));
    let elbow = v.joint("r_elbow").unwrap();
    assert!(matches!(elbow.grade, Grade::NotDetermined | Grade::Poor), "{elbow:?}");
    assert!(elbow.advice.as_deref().is_some_and(|a| a.contains("r_forearm")), "{:?}", elbow.advice);
    for j in &v.joints {
        if j.joint != "r_elbow" && !j.joint.ends_with("sternoclavicular") {
            assert_eq!(j.grade, Grade::Good, "{}: {:?}", j.joint, j.reasons);
        }
    }
}

#[test]
fn a_joint_the_template_says_moves_is_poor_when_held_still() {
    let (mut take, _) = common::take(&CLIPS, NoiseLevel::Realistic, 1);
    freeze(&mut take, "r_upperarm", "r_forearm", &["r_hand"]);
    let text = bodycal_core::subject::template::DEFAULT_TOML.replacen(
        "name = \"r_forearm\"\n",
        "name = \"r_forearm\"\nmoves = true\n",
        1,
    );
    let t = Template::from_toml_str(&text, "moves.toml").unwrap();
    assert!(t.segments.iter().any(|s| s.name == "r_forearm" && s.moves));
    let c = calibrate(&take, &t, &CalibrateOptions::default()).unwrap();
    let v = c.verdict();
    let elbow = v.joint("r_elbow").unwrap();
    assert_eq!(elbow.grade, Grade::Poor, "{elbow:?}");
    assert!(elbow.reasons[0].text.contains("moves = true"));
    assert_eq!(v.overall, Grade::Poor);
    // the clavicles, which the template does not say move, stay not determined
    assert_eq!(v.joint("l_sternoclavicular").unwrap().grade, Grade::NotDetermined);
}

#[test]
fn a_sensor_sliding_on_its_segment_is_poor() {
    // the r_forearm sensor slides 3 cm back and forth along its own x axis
    // (a loose strap), unrelated to the motion: no refusal catches it
    let (mut take, _) = common::take(&CLIPS, NoiseLevel::Realistic, 1);
    let s = take.sensor_index("r_forearm").unwrap();
    for f in 0..take.frames {
        if take.is_valid(f, s) {
            let i = take.idx(f, s);
            let slide = 0.03 * (2.0 * std::f64::consts::PI * 0.4 * f as f64 / take.fps).sin();
            let d = take.rotation_at(i).x_axis * slide;
            take.positions[i] += d;
        }
    }
    let c = cal(&take);
    let v = c.verdict();
    eprintln!("{:?}", grades(&c));
    assert_eq!(v.overall, Grade::Poor);
    let worst: Vec<&str> = v.worst(3).iter().map(|j| j.joint.as_str()).collect();
    assert!(worst[0] == "r_elbow" || worst[0] == "r_wrist", "{worst:?}");
    let w = v.joint(worst[0]).unwrap();
    assert_eq!(w.worst().unwrap().criterion.name(), "gap", "{w:?}");
    assert!(w.advice.as_deref().is_some_and(|a| a.contains("rigid")), "{:?}", w.advice);
    // the left side, far from the loose sensor, stays good
    assert_eq!(v.joint("l_knee").unwrap().grade, Grade::Good);
}

#[test]
fn heavy_noise_is_poor() {
    // 12 mm of white noise on every position: four times the hard level
    let (mut take, _) = common::take(&CLIPS, NoiseLevel::Realistic, 1);
    // (a fixed xorshift; the sum of 12 uniforms less 6 is close to a unit normal)
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    let mut normal = || {
        let mut s = 0.0;
        for _ in 0..12 {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            s += (state >> 11) as f64 / (1u64 << 53) as f64;
        }
        s - 6.0
    };
    for p in take.positions.iter_mut() {
        *p += bodycal_core::maths::Vec3::new(normal(), normal(), normal()) * 0.012;
    }
    let c = cal(&take);
    eprintln!("{:?}", grades(&c));
    assert_eq!(c.verdict().overall, Grade::Poor);
}

#[test]
fn solve_with_a_subject_grades_the_new_takes_own_gaps() {
    let (take_a, _) = common::take(&CLIPS, NoiseLevel::Realistic, 1);
    let opts = SolveOptions::default();
    let c = cal(&take_a);
    // the same take: its gaps are the calibration's
    let same = solve::solve_with_subject(&take_a, c.subject.clone(), c.report.clone(), &opts, &NoProgress).unwrap();
    assert!(same.verdict.with_subject);
    for j in c.subject.fitted_joints() {
        let (g, cg) = (same.rms_gap_ls[j.child].unwrap(), c.report.joint(j.child).rms_gap_ls.unwrap());
        assert!((g - cg).abs() <= 1e-6 * cg.max(1e-3), "{}: {g} vs {cg}", j.name);
    }
    assert_eq!(same.verdict.overall, Grade::Good);
    // another take of the same person, noisier: its own gaps, larger
    let (take_b, _) = common::take(&["131_02"], NoiseLevel::Hard, 5);
    let other = solve::solve_with_subject(&take_b, c.subject.clone(), c.report.clone(), &opts, &NoProgress).unwrap();
    let mut larger = 0;
    for j in c.subject.fitted_joints() {
        let (g, cg) = (other.rms_gap_ls[j.child].unwrap(), c.report.joint(j.child).rms_gap_ls.unwrap());
        assert!((g - cg).abs() > 1e-4, "{}: {g} vs {cg}", j.name);
        larger += usize::from(g > cg);
        let jv = other.verdict.joint(&j.name).unwrap();
        if jv.grade != Grade::NotDetermined {
            assert!(jv.reasons.iter().any(|r| r.criterion.name() == "gap_ratio"), "{jv:?}");
            let gap = jv.reasons.iter().find(|r| r.criterion.name() == "gap").unwrap();
            assert_eq!(gap.value, g);
        }
    }
    assert!(larger >= 10, "{larger}");
}

#[test]
fn calibration_json_carries_the_verdict() {
    let (take, _) = common::take(&CLIPS, NoiseLevel::Realistic, 1);
    let sol = solve::solve(&take, &Template::default_template(), &SolveOptions::default(), &NoProgress).unwrap();
    let v = bodycal_core::export::calibration_json::calibration_json(&sol);
    assert_eq!(v["verdict"]["overall"], "good");
    assert_eq!(v["verdict"]["with_subject"], false);
    assert_eq!(v["verdict"]["graded"], 12);
    let knee = &v["verdict"]["joints"]["l_knee"];
    assert_eq!(knee["grade"], "good");
    for r in knee["reasons"].as_array().unwrap() {
        for k in ["criterion", "grade", "value", "unit", "good", "poor", "text"] {
            assert!(!r[k].is_null(), "{k}");
        }
    }
    assert_eq!(v["verdict"]["joints"]["l_sternoclavicular"]["grade"], "not_determined");
    assert!(v["joints"]["l_knee"]["centre_spread"].as_f64().unwrap() > 0.0);
    assert!(v.get("subject_calibration").is_none() && v["joints"]["l_knee"].get("subject_rms_gap_ls").is_none());
    // the subject file reads its spread back
    let dir = std::env::temp_dir().join(format!("bodycal-verdict-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("subject.json");
    std::fs::write(&path, serde_json::to_string(&v).unwrap()).unwrap();
    let (subject, report) = bodycal_core::subject::file::read(&path).unwrap();
    let knee = subject.joint("l_knee").unwrap().child;
    assert_eq!(report.joint(knee).centre_spread, sol.calibration.joint(knee).centre_spread);
    // with the subject: this take's gaps, the subject's beside them
    let with = solve::solve_with_subject(&take, subject, report, &SolveOptions::default(), &NoProgress).unwrap();
    let w = bodycal_core::export::calibration_json::calibration_json(&with);
    assert_eq!(w["verdict"]["with_subject"], true);
    assert!(w["subject_calibration"]["frames"].as_u64().is_some());
    assert!(w["joints"]["l_knee"]["subject_rms_gap_ls"].as_f64().is_some());
    assert!(w["joints"]["l_knee"]["gap_ratio"].as_f64().is_some());
    std::fs::remove_dir_all(&dir).unwrap();
}

/// A joint's segments: parent sensor, child sensor, the sensors below.
type Limb<'a> = (&'a str, &'a str, &'a [&'a str]);

/// The take with the motion of `child` (and of the segments below it, whose
/// sensors are `below`) relative to `parent` scaled by `alpha` about its
/// frame-0 posture, turning about the true joint centre: a joint moved less.
fn scale_motion(
    take: &mut Take,
    truth: &bodycal_core::analysis::simulate::Truth,
    joint: &str,
    (parent, child, below): Limb,
    alpha: f64,
) {
    use bodycal_core::maths::{Mat3, Quat, Vec3};
    let (p, c) = (take.sensor_index(parent).unwrap(), take.sensor_index(child).unwrap());
    let moved: Vec<usize> = std::iter::once(c).chain(below.iter().map(|s| take.sensor_index(s).unwrap())).collect();
    let jt = truth.joints.iter().position(|n| n == joint).unwrap();
    let q0 = Quat::from_mat3(&(take.rotation(0, p).transpose() * take.rotation(0, c)));
    for f in 0..take.frames {
        if !(take.is_valid(f, p) && take.is_valid(f, c)) {
            continue;
        }
        let (rp, rc) = (take.rotation(f, p), take.rotation(f, c));
        let mut q = Quat::from_mat3(&(rp.transpose() * rc));
        if q.dot(q0) < 0.0 {
            q = -q;
        }
        let r_new = rp * Mat3::from_quat(q0.slerp(q, alpha));
        let e = Vec3::from(truth.centres[f][jt]);
        // the rigid motion turning the child about the joint centre
        let tr = r_new * rc.transpose();
        let tt = e - tr * e;
        move_rigidly(take, f, &moved, tr, tt);
    }
}

/// The range-of-motion and least-seen thresholds against the truth: a hip
/// and an elbow moved less and less; the step-1 error against the true
/// centre grows as the grade drops (`-- --nocapture` prints the figures of
/// docs/verdict.md).
#[test]
fn a_joint_moved_less_grades_worse_and_errs_more() {
    let cases: [(&str, Limb); 2] = [
        ("l_hip", ("pelvis", "l_thigh", &["l_calf", "l_foot"])),
        ("r_elbow", ("r_upperarm", "r_forearm", &["r_hand"])),
    ];
    for (joint, chain) in cases {
        let mut rows = Vec::new();
        for alpha in [1.0, 0.5, 0.3, 0.2, 0.12, 0.06] {
            let (mut take, truth) = common::take(&CLIPS, NoiseLevel::Realistic, 1);
            scale_motion(&mut take, &truth, joint, chain, alpha);
            let c = cal(&take);
            let v = c.verdict();
            let jv = v.joint(joint).unwrap().clone();
            let s =
                bodycal_core::analysis::score::score_step1(&c.subject, &c.report, &c.prepare(&take).unwrap(), &truth);
            let err = s.joints.iter().find(|j| j.name == joint).unwrap().median;
            let fig = |name: &str| jv.reasons.iter().find(|r| r.criterion.name() == name).map_or(f64::NAN, |r| r.value);
            eprintln!(
                "{joint} motion x{alpha}: {} (range {:.1} deg, least-seen {:.1} deg, spread {:.1} mm, gap {:.1} mm), step-1 error against the truth {:.1} mm",
                jv.grade.label(),
                fig("range_of_motion"),
                fig("least_seen_axis"),
                fig("centre_spread") * 1e3,
                fig("gap") * 1e3,
                err * 1e3
            );
            rows.push((alpha, jv.grade, err));
        }
        let (first, last) = (rows[0], rows[rows.len() - 1]);
        assert_eq!(first.1, Grade::Good, "{joint}");
        assert_ne!(last.1, Grade::Good, "{joint}");
        assert!(last.2 > 2.0 * first.2, "{joint}: {rows:?}");
    }
}
