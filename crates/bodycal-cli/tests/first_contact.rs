//! A user's first minutes with their own recording: a C3D opens without a
//! template (`info`, `template --from`), and the mistakes that give wrong
//! numbers (quaternion order, units, up axis) are refused before solving,
//! each with its fix and the flag that overrides it (docs/formats.md,
//! "Checks before solving").

use bodycal_core::io::c3d::{read_c3d, C3dOptions};
use bodycal_core::subject::template::Template;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn bin() -> Command {
    Command::new(env!("CARGO_BIN_EXE_bodycal-rs"))
}

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data").join(name)
}

fn c3d(name: &str) -> PathBuf {
    data(&format!("c3d/kineticstoolkit/{name}.c3d"))
}

fn run(cmd: &mut Command) -> Output {
    cmd.output().expect("run bodycal-rs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// A simulated take (CMU 131_01, realistic noise) written as CSV.
fn take(dir: &Path) -> PathBuf {
    let take = dir.join("take.csv");
    let o = run(bin()
        .args(["simulate", "--seed", "2", "--quiet", "--out"])
        .arg(&take)
        .arg("--truth")
        .arg(dir.join("truth.json"))
        .arg(data("cmu/131_01.bvh")));
    assert!(o.status.success(), "{}", stderr(&o));
    take
}

/// `take` rewritten by `f(columns)` on every row after the header.
fn rewrite(take: &Path, out: &Path, f: impl Fn(&mut Vec<String>)) {
    let text = std::fs::read_to_string(take).unwrap();
    let mut lines = text.lines();
    let mut o = format!("{}\n", lines.next().unwrap());
    for l in lines {
        let mut c: Vec<String> = l.split(',').map(str::to_string).collect();
        f(&mut c);
        o.push_str(&c.join(","));
        o.push('\n');
    }
    std::fs::write(out, o).unwrap();
}

/// Asserts exit 2, every `expect` in the message and no output written.
fn assert_refused(o: &Output, out: &Path, expect: &[&str]) {
    let e = stderr(o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    for x in expect {
        assert!(e.contains(x), "expected {x:?} in {e}");
    }
    assert!(!out.join("motion.bvh").exists() && !out.join("calibration.json").exists(), "partial output: {e}");
}

#[test]
fn info_lists_a_c3ds_markers_without_a_template() {
    let o = run(bin().arg("info").arg(c3d("walk_3")));
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    for line in ["frames: 3 (first frame 253)", "rate: 100.000 Hz", "units: mm (POINT:UNITS", "markers: 96"] {
        assert!(out.contains(line), "{line:?} in {out}");
    }
    assert!(out.contains("| 1 | PELO | 3 | 0 | 0 | 0 |"), "{out}");
    // the racing crop has gaps: each marker's row counts them as the file holds them
    let path = c3d("kinematics_racing_propulsion_300");
    let o = run(bin().arg("info").arg(&path));
    assert!(o.status.success(), "{}", stderr(&o));
    let out = stdout(&o);
    let rec = read_c3d(&path, &C3dOptions::default()).unwrap();
    let mut with_gaps = 0;
    for (i, label) in rec.labels.iter().enumerate() {
        let seen: Vec<bool> = (0..rec.frames).map(|f| rec.points[f * rec.labels.len() + i].is_finite()).collect();
        let missing = seen.iter().filter(|s| !**s).count();
        let gaps = (0..rec.frames).filter(|&f| !seen[f] && (f == 0 || seen[f - 1])).count();
        let row = format!("| {} | {label} | {} | {missing} | {gaps} |", i + 1, rec.frames - missing);
        assert!(out.contains(&row), "{row:?} in {out}");
        with_gaps += (gaps > 0) as usize;
    }
    assert!(with_gaps > 5, "{with_gaps} markers with gaps");
    assert!(out.contains("template --from"), "{out}");
}

#[test]
fn a_c3d_solved_without_a_template_says_what_to_do() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("out");
    let o = run(bin().arg("solve").arg(c3d("walk_3")).arg("--out").arg(&out).arg("--quiet"));
    assert_refused(&o, &out, &["96 markers", "--template FILE", "bodycal-rs template --from", "bodycal-rs info"]);
    assert!(!stderr(&o).contains("template default template"), "{}", stderr(&o));
}

/// The proposed template's segments: (name, parent name, markers).
fn segments(t: &Template) -> Vec<(String, Option<String>, Vec<String>)> {
    t.segments
        .iter()
        .map(|s| (s.name.clone(), s.parent.map(|p| t.segments[p].name.clone()), s.markers.clone().unwrap_or_default()))
        .collect()
}

fn propose(name: &str) -> (String, Template) {
    let o = run(bin().args(["template", "--from"]).arg(c3d(name)));
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    let t = Template::from_toml_str(&text, "proposed").unwrap_or_else(|e| panic!("{e}\n{text}"));
    (text, t)
}

/// The documented template's marker clusters (data/templates), in its
/// tree: (markers, parent's markers).
fn documented(file: &str) -> Vec<(Vec<String>, Option<Vec<String>>)> {
    let t = Template::from_file(&data(&format!("templates/{file}"))).unwrap();
    t.segments
        .iter()
        .map(|s| (s.markers.clone().unwrap(), s.parent.map(|p| t.segments[p].markers.clone().unwrap())))
        .collect()
}

#[test]
fn template_from_the_racing_trial_finds_its_nine_clusters() {
    let (text, t) = propose("kinematics_racing_propulsion_300");
    let segs = segments(&t);
    let mut names: Vec<&str> = segs.iter().map(|s| s.0.as_str()).collect();
    names.sort_unstable();
    // data/c3d/kineticstoolkit/README.md: 3-marker clusters on head, scapulae, arms, forearms, gloves
    assert_eq!(names, ["ArmL", "ArmR", "ForearmL", "ForearmR", "GloveL", "GloveR", "Head", "ScapulaL", "ScapulaR"]);
    for (name, _, markers) in &segs {
        assert_eq!(markers, &(1..=3).map(|k| format!("{name}{k}")).collect::<Vec<_>>());
    }
    // the right arm is the documented template's chain (racing_arm.toml):
    // scapula - upper arm - forearm - glove, each the parent of the next
    for (markers, parent) in documented("racing_arm.toml").into_iter().skip(1) {
        let seg = segs.iter().find(|s| s.2 == markers).unwrap_or_else(|| panic!("{markers:?} in {text}"));
        let p = segs.iter().find(|s| Some(&s.0) == seg.1.as_ref()).unwrap();
        assert_eq!(Some(&p.2), parent.as_ref(), "parent of {}: {text}", seg.0);
    }
    // the landmarks and single markers stay out, and the text says so
    assert!(text.contains("Markers in no cluster (landmarks, single markers): Probe1,"), "{text}");
    assert!(text.contains("Sternum") && text.contains("LateralEpicondyleR"), "{text}");
    // and the proposal solves as it is
    let dir = tempfile::tempdir().unwrap();
    let tpl = dir.path().join("t.toml");
    std::fs::write(&tpl, &text).unwrap();
    let out = dir.path().join("out");
    let o = run(bin()
        .arg("calibrate")
        .arg(c3d("kinematics_racing_propulsion_300"))
        .arg("--template")
        .arg(&tpl)
        .arg("--out")
        .arg(out.join("s.json"))
        .arg("--quiet"));
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn template_from_the_basketball_trial_finds_the_arm_and_leaves_the_wheelchair_out() {
    for crop in ["kinematics_basket_sprint_1400_400", "kinematics_basket_sprint_1300_900"] {
        let (text, t) = propose(crop);
        let segs = segments(&t);
        // basket_arm.toml: ArmL:Marker1-4 (root), ForearmL:Marker1-4 (its child)
        let doc = documented("basket_arm.toml");
        assert_eq!(segs.len(), 2, "{text}");
        assert_eq!(segs[0].2, doc[0].0, "{text}");
        assert_eq!(segs[1].2, doc[1].0, "{text}");
        assert_eq!(segs[1].1.as_deref(), Some("ArmL"), "{text}");
        // the wheelchair's two clusters are found but are not the body
        for c in ["WheelchairL", "SWL"] {
            assert!(text.contains(&format!("# name = \"{c}\"")), "{c} in {text}");
        }
        assert!(text.contains("BodyL:Forehead") && text.contains("BodyL:LateralEpicondyleL"), "{text}");
    }
}

#[test]
fn quaternions_in_the_other_order_are_refused_and_accepted_when_said() {
    let dir = tempfile::tempdir().unwrap();
    let take = take(dir.path());
    // scipy's scalar-last order in the columns qw,qx,qy,qz
    let xyzw = dir.path().join("xyzw.csv");
    rewrite(&take, &xyzw, |c| c[6..10].rotate_left(1));
    let out = dir.path().join("out");
    let o = run(bin().arg("solve").arg(&xyzw).arg("--out").arg(&out).arg("--quiet"));
    assert_refused(&o, &out, &["look scalar-last (x, y, z, w)", "--quaternion-order xyzw", "--quaternion-order wxyz"]);
    // the finding: the joints fit far better in the other order
    let e = stderr(&o);
    let mm: Vec<f64> = e.split(" mm").filter_map(|s| s.rsplit(' ').next()?.parse().ok()).collect();
    assert!(mm.len() == 2 && mm[0] > 4.0 * mm[1], "{e}");
    // said: read scalar last, the same calibration as the take in its own order
    let a = dir.path().join("a.json");
    let b = dir.path().join("b.json");
    let o = run(bin().arg("calibrate").arg(&xyzw).args(["--quaternion-order", "xyzw", "--quiet", "--out"]).arg(&a));
    assert!(o.status.success(), "{}", stderr(&o));
    let o = run(bin().arg("calibrate").arg(&take).args(["--quiet", "--out"]).arg(&b));
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    // the take in its own order is not refused, and wxyz said keeps the file as it is
    let o = run(bin().arg("calibrate").arg(&xyzw).args(["--quaternion-order", "wxyz", "--quiet", "--out"]).arg(&a));
    assert!(o.status.success(), "{}", stderr(&o));
}

#[test]
fn a_body_of_the_wrong_size_is_refused_unless_accepted() {
    let dir = tempfile::tempdir().unwrap();
    let take = take(dir.path());
    let out = dir.path().join("out");
    let o = run(bin().arg("solve").arg(&take).args(["--units", "mm", "--quiet", "--out"]).arg(&out));
    assert_refused(
        &o,
        &out,
        &["read in millimetres, the sensors span 1.", "a body spans 0.5-3 m", "(--units m)", "pass --accept units"],
    );
    // the same in kilometres: metres read as millimetres are too small, these too large
    let km = dir.path().join("km.csv");
    rewrite(&take, &km, |c| {
        for v in &mut c[3..6] {
            if let Ok(x) = v.parse::<f64>() {
                *v = format!("{}", x * 1000.0);
            }
        }
    });
    let o = run(bin().arg("calibrate").arg(&km).args(["--quiet", "--out"]).arg(out.join("s.json")));
    assert_refused(&o, &out, &["read in metres, the sensors span 1", "the file may be in millimetres (--units mm)"]);
    let o = run(bin().arg("calibrate").arg(&km).args(["--units", "mm", "--quiet", "--out"]).arg(out.join("s.json")));
    assert!(o.status.success(), "{}", stderr(&o));
    let o = run(bin()
        .arg("calibrate")
        .arg(&take)
        .args(["--units", "mm", "--accept", "units", "--quiet", "--out"])
        .arg(out.join("s.json")));
    assert!(!stderr(&o).contains("--accept units"), "{}", stderr(&o));
}

#[test]
fn the_up_axis_is_found_and_a_wrong_one_refused() {
    let dir = tempfile::tempdir().unwrap();
    let take = take(dir.path());
    // auto on the Y-up simulation: +y, said, and the same files as --up +y
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    let o = run(bin().arg("solve").arg(&take).arg("--out").arg(&a));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o)
            .contains("up +y (auto: the head and chest sensors (chest, skull) sit above the feet and pelvis sensors"),
        "{}",
        stderr(&o)
    );
    let o = run(bin().arg("solve").arg(&take).args(["--up", "+y", "--quiet", "--out"]).arg(&b));
    assert!(o.status.success(), "{}", stderr(&o));
    for f in ["motion.bvh", "calibration.json", "character.glb"] {
        assert_eq!(std::fs::read(a.join(f)).unwrap(), std::fs::read(b.join(f)).unwrap(), "{f}");
    }
    // the take turned Z-up, (x, y, z) -> (x, -z, y), positions and rotations
    let zup = dir.path().join("zup.csv");
    rewrite(&take, &zup, |c| {
        if c[3].is_empty() {
            return;
        }
        let n = |i: usize| c[i].parse::<f64>().unwrap();
        let (y, z, qy, qz) = (n(4), n(5), n(8), n(9));
        // q' = r q with r = 90 deg about +x: (w, x, y, z) -> the rotated quaternion
        let (s, w, x) = (std::f64::consts::FRAC_1_SQRT_2, n(6), n(7));
        let q = [s * (w - x), s * (x + w), s * (qy - qz), s * (qz + qy)];
        c[4] = format!("{}", -z);
        c[5] = format!("{y}");
        for (k, v) in q.iter().enumerate() {
            c[6 + k] = format!("{v}");
        }
    });
    let out = dir.path().join("z");
    let o = run(bin().arg("calibrate").arg(&zup).arg("--out").arg(out.join("s.json")));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("up +z (auto:"), "{}", stderr(&o));
    let s: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(out.join("s.json")).unwrap()).unwrap();
    assert_eq!(s["model"]["up"], serde_json::json!([0.0, 0.0, 1.0]));
    let refused = dir.path().join("r");
    let o = run(bin().arg("solve").arg(&zup).args(["--up", "+y", "--quiet", "--out"]).arg(&refused));
    assert_refused(
        &o,
        &refused,
        &["--up +y disagrees with the take", "along +z in", "pass --up +z", "pass --accept up"],
    );
    let o = run(bin()
        .arg("calibrate")
        .arg(&zup)
        .args(["--up", "+y", "--accept", "up", "--quiet", "--out"])
        .arg(out.join("t.json")));
    assert!(o.status.success(), "{}", stderr(&o));
    // an arm without head or feet: auto cannot tell and keeps +y, saying so
    let o = run(bin()
        .arg("calibrate")
        .arg(c3d("kinematics_racing_propulsion_300"))
        .arg("--template")
        .arg(data("templates/racing_arm.toml"))
        .arg("--out")
        .arg(out.join("arm.json")));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stderr(&o).contains("up +y (auto could not tell: the template names no head or chest sensor"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn messages_say_things_once_and_plainly() {
    let dir = tempfile::tempdir().unwrap();
    let missing = dir.path().join("nope.csv");
    let o = run(bin().arg("solve").arg(&missing).arg("--out").arg(dir.path().join("o")));
    assert_eq!(o.status.code(), Some(2));
    assert_eq!(stderr(&o).matches("nope.csv").count(), 1, "{}", stderr(&o));
    let take = take(dir.path());
    let o = run(bin().arg("solve").arg(&take).args(["--threads", "1", "--out"]).arg(dir.path().join("o")));
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(stderr(&o).contains("frames, 1 thread)"), "{}", stderr(&o));
    // help texts name every input format the command reads
    for cmd in ["solve", "calibrate", "info", "landmarks", "template"] {
        let o = run(bin().args([cmd, "--help"]));
        let h = stdout(&o);
        let need: &[&str] = match cmd {
            "landmarks" => &["C3D"],
            "template" => &["CSV", "NPZ", "C3D", "tracker CSV"],
            _ => &["CSV", "NPZ", "C3D", "tracker CSV"],
        };
        for f in need {
            assert!(h.contains(f), "{cmd} --help names {f}: {h}");
        }
    }
}
