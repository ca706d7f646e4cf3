//! The command line as a user meets it: exit codes, messages naming file and
//! line, no partial output, byte-identical outputs for any thread count.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_bodycal-rs"))
}

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data").join(name)
}

fn run(cmd: &mut Command) -> Output {
    cmd.output().expect("run bodycal-rs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn read_json(p: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(p).unwrap()).unwrap()
}

/// A small clean take (CMU 131_01) as CSV text.
fn clean_take(dir: &Path) -> String {
    let take = dir.join("take.csv");
    let o = run(bin()
        .args(["simulate", "--noise", "clean", "--seed", "4", "--quiet", "--out"])
        .arg(&take)
        .arg("--truth")
        .arg(dir.join("truth.json"))
        .arg(data("cmu/131_01.bvh")));
    assert!(o.status.success(), "{}", stderr(&o));
    std::fs::read_to_string(take).unwrap()
}

/// Solves a take file and returns the output; asserts exit code 2, the
/// expected `file:line` prefix and that nothing was written.
fn assert_bad(dir: &Path, name: &str, text: &str, expect: &str) {
    let path = dir.join(name);
    std::fs::write(&path, text).unwrap();
    let out = dir.join(format!("out-{name}"));
    let o = run(bin().arg("solve").arg(&path).arg("--out").arg(&out).arg("--quiet"));
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{name}: {e}");
    assert!(e.contains(expect), "{name}: expected {expect:?} in {e}");
    assert!(!e.contains("panicked"), "{e}");
    assert!(!out.join("motion.bvh").exists() && !out.join("calibration.json").exists(), "{name}: partial output");
}

fn replace_line(text: &str, line: usize, f: impl Fn(&str) -> String) -> String {
    text.lines()
        .enumerate()
        .map(|(i, l)| if i + 1 == line { f(l) } else { l.to_string() })
        .collect::<Vec<_>>()
        .join("\n")
}

#[test]
fn bad_takes_are_refused_with_file_and_line() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let good = clean_take(d);
    let p = |n: &str| d.join(n).display().to_string();

    // malformed number on line 40
    let t = replace_line(&good, 40, |l| l.replacen(",0.", ",0.x", 1));
    assert_bad(d, "number.csv", &t, &format!("{}:40:", p("number.csv")));
    // wrong column count on line 41
    let t = replace_line(&good, 41, |l| format!("{l},7"));
    assert_bad(d, "columns.csv", &t, &format!("{}:41: 11 columns, expected 10", p("columns.csv")));
    // unknown sensor label, with a suggestion
    let t = good.replace(",l_hand,", ",l_hnd,");
    assert_bad(d, "label.csv", &t, "unknown sensor label \"l_hnd\"");
    assert_bad(d, "label.csv", &t, "did you mean \"l_hand\"?");
    // frames out of order: swap the blocks of frames 1 and 2
    let lines: Vec<&str> = good.lines().collect();
    let mut swapped: Vec<&str> = vec![lines[0]];
    swapped.extend(&lines[1..18]);
    swapped.extend(&lines[35..52]);
    swapped.extend(&lines[18..35]);
    swapped.extend(&lines[52..]);
    assert_bad(d, "order.csv", &swapped.join("\n"), &format!("{}:19: frame 2 follows frame 0", p("order.csv")));
    // a sensor missing from a frame's rows (frame 3 loses one row)
    let mut t: Vec<&str> = lines.clone();
    t.remove(1 + 3 * 17 + 5);
    assert_bad(d, "row.csv", &t.join("\n"), &format!("{}:{}: frame lists 16 of 17 sensors", p("row.csv"), 2 + 3 * 17));
    // a sensor missing in every frame
    let t: Vec<String> = lines
        .iter()
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            if f.get(2) == Some(&"r_foot") {
                format!("{},{},r_foot,,,,,,,", f[0], f[1])
            } else {
                l.to_string()
            }
        })
        .collect();
    assert_bad(d, "absent.csv", &t.join("\n"), "sensor \"r_foot\" is missing in every frame");
    // a missing file
    let o = run(bin().arg("solve").arg(d.join("nope.csv")).arg("--out").arg(d.join("o")));
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("nope.csv"), "{}", stderr(&o));
    // a quaternion far from unit norm is a warning, not an error
    let t = replace_line(&good, 30, |l| {
        let mut f: Vec<String> = l.split(',').map(String::from).collect();
        f[6] = "3.0".into();
        f.join(",")
    });
    std::fs::write(d.join("norm.csv"), t).unwrap();
    let o = run(bin().arg("solve").arg(d.join("norm.csv")).arg("--out").arg(d.join("norm")).arg("--quiet"));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("quaternion norm outside 0.9..1.1"), "{}", stderr(&o));
    assert!(d.join("norm/motion.bvh").exists());
}

#[test]
fn usage_errors_exit_2() {
    let o = run(bin().args(["solve", "--out", "x", "--steps", "many"]));
    assert_eq!(o.status.code(), Some(2));
    let o = run(bin().args(["solve", "--demo", "--out", "x", "--up", "+w"]));
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--up"), "{}", stderr(&o));
    // step-1 options cannot change a subject calibrated before
    let o = run(bin().args(["solve", "take.csv", "--subject", "s.json", "--no-soft-tissue", "--out", "x"]));
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("cannot change the calibration of --subject"), "{}", stderr(&o));
    let o = run(bin().arg("--version"));
    assert!(o.status.success());
    assert!(String::from_utf8_lossy(&o.stdout).starts_with("bodycal-rs "));
}

#[test]
fn template_prints_the_default_layout() {
    let o = run(bin().arg("template"));
    assert!(o.status.success());
    let text = String::from_utf8(o.stdout).unwrap();
    let t = bodycal_core_template(&text);
    assert_eq!(t, 17);
}

fn bodycal_core_template(text: &str) -> usize {
    text.lines().filter(|l| l.trim_start().starts_with("sensor = ")).count()
}

#[test]
fn outputs_are_byte_identical_for_any_thread_count() {
    // the demo take: 3343 frames = 4 step-1 chunks and 14 relaxation chunks
    let dir = tempfile::tempdir().unwrap();
    let solve = |name: &str, threads: Option<&str>, env: Option<&str>| -> PathBuf {
        let out = dir.path().join(name);
        let mut c = bin();
        c.args(["solve", "--demo", "--quiet", "--out"]).arg(&out).env_remove("RAYON_NUM_THREADS");
        if let Some(t) = threads {
            c.args(["--threads", t]);
        }
        if let Some(e) = env {
            c.env("RAYON_NUM_THREADS", e);
        }
        let o = run(&mut c);
        assert!(o.status.success(), "{}", stderr(&o));
        out
    };
    let a = solve("t1", Some("1"), None);
    let b = solve("t2", Some("2"), None);
    let c = solve("env2", None, Some("2"));
    let files: Vec<String> = {
        let mut v: Vec<String> =
            std::fs::read_dir(&a).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        v.sort();
        v
    };
    assert!(files.contains(&"motion.bvh".to_string()) && files.contains(&"calibration.json".to_string()), "{files:?}");
    for f in &files {
        let x = std::fs::read(a.join(f)).unwrap();
        assert_eq!(x, std::fs::read(b.join(f)).unwrap(), "{f} differs between 1 and 2 threads");
        assert_eq!(x, std::fs::read(c.join(f)).unwrap(), "{f} differs under RAYON_NUM_THREADS=2");
    }
    // no timings or timestamps in the outputs
    let json = std::fs::read_to_string(a.join("calibration.json")).unwrap();
    for word in ["seconds", "time\"", "date", "host"] {
        assert!(!json.contains(word), "calibration.json mentions {word}");
    }
}

#[test]
fn progress_json_reports_every_stage() {
    let dir = tempfile::tempdir().unwrap();
    let o = run(bin().args(["solve", "--demo", "--progress", "json", "--out"]).arg(dir.path().join("p")));
    assert!(o.status.success(), "{}", stderr(&o));
    let lines: Vec<serde_json::Value> = stderr(&o)
        .lines()
        .filter(|l| l.starts_with('{'))
        .map(|l| serde_json::from_str(l).expect("a JSON line"))
        .collect();
    let stages: Vec<String> = lines.iter().map(|v| v["stage"].as_str().unwrap().to_string()).collect();
    for s in ["step 1: joint vectors", "steps 2-3: relaxation and joining", "writing"] {
        assert!(stages.iter().any(|x| x == s), "no {s} in {stages:?}");
        let of: Vec<&serde_json::Value> = lines.iter().filter(|v| v["stage"] == s).collect();
        let done: Vec<u64> = of.iter().map(|v| v["done"].as_u64().unwrap()).collect();
        assert!(done.windows(2).all(|w| w[0] <= w[1]), "{s}: {done:?}");
        let last = of.last().unwrap();
        assert_eq!(last["finished"], true);
        assert_eq!(last["done"], last["total"]);
    }
    // the relaxation reports along the way, not only at its ends
    assert!(lines.iter().filter(|v| v["stage"] == "steps 2-3: relaxation and joining").count() >= 5);
    // --quiet silences progress and the summary
    let o = run(bin().args(["solve", "--demo", "--quiet", "--progress", "json", "--out"]).arg(dir.path().join("q")));
    assert!(o.status.success());
    assert!(!stderr(&o).lines().any(|l| l.starts_with('{')), "{}", stderr(&o));
}

/// `bodycal-rs info`: the counts of a hard simulated take of two spliced clips against its
/// truth file, the splice found as a cut, and a units warning.
#[test]
fn info_summarises_a_take_against_its_truth() {
    let dir = tempfile::tempdir().unwrap();
    let (take, truth) = (dir.path().join("t.csv"), dir.path().join("t.json"));
    let cmu = |c: &str| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join(format!("../../data/cmu/{c}.bvh"));
    let o = run(bin()
        .arg("simulate")
        .arg(cmu("131_01"))
        .arg(cmu("131_02"))
        .args(["--noise", "hard", "--seed", "3", "--out"])
        .arg(&take)
        .arg("--truth")
        .arg(&truth));
    assert!(o.status.success(), "{}", stderr(&o));
    let t = read_json(&truth);
    let o = run(bin().arg("info").arg(&take));
    assert!(o.status.success(), "{}", stderr(&o));
    let out = String::from_utf8_lossy(&o.stdout).into_owned();
    let line = |key: &str| out.lines().find(|l| l.starts_with(key)).unwrap_or_else(|| panic!("no {key}: {out}"));
    assert_eq!(line("frames:"), format!("frames: {}", t["frames"]));
    assert_eq!(line("rate:"), "rate: 120.000 fps");
    assert!(line("sensors (17):").contains("l_forearm"));
    assert_eq!(line("units:"), "units: plausible for a body in m");
    assert!(line("up +y (auto: the head and chest sensors (chest, skull)").contains("along +y in 100 % of"), "{out}");
    // "missing samples: pelvis 14, l_thigh 6, ...": their sum is the truth's
    let counts = |l: &str| -> usize {
        l.split(": ").nth(1).unwrap().split(", ").map(|x| x.rsplit(' ').next().unwrap().parse::<usize>().unwrap()).sum()
    };
    assert_eq!(counts(line("missing samples:")), t["missing_samples"].as_u64().unwrap() as usize);
    // glitches per sensor, "l_thigh 3 (frames 37, 51, 905)": the total is the truth's within 5 %
    let glitches: usize = line("glitches (single-frame jumps):")
        .trim_start_matches("glitches (single-frame jumps): ")
        .split("; ")
        .map(|x| x.split(" (").next().unwrap().rsplit(' ').next().unwrap().parse::<usize>().unwrap())
        .sum();
    let injected = t["glitches"].as_array().unwrap().len();
    assert!(glitches.abs_diff(injected) * 20 <= injected, "{glitches} glitches, {injected} injected");
    // the splice of the two clips (131_01 has 994 frames) is one cut
    let cuts = line("cuts (");
    assert!(cuts.ends_with(": 1 (frames 993)") || cuts.ends_with(": 1 (frames 994)"), "{cuts}");
    // the same take read as millimetres: a body 1 mm across
    let o = run(bin().arg("info").arg(&take).args(["--units", "mm"]));
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.contains("read in millimetres, the sensors span 1."), "{out}");
    assert!(out.contains("the file may be in metres (--units m) (solve and calibrate refuse it)"), "{out}");
}

/// Every subcommand's `--help` explains every flag (a description on each), gives the
/// default of each flag that has one, names the unit of the numeric flags that carry one,
/// and ends with the exit codes.
#[test]
fn help_explains_every_flag_of_every_subcommand() {
    for cmd in ["solve", "calibrate", "simulate", "template", "info", "bench", "eval", "landmarks", "stream"] {
        let o = run(bin().args([cmd, "--help"]));
        assert!(o.status.success(), "{cmd}");
        let text = String::from_utf8_lossy(&o.stdout).into_owned();
        assert!(text.contains("Exit codes: 0 outputs written"), "{cmd}: no exit codes");
        // option blocks: a line starting with `--flag` or `-x, --flag`, then its description
        let mut blocks: Vec<(String, String)> = Vec::new();
        for line in text.lines() {
            let t = line.trim_start();
            let indent = line.len() - t.len();
            if (2..=6).contains(&indent) && (t.starts_with("--") || (t.starts_with('-') && t.get(2..4) == Some(", "))) {
                let name =
                    t.split_whitespace().find(|w| w.starts_with("--")).unwrap().trim_end_matches(',').to_string();
                let desc = t.split_once("  ").map_or("", |(_, d)| d).trim().to_string();
                blocks.push((name, desc));
            } else if let Some(last) = blocks.last_mut() {
                if line.starts_with("          ") {
                    last.1.push(' ');
                    last.1.push_str(t);
                }
            }
        }
        blocks.retain(|(n, _)| n != "--help");
        assert!(!blocks.is_empty() || cmd == "template", "{cmd}: no flags found in\n{text}");
        if cmd == "solve" {
            assert!(blocks.len() >= 20, "solve: {} flags parsed", blocks.len());
        }
        for (name, desc) in &blocks {
            assert!(desc.len() > 10, "{cmd} {name}: no description ({desc:?})");
        }
        let desc = |flag: &str| blocks.iter().find(|(n, _)| n == flag).map(|(_, d)| d.clone());
        let units: [(&str, &[&str]); 4] = [
            ("--tolerance-mm", &["mm", "millimetre"]),
            ("--fps", &["frames per second"]),
            ("--min-rotation", &["degree", "DEG"]),
            ("--shrug", &["degree", "DEG"]),
        ];
        for (flag, names) in units {
            if let Some(d) = desc(flag) {
                assert!(names.iter().any(|u| d.contains(u)), "{cmd} {flag}: no unit in {d:?}");
            }
        }
        for flag in ["--steps", "--units", "--noise", "--replicates", "--seed", "--spring", "--up"] {
            if let Some(d) = desc(flag) {
                assert!(d.contains("[default: "), "{cmd} {flag}: no default in {d:?}");
            }
        }
    }
}

/// A realistic take of `clip` (mounting from `seed`) as CSV text.
fn simulated(dir: &Path, clip: &str, seed: u32) -> String {
    let take = dir.join(format!("{clip}-{seed}.csv"));
    let o = run(bin()
        .args(["simulate", "--noise", "realistic", "--seed", &seed.to_string(), "--quiet", "--out"])
        .arg(&take)
        .arg("--truth")
        .arg(dir.join(format!("{clip}-{seed}.json")))
        .arg(data(&format!("cmu/{clip}.bvh"))));
    assert!(o.status.success(), "{}", stderr(&o));
    std::fs::read_to_string(take).unwrap()
}

/// A subject is bound to a take by sensor label: a later take whose rows
/// list the sensors in another order, with two sensors the subject does not
/// know, gives the same motion byte for byte (the unknown ones are ignored
/// with a warning).
#[test]
fn a_subject_solves_a_shuffled_take_with_extra_sensors_to_the_same_bvh() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let rom = d.join("rom.csv");
    std::fs::write(&rom, simulated(d, "131_01", 3)).unwrap();
    let later = simulated(d, "131_02", 3);
    let o = run(bin().arg("calibrate").arg(&rom).arg("--out").arg(d.join("subject.json")).arg("--quiet"));
    assert!(o.status.success(), "{}", stderr(&o));
    // the later take shuffled within every frame (a fixed permutation of
    // its rows per frame, different from frame to frame), plus two props
    let mut lines = later.lines();
    let mut shuffled = vec![lines.next().unwrap().to_string()];
    let rows: Vec<&str> = lines.collect();
    let per_frame = 17;
    assert_eq!(rows.len() % per_frame, 0);
    for (f, frame) in rows.chunks(per_frame).enumerate() {
        let mut frame: Vec<String> = frame.iter().map(|s| s.to_string()).collect();
        frame.rotate_left(1 + f % (per_frame - 1));
        frame.swap(0, per_frame - 1);
        let time = frame[0].split(',').nth(1).unwrap().to_string();
        frame.insert(3, format!("{f},{time},prop_a,0.1,1.0,0.2,1,0,0,0"));
        frame.push(format!("{f},{time},prop_b,,,,,,,"));
        shuffled.extend(frame);
    }
    let (plain, mixed) = (d.join("later.csv"), d.join("later-shuffled.csv"));
    std::fs::write(&plain, later).unwrap();
    std::fs::write(&mixed, shuffled.join("\n") + "\n").unwrap();
    let solve = |take: &Path, out: &str| {
        let o = run(bin()
            .arg("solve")
            .arg(take)
            .arg("--subject")
            .arg(d.join("subject.json"))
            .arg("--out")
            .arg(d.join(out)));
        assert!(o.status.success(), "{}", stderr(&o));
        stderr(&o)
    };
    let (quiet, noisy) = (solve(&plain, "a"), solve(&mixed, "b"));
    for f in ["motion.bvh", "character.glb"] {
        assert!(std::fs::read(d.join("a").join(f)).unwrap() == std::fs::read(d.join("b").join(f)).unwrap(), "{f}");
    }
    let ignored = "sensor(s) \"prop_a\", \"prop_b\" not in the subject's template: ignored";
    assert!(noisy.contains(ignored) && !quiet.contains("ignored"), "{noisy}");
}

/// `--template` with `--subject` is refused (the subject carries its
/// template); the subject's own template is accepted.
#[test]
fn a_subject_carries_its_template() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let take = d.join("take.csv");
    std::fs::write(&take, clean_take(d)).unwrap();
    let subject = d.join("subject.json");
    assert!(run(bin().arg("calibrate").arg(&take).arg("--out").arg(&subject).arg("--quiet")).status.success());
    let other = d.join("other.toml");
    let default = String::from_utf8(run(bin().arg("template")).stdout).unwrap();
    // the same skeleton with one prior moved
    std::fs::write(&other, default.replacen("# bodycal skeleton template", "# an edited template", 1)).unwrap();
    let o = run(bin()
        .arg("solve")
        .arg(&take)
        .arg("--subject")
        .arg(&subject)
        .arg("--template")
        .arg(&other)
        .arg("--out")
        .arg(d.join("y"))
        .arg("--quiet"));
    assert!(o.status.success(), "the subject's own template, as text: {}", stderr(&o));
    std::fs::write(&other, default.replacen("name = \"seed-17\"", "name = \"another\"", 1)).unwrap();
    let o = run(bin()
        .arg("solve")
        .arg(&take)
        .arg("--subject")
        .arg(&subject)
        .arg("--template")
        .arg(&other)
        .arg("--out")
        .arg(d.join("x")));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("the subject file carries its own template"), "{}", stderr(&o));
    assert!(!d.join("x").exists());
}

/// An export format beyond the default ones, through the registry.
#[test]
fn positions_csv_is_written_when_asked_for() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let take = d.join("take.csv");
    std::fs::write(&take, clean_take(d)).unwrap();
    let o = run(bin().arg("solve").arg(&take).arg("--out").arg(d.join("out")).arg("--export").arg("positions-csv"));
    assert!(o.status.success(), "{}", stderr(&o));
    let text = std::fs::read_to_string(d.join("out/positions.csv")).unwrap();
    let mut lines = text.lines();
    assert_eq!(lines.next(), Some("frame,time,joint,x,y,z"));
    let rows: Vec<Vec<&str>> = lines.map(|l| l.split(',').collect()).collect();
    let frames = clean_take(d).lines().count().saturating_sub(1) / 17;
    assert_eq!(rows.len(), frames * 22, "22 joints per frame");
    assert_eq!((rows[0][0], rows[0][2]), ("0", "HumanoidRoot"));
    assert!(rows.iter().all(|r| r.len() == 6 && r[3..].iter().all(|x| x.parse::<f64>().unwrap().is_finite())));
    // not asked for: not written; an unknown name is a usage error
    let o = run(bin().arg("solve").arg(&take).arg("--out").arg(d.join("plain")).arg("--quiet"));
    assert!(o.status.success() && !d.join("plain/positions.csv").exists());
    let o = run(bin().arg("solve").arg(&take).arg("--out").arg(d.join("bad")).arg("--export").arg("fbx"));
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("positions-csv"), "{}", stderr(&o));
}

/// The outputs replace the previous run's as a set: `--character none`
/// removes the earlier character, a user's file stays, `info DIR` reports a
/// complete set; an unusable `--out` exits 2 before any work, said once.
#[test]
fn outputs_replace_the_previous_set() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let take = d.join("take.csv");
    std::fs::write(&take, clean_take(d)).unwrap();
    let out = d.join("out");
    let o = run(bin().arg("solve").arg(&take).arg("--out").arg(&out).arg("--quiet"));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(out.join("character.glb").exists());
    std::fs::write(out.join("notes.txt"), "mine").unwrap();
    let o = run(bin().arg("solve").arg(&take).arg("--out").arg(&out).args(["--quiet", "--character", "none"]));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(!out.join("character.glb").exists(), "a stale character.glb");
    assert_eq!(std::fs::read_to_string(out.join("notes.txt")).unwrap(), "mine");
    let marker = std::fs::read_to_string(out.join(".bodycal-run")).unwrap();
    let names: Vec<&str> = marker.lines().skip(1).map(|l| l.rsplit_once(' ').unwrap().0).collect();
    assert_eq!(names, ["calibration.json", "motion.bvh", "report.html"]);
    let o = run(bin().arg("info").arg(&out));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success() && text.contains("a complete set of 3 files"), "{text}");
    // an --out that is a file: exit 2 at once, the path named once
    let file = d.join("a-file");
    std::fs::write(&file, "").unwrap();
    let o = run(bin().arg("solve").arg(&take).arg("--out").arg(&file).arg("--quiet"));
    let e = stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert_eq!(e.matches("error:").count(), 1, "{e}");
    assert!(e.contains(&format!("{}: cannot write the outputs here: not a directory", file.display())), "{e}");
    // and --threads beyond 4 per core is refused, never a hang
    let o = run(bin().arg("solve").arg(&take).arg("--out").arg(d.join("t")).args(["--quiet", "--threads", "100000"]));
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--threads: 100000: expected at most"), "{}", stderr(&o));
}

/// `simulate --proportions` makes another body of the motion and records its factors;
/// `eval --proportions` scores the calibration against that body; a spread out of range
/// is a usage error naming the option.
#[test]
fn simulate_and_eval_take_another_body() {
    let dir = tempfile::tempdir().unwrap();
    let (take, truth) = (dir.path().join("t.csv"), dir.path().join("truth.json"));
    let sim = |extra: &[&str]| {
        run(bin()
            .args(["simulate", "--noise", "clean", "--seed", "4", "--quiet", "--out"])
            .arg(&take)
            .arg("--truth")
            .arg(&truth)
            .args(extra)
            .arg(data("cmu/131_01.bvh")))
    };
    let o = sim(&[]);
    assert!(o.status.success(), "{}", stderr(&o));
    let t0 = read_json(&truth);
    let o = sim(&["--proportions", "0.05"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let t1 = read_json(&truth);
    assert!(t0.get("proportions").is_none());
    assert_eq!(t1["proportions"]["sd"], 0.05);
    let f = t1["proportions"]["factors"].as_object().unwrap();
    assert_eq!(f.len(), 17);
    let (l0, l1) = (t0["bone_lengths"]["l_thigh"].as_f64().unwrap(), t1["bone_lengths"]["l_thigh"].as_f64().unwrap());
    assert!((l1 - l0 * f["l_thigh"].as_f64().unwrap()).abs() < 1e-6, "{l0} {l1} {f:?}");
    let o = sim(&["--proportions", "0.5"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("proportions"), "{}", stderr(&o));
    let o = run(bin()
        .args(["eval", "--json", "--frames", "600", "--noise", "clean", "--proportions", "0.05"])
        .arg(data("cmu/131_01.bvh")));
    assert!(o.status.success(), "{}", stderr(&o));
    let l: serde_json::Value =
        serde_json::from_str(String::from_utf8_lossy(&o.stdout).lines().next().unwrap()).unwrap();
    assert!(l["median_mm"].as_f64().unwrap() < 0.5, "{l}");
    // the bones are scored against the other body's truth: within a millimetre of it
    let thigh = l["bone_errors_mm"]["l_thigh"].as_f64().unwrap();
    assert!(thigh.abs() < 1.0, "{l}");
}

/// `simulate --without TERM,...` leaves those noise terms out (recorded in the truth, its
/// parameters zero), every other draw the full take's; `eval --without` scores such takes
/// and names the terms in its JSON; an unknown term is a usage error listing the terms.
#[test]
fn simulate_and_eval_leave_noise_terms_out() {
    let dir = tempfile::tempdir().unwrap();
    let sim = |name: &str, extra: &[&str]| {
        let (take, truth) = (dir.path().join(format!("{name}.csv")), dir.path().join(format!("{name}.json")));
        let o = run(bin()
            .args(["simulate", "--seed", "4", "--quiet", "--out"])
            .arg(&take)
            .arg("--truth")
            .arg(&truth)
            .args(extra)
            .arg(data("cmu/131_01.bvh")));
        let t = std::fs::read_to_string(&truth).ok().map(|t| serde_json::from_str::<serde_json::Value>(&t).unwrap());
        (o, std::fs::read_to_string(&take).ok(), t)
    };
    let (o, full, t_full) = sim("full", &["--noise", "realistic"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (o, clean, _) = sim("clean", &["--noise", "clean"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let (o, none, t_none) = sim("none", &["--noise", "realistic", "--without", "white,drift,soft-tissue"]);
    assert!(o.status.success(), "{}", stderr(&o));
    // the realistic level has no missing samples or glitches: without its three other
    // terms it is the clean take, byte for byte
    assert_eq!(none, clean);
    assert_ne!(none, full);
    let (t_full, t_none) = (t_full.unwrap(), t_none.unwrap());
    assert!(t_full.get("without").is_none());
    assert_eq!(t_none["without"], serde_json::json!(["white", "drift", "soft-tissue"]));
    assert_eq!(t_none["parameters"]["drift_mm"], 0.0);
    assert_eq!(t_full["parameters"]["drift_mm"], 3.0);
    let (o, _, _) = sim("bad", &["--without", "jitter"]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("soft-tissue"), "{}", stderr(&o));
    let o = run(bin()
        .args(["eval", "--json", "--frames", "600", "--noise", "realistic", "--without", "drift"])
        .arg(data("cmu/131_01.bvh")));
    assert!(o.status.success(), "{}", stderr(&o));
    let l: serde_json::Value =
        serde_json::from_str(String::from_utf8_lossy(&o.stdout).lines().next().unwrap()).unwrap();
    assert_eq!(l["without"], serde_json::json!(["drift"]), "{l}");
}

/// `simulate` reads the Daz naming and records a soft-tissue model other than the
/// contract's; `eval --frames N --json` scores a short take, one JSON line per level.
#[test]
fn simulate_and_eval_take_other_namings_and_soft_tissue_models() {
    let dir = tempfile::tempdir().unwrap();
    let (take, truth) = (dir.path().join("t.csv"), dir.path().join("truth.json"));
    let o = run(bin()
        .args(["simulate", "--bvh-scale", "1", "--soft-tissue-model", "literature", "--out"])
        .arg(&take)
        .arg("--truth")
        .arg(&truth)
        .arg(data("daz/60_10_excerpt.bvh")));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("from a daz skeleton"), "{}", stderr(&o));
    let t = read_json(&truth);
    assert_eq!(t["soft_tissue_model"], "literature");
    assert_eq!(t["sensors"]["l_thigh"]["bvh_joint"], "lThigh");
    let o = run(bin()
        .args(["simulate", "--soft-tissue-model", "sideways", "--out"])
        .arg(&take)
        .arg("--truth")
        .arg(&truth)
        .arg(data("cmu/131_01.bvh")));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let o = run(bin()
        .args(["eval", "--json", "--frames", "250", "--noise", "clean,realistic", "--soft-tissue-model", "distal"])
        .arg(data("cmu/131_01.bvh")));
    assert!(o.status.success(), "{}", stderr(&o));
    let lines: Vec<serde_json::Value> =
        String::from_utf8_lossy(&o.stdout).lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(lines.len(), 2);
    assert_eq!((lines[0]["noise"].as_str(), lines[1]["noise"].as_str()), (Some("clean"), Some("realistic")));
    for l in &lines {
        assert_eq!(l["frames"], 250);
        assert_eq!(l["soft_tissue_model"], "distal");
        assert_eq!(l["joints"].as_array().unwrap().len(), 14);
    }
    assert!(lines[0]["median_mm"].as_f64().unwrap() < 0.5, "clean: {}", lines[0]);
    // the rigid reference: exact on the clean take, the soft tissue's millimetres on the other
    assert!(lines[0]["rigid_median_mm"].as_f64().unwrap() < 0.05, "clean: {}", lines[0]);
    assert!(lines[1]["rigid_median_mm"].as_f64().unwrap() > 0.5, "realistic: {}", lines[1]);
    assert!(lines[1]["joints"].as_array().unwrap().iter().all(|j| j["rigid_mm"].is_number()), "{}", lines[1]);
    assert!(lines[1]["max_mm"].as_f64().unwrap() > lines[0]["max_mm"].as_f64().unwrap());
    // a take of 2 s: too short for one-second blocks; the joint centres and the bones are
    // resampled in eight shorter blocks, their spreads widened
    for l in &lines {
        let bones = l["bone_spreads"].as_object().unwrap();
        assert_eq!(bones.len(), 8, "{l}");
        for b in bones.values() {
            let (len, lo95, hi95) =
                (b["length_mm"].as_f64().unwrap(), b["lo95_mm"].as_f64().unwrap(), b["hi95_mm"].as_f64().unwrap());
            assert!(lo95 <= len && len <= hi95, "{b}");
            // noise widens every interval; a clean take's is its rounding
            let half = 0.5 * (hi95 - lo95);
            assert!(if l["noise"] == "clean" { half < 0.05 } else { half > 1.0 }, "{b}");
        }
        // (a fixed joint sits at the template's prior: no stated radius)
        let joints = l["joints"].as_array().unwrap();
        assert!(joints.iter().all(|j| j["spread"].is_null() == (j["kind"] == "fixed")), "{l}");
        assert!(joints.iter().filter(|j| j["spread"]["radius95_mm"].is_number()).count() >= 12, "{l}");
        // blocks of 32 frames at 120 Hz: the spread is scaled by sqrt(120 / 32)
        for j in joints.iter().filter(|j| !j["spread"].is_null()) {
            let s = &j["spread"];
            let f = |k: &str| s[k].as_f64().unwrap();
            assert!((f("understated") - 1.94).abs() < 0.006, "{j}");
            // the radius from its printed parts (the gap multiple is a bare number, at least 3)
            let gap = j["gap_mm"].as_f64().unwrap();
            assert!((3.0..100.0).contains(&f("gap_factor")), "{j}");
            let radius =
                ((f("understated") * f("r95_mm")).powi(2) + (f("gap_factor") * gap).powi(2) + f("rule_mm").powi(2))
                    .sqrt();
            assert!((radius - f("radius95_mm")).abs() < 0.02 * f("radius95_mm") + 0.05, "{j}");
        }
        for b in bones.values() {
            let factors = b["gap_factors"].as_array().unwrap();
            assert!(factors.iter().all(|x| (1.0..40.0).contains(&x.as_f64().unwrap())), "{b}");
        }
    }
}

/// `eval --json` states the bootstrap's intervals of a long enough take: per bone its quantiles
/// and the 95 % interval with the gap bias about the calibrated length, per joint the radius;
/// at hard noise the never-moving CMU clavicles are undetermined and not scored, whatever their
/// apparent range of motion.
#[test]
fn eval_states_intervals_and_undetermined_joints() {
    let o = run(bin().args(["eval", "--json", "--noise", "realistic,hard"]).arg(data("cmu/131_01.bvh")));
    assert!(o.status.success(), "{}", stderr(&o));
    let lines: Vec<serde_json::Value> =
        String::from_utf8_lossy(&o.stdout).lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    for l in &lines {
        let bones = l["bone_spreads"].as_object().unwrap();
        assert!(bones.len() >= 8, "{l}");
        for (name, b) in bones {
            let f = |k: &str| b[k].as_f64().unwrap();
            assert!(f("lo_mm") <= f("hi_mm") && f("std_mm") >= 0.0, "{name}: {b}");
            assert!(f("lo95_mm") <= f("length_mm") && f("length_mm") <= f("hi95_mm"), "{name}: {b}");
            // the bias only widens the bootstrap's half-width
            assert!(f("hi95_mm") - f("lo95_mm") >= f("hi_mm") - f("lo_mm") - 0.02, "{name}: {b}");
            assert!((f("length_mm") - f("true_mm") - l["bone_errors_mm"][name].as_f64().unwrap()).abs() < 0.06);
            // a rule's term only for a bone with a twist-only joint
            assert!(f("rule_mm") >= 0.0 && (b["from_prior"] == true || f("rule_mm") == 0.0), "{name}: {b}");
        }
        for j in l["joints"].as_array().unwrap() {
            let name = j["name"].as_str().unwrap();
            if name.contains("sternoclavicular") {
                assert!(j["undetermined"].as_str().is_some_and(|w| w.contains("noise")), "{j}");
                assert_eq!(j["scored"], false, "{j}");
            } else {
                let s = &j["spread"];
                let f = |k: &str| s[k].as_f64().unwrap();
                assert!(f("radius95_mm") >= f("r95_mm") && f("radius95_mm") >= f("rule_mm"), "{j}");
                // one-second blocks; a rule's term only where a hinge was placed along its axis
                assert_eq!(f("understated"), 1.0, "{j}");
                assert!(f("rule_mm") >= 0.0 && (j["kind"] == "hinge" || f("rule_mm") == 0.0), "{j}");
                assert!(j["placement"].is_string(), "{j}");
                // the typed rule beside the words: eq. (6)'s centre is the data's, a hinge a rule's
                let rule = j["rule"].as_str().unwrap();
                assert_eq!(rule == "data", j["placement"].as_str().unwrap().starts_with("least"), "{j}");
                assert!(j["kind"] != "hinge" || rule.starts_with("plane") || rule.starts_with("twist"), "{j}");
            }
        }
    }
}

/// `--start`/`--end`: frames or seconds; the outputs are those of the take cut
/// to the range; out-of-range, empty and reversed ranges exit 2 naming the flag.
#[test]
fn start_and_end_select_frames_and_refuse_ranges_without_frames() {
    let dir = tempfile::tempdir().unwrap();
    let text = clean_take(dir.path());
    let take = dir.path().join("take.csv");
    // the same take cut to frames 100..400 by hand (17 sensors: a frame is 17 rows)
    let lines: Vec<&str> = text.lines().collect();
    let sensors = lines[1..].iter().take_while(|l| l.starts_with("0,")).count();
    let cut: Vec<&str> =
        std::iter::once(lines[0]).chain(lines[1 + 100 * sensors..1 + 400 * sensors].iter().copied()).collect();
    let cut_path = dir.path().join("cut.csv");
    std::fs::write(&cut_path, cut.join("\n") + "\n").unwrap();
    // (the rate given: the cut file's time column alone would give a rate a hair off the whole take's)
    let solve = |path: &Path, out: &str, extra: &[&str]| {
        let o = run(bin()
            .arg("solve")
            .arg(path)
            .arg("--out")
            .arg(dir.path().join(out))
            .args(extra)
            .args(["--fps", "120", "--quiet"]));
        assert!(o.status.success(), "{}", stderr(&o));
    };
    solve(&take, "range", &["--start", "100", "--end", "400", "--character", "none"]);
    solve(&cut_path, "cut", &["--character", "none"]);
    // seconds: the take is at 120 fps, so 100/120 s and 400/120 s are the same frames
    solve(&take, "secs", &["--start", "0.8333333333s", "--end", "3.3333333333s", "--character", "none"]);
    for name in ["motion.bvh", "calibration.json"] {
        let a = std::fs::read(dir.path().join("range").join(name)).unwrap();
        assert_eq!(a, std::fs::read(dir.path().join("cut").join(name)).unwrap(), "{name}");
        assert_eq!(a, std::fs::read(dir.path().join("secs").join(name)).unwrap(), "{name} (seconds)");
    }
    let o = run(bin().arg("calibrate").arg(&take).arg("--out").arg(dir.path().join("s.json")).args(["--end", "300"]));
    assert!(o.status.success(), "{}", stderr(&o));
    for (args, flag) in [
        (&["--start", "100000"][..], "--start: 100000: at or after the take's end"),
        (&["--end", "100000"][..], "--end: 100000: past the take's end"),
        (&["--start", "300", "--end", "200"][..], "--start: 300 is not before --end 200"),
        (&["--start", "200", "--end", "200"][..], "the range holds no frame"),
        (&["--start", "-3"][..], "--start: \"-3\": expected a frame number"),
        (&["--end", "2.5"][..], "--end: \"2.5\": expected a frame number (120) or a time in seconds"),
    ] {
        for cmd in ["solve", "calibrate"] {
            let out = dir.path().join(format!("bad-{cmd}"));
            let o = run(bin().arg(cmd).arg(&take).arg("--out").arg(&out).args(args).arg("--quiet"));
            let e = stderr(&o);
            assert_eq!(o.status.code(), Some(2), "{cmd} {args:?}: {e}");
            assert!(e.contains(flag), "{cmd} {args:?}: expected {flag:?} in {e}");
            assert!(!out.exists() || std::fs::read_dir(&out).unwrap().next().is_none(), "{cmd}: output written");
        }
    }
    let o = run(bin().args(["solve", "--demo", "--start", "10", "--out"]).arg(dir.path().join("demo")));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
}

/// `--map` that names no file, or a map without a glTF character to apply to,
/// is an error naming the file (it was silently ignored); a map entry naming a
/// bone the character lacks names the entry.
#[test]
fn a_bone_map_that_cannot_apply_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    clean_take(dir.path());
    let take = dir.path().join("take.csv");
    let solve = |extra: &[&str]| {
        let out = dir.path().join("out");
        let o = run(bin().arg("solve").arg(&take).arg("--out").arg(&out).args(extra).arg("--quiet"));
        assert!(!out.join("motion.bvh").exists(), "output written with {extra:?}");
        (o.status.code(), stderr(&o))
    };
    let missing = dir.path().join("missing.toml");
    let (code, e) = solve(&["--map", missing.to_str().unwrap()]);
    assert!(code == Some(2) && e.contains("missing.toml") && !e.contains("panicked"), "{e}");
    let map = dir.path().join("map.toml");
    std::fs::write(&map, "\"NoSuchBone\" = \"l_hand\"\n").unwrap();
    let (code, e) = solve(&["--map", map.to_str().unwrap()]);
    assert!(code == Some(2) && e.contains("--map") && e.contains("map.toml") && e.contains("--character"), "{e}");
    let glb = data("gltf/RobotExpressive.glb");
    let (code, e) = solve(&["--map", map.to_str().unwrap(), "--character", glb.to_str().unwrap()]);
    assert!(code == Some(2) && e.contains("map.toml") && e.contains("\"NoSuchBone\""), "{e}");
}

/// `take` (CSV text) with `sensor` sliding 3 cm back and forth along its own
/// x axis (a loose strap): a mistake no check refuses.
fn sliding(take: &str, sensor: &str) -> String {
    let mut out = String::new();
    for (k, line) in take.lines().enumerate() {
        let f: Vec<&str> = line.split(',').collect();
        if k == 0 || f[2] != sensor {
            out.push_str(line);
        } else {
            let n = |i: usize| f[i].parse::<f64>().unwrap();
            let (t, w, x, y, z) = (n(1), n(6), n(7), n(8), n(9));
            // the sensor's x axis: the first column of its rotation
            let axis = [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + z * w), 2.0 * (x * z - y * w)];
            let s = 0.03 * (2.0 * std::f64::consts::PI * 0.4 * t).sin();
            let p: Vec<String> = (0..3).map(|i| format!("{:.6}", n(3 + i) + axis[i] * s)).collect();
            out.push_str(&format!("{},{},{},{},{}", f[0], f[1], f[2], p.join(","), f[6..].join(",")));
        }
        out.push('\n');
    }
    out
}

/// `--strict` exits 4 on a poor verdict with every output written, 0 on a
/// good one; without it a poor verdict exits 0.
#[test]
fn strict_exits_4_on_a_poor_verdict_with_the_outputs_written() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let good = d.join("good.csv");
    let text = simulated(d, "131_01", 3);
    std::fs::write(&good, &text).unwrap();
    let loose = d.join("loose.csv");
    std::fs::write(&loose, sliding(&text, "r_forearm")).unwrap();
    let o = run(bin().args(["solve", "--strict", "--out"]).arg(d.join("g")).arg(&good));
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    assert!(stderr(&o).contains("verdict: GOOD"), "{}", stderr(&o));
    let o = run(bin().args(["solve", "--strict", "--out"]).arg(d.join("p")).arg(&loose));
    assert_eq!(o.status.code(), Some(4), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("verdict: POOR") && err.contains("verdict is poor (--strict)") && err.contains("r_elbow"),
        "{err}"
    );
    assert!(err.contains("rigid"), "{err}");
    for f in ["motion.bvh", "calibration.json", "character.glb", "report.html"] {
        assert!(d.join("p").join(f).is_file(), "{f}");
    }
    let json = read_json(&d.join("p/calibration.json"));
    assert_eq!(json["verdict"]["overall"], "poor");
    assert_eq!(json["verdict"]["joints"]["r_elbow"]["grade"], "poor");
    let o = run(bin().args(["info"]).arg(d.join("p")));
    assert!(o.status.success(), "{}", stderr(&o));
    // the same take without --strict: written, exit 0
    let o = run(bin().args(["solve", "--quiet", "--out"]).arg(d.join("p2")).arg(&loose));
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
    // calibrate: the same rule, the subject file written
    let o = run(bin().args(["calibrate", "--strict", "--out"]).arg(d.join("loose.json")).arg(&loose));
    assert_eq!(o.status.code(), Some(4), "{}", stderr(&o));
    assert!(d.join("loose.json").is_file());
    let o = run(bin().args(["calibrate", "--strict", "--out"]).arg(d.join("good.json")).arg(&good));
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
}

/// `solve --subject` reports the new take's own gaps with the subject's
/// joint vectors: equal to the calibration's on the calibration take,
/// different on another take; the subject's figures are labelled so.
#[test]
fn solve_with_a_subject_reports_the_new_takes_own_gaps() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let rom = d.join("rom.csv");
    std::fs::write(&rom, simulated(d, "131_01", 3)).unwrap();
    let other = d.join("other.csv");
    std::fs::write(&other, simulated(d, "131_02", 5)).unwrap();
    let subject = d.join("subject.json");
    let o = run(bin().args(["calibrate", "--quiet", "--out"]).arg(&subject).arg(&rom));
    assert!(o.status.success(), "{}", stderr(&o));
    let read = |p: PathBuf| read_json(&p);
    let sub = read(subject.clone());
    let mut ratios = Vec::new();
    for (take, out) in [(&rom, "same"), (&other, "other")] {
        let o = run(bin().args(["solve", "--subject"]).arg(&subject).arg("--out").arg(d.join(out)).arg(take));
        assert!(o.status.success(), "{}", stderr(&o));
        let err = stderr(&o);
        assert!(
            err.contains("subj gap mm")
                && err.contains("take gap mm")
                && err.contains("the subject's calibration take"),
            "{err}"
        );
        let cal = read(d.join(out).join("calibration.json"));
        assert_eq!(cal["verdict"]["with_subject"], true);
        assert!(cal["subject_calibration"]["frames"].as_u64().is_some());
        let report = std::fs::read_to_string(d.join(out).join("report.html")).unwrap();
        assert!(report.contains("subject&#39;s") || report.contains("subject's"), "no subject labels");
        let mut r = Vec::new();
        for (name, j) in cal["joints"].as_object().unwrap() {
            let Some(g) = j["rms_gap_ls"].as_f64() else { continue };
            if j["kind"] == "fixed" || j.get("subject_rms_gap_ls").is_none() {
                continue;
            }
            let s = j["subject_rms_gap_ls"].as_f64().unwrap();
            // the subject's gap is the subject file's, not this take's
            assert_eq!(s, sub["joints"][name]["rms_gap_ls"].as_f64().unwrap(), "{name}");
            r.push((name.clone(), g / s));
        }
        assert!(r.len() >= 12, "{r:?}");
        ratios.push(r);
    }
    for (name, q) in &ratios[0] {
        assert!((q - 1.0).abs() < 1e-4, "{name}: the same take, ratio {q}");
    }
    let differ = ratios[1].iter().filter(|(_, q)| (q - 1.0).abs() > 0.02).count();
    assert!(differ >= 10, "{:?}", ratios[1]);
}

/// `eval --json` states the numbers the calibration stored: the same take simulated to an NPZ
/// (full precision) and solved gives a calibration.json whose `centre_radius95` and
/// `length_interval95` are eval's `radius95_mm` and `lo95_mm`/`hi95_mm` to eval's rounding
/// (0.01 mm); `calibrate --out` writes them into the subject file, and `solve --subject` states
/// the subject's.
#[test]
fn eval_states_the_intervals_the_calibration_stores() {
    let dir = tempfile::tempdir().unwrap();
    let take = dir.path().join("take.npz");
    let o = run(bin()
        .args(["simulate", "--noise", "hard", "--seed", "2", "--bvh-scale", "0.056444", "--quiet", "--out"])
        .arg(&take)
        .arg("--truth")
        .arg(dir.path().join("truth.json"))
        .arg(data("cmu/131_01.bvh")));
    assert!(o.status.success(), "{}", stderr(&o));
    let out = dir.path().join("out");
    let o = run(bin().arg("solve").arg(&take).arg("--out").arg(&out).arg("--quiet"));
    assert!(o.status.success(), "{}", stderr(&o));
    let read = read_json;
    let cal = read(&out.join("calibration.json"));
    let o = run(bin().args(["eval", "--json", "--noise", "hard", "--seed", "2"]).arg(data("cmu/131_01.bvh")));
    assert!(o.status.success(), "{}", stderr(&o));
    let e: serde_json::Value =
        serde_json::from_str(String::from_utf8_lossy(&o.stdout).lines().next().unwrap()).unwrap();
    // eval rounds to 0.01 mm
    let same = |mm: &serde_json::Value, m: &serde_json::Value| {
        (mm.as_f64().unwrap() - m.as_f64().unwrap() * 1e3).abs() <= 0.005 + 1e-6
    };
    let mut radii = 0;
    for j in e["joints"].as_array().unwrap() {
        let name = j["name"].as_str().unwrap();
        if j["spread"].is_null() {
            assert!(cal["joints"][name]["centre_radius95"].is_null(), "{name}");
            continue;
        }
        assert!(
            same(&j["spread"]["radius95_mm"], &cal["joints"][name]["centre_radius95"]),
            "{name}: {j} / {}",
            cal["joints"][name]
        );
        radii += 1;
    }
    assert!(radii >= 12, "{radii}");
    let bones = e["bone_spreads"].as_object().unwrap();
    assert!(bones.len() >= 8, "{e}");
    for (name, b) in bones {
        let s = &cal["segments"][name];
        assert_eq!(b["from"], s["length_from"], "{name}");
        assert!(
            same(&b["lo95_mm"], &s["length_interval95"][0]) && same(&b["hi95_mm"], &s["length_interval95"][1]),
            "{name}: {b} / {s}"
        );
    }
    // the subject file of `calibrate` carries them; `solve --subject` states the subject's
    let subject = dir.path().join("subject.json");
    let o = run(bin().arg("calibrate").arg(&take).arg("--out").arg(&subject));
    assert!(o.status.success(), "{}", stderr(&o));
    let s = read(&subject);
    for k in ["l_knee", "r_shoulder"] {
        assert_eq!(s["joints"][k]["centre_radius95"], cal["joints"][k]["centre_radius95"], "{k}");
    }
    assert_eq!(s["segments"]["l_thigh"]["length_interval95"], cal["segments"]["l_thigh"]["length_interval95"]);
    // and its summary says them: the knee's row its radius, the thigh its half-width
    let text = stderr(&o);
    let mm = |m: f64| format!("{:.1}", m * 1e3);
    let knee = text.lines().find(|l| l.starts_with("l_knee ")).unwrap_or_else(|| panic!("{text}"));
    let radius = mm(s["joints"]["l_knee"]["centre_radius95"].as_f64().unwrap());
    assert!(knee.split_whitespace().any(|w| w == radius), "{knee} / {radius}");
    let iv = &s["segments"]["l_thigh"]["length_interval95"];
    let half = mm(0.5 * (iv[1].as_f64().unwrap() - iv[0].as_f64().unwrap()));
    let thigh = mm(s["segments"]["l_thigh"]["length"].as_f64().unwrap());
    assert!(text.contains(&format!("l_thigh {thigh} ± {half}")), "{text}");
    let again = dir.path().join("again");
    let o = run(bin().arg("solve").arg(&take).arg("--subject").arg(&subject).arg("--out").arg(&again).arg("--quiet"));
    assert!(o.status.success(), "{}", stderr(&o));
    let w = read(&again.join("calibration.json"));
    assert_eq!(w["joints"]["l_knee"]["centre_radius95"], cal["joints"]["l_knee"]["centre_radius95"]);
    assert_eq!(w["segments"]["l_calf"]["length_interval95"], cal["segments"]["l_calf"]["length_interval95"]);
    assert_eq!(w["verdict"]["joints"]["l_knee"]["centre_radius95"], cal["joints"]["l_knee"]["centre_radius95"]);
}

/// `--offsets`: by default a take CSV's slow offsets are fitted and said in
/// calibration.json (each sensor's rms, metres), `off` leaves the positions as
/// recorded (no `offsets`, other joint vectors), and with `--subject` the
/// option is refused like every step-1 option.
#[test]
fn offsets_are_fitted_said_and_can_be_left_out() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let take = d.join("take.csv");
    std::fs::write(&take, simulated(d, "131_01", 6)).unwrap();
    let read = |p: PathBuf| read_json(&p);
    let mut cals = Vec::new();
    for (out, flag) in [("auto", None), ("off", Some("off"))] {
        let mut cmd = bin();
        cmd.args(["solve", "--quiet", "--character", "none", "--out"]).arg(d.join(out)).arg(&take);
        if let Some(f) = flag {
            cmd.args(["--offsets", f]);
        }
        let o = run(&mut cmd);
        assert!(o.status.success(), "{}", stderr(&o));
        cals.push(read(d.join(out).join("calibration.json")));
    }
    let rms = cals[0]["offsets"]["rms"].as_object().expect("offsets said");
    assert_eq!(rms.len(), 17, "{rms:?}");
    assert!(rms.values().all(|v| (0.0..0.02).contains(&v.as_f64().unwrap())));
    assert!(rms.values().any(|v| v.as_f64().unwrap() > 2e-4), "{rms:?}");
    let step = cals[0]["offsets"]["knot_interval_s"].as_f64().unwrap();
    assert!((1.5..=2.0).contains(&step), "{step}");
    assert!(cals[1].get("offsets").is_none());
    let v = |c: &serde_json::Value| c["joints"]["l_knee"]["in_parent_sensor"].clone();
    assert_ne!(v(&cals[0]), v(&cals[1]));
    // step 1's option cannot change a subject
    // the summary says them (largest first), `off` does not
    let subject = d.join("subject.json");
    let o = run(bin().args(["calibrate", "--out"]).arg(&subject).arg(&take));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("slow offsets taken out before step 1"), "{}", stderr(&o));
    let o = run(bin().args(["calibrate", "--offsets", "off", "--out"]).arg(d.join("off.json")).arg(&take));
    assert!(o.status.success() && !stderr(&o).contains("slow offsets"), "{}", stderr(&o));
    let o = run(bin()
        .args(["solve", "--quiet", "--offsets", "on", "--subject"])
        .arg(&subject)
        .arg("--out")
        .arg(d.join("s"))
        .arg(&take));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--offsets"), "{}", stderr(&o));
}

/// `--bone-lengths`: a measured forearm whose wrist only twists (the CMU 01
/// hands) is the calibrated length, stated as measured; a malformed value
/// or an unknown segment exits 2 naming the flag; with `--subject` it is a
/// step-1 option.
#[test]
fn measured_bone_lengths_are_taken_where_the_take_cannot_measure_the_bone() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(d.join("jump.csv"), simulated(d, "01_01_first300", 1)).unwrap();
    let calibrate = |extra: &[&str]| {
        run(bin().arg("calibrate").arg(d.join("jump.csv")).arg("--out").arg(d.join("s.json")).args(extra))
    };
    let o = calibrate(&["--bone-lengths", "l_forearm=0.21,r_forearm=0.2"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let s = read_json(&d.join("s.json"));
    for (bone, len) in [("l_forearm", 0.21), ("r_forearm", 0.2)] {
        let seg = &s["segments"][bone];
        assert_eq!(seg["length_from"], "measured", "{seg}");
        assert!((seg["length"].as_f64().unwrap() - len).abs() < 1e-9, "{seg}");
        let iv = seg["length_interval95"].as_array().unwrap();
        assert!((iv[0].as_f64().unwrap() - (len - 0.01)).abs() < 1e-9, "{seg}");
    }
    let wrist = &s["joints"]["l_wrist"];
    assert_eq!(wrist["rule"], "twist_measured", "{wrist}");
    assert!(stderr(&o).contains("placed at the l_forearm length measured on the subject"), "{}", stderr(&o));
    for (bad, want) in [
        ("l_forearm", "expected SEGMENT=METRES"),
        ("l_forearm=long", "is not a length in metres"),
        ("l_forarm=0.2", "--bone-lengths: the template has no segment \"l_forarm\" (did you mean l_forearm?)"),
        ("l_forearm=5", "--bone-lengths: l_forearm: 5 m is not a bone length"),
    ] {
        let o = calibrate(&["--bone-lengths", bad]);
        assert_eq!(o.status.code(), Some(2), "{bad}: {}", stderr(&o));
        assert!(stderr(&o).contains(want) && stderr(&o).contains("--bone-lengths"), "{bad}: {}", stderr(&o));
    }
    let o =
        run(bin().args(["solve", "take.csv", "--subject", "s.json", "--bone-lengths", "l_forearm=0.2", "--out", "x"]));
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--bone-lengths are step-1 options"), "{}", stderr(&o));
}

/// `eval --measured-bones`: step 1 is given the truth's lengths with a tape's
/// error (none here), which then are the bones; an unknown bone exits 2.
#[test]
fn eval_gives_step_1_the_measured_bones() {
    let o = run(bin()
        .args([
            "eval",
            "--json",
            "--noise",
            "realistic",
            "--measured-bones",
            "l_forearm,r_forearm",
            "--measured-sd",
            "0",
        ])
        .arg(data("cmu/01_01_first300.bvh")));
    assert!(o.status.success(), "{}", stderr(&o));
    let l: serde_json::Value =
        serde_json::from_str(String::from_utf8_lossy(&o.stdout).lines().next().unwrap()).unwrap();
    for b in ["l_forearm", "r_forearm"] {
        assert_eq!(l["bone_errors_mm"][b].as_f64(), Some(0.0), "{l}");
    }
    let wrist = l["joints"].as_array().unwrap().iter().find(|j| j["name"] == "l_wrist").unwrap();
    assert_eq!(wrist["rule"], "twist_measured", "{wrist}");
    let o = run(bin()
        .args(["eval", "--json", "--noise", "clean", "--measured-bones", "l_fore"])
        .arg(data("cmu/01_01_first300.bvh")));
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("--measured-bones: the truth has no bone \"l_fore\""), "{}", stderr(&o));
}
