//! The HTML report (`DIR/report.html`): how good the fit is and where it is
//! weak. One self-contained file: inline CSS and SVG drawn here, no scripts,
//! no external resources, no timings (the same input gives the same bytes).
//!
//! Sections follow the seed's figures: Fig. 5 (the skeleton at each stage at
//! one frame, front and side), Fig. 3 (sum of the end errors against the
//! relaxation step, cold and warm start), then the per-joint table, the bone
//! lengths with their bootstrap spread and a body diagram, and the gaps over
//! the take.

pub(crate) mod svg;

use crate::analysis::figures::ReportFigures;
use crate::calibrate::verdict::{Criterion, Grade};
use crate::error::{spell, Caller};
use crate::export::report::svg::{esc, Figure, LinePlot, Series};
use crate::maths::{Mat3, Pose, Vec3};
use crate::solve::Solution;
use crate::subject::Subject;
use std::fmt::Write as _;

#[derive(Clone, Debug, Default)]
pub struct ReportOptions {
    /// Frame of the Fig. 5 panels; `None` = the frame with the largest gaps.
    pub frame: Option<usize>,
    /// Per joint, its error against a known truth (m, median over frames):
    /// the demo's simulation ([`crate::analysis::score::score_solution`]);
    /// empty when the truth is not known.
    pub truth_errors: Vec<(String, f64)>,
}

/// Gaps in the Fig. 5 panels are drawn this many times longer.
pub const GAP_SCALE: f64 = 10.0;

/// `DIR/report.html`.
pub struct Html;

impl crate::export::Exporter for Html {
    fn name(&self) -> &'static str {
        "report"
    }
    fn description(&self) -> &'static str {
        "report.html: how good the fit is and where it is weak (self-contained)"
    }
    fn default_on(&self) -> bool {
        true
    }
    fn files(&self, _: &crate::export::ExportOptions) -> Vec<&'static str> {
        vec!["report.html"]
    }
    fn needs(&self) -> crate::export::Needs {
        crate::export::Needs { character: false, figures: true }
    }
    fn write(&self, ctx: &crate::export::Context, dir: &std::path::Path) -> crate::error::Result<()> {
        let html = render_with(ctx.sol, ctx.figures()?, &ctx.options.report);
        crate::io::fs::write_atomic(&dir.join("report.html"), html.as_bytes())
    }
}

fn mm(x: f64) -> String {
    if x.is_finite() {
        format!("{:.1}", x * 1000.0)
    } else {
        "–".into()
    }
}

const CSS: &str = "body{font:14px/1.45 system-ui,-apple-system,'Segoe UI',sans-serif;margin:24px auto;max-width:1320px;color:#222;padding:0 16px}\
h1{font-size:22px;margin:0 0 4px}h2{font-size:17px;margin:28px 0 8px;border-bottom:1px solid #ddd;padding-bottom:4px}\
table{border-collapse:collapse;margin:8px 0}td,th{border:1px solid #ddd;padding:3px 8px;text-align:right}th{background:#f3f3f3}\
td.l,th.l{text-align:left}.warn{color:#a33}.note{color:#666;font-size:13px}.row{display:flex;flex-wrap:wrap;gap:8px}\
svg text.title{font-size:13px;font-weight:600}svg text.tick{font-size:11px;fill:#444}svg text.label{font-size:12px;fill:#222}\
.kpi{display:inline-block;margin:4px 18px 4px 0}.kpi b{font-size:18px}\
.verdict{font-size:20px;font-weight:600;padding:10px 14px;border-radius:6px;margin:10px 0}\
.g-good{background:#dff3e0;color:#1d5e24}.g-fair{background:#fff1cc;color:#7a5600}.g-poor{background:#fbdcdc;color:#8a1c1c}.g-nd{background:#eceff3;color:#445}\
td.g-good,td.g-fair,td.g-poor,td.g-nd{font-weight:600}ol.worst li{margin:4px 0}.multi{display:flex;flex-wrap:wrap;gap:6px}\
.legend{display:inline-block;margin-right:18px;font-size:13px}.legend i{display:inline-block;width:22px;height:0;border-top:2px solid;vertical-align:middle;margin-right:6px}";

/// Renders the whole report (no truth known).
pub fn render(sol: &Solution, figs: &ReportFigures) -> String {
    render_with(sol, figs, &ReportOptions::default())
}

/// Renders the whole report; `opts.truth_errors` adds the error against the
/// truth to the verdict's table.
pub fn render_with(sol: &Solution, figs: &ReportFigures, opts: &ReportOptions) -> String {
    let cal = &sol.subject;
    let r = &sol.report;
    let mut o = String::with_capacity(400_000);
    o.push_str("<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n");
    o.push_str("<meta name=\"viewport\" content=\"width=device-width, initial-scale=1\">\n");
    let _ = writeln!(o, "<title>bodycal report: {}</title>", esc(&cal.template.name));
    let _ = writeln!(o, "<style>{CSS}</style>\n</head>\n<body>");
    let _ = writeln!(o, "<h1>bodycal calibration report</h1>");
    let _ = writeln!(
        o,
        "<p class=\"note\">{} frames at {:.2} fps ({:.1} s), {} sensors, template {}</p>",
        sol.frames,
        sol.fps,
        sol.frames.saturating_sub(1) as f64 / sol.fps,
        cal.segments.iter().filter(|s| s.sensor.is_some()).count(),
        esc(&cal.template.name)
    );
    if sol.verdict.with_subject {
        let _ = writeln!(
            o,
            "<p class=\"note\">Solved with a subject calibrated before, on a take of {} frames at {:.2} fps: the ranges of motion, least-seen axes, centre spreads and the subject's gaps below are that calibration take's figures; the gaps and ratios marked <i>this take</i> are this take's, with the subject's joint vectors.</p>",
            sol.calibration.frames, sol.calibration.fps
        );
    }
    verdict_section(&mut o, sol, opts);
    summary(&mut o, sol);
    verdict_table(&mut o, sol, opts);
    fig5(&mut o, sol, figs);
    fig3(&mut o, sol, figs);
    joint_table(&mut o, cal, sol);
    bones(&mut o, sol);
    gaps_over_time(&mut o, sol);
    let _ = writeln!(
        o,
        "<p class=\"note\">Joint kinds, placement rules and the figures are explained in bodycal's docs/method.md and docs/report.md. Filled samples: {}; ignored outliers: {}.</p>",
        r.filled.len(),
        sol.outliers.len()
    );
    o.push_str("</body>\n</html>\n");
    o
}

fn summary(o: &mut String, sol: &Solution) {
    let cal = &sol.subject;
    let r = &sol.report;
    let fitted: Vec<f64> = cal.joint_list().filter_map(|j| sol.rms_gap_ls[j.child]).collect();
    let mean_ls = fitted.iter().sum::<f64>() / fitted.len().max(1) as f64;
    let relaxed: Vec<f64> = cal.fitted_joints().filter_map(|j| r.rms_gap_relaxed[j.child]).collect();
    let mean_rel = relaxed.iter().sum::<f64>() / relaxed.len().max(1) as f64;
    o.push_str("<div>");
    let kpi = |o: &mut String, label: &str, v: String| {
        let _ = write!(o, "<span class=\"kpi\">{} <b>{}</b></span>", esc(label), v);
    };
    kpi(
        o,
        if sol.verdict.with_subject {
            "mean joint gap after step 1, this take (mm)"
        } else {
            "mean joint gap after step 1 (mm)"
        },
        mm(mean_ls),
    );
    kpi(o, "after relaxation (mm)", mm(mean_rel));
    kpi(o, "end errors joined without relaxation, Fig. 5c (mm)", mm(r.ends_unrelaxed.mean()));
    kpi(o, "relaxed and joined, Fig. 5e (mm)", mm(r.ends_relaxed.mean()));
    kpi(o, "relaxation steps per frame (mean / max)", format!("{:.0} / {}", r.steps_mean, r.steps_max));
    o.push_str("</div>\n");
    if !sol.warnings.is_empty() {
        o.push_str("<h2>Calibration warnings</h2>\n<ul>\n");
        for w in &sol.warnings {
            let _ = writeln!(o, "<li class=\"warn\">{}</li>", esc(&spell(&w.message, Caller::Cli)));
        }
        o.push_str("</ul>\n");
    }
}

/// Projection of world points for a view: origin, right and up axes.
#[derive(Clone, Copy)]
struct View {
    origin: Vec3,
    right: Vec3,
    up: Vec3,
}

impl View {
    fn p(&self, x: Vec3) -> (f64, f64) {
        ((x - self.origin).dot(self.right), (x - self.origin).dot(self.up))
    }
}

/// Front and side views at a frame: up is the input's up axis, the facing
/// direction comes from the root's rest frame (the BVH's `+z`).
fn views(cal: &Subject, joined: &[Pose]) -> [View; 2] {
    let up = cal.up.normalize();
    let g = joined[0].r * cal.segments[0].rest.conjugate();
    let mut left = g * Vec3::X;
    left = (left - up * left.dot(up)).try_normalize().unwrap_or_else(|| up.any_orthonormal_vector());
    let forward = left.cross(up);
    let origin = joined[0].apply(cal.segments[0].proximal);
    // front: the viewer faces the subject, so the subject's left is on the right
    [View { origin, right: left, up }, View { origin, right: forward, up }]
}

fn draw_bones(fig: &mut Figure, cal: &Subject, poses: &[Pose], v: &View, gaps: bool) {
    for (s, seg) in cal.segments.iter().enumerate() {
        let prox = poses[s].apply(seg.proximal);
        for &(_, d) in &seg.distal {
            fig.line(v.p(prox), v.p(poses[s].apply(d)), "#345", 2.2);
        }
        if let Some(e) = seg.end {
            fig.line(v.p(prox), v.p(poses[s].apply(e)), "#345", 2.2);
        }
        fig.dot(v.p(prox), 2.2, "#345");
    }
    if gaps {
        // gaps are millimetres on a body of metres: drawn GAP_SCALE times longer
        for j in cal.joint_list() {
            let a = poses[j.parent].apply(j.in_parent);
            let b = poses[j.child].apply(cal.segments[j.child].proximal);
            let m = (a + b) * 0.5;
            let d = (b - a) * (0.5 * GAP_SCALE);
            fig.line(v.p(m - d), v.p(m + d), "#d22", 2.0);
        }
    }
}

fn draw_ends(fig: &mut Figure, cal: &Subject, poses: &[Pose], sensors: &[(Vec3, Mat3)], v: &View) {
    for (s, seg) in cal.segments.iter().enumerate() {
        if let (Some(e), Some(i)) = (seg.end, seg.sensor) {
            let p = poses[s].apply(e);
            let (sp, _) = sensors[i];
            fig.line(v.p(p), v.p(sp), "#d22", 2.0);
            fig.dot(v.p(sp), 3.0, "#d22");
        }
    }
}

fn fig5(o: &mut String, sol: &Solution, figs: &ReportFigures) {
    let cal = &sol.subject;
    let (frame, st) = (figs.frame, &figs.stages);
    let take = &sol.prepared;
    let sensors: Vec<(Vec3, Mat3)> =
        (0..take.n_sensors()).map(|i| (take.position(frame, i), take.rotation(frame, i))).collect();
    let vs = views(cal, &st.joined);
    let _ = writeln!(
        o,
        "<h2>The skeleton at each stage (seed Fig. 5), frame {frame} ({:.2} s)</h2>\n<p class=\"note\">Frame with the largest gaps after step 1 unless chosen with <code>--report-frame</code>. Red: (b, d) the gaps at the joints, drawn {GAP_SCALE:.0} times longer; (c, e) the distance from each End Site ({}) to its sensor (true length). The 3 short lines are each sensor's axes.</p>",
        frame as f64 / sol.fps,
        esc(&ends_label(cal))
    );
    for (vi, v) in vs.iter().enumerate() {
        let mut figs: Vec<(String, Figure)> = Vec::new();
        let mut a = Figure::default();
        for &(p, r) in &sensors {
            let c = v.p(p);
            for (axis, col) in [(r.x_axis, "#d33"), (r.y_axis, "#3a3"), (r.z_axis, "#33d")] {
                a.line(c, v.p(p + axis * 0.04), col, 1.6);
            }
            a.dot(c, 2.0, "#222");
        }
        figs.push(("(a) sensors".into(), a));
        let mut b = Figure::default();
        draw_bones(&mut b, cal, &st.fixed, v, true);
        figs.push(("(b) fixed joint vectors".into(), b));
        let mut c = Figure::default();
        draw_bones(&mut c, cal, &st.fixed_joined, v, false);
        draw_ends(&mut c, cal, &st.fixed_joined, &sensors, v);
        figs.push(("(c) (b) joined from the root".into(), c));
        let mut d = Figure::default();
        draw_bones(&mut d, cal, &st.relaxed, v, true);
        figs.push(("(d) relaxed".into(), d));
        let mut e = Figure::default();
        draw_bones(&mut e, cal, &st.joined, v, false);
        draw_ends(&mut e, cal, &st.joined, &sensors, v);
        figs.push(("(e) relaxed and joined".into(), e));
        let mut bx = (f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY);
        for (_, f) in &figs {
            let b = f.bounds();
            bx = (bx.0.min(b.0), bx.1.min(b.1), bx.2.max(b.2), bx.3.max(b.3));
        }
        let m = 0.05;
        let bx = (bx.0 - m, bx.1 - m, bx.2 + m, bx.3 + m);
        let _ = writeln!(
            o,
            "<p class=\"note\">{}</p>\n<div class=\"row\">",
            if vi == 0 { "Front view" } else { "Side view" }
        );
        for (t, f) in &figs {
            o.push_str(&f.render(254.0, 400.0, bx, t));
        }
        o.push_str("</div>\n");
    }
}

/// The End Sites with a sensor (the leaves the end errors are measured at),
/// named as the skeleton names them.
pub fn ends_label(cal: &Subject) -> String {
    let names: Vec<&str> =
        cal.segments.iter().filter(|s| s.end.is_some() && s.sensor.is_some()).map(|s| s.name.as_str()).collect();
    if names.is_empty() {
        "none".into()
    } else {
        names.join(", ")
    }
}

fn fig3(o: &mut String, sol: &Solution, figs: &ReportFigures) {
    let ends = ends_label(&sol.subject);
    let frames = &figs.traces.frames;
    let mean_curve = |t: &[Vec<f64>]| -> Vec<(f64, f64)> {
        let len = t.iter().map(|x| x.len()).max().unwrap_or(0);
        (0..len)
            .map(|k| {
                let s: f64 = t.iter().map(|x| *x.get(k).or(x.last()).unwrap_or(&0.0)).sum();
                (k as f64, s / t.len().max(1) as f64 * 1000.0)
            })
            .collect()
    };
    let (cold, warm) = (&figs.traces.cold, &figs.traces.warm);
    let steps =
        |t: &[Vec<f64>]| t.iter().map(|x| x.len().saturating_sub(1)).sum::<usize>() as f64 / t.len().max(1) as f64;
    let plot = LinePlot {
        width: 640.0,
        height: 320.0,
        title: format!("Sum of the end errors ({ends}) vs relaxation step"),
        x_label: "relaxation step".into(),
        y_label: "sum of end errors (mm)".into(),
        series: vec![
            Series {
                name: format!("cold start ({:.0} steps)", steps(cold)),
                color: "#c44",
                points: mean_curve(cold),
                dashed: false,
            },
            Series {
                name: format!("warm start ({:.0} steps)", steps(warm)),
                color: "#27a",
                points: mean_curve(warm),
                dashed: true,
            },
        ],
        marks: vec![],
    };
    let _ = writeln!(
        o,
        "<h2>Convergence (seed Fig. 3)</h2>\n<p class=\"note\">Mean over {} frames spread over the take: the distance from each End Site ({}) to its sensor after joining, summed, after each step of the relaxation; cold start from the fixed-joint-vector pose, warm start from the previous frame's correction. Each frame stops at the tolerance.</p>",
        frames.len(),
        esc(&ends)
    );
    o.push_str(&plot.render());
    o.push('\n');
}

fn joint_table(o: &mut String, cal: &Subject, sol: &Solution) {
    let r = &sol.report;
    let subj = sol.verdict.with_subject;
    let _ = writeln!(
        o,
        "<h2>Joints</h2>\n<table>\n<tr><th class=\"l\">joint</th><th class=\"l\">between</th><th>kind</th><th>range seen (°){}</th><th>least-seen axis (° rms, past a hinge's axis){}</th>{}<th>gap step 1 (mm rms){}</th><th>gap relaxed (mm rms)</th><th class=\"l\">placement / warning</th></tr>",
        if subj { ", subject's" } else { "" },
        if subj { ", subject's" } else { "" },
        if subj { "<th>subject's gap step 1 (mm rms)</th>" } else { "" },
        if subj { ", this take" } else { "" },
    );
    for j in cal.joint_list() {
        let t = &cal.template;
        let jr = sol.calibration.joint(j.child);
        let (rom, least) = jr.fit.as_ref().map_or(("–".into(), "–".into()), |f| {
            (format!("{:.0}", f.rom_deg), format!("{:.1}", f.angles_deg[least_seen(j.kind)]))
        });
        let note = match &jr.advice {
            Some(a) => format!("<span class=\"warn\">{}</span>", esc(a)),
            None => esc(&j.placement),
        };
        let subject_gap =
            if subj { format!("<td>{}</td>", jr.rms_gap_ls.map_or("–".into(), mm)) } else { String::new() };
        let _ = writeln!(
            o,
            "<tr><td class=\"l\">{}</td><td class=\"l\">{} – {}</td><td>{}</td><td>{rom}</td><td>{least}</td>{subject_gap}<td>{}</td><td>{}</td><td class=\"l\">{note}</td></tr>",
            esc(&j.name),
            esc(&t.segments[j.parent].name),
            esc(&t.segments[j.child].name),
            if cal.joint_sensors(j).is_some() { j.kind.name() } else { "chain" },
            sol.rms_gap_ls[j.child].map_or("–".into(), mm),
            r.rms_gap_relaxed[j.child].map_or("–".into(), mm),
        );
    }
    o.push_str("</table>\n");
}

fn bones(o: &mut String, sol: &Solution) {
    let cal = &sol.subject;
    o.push_str("<h2>Bone lengths</h2>\n<div class=\"row\"><div>\n<table>\n<tr><th class=\"l\">segment</th><th>length (mm)</th><th>± (mm, s.d.)</th><th>bootstrap 2.5-97.5 % (mm)</th><th>stated 95 % interval (mm)</th><th class=\"l\">from</th></tr>\n");
    for (s, seg) in cal.segments.iter().enumerate() {
        if seg.length <= 0.0 {
            continue;
        }
        let b = sol.calibration.bone(s);
        let terms = b.and_then(|b| b.terms.as_ref());
        let _ = writeln!(
            o,
            "<tr><td class=\"l\">{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td class=\"l\">{}</td></tr>",
            esc(&seg.name),
            mm(seg.length),
            terms.map_or("–".into(), |t| mm(t.std)),
            terms.map_or("–".into(), |t| format!("{} – {}", mm(t.lo), mm(t.hi))),
            b.and_then(|b| b.interval95).map_or("–".into(), |(lo, hi)| format!("{} – {}", mm(lo), mm(hi))),
            b.map_or("–", |b| b.from.name()),
        );
    }
    let _ = writeln!(
        o,
        "</table>\n<p class=\"note\">Spread: block bootstrap of step 1 over frames ({} replicates, blocks of {} frames = 1 s), for bones between two fitted joints. The stated 95 % interval adds the joints' gaps as a bias and what a placement rule leaves open (<i>from</i> rule); a chain's bone (<i>from</i> prior) has the prior's spread; a bone ended by a fixed joint (placed by the template's prior centre), End Sites and the root have none (docs/formats.md). With a subject calibrated before, these are its calibration take's, and the bootstrap's own columns are not kept in the subject file.</p></div>",
        crate::analysis::bootstrap::REPLICATES,
        (sol.calibration.fps.round() as usize).max(1)
    );
    // body diagram: the rest T-pose, front view
    let offsets = crate::export::bvh::rest_offsets(cal);
    let ends = crate::export::bvh::end_offsets(cal);
    let mut pos = vec![Vec3::ZERO; cal.segments.len()];
    for s in 1..cal.segments.len() {
        let p = cal.template.segments[s].parent.expect("non-root");
        pos[s] = pos[p] + offsets[s];
    }
    let mut fig = Figure::default();
    for s in 0..cal.segments.len() {
        let a = (pos[s].x, pos[s].y);
        if let Some(p) = cal.template.segments[s].parent {
            fig.line((pos[p].x, pos[p].y), a, if cal.is_chain(s) || cal.is_chain(p) { "#999" } else { "#345" }, 2.4);
        }
        if let Some(e) = ends[s] {
            let b = pos[s] + e;
            fig.line(a, (b.x, b.y), "#345", 2.4);
        }
        fig.dot(a, 2.6, "#345");
    }
    for (s, seg) in cal.segments.iter().enumerate() {
        if seg.length > 0.0 && seg.sensor.is_some() && !cal.template.is_leaf(s) && s != 0 {
            let end = seg.primary.map_or(pos[s], |c| pos[c]);
            let mid = (pos[s] + end) * 0.5;
            fig.labels.push(((mid.x, mid.y), format!("{:.0}", seg.length * 1000.0)));
        }
    }
    let b = fig.bounds();
    o.push_str(&fig.render(
        520.0,
        560.0,
        (b.0 - 0.12, b.1 - 0.05, b.2 + 0.12, b.3 + 0.05),
        "Rest pose (front), lengths in mm",
    ));
    o.push_str("</div>\n");
}

/// The eigen-direction of eq. (6)'s spectrum the verdict grades as the
/// least-seen axis: the smallest, past a hinge's axis (undetermined by
/// design); a fixed joint's smallest.
fn least_seen(kind: crate::subject::JointKind) -> usize {
    match kind {
        crate::subject::JointKind::Hinge => 1,
        _ => 0,
    }
}

/// The CSS class of a grade's colour.
fn grade_class(g: Grade) -> &'static str {
    match g {
        Grade::Good => "g-good",
        Grade::Fair => "g-fair",
        Grade::Poor => "g-poor",
        Grade::NotDetermined => "g-nd",
    }
}

/// The first screen: the verdict, the three worst joints with a line of
/// advice each, and the warnings of reading the take.
fn verdict_section(o: &mut String, sol: &Solution, _opts: &ReportOptions) {
    let v = &sol.verdict;
    let graded = v.joints.len() - v.count(Grade::NotDetermined);
    let nd: Vec<&str> = v.joints.iter().filter(|j| j.grade == Grade::NotDetermined).map(|j| j.joint.as_str()).collect();
    let _ = writeln!(
        o,
        "<div class=\"verdict {}\">Verdict: {} <span style=\"font-weight:400;font-size:15px\">— {graded} joints graded: {} good, {} fair, {} poor{}</span></div>",
        grade_class(v.overall),
        v.overall.label(),
        v.count(Grade::Good),
        v.count(Grade::Fair),
        v.count(Grade::Poor),
        if nd.is_empty() { String::new() } else { format!("; not determined (placed by priors): {}", esc(&nd.join(", "))) }
    );
    let worst = v.worst(3);
    if worst.is_empty() {
        o.push_str("<p>Every graded joint is good: its gap, range of motion, least-seen axis and centre spread are inside the thresholds of docs/verdict.md.</p>\n");
    } else {
        o.push_str("<p><b>Look at first</b></p>\n<ol class=\"worst\">\n");
        for j in worst {
            let why = j.worst().map_or(String::new(), |r| r.text.clone());
            let _ = writeln!(
                o,
                "<li><b>{}</b> <span class=\"{}\" style=\"padding:0 6px;border-radius:3px\">{}</span> {}{}</li>",
                esc(&j.joint),
                grade_class(j.grade),
                j.grade.label(),
                esc(&why),
                j.advice.as_ref().map_or(String::new(), |a| format!("<br>→ {}", esc(a)))
            );
        }
        o.push_str("</ol>\n");
    }
    let reading = &sol.prepared.warnings;
    if !reading.is_empty() {
        o.push_str("<p><b>Reading the take</b></p>\n<ul>\n");
        for w in reading {
            let _ = writeln!(o, "<li class=\"warn\">{}</li>", esc(&spell(&w.message, Caller::Cli)));
        }
        o.push_str("</ul>\n");
    }
}

/// Every fitted joint's grade and figures, each cell coloured by its grade.
fn verdict_table(o: &mut String, sol: &Solution, opts: &ReportOptions) {
    let v = &sol.verdict;
    let subj = v.with_subject;
    let truth = !opts.truth_errors.is_empty();
    let _ = writeln!(
        o,
        "<h2>Verdict per joint</h2>\n<table>\n<tr><th class=\"l\">joint</th><th>grade</th><th>gap step 1 (mm rms){}</th>{}<th>range of motion (°){}</th><th>least-seen axis (° rms){}</th><th>centre spread (mm){}</th><th>stated 95 % radius (mm){}</th>{}<th class=\"l\">advice</th></tr>",
        if subj { ", this take" } else { "" },
        if subj { "<th>this take / subject's gap</th>" } else { "" },
        if subj { ", subject's" } else { "" },
        if subj { ", subject's" } else { "" },
        if subj { ", subject's" } else { "" },
        if subj { ", subject's" } else { "" },
        if truth { "<th>error vs truth (mm, median)</th>" } else { "" },
    );
    let mut criteria = vec![Criterion::Gap];
    if subj {
        criteria.push(Criterion::GapRatio);
    }
    criteria.extend([Criterion::Range, Criterion::LeastSeen, Criterion::Spread]);
    for j in &v.joints {
        let _ = write!(
            o,
            "<tr><td class=\"l\">{}</td><td class=\"{}\">{}</td>",
            esc(&j.joint),
            grade_class(j.grade),
            j.grade.label()
        );
        for c in &criteria {
            match j.reasons.iter().find(|r| r.criterion == *c) {
                Some(r) => {
                    let value = match c.unit() {
                        "m" => mm(r.value),
                        "deg" => format!("{:.1}", r.value),
                        // the plain ratio (graded with the subject's gap taken as at least 5 mm)
                        _ => match (sol.rms_gap_ls[j.segment], sol.calibration.joint(j.segment).rms_gap_ls) {
                            (Some(g), Some(c)) if c > 0.0 => format!("{:.2}", g / c),
                            _ => "–".into(),
                        },
                    };
                    let _ = write!(o, "<td class=\"{}\" title=\"{}\">{value}</td>", grade_class(r.grade), esc(&r.text));
                }
                None => {
                    // a fixed joint: its range, not graded
                    let x = match (c, j.reasons.first()) {
                        (Criterion::Range, Some(r)) if r.criterion == Criterion::NoRotation => {
                            format!("{:.1}", r.value)
                        }
                        (Criterion::Gap, _) => sol.rms_gap_ls[j.segment].map_or("–".into(), mm),
                        _ => "–".into(),
                    };
                    let _ = write!(o, "<td class=\"g-nd\">{x}</td>");
                }
            }
        }
        // what the calibration states (not graded)
        let _ = write!(o, "<td>{}</td>", j.centre_radius95.map_or("–".into(), mm));
        if truth {
            let e = opts.truth_errors.iter().find(|(n, _)| *n == j.joint).map_or("–".into(), |(_, e)| mm(*e));
            let _ = write!(o, "<td>{e}</td>");
        }
        let _ = writeln!(o, "<td class=\"l\">{}</td></tr>", j.advice.as_deref().map_or(String::new(), esc));
    }
    let _ = writeln!(
        o,
        "</table>\n<p class=\"note\">Good / fair / poor against the thresholds of docs/verdict.md (hover a cell for its thresholds); the overall verdict is the worst graded joint. The stated 95 % radius of a centre (not graded) adds to the bootstrap's radius the joint's gap as a bias and what its placement rule leaves open (docs/formats.md). Joints classified fixed (no rotation seen) are placed by the template's prior: not determined, not graded; chain joints are always placed by priors and not listed.{}</p>",
        if truth { " The error against the truth is the simulation's: the median distance over frames between the solved joint centre and the true one." } else { "" }
    );
}

/// Frames per bin of the small multiples (at most [`BINS`] bins a plot).
const BINS: usize = 160;

fn gaps_over_time(o: &mut String, sol: &Solution) {
    let cal = &sol.subject;
    let take = &sol.prepared;
    let ns = cal.segments.len();
    let frames = sol.frames;
    let per_bin = frames.div_ceil(BINS).max(1);
    let t = |f: usize| f as f64 / sol.fps;
    // the largest value of each bin of frames (a one-frame spike stays visible)
    let binned = |gap: &dyn Fn(usize) -> Option<f64>| -> Vec<(f64, f64)> {
        (0..frames.div_ceil(per_bin))
            .filter_map(|b| {
                let (lo, hi) = (b * per_bin, ((b + 1) * per_bin).min(frames));
                let m = (lo..hi).filter_map(gap).fold(f64::NAN, f64::max);
                m.is_finite().then(|| (t((lo + hi - 1) / 2), m * 1000.0))
            })
            .collect()
    };
    let _ = writeln!(
        o,
        "<h2>Gaps over time, per joint</h2>\n<p class=\"note\">One plot per joint between two sensored segments, the largest gap in each bin of {per_bin} frames ({:.2} s). <span class=\"legend\"><i style=\"border-color:#c44\"></i>after step 1 (fixed joint vectors)</span><span class=\"legend\"><i style=\"border-color:#27a\"></i>after relaxation</span> Spikes point at glitches and bad sections. Ticks at the bottom: red, samples of the joint's sensors ignored as outliers; orange, samples filled from neighbouring frames.</p>\n<div class=\"multi\">",
        per_bin as f64 / sol.fps
    );
    // the fitted joints (a chain's joints close to the chain gap of the summary)
    for j in cal.fitted_joints() {
        let sensors = cal.joint_sensors(j);
        let step1 = |f: usize| -> Option<f64> {
            let (i, k) = sensors?;
            (take.is_valid(f, i) && take.is_valid(f, k)).then(|| {
                let a = take.position(f, i) + take.rotation(f, i) * j.in_parent;
                let b = take.position(f, k) + take.rotation(f, k) * j.in_child;
                (a - b).length()
            })
        };
        let relaxed = |f: usize| Some(sol.gaps[f * ns + j.child]);
        let mut series = Vec::new();
        if sensors.is_some() {
            series.push(Series { name: String::new(), color: "#c44", points: binned(&step1), dashed: false });
        }
        series.push(Series { name: String::new(), color: "#27a", points: binned(&relaxed), dashed: false });
        let mine = |s: usize| sensors.is_some_and(|(i, k)| s == i || s == k);
        let mut marks: Vec<(f64, &'static str)> =
            sol.outliers.iter().filter(|x| mine(x.1)).map(|&(f, _)| (t(f), "#d22")).collect();
        marks.extend(sol.report.filled.iter().filter(|x| mine(x.1)).map(|&(f, _)| (t(f), "#e90")));
        marks.sort_by(|a, b| a.0.total_cmp(&b.0));
        marks.dedup_by(|a, b| a.0 == b.0);
        let rms = sol.rms_gap_ls[j.child].or(sol.report.rms_gap_relaxed[j.child]);
        let plot = LinePlot {
            width: 312.0,
            height: 170.0,
            title: format!("{} ({} mm rms)", j.name, rms.map_or("–".into(), mm)),
            x_label: "time (s)".into(),
            y_label: "gap (mm)".into(),
            series,
            marks,
        };
        o.push_str(&plot.render());
        o.push('\n');
    }
    o.push_str("</div>\n");
}
