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
        "Gaps over time",
        "Front view",
        "Side view",
        "cold start",
        "warm start",
    ] {
        assert!(html.contains(section), "missing {section}");
    }
    // 10 Fig. 5 panels, the Fig. 3 plot, the body diagram, the gap plot
    assert_eq!(html.matches("<svg ").count(), 13);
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
