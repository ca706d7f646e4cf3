//! The human summary on stderr.

use bodycal_core::analysis::score;
use bodycal_core::analysis::simulate::Truth;
use bodycal_core::calibrate::verdict::{Grade, Verdict};
use bodycal_core::calibrate::Calibration;
use bodycal_core::error::{spell, Caller};
use bodycal_core::solve::Solution;
use bodycal_core::subject::report::LengthFrom;
use bodycal_core::take::Take;

fn mm(x: f64) -> String {
    format!("{:.1}", x * 1000.0)
}

/// The verdict (docs/verdict.md): overall, then the joints not graded good
/// with their worst figure and a line of advice.
pub fn print_verdict(v: &Verdict) {
    let graded = v.joints.len() - v.count(Grade::NotDetermined);
    let undetermined: Vec<&str> =
        v.joints.iter().filter(|j| j.grade == Grade::NotDetermined).map(|j| j.joint.as_str()).collect();
    eprintln!(
        "verdict: {} ({} joints graded: {} good, {} fair, {} poor{})",
        v.overall.label().to_uppercase(),
        graded,
        v.count(Grade::Good),
        v.count(Grade::Fair),
        v.count(Grade::Poor),
        if undetermined.is_empty() {
            String::new()
        } else {
            format!("; not determined, placed by priors: {}", undetermined.join(", "))
        }
    );
    for j in v.worst(v.joints.len()) {
        if j.grade == Grade::NotDetermined {
            continue;
        }
        let why = j.worst().map_or(String::new(), |r| r.text.clone());
        eprintln!("  {} {}: {why}", j.joint, j.grade.label());
        if let Some(a) = &j.advice {
            eprintln!("    advice: {a}");
        }
    }
}

/// The slow offsets step 1 took out of its take (`--offsets`), largest first.
fn print_offsets(cal: &bodycal_core::Subject, report: &bodycal_core::subject::report::CalibrationReport) {
    let Some(o) = &report.offsets else { return };
    let labels = cal.sensors();
    let mut rms: Vec<(f64, &str)> = o.rms().into_iter().zip(labels.iter().copied()).collect();
    rms.sort_by(|a, b| b.0.total_cmp(&a.0));
    let median = rms.get(rms.len() / 2).map_or(0.0, |r| r.0);
    let largest: Vec<String> = rms.iter().take(3).map(|(r, l)| format!("{l} {}", mm(*r))).collect();
    eprintln!(
        "slow offsets taken out before step 1 (rms over the take, mm; --offsets): largest {}; median {}",
        largest.join(", "),
        mm(median)
    );
}

pub fn print_calibration(calibration: &Calibration) {
    let (cal, report) = (&calibration.subject, &calibration.report);
    let verdict = calibration.verdict();
    eprintln!(
        "{:<20} {:>6} {:>8} {:>9} {:>10} {:>12} {:>14}  placement",
        "joint", "kind", "rom deg", "gap mm", "spread mm", "95 % r mm", "verdict"
    );
    for j in cal.fitted_joints() {
        let r = report.joint(j.child);
        eprintln!(
            "{:<20} {:>6} {:>8.1} {:>9} {:>10} {:>12} {:>14}  {}",
            j.name,
            j.kind.name(),
            r.fit.as_ref().map_or(0.0, |f| f.rom_deg),
            r.rms_gap_ls.map_or("-".into(), mm),
            r.centre_spread.map_or("-".into(), mm),
            r.centre_radius95.map_or("-".into(), mm),
            verdict.joint(&j.name).map_or("-", |v| v.grade.label()),
            j.placement
        );
    }
    let lengths: Vec<String> = cal
        .segments
        .iter()
        .enumerate()
        .filter(|(_, s)| s.sensor.is_some() && s.length > 0.0)
        .map(|(k, s)| match report.bone(k).and_then(|b| b.interval95) {
            // the stated 95 % interval, centred on the length
            Some((lo, hi)) => format!("{} {} ± {}", s.name, mm(s.length), mm(0.5 * (hi - lo))),
            None => format!("{} {}", s.name, mm(s.length)),
        })
        .collect();
    eprintln!("bone lengths (mm, ± the stated 95 % interval): {}", lengths.join(", "));
    eprintln!("reference frame (rest pose): {}", report.reference_frame);
    print_offsets(cal, report);
    print_verdict(&verdict);
}

pub fn print_solve(sol: &Solution, truth: Option<&Truth>) {
    let cal = &sol.subject;
    let r = &sol.report;
    let grade = |name: &str| sol.verdict.joint(name).map_or("-", |v| v.grade.label());
    if sol.verdict.with_subject {
        // the subject's figures (its calibration take) beside this take's
        eprintln!(
            "{:<20} {:>6} {:>13} {:>13} {:>13} {:>6} {:>13} {:>14}",
            "joint", "kind", "subj rom deg", "subj gap mm", "take gap mm", "ratio", "gap relax mm", "verdict"
        );
        for j in cal.fitted_joints() {
            let jr = sol.calibration.joint(j.child);
            let (g, c) = (sol.rms_gap_ls[j.child], jr.rms_gap_ls);
            eprintln!(
                "{:<20} {:>6} {:>13.1} {:>13} {:>13} {:>6} {:>13} {:>14}",
                j.name,
                j.kind.name(),
                jr.fit.as_ref().map_or(0.0, |f| f.rom_deg),
                c.map_or("-".into(), mm),
                g.map_or("-".into(), mm),
                match (g, c) {
                    (Some(g), Some(c)) if c > 0.0 => format!("{:.2}", g / c),
                    _ => "-".into(),
                },
                r.rms_gap_relaxed[j.child].map_or("-".into(), mm),
                grade(&j.name)
            );
        }
        eprintln!(
            "subj: the subject's calibration take ({} frames); take: this take's gaps with the subject's joint vectors",
            sol.calibration.frames
        );
    } else {
        eprintln!(
            "{:<20} {:>6} {:>8} {:>11} {:>13} {:>14}",
            "joint", "kind", "rom deg", "gap ls mm", "gap relax mm", "verdict"
        );
        for j in cal.fitted_joints() {
            let jr = sol.calibration.joint(j.child);
            eprintln!(
                "{:<20} {:>6} {:>8.1} {:>11} {:>13} {:>14}",
                j.name,
                j.kind.name(),
                jr.fit.as_ref().map_or(0.0, |f| f.rom_deg),
                sol.rms_gap_ls[j.child].map_or("-".into(), mm),
                r.rms_gap_relaxed[j.child].map_or("-".into(), mm),
                grade(&j.name)
            );
        }
    }
    eprintln!(
        "end errors ({}) vs their sensors: joined without relaxation {} mm (Fig. 5c), relaxed and joined {} mm (Fig. 5e)",
        bodycal_core::export::report::ends_label(cal),
        mm(r.ends_unrelaxed.mean()),
        mm(r.ends_relaxed.mean())
    );
    eprintln!(
        "relaxation: {:.1} steps per frame on average, {} at most (the chains {:.1}, {} at most); chains close to {} mm",
        r.steps_mean,
        r.steps_max,
        r.chain_steps_mean,
        r.chain_steps_max,
        mm(r.chain_gap_max)
    );
    if !r.filled.is_empty() {
        eprintln!("filled {} missing samples from neighbouring frames", r.filled.len());
    }
    print_offsets(cal, &sol.calibration);
    if let Some(t) = truth {
        let s = score::score_solution(sol, t);
        let per: Vec<String> =
            s.joints.iter().filter(|j| j.scored).map(|j| format!("{} {}", j.name, mm(j.median))).collect();
        eprintln!("error against the truth (median over frames, mm): {}", per.join(", "));
        eprintln!("median over joints {} mm, max {} mm", mm(s.median()), mm(s.max()));
    }
    print_verdict(&sol.verdict);
}

/// A C3D's markers as they are (no template): labels, rate, units, frames
/// and where each marker is missing.
pub fn print_markers(rec: &bodycal_core::io::c3d::MarkerRecording) {
    println!("recording: {} (C3D)", rec.origin);
    println!("frames: {} (first frame {})", rec.frames, rec.first_frame);
    println!("rate: {:.3} Hz", rec.rate);
    println!("duration: {:.3} s", rec.frames as f64 / rec.rate);
    println!("units: {} (POINT:UNITS)", rec.units().name());
    println!("markers: {}", rec.n_markers());
    println!("| # | marker | seen frames | missing frames | gaps | longest gap (frames) | description |");
    println!("|---|---|---|---|---|---|---|");
    for (i, label) in rec.labels.iter().enumerate() {
        let g = rec.gaps(i);
        let desc = rec.descriptions.get(i).map(String::as_str).unwrap_or("");
        println!(
            "| {} | {label} | {} | {} | {} | {} | {desc} |",
            i + 1,
            rec.frames - g.missing,
            g.missing,
            g.gaps,
            g.longest
        );
    }
    for w in &rec.warnings {
        println!("warning: {}", spell(&w.message, Caller::Cli));
    }
    println!(
        "sensors: none yet; a template's marker clusters make them (`bodycal-rs template --from {}` proposes one, `--template FILE` reads one)",
        rec.origin
    );
}

pub fn print_info(take: &Take, template: &bodycal_core::subject::template::Template, units: bodycal_core::take::Units) {
    println!("take: {}", take.origin);
    println!("frames: {}", take.frames);
    println!("rate: {:.3} fps", take.fps);
    println!("duration: {:.3} s", take.duration());
    println!("sensors ({}): {}", take.n_sensors(), take.sensors.join(", "));
    let missing = take.missing_per_sensor();
    let with: Vec<String> =
        take.sensors.iter().zip(&missing).filter(|(_, &m)| m > 0).map(|(s, m)| format!("{s} {m}")).collect();
    println!("missing samples: {}", if with.is_empty() { "none".into() } else { with.join(", ") });
    match bodycal_core::calibrate::checks::units_finding(take, template, units) {
        Some(m) => println!("units: {} (solve and calibrate refuse it)", spell(&m, Caller::Cli)),
        None => println!("units: plausible for a body in {}", units.name()),
    }
    match bodycal_core::calibrate::checks::resolve_up(take, template, bodycal_core::options::Up::Auto, &[]) {
        Ok(up) => println!("{}", spell(&up.note, Caller::Cli)),
        Err(e) => println!("up: {e}"),
    }
    let opts = bodycal_core::calibrate::robust::RobustOptions::default();
    let ns = take.n_sensors();
    let found: Vec<(Vec<usize>, Vec<usize>)> =
        (0..ns).map(|s| bodycal_core::calibrate::robust::jumps_and_steps(take, s, &opts)).collect();
    // a step of most sensors within a frame of each other is the whole body
    // jumping: a cut in the take (spliced clips, a lost synchronisation)
    let mut cuts: Vec<usize> = Vec::new();
    let mut all_steps: Vec<usize> = found.iter().flat_map(|(_, st)| st.iter().copied()).collect();
    all_steps.sort_unstable();
    for &f in &all_steps {
        if cuts.last().is_some_and(|&c| f <= c + 1) {
            continue;
        }
        let with = found.iter().filter(|(_, st)| st.iter().any(|&g| g >= f && g <= f + 1)).count();
        if 2 * with > ns {
            cuts.push(f);
        }
    }
    let near_cut = |f: usize| cuts.iter().any(|&c| f + 1 >= c && f <= c + 2);
    type Pick<'a> = &'a dyn Fn(&(Vec<usize>, Vec<usize>)) -> Vec<usize>;
    let list = |what: Pick| -> Vec<String> {
        (0..ns)
            .filter_map(|s| {
                let j: Vec<usize> = what(&found[s]).into_iter().filter(|&f| !near_cut(f)).collect();
                (!j.is_empty()).then(|| {
                    let first: Vec<String> = j.iter().take(5).map(|f| f.to_string()).collect();
                    format!(
                        "{} {} (frames {}{})",
                        take.sensors[s],
                        j.len(),
                        first.join(", "),
                        if j.len() > 5 { ", ..." } else { "" }
                    )
                })
            })
            .collect()
    };
    let none_or = |v: Vec<String>| if v.is_empty() { "none".to_string() } else { v.join("; ") };
    println!("glitches (single-frame jumps): {}", none_or(list(&|x| x.0.clone())));
    println!(
        "steps (a sensor jumps and stays there: fast motion, a slipped sensor, a re-synchronisation): {}",
        none_or(list(&|x| x.1.clone()))
    );
    let cut_list: Vec<String> = cuts.iter().take(10).map(|f| f.to_string()).collect();
    println!(
        "cuts (the whole body jumps: spliced clips or lost synchronisation): {}",
        if cuts.is_empty() {
            "none".to_string()
        } else {
            format!("{} (frames {}{})", cuts.len(), cut_list.join(", "), if cuts.len() > 10 { ", ..." } else { "" })
        }
    );
    for w in &take.warnings {
        println!("warning: {}", spell(&w.message, Caller::Cli));
    }
}

/// One noise level of `eval`: per-joint errors of the plain step 1 and of
/// the final BVH, bone lengths, the Fig. 5 end errors.
pub fn print_eval(
    level: &str,
    take: &Take,
    plain: &Calibration,
    sol: &Solution,
    truth: &Truth,
    seconds: f64,
) -> bodycal_core::Result<()> {
    let cal = &sol.subject;
    let s0 = score::score_step1(&plain.subject, &plain.report, &plain.prepare(take)?, truth);
    let solved = Calibration { subject: sol.subject.clone(), report: sol.calibration.clone() };
    let s1 = score::score_step1(cal, &sol.calibration, &solved.prepare(take)?, truth);
    let fin = score::score_solution(sol, truth);
    println!("## noise: {level} ({} frames, {:.1} min, solved in {seconds:.2} s)", take.frames, take.duration() / 60.0);
    println!("| joint | kind | rom deg | seed step 1 mm | bodycal step 1 mm | final BVH mm |");
    println!("|---|---|---|---|---|---|");
    for ((z, a), b) in s0.joints.iter().zip(&s1.joints).zip(&fin.joints) {
        let kind = cal.joint(&a.name).map_or("-", |j| j.kind.name());
        let mark = if a.scored { "" } else { " (not scored)" };
        println!(
            "| {}{mark} | {kind} | {:.1} | {} | {} | {} |",
            a.name,
            a.rom_deg,
            mm(z.median),
            mm(a.median),
            mm(b.median)
        );
    }
    println!(
        "| **median / max** | | | {} / {} | {} / {} | {} / {} |",
        mm(s0.median()),
        mm(s0.max()),
        mm(s1.median()),
        mm(s1.max()),
        mm(fin.median()),
        mm(fin.max())
    );
    let bones: Vec<String> =
        score::bone_length_errors(cal, truth).iter().map(|(n, _, e)| format!("{n} {:+.1}", e * 1000.0)).collect();
    println!("bone length errors (mm): {}", bones.join(", "));
    if !truth.glitches.is_empty() || !sol.outliers.is_empty() {
        let sensors = cal.sensors();
        let flagged: std::collections::HashSet<(usize, &str)> =
            sol.outliers.iter().map(|&(f, s)| (f, sensors[s])).collect();
        let found = truth.glitches.iter().filter(|(f, s)| flagged.contains(&(*f, s.as_str()))).count();
        println!(
            "outliers: {} samples ignored; {} of {} injected glitches among them",
            sol.outliers.len(),
            found,
            truth.glitches.len()
        );
    }
    let r = &sol.report;
    println!(
        "ends vs sensors: Fig. 5c {} mm, Fig. 5e {} mm; relaxation {:.1} steps/frame (max {}); chain gap max {} mm\n",
        mm(r.ends_unrelaxed.mean()),
        mm(r.ends_relaxed.mean()),
        r.steps_mean,
        r.steps_max,
        mm(r.chain_gap_max)
    );
    Ok(())
}

/// One noise level of `eval --json`: one line, the final BVH's per-joint
/// medians and 95th percentiles (mm), their median and maximum over the
/// scored joints, the bone length errors (mm).
pub fn print_eval_json(level: &str, take: &Take, sol: &Solution, truth: &Truth, seconds: f64) {
    let cal = &sol.subject;
    let fin = score::score_solution(sol, truth);
    // the best rigid vectors fitted to the truth: what constant vectors leave
    let rigid = score::score_rigid(cal, &sol.calibration, take, truth);
    let r1 = |x: f64| (x * 1e4).round() / 10.0;
    let r2 = |x: f64| (x * 1e5).round() / 100.0;
    // a bare number (a multiple), two decimals
    let n2 = |x: f64| (x * 100.0).round() / 100.0;
    // the stated 95 % figures of the calibration (its block bootstrap of step
    // 1, on the take as step 2 saw it): read, not computed again
    let joints: Vec<serde_json::Value> = fin
        .joints
        .iter()
        .map(|j| {
            let seg = cal.template.joint_index(&j.name);
            let gap = seg.and_then(|s| sol.calibration.joint(s).rms_gap_ls);
            let spread = seg.map(|s| sol.calibration.joint(s)).and_then(|r| Some((r.centre_terms.as_ref()?, r.centre_radius95?))).map(|(c, radius)| {
                serde_json::json!({"rms_mm": r2(c.rms), "r95_mm": r2(c.r95), "understated": (c.understated * 100.0).round() / 100.0,
                    "gap_factor": n2(c.gap_factor), "rule_mm": r2(c.rule), "radius95_mm": r2(radius)})
            });
            // the verdict's grade and figures of the joint (docs/verdict.md)
            let v = sol.verdict.joint(&j.name);
            let jr = cal.joint(&j.name).map(|jc| (sol.calibration.joint(jc.child), jc.child));
            let rigid_mm = rigid.joint(&j.name).map(|r| r1(r.median));
            serde_json::json!({"name": j.name, "median_mm": r1(j.median), "p95_mm": r1(j.p95), "rigid_mm": rigid_mm,
            "rom_deg": (j.rom_deg * 10.0).round() / 10.0, "scored": j.scored,
            "undetermined": j.undetermined, "gap_mm": gap.map(r2), "spread": spread,
            "grade": v.map(|v| v.grade.name()),
            "kind": cal.joint(&j.name).map(|jc| jc.kind.name()),
            "placement": cal.joint(&j.name).map(|jc| jc.placement.clone()),
            "rule": cal.joint(&j.name).map(|jc| jc.rule.to_string()),
            "spread_mm": jr.and_then(|(r, _)| r.centre_spread).map(r1),
            "least_seen_deg": jr.and_then(|(r, c)| r.fit.as_ref().map(|f| {
                let k = cal.joints[c].as_ref().map_or(0, |jc| jc.kind.undetermined().min(5));
                (f.angles_deg[k] * 10.0).round() / 10.0
            }))})
        })
        .collect();
    let bones: serde_json::Map<String, serde_json::Value> =
        score::bone_length_errors(cal, truth).into_iter().map(|(n, _, e)| (n, serde_json::json!(r1(e)))).collect();
    // the bones the bootstrap measured (between two fitted, non-fixed joints)
    let spreads: serde_json::Map<String, serde_json::Value> = (0..cal.segments.len())
        .filter_map(|s| {
            let b = sol.calibration.bone(s)?;
            let (t, (lo95, hi95)) = (b.terms.as_ref()?, b.interval95?);
            let name = cal.template.segments[s].name.clone();
            let truth = *truth.bone_lengths.get(&name)?;
            // a joint of the bone placed along its axis by a rule or a prior (twist-only
            // hinges): the length is the rule's as much as the data's, and the bootstrap
            // cannot tell
            let prior = b.from != LengthFrom::Data;
            let v = serde_json::json!({"length_mm": r2(cal.segments[s].length), "true_mm": r2(truth), "std_mm": r2(t.std),
                    "lo_mm": r2(t.lo), "hi_mm": r2(t.hi), "gaps_mm": [r2(t.gaps.0), r2(t.gaps.1)], "gap_factors": [n2(t.gap_factors.0), n2(t.gap_factors.1)],
                    "rule_mm": r2(t.rule), "attenuation_mm": r2(t.attenuation), "lo95_mm": r2(lo95), "hi95_mm": r2(hi95), "from_prior": prior,
                    "from": b.from.name()});
            Some((name, v))
        })
        .collect();
    let v = serde_json::json!({
        "noise": level,
        "soft_tissue_model": truth.soft_tissue_model.name(),
        "without": truth.without.iter().map(|t| t.to_string()).collect::<Vec<_>>(),
        "motions": truth.motions,
        "frames": take.frames,
        "seconds": (seconds * 100.0).round() / 100.0,
        "median_mm": r1(fin.median()),
        "max_mm": r1(fin.max()),
        "rigid_median_mm": r1(rigid.median()),
        "verdict": sol.verdict.overall.name(),
        "joints": joints,
        "bone_errors_mm": bones,
        "bone_spreads": spreads,
    });
    println!("{v}");
}

/// What a C3D or tracker recording added to the take.
pub fn print_recording(rec: &bodycal_core::io::RecordingInfo) {
    if let Some(m) = &rec.markers {
        println!("markers ({}, {:.2} Hz): {}", m.labels.len(), m.rate, m.labels.join(", "));
    }
    for c in &rec.clusters {
        let mut r: Vec<f64> = c.residuals.iter().copied().filter(|x| x.is_finite()).collect();
        let med = bodycal_core::maths::stats::quantile(&mut r, 0.5);
        println!(
            "cluster {} ({}): rms fit residual {:.2} mm (median), {} frames with every marker, {} with fewer than 3",
            c.segment,
            c.markers.join(" "),
            med * 1e3,
            c.full_frames,
            c.too_few
        );
    }
    if let Some(m) = &rec.column_map {
        println!("column map: {m}");
    }
}
