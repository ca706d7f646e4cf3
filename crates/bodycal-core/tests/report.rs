//! The HTML report: self-contained, complete, deterministic.

mod common;

use bodycal_core::analysis::figures::{panel_frame, report_figures};
use bodycal_core::analysis::simulate::NoiseLevel;
use bodycal_core::export::report;
use bodycal_core::solve::{self, NoProgress, SolveOptions};
use bodycal_core::subject::template::Template;

#[test]
fn report_is_self_contained_and_complete() {
    let (take, _) = common::take(&["131_01"], NoiseLevel::Hard, 2);
    let sol = solve::solve(&take, &Template::default_template(), &SolveOptions::default(), &NoProgress).unwrap();
    let figs = report_figures(&sol, None);
    let html = report::render(&sol, &figs);
    for section in [
        "The skeleton at each stage (seed Fig. 5)",
        "Convergence (seed Fig. 3)",
        "<h2>Joints</h2>",
        "<h2>Bone lengths</h2>",
        "Gaps over time, per joint",
        "Verdict per joint",
        "Front view",
        "Side view",
        "cold start",
        "warm start",
    ] {
        assert!(html.contains(section), "missing {section}");
    }
    // 10 Fig. 5 panels, the Fig. 3 plot, the body diagram, a gap plot per fitted joint
    let fitted = sol.subject.fitted_joints().count();
    assert_eq!(html.matches("<svg ").count(), 12 + fitted);
    assert_eq!(html.matches("<svg ").count(), html.matches("</svg>").count());
    // nothing to fetch: no URLs, no scripts, no external styles or images
    for bad in ["http://", "https://", "<script", "<link", "<img", "url("] {
        assert!(!html.contains(bad), "{bad}");
    }
    // every joint of the template has a row; the hard take's outliers are counted
    for j in sol.subject.joint_list() {
        assert!(html.contains(&format!("<td class=\"l\">{}</td>", j.name)), "{}", j.name);
    }
    assert!(!sol.outliers.is_empty());
    assert!(html.contains(&format!("ignored outliers: {}", sol.outliers.len())));
    // the same solution renders the same bytes; the chosen frame is honoured
    assert_eq!(html, report::render(&sol, &report_figures(&sol, None)));
    let other = report::render(&sol, &report_figures(&sol, Some(10)));
    assert!(other.contains("frame 10 ("));
    assert_eq!(panel_frame(&sol, None), {
        let g = &sol.report.frame_gap_fixed;
        (0..g.len()).max_by(|&a, &b| g[a].total_cmp(&g[b])).unwrap()
    });
}

#[test]
fn bone_length_spread_is_small_for_a_long_take_and_covers_the_truth() {
    let (take, truth) = common::take(&["131_01", "131_02", "131_03"], NoiseLevel::Realistic, 3);
    let sol = solve::solve(&take, &Template::default_template(), &SolveOptions::default(), &NoProgress).unwrap();
    let spread = bodycal_core::analysis::bootstrap::bone_lengths(&sol.subject, &sol.prepared);
    let names: Vec<&str> = spread.iter().map(|b| sol.subject.segments[b.segment].name.as_str()).collect();
    for n in ["l_thigh", "l_calf", "l_upperarm", "l_forearm", "r_thigh", "r_calf", "r_upperarm", "r_forearm"] {
        assert!(names.contains(&n), "{n} has no spread: {names:?}");
    }
    for b in &spread {
        assert!(b.std > 0.0 && b.std < 0.005, "{}: {:.2} mm", sol.subject.segments[b.segment].name, b.std * 1e3);
        assert!(b.lo <= b.hi);
        if let Some(t) = truth.bone_lengths.get(&sol.subject.segments[b.segment].name) {
            // the truth lies within the interval widened by 3 mm (the accuracy target)
            assert!(
                b.lo - 0.003 <= *t && *t <= b.hi + 0.003,
                "{}: truth {:.1} interval {:.1}-{:.1} calibrated {:.1}",
                sol.subject.segments[b.segment].name,
                t * 1e3,
                b.lo * 1e3,
                b.hi * 1e3,
                b.length * 1e3
            );
        }
    }
}

#[test]
fn the_first_screen_says_the_verdict_the_worst_joints_and_the_reading_warnings() {
    // a hard short take: some joints fair or poor; one reading warning
    let (mut take, _) = common::take(&["131_01"], NoiseLevel::Hard, 2);
    take.warnings.push(bodycal_core::Warning::new(
        bodycal_core::WarningKind::Reading,
        "take.c3d: cluster r_forearm: 293 frame(s) with fewer than 3 usable markers".to_string(),
    ));
    let sol = solve::solve(&take, &Template::default_template(), &SolveOptions::default(), &NoProgress).unwrap();
    let html = report::render(&sol, &report_figures(&sol, None));
    let first = &html[..html.find("The skeleton at each stage").unwrap()];
    let v = &sol.verdict;
    assert_ne!(v.overall, bodycal_core::calibrate::verdict::Grade::Good);
    assert!(first.contains(&format!("Verdict: {}", v.overall.label())), "no verdict");
    let at = first.find("Look at first").expect("the worst joints");
    let worst = v.worst(3);
    assert_eq!(worst.len(), 3);
    for j in &worst {
        let pos = first.find(&format!("<li><b>{}</b>", j.joint)).unwrap_or_else(|| panic!("{}", j.joint));
        assert!(pos > at);
        let advice = j.advice.as_ref().expect("advice");
        assert!(first.contains(&format!("→ {advice}")), "{advice}");
    }
    assert!(first.contains("293 frame(s) with fewer than 3 usable markers"));
    // the end segments are the skeleton's
    assert!(html.contains("Sum of the end errors (l_foot, r_foot, skull, l_hand, r_hand)"));
    assert!(!html.contains("hand, foot and head"));
}

#[test]
fn an_arm_names_its_own_ends_and_the_demo_shows_its_truth() {
    // a two-segment arm (forearm and hand): its one End Site is the hand
    let text = std::fs::read_to_string(common::data("templates/vr_wrist.toml")).unwrap();
    let arm = Template::from_toml_str(&text, "vr_wrist.toml").unwrap();
    let (take, truth) = common::take(&["131_01"], NoiseLevel::Realistic, 1);
    let sol = solve::solve(&take, &arm, &SolveOptions::default(), &NoProgress).unwrap();
    let html = report::render(&sol, &report_figures(&sol, None));
    assert!(html.contains("Sum of the end errors (r_hand) vs relaxation step"));
    assert!(!html.contains("hand, foot and head"));
    assert_eq!(html.matches("<svg ").count(), 12 + 1);
    assert_eq!(sol.verdict.joints.len(), 1);
    drop(truth);
    let (take, truth) = common::take(&["131_01", "131_02", "131_03"], NoiseLevel::Realistic, 1);
    let sol = solve::solve(&take, &Template::default_template(), &SolveOptions::default(), &NoProgress).unwrap();
    let s = bodycal_core::analysis::score::score_solution(&sol, &truth);
    let opts = report::ReportOptions {
        truth_errors: s.joints.iter().filter(|j| j.scored).map(|j| (j.name.clone(), j.median)).collect(),
        ..Default::default()
    };
    let html = report::render_with(&sol, &report_figures(&sol, None), &opts);
    assert!(html.contains("error vs truth (mm, median)"));
    let knee = s.joints.iter().find(|j| j.name == "l_knee").unwrap();
    let row = &html[html.find("<tr><td class=\"l\">l_knee</td><td class=\"g-good\">").unwrap()..];
    let row = &row[..row.find("</tr>").unwrap()];
    assert!(row.contains(&format!("<td>{:.1}</td>", knee.median * 1e3)), "{row}");
    assert!(!report::render(&sol, &report_figures(&sol, None)).contains("error vs truth"));
}

/// A take under four seconds is resampled in eight blocks shorter than a second: its centres'
/// bootstrap spread is scaled by `sqrt(fps / block)`; a longer take's one-second blocks by 1.
#[test]
fn a_short_take_scales_its_centre_spread_for_its_short_blocks() {
    use bodycal_core::analysis::bootstrap::{block_factor, centre_radius, joint_centres, CENTRE_GAP_BIAS};
    let (take, _) = common::take(&["131_01"], NoiseLevel::Realistic, 1);
    let t = Template::default_template();
    let short = take.slice(0, 300);
    let sol = solve::solve(&short, &t, &SolveOptions::default(), &NoProgress).unwrap();
    let centres = joint_centres(&sol.subject, &sol.prepared);
    let second = take.fps.round() as usize;
    assert!(!centres.is_empty());
    for c in &centres {
        assert!((c.understated - block_factor(300usize.div_ceil(8), second)).abs() < 1e-12);
        assert!(c.understated > 1.7, "{}", c.understated);
        assert!(centre_radius(c, 0.0, CENTRE_GAP_BIAS, 0.0) >= c.r95 * c.understated - 1e-15);
    }
    let long = take.slice(0, 6 * second);
    let sol = solve::solve(&long, &t, &SolveOptions::default(), &NoProgress).unwrap();
    assert!(joint_centres(&sol.subject, &sol.prepared).iter().all(|c| c.understated == 1.0));
}

/// The Daz wrists turn about an axis along the forearm: step 1 places them at the prior
/// forearm length bounded by the sensors (tests/pipeline.rs). No resampling sees the prior's
/// error: on a take with 0.2 mm of white noise the bootstrap's interval of the forearm is a
/// fraction of a millimetre wide and misses the truth; the stated interval adds the bounded
/// prior's spread (at most 1.96 x `PRIOR_SPREAD` x the length) and holds it; the wrist's
/// radius states that spread along its tilted axis. The elbows (plane rule, axis across the bone) add a term to their centre's
/// radius but none to the forearm; ball joints add none.
#[test]
fn a_bone_placed_by_the_prior_states_the_priors_spread() {
    use bodycal_core::analysis::bootstrap::PRIOR_SPREAD;
    use bodycal_core::analysis::bootstrap::{
        axial_ratio, bone_gap_terms, bone_lengths, bone_rule, length_interval, rule_spread,
    };
    use bodycal_core::subject::Rule;
    // 0.2 mm of white noise: without any, the take places the wrist itself
    // (a ball, tests/pipeline.rs)
    let (take, truth) = common::daz_take(16, 0.2);
    let sol = solve::solve(&take, &Template::default_template(), &SolveOptions::default(), &NoProgress).unwrap();
    let cal = &sol.subject;
    let spreads = bone_lengths(cal, &sol.prepared);
    let mut off = 0;
    for side in ["l", "r"] {
        let wrist = cal.template.joint_index(&format!("{side}_wrist")).unwrap();
        let elbow = cal.template.joint_index(&format!("{side}_elbow")).unwrap();
        let shoulder = cal.template.joint_index(&format!("{side}_shoulder")).unwrap();
        let w = cal.joints[wrist].as_ref().unwrap();
        assert_eq!(w.rule, Rule::TwistBounded, "{}", w.placement);
        let forearm = spreads.iter().find(|b| b.segment == elbow).expect("the forearm's spread");
        let (rule, along) = rule_spread(cal, &sol.calibration, wrist);
        assert!(along);
        assert_eq!(Some(rule), w.rule_half95);
        // the Daz twist axis runs about 19 deg from the forearm: along it the prior's spread is
        // the length's over the axial ratio, which the sensors' bounds can only narrow
        let ratio = axial_ratio(cal, wrist);
        assert!(0.9 < ratio && ratio < 0.99, "{side}: {ratio}");
        let length_term = 1.96 * PRIOR_SPREAD * forearm.length;
        assert!(rule * ratio < length_term && rule * ratio > 0.3 * length_term, "{rule} {length_term}");
        // the bone: a move of the centre that far along the tilted axis (within 2 %)
        let bone = bone_rule(cal, &sol.calibration, elbow);
        assert!((bone - rule * ratio).abs() < 0.02 * rule * ratio, "{bone} {}", rule * ratio);
        let (re, along) = rule_spread(cal, &sol.calibration, elbow);
        assert!(!along && re > 0.0, "{side}_elbow: {re} ({})", cal.joints[elbow].as_ref().unwrap().placement);
        assert_eq!(rule_spread(cal, &sol.calibration, shoulder), (0.0, false));
        let t = truth.bone_lengths[&format!("{side}_forearm")];
        let gaps = bone_gap_terms(cal, &sol.calibration, elbow, &sol.prepared);
        let (lo0, hi0) = length_interval(forearm, gaps, 0.0, 0.0);
        let (lo, hi) = length_interval(forearm, gaps, bone_rule(cal, &sol.calibration, elbow), 0.0);
        assert!(lo <= t && t <= hi, "{side}_forearm: truth {:.1} mm, stated {:.1}-{:.1}", t * 1e3, lo * 1e3, hi * 1e3);
        // where the bounded prior is off, the bootstrap and the interval without the
        // prior's term miss the truth
        if (forearm.length - t).abs() > 0.001 {
            assert!(!(forearm.lo <= t && t <= forearm.hi), "the bootstrap holds the truth: {side}");
            assert!(!(lo0 <= t && t <= hi0), "the interval without the prior holds the truth: {side}");
            off += 1;
        }
    }
    assert!(off > 0, "the bounded prior happens to be right on both sides");
}
