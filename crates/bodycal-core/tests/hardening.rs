//! Bad numbers never reach an output, chains of any length, subjects
//! checked against their template, outputs replaced as a set.

mod common;

use bodycal_core::analysis::simulate::NoiseLevel;
use bodycal_core::error::ErrorKind;
use bodycal_core::export::set::{status, SetStatus, MARKER};
use bodycal_core::export::{write_outputs, ExportOptions};
use bodycal_core::solve::{self, NoProgress, SolveOptions};
use bodycal_core::subject::template::{Template, DEFAULT_TOML};

/// The default template with its 3-segment spine replaced by `n` segments.
fn long_spine(n: usize) -> Template {
    let t = DEFAULT_TOML;
    let a = t.find("[[segment]]\nname = \"l5\"").unwrap();
    let b = t.find("[[segment]]\nname = \"chest\"").unwrap();
    let mut spine = String::new();
    for k in 0..n {
        let parent = if k == 0 { "pelvis".to_string() } else { format!("v{}", k - 1) };
        let y = 1.0568 + (1.4951 - 1.0568) * k as f64 / n as f64;
        spine.push_str(&format!(
            "[[segment]]\nname = \"v{k}\"\nparent = \"{parent}\"\njoint = \"jv{k}\"\nrest = \"+y\"\nprior = [0.0028, {y:.4}, -0.0776]\n\n"
        ));
    }
    let text =
        format!("{}{}{}", &t[..a], spine, t[b..].replacen("parent = \"t10\"", &format!("parent = \"v{}\"", n - 1), 1));
    Template::from_toml_str(&text, "long.toml").unwrap()
}

/// A chain of 24 unsensored segments (longer than the 16 points kept on the
/// stack) is solved and closed, every number finite.
#[test]
fn chains_of_any_length_are_solved() {
    let (take, _) = common::take(&["131_02"], NoiseLevel::Realistic, 2);
    let template = long_spine(24);
    assert_eq!(template.chains[0].segments.len(), 24);
    let sol = solve::solve(&take, &template, &SolveOptions::default(), &NoProgress).unwrap();
    sol.check_finite().unwrap();
    assert!(sol.report.chain_gap_max < 1e-3, "chain gap {} m", sol.report.chain_gap_max);
    let dir = tempfile::tempdir().unwrap();
    write_outputs(&sol, &ExportOptions::default(), dir.path()).unwrap();
    let bvh = std::fs::read_to_string(dir.path().join("motion.bvh")).unwrap();
    assert!(!bvh.contains("NaN") && !bvh.contains("inf"));
    assert!(bvh.contains("JOINT jv23"));
}

/// The last line of defence: a solution holding a NaN is refused before any
/// file is written (an internal error naming the field), and the directory
/// keeps its previous complete set.
#[test]
fn no_output_is_written_with_a_non_finite_number() {
    let (take, _) = common::take(&["131_02"], NoiseLevel::Clean, 4);
    let mut sol = solve::solve(&take, &Template::default_template(), &SolveOptions::default(), &NoProgress).unwrap();
    let dir = tempfile::tempdir().unwrap();
    write_outputs(&sol, &ExportOptions::default(), dir.path()).unwrap();
    let before = std::fs::read(dir.path().join(MARKER)).unwrap();
    let n = sol.segments();
    sol.joined[7 * n + 3].t.y = f64::NAN;
    let e = write_outputs(&sol, &ExportOptions::default(), dir.path()).unwrap_err();
    assert_eq!(e.kind(), ErrorKind::Internal);
    let name = &sol.subject.segments[3].name;
    assert!(e.to_string().contains(&format!("the pose of segment {name:?} in frame 7")), "{e}");
    assert_eq!(std::fs::read(dir.path().join(MARKER)).unwrap(), before);
    assert!(matches!(status(dir.path()).unwrap(), (SetStatus::Complete { .. }, ref l) if l.is_empty()));
    let listing: Vec<String> =
        std::fs::read_dir(dir.path()).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
    assert!(listing.iter().all(|n| !n.starts_with(".bodycal-staging")), "{listing:?}");
}

/// A change made to a subject file's `model`.
type Change = Box<dyn Fn(&mut serde_json::Value)>;

/// A subject file is checked against its own template: every list as long
/// as the template says, every number finite and plausible, the message
/// naming the key.
#[test]
fn subject_files_are_checked_against_their_template() {
    let (take, _) = common::take(&["131_02"], NoiseLevel::Clean, 4);
    let cal = bodycal_core::calibrate::calibrate(&take, &Template::default_template(), &Default::default()).unwrap();
    let doc = serde_json::json!({ "model": bodycal_core::subject::file::model_json(&cal.subject, &cal.report) });
    bodycal_core::subject::file::from_json(&doc, "s.json").unwrap();
    let cases: Vec<(&str, Change, &str)> = vec![
        (
            "chain_bone_lengths",
            Box::new(|m| m["chain_bone_lengths"][0] = 0.0.into()),
            "s.json: chain_bone_lengths[0]: 0: expected a length above 0",
        ),
        ("chain_bone_lengths", Box::new(|m| m["chain_bone_lengths"][0] = (-0.1).into()), "chain_bone_lengths[0]: -0.1"),
        ("chain_bone_lengths", Box::new(|m| m["chain_bone_lengths"][0] = 1e308.into()), "chain_bone_lengths[0]: 1e308"),
        (
            "chain_bone_lengths",
            Box::new(|m| m["chain_bone_lengths"].as_array_mut().unwrap().truncate(1)),
            "chain_bone_lengths: 1 entries, its template has 2 chains",
        ),
        (
            "in_parent",
            Box::new(|m| m["joints"][3]["in_parent"] = serde_json::json!([1e300, 0, 0])),
            ".in_parent: [1e300, 0, 0] is more than 5 m long",
        ),
        (
            "proximal",
            Box::new(|m| m["segments"][2]["proximal"] = serde_json::json!([1e308, 0, 0])),
            "(\"l_calf\").proximal: [1e308, 0, 0]",
        ),
        ("length", Box::new(|m| m["segments"][2]["length"] = 0.0.into()), "(\"l_calf\").length: 0"),
        ("name", Box::new(|m| m["segments"][2]["name"] = "knee".into()), "segments[2] (\"l_calf\").name: \"knee\""),
        ("prior_scale", Box::new(|m| m["prior_scale"] = 1e300.into()), "prior_scale: 1e300"),
        ("up", Box::new(|m| m["up"] = serde_json::json!([0, 2, 0])), "up: [0, 2, 0] is not a unit vector"),
    ];
    for (what, change, said) in cases {
        let mut bad = doc.clone();
        change(&mut bad["model"]);
        let e = bodycal_core::subject::file::from_json(&bad, "s.json").map(|_| ()).unwrap_err();
        assert!(e.to_string().contains(said), "{what}: {e}");
        assert_eq!(e.kind(), ErrorKind::Input, "{what}");
    }
}
