//! `bodycal-rs landmarks`: the markdown tables of docs/recordings.md
//! ("Checked against real anatomy") and its errors.

use std::path::PathBuf;
use std::process::Command;

fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data").join(name)
}

fn landmarks(args: &[&str]) -> (Option<i32>, String, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_bodycal-rs")).arg("landmarks").args(args).output().unwrap();
    (o.status.code(), String::from_utf8_lossy(&o.stdout).into_owned(), String::from_utf8_lossy(&o.stderr).into_owned())
}

#[test]
fn racing_full_trial_tables_and_errors() {
    let file = data("c3d/kineticstoolkit/kinematics_racing_full.c3d");
    let template = data("templates/racing_arm.toml");
    let (f, t) = (file.to_str().unwrap(), template.to_str().unwrap());
    let elbow = "--joint=r_elbow=LateralEpicondyleR,MedialEpicondyleR";
    let (code, out, err) =
        landmarks(&[f, "--template", t, elbow, "--joint", "r_wrist=RadialStyloidR,UlnarStyloidR", "--replicates", "4"]);
    assert_eq!(code, Some(0), "{err}");
    assert!(out.contains("4 replicates of 70-frame blocks, each recalibrated"), "{out}");
    for fit in ["bodycal", "bodycal, no soft tissue", "plain eq. (6)"] {
        for joint in ["r_elbow | LateralEpicondyleR+MedialEpicondyleR", "r_wrist | RadialStyloidR+UlnarStyloidR"] {
            assert!(out.contains(&format!("| {joint} | {fit} | ball | ")), "{joint} {fit}:\n{out}");
        }
    }
    assert!(out.contains("| MedialEpicondyleR | r_upperarm | 700 | 0.0 | 0.0 |"), "{out}");
    // a misspelt landmark, a malformed spec, a tracker CSV without markers: exit 2 with the reason
    let (code, _, err) = landmarks(&[f, "--template", t, "--joint", "r_elbow=LateralEpicondyleR,MedialEpicondyl"]);
    assert_eq!(code, Some(2));
    assert!(err.contains("landmark \"MedialEpicondyl\" of joint r_elbow is not in the file"), "{err}");
    // and the names the file has, to pick from
    assert!(
        err.contains("its markers: ") && err.contains("MedialEpicondyleR") && err.contains("RadialStyloidR"),
        "{err}"
    );
    let (code, _, err) = landmarks(&[f, "--template", t, "--joint", "r_elbow"]);
    assert!(code == Some(2) && err.contains("expected JOINT=MARKER_A,MARKER_B or JOINT=MARKER"), "{err}");
    let csv = data("tracker6dof/vr-trackers/000_tracker_data_record.csv");
    let vr = data("templates/vr_wrist.toml");
    let (code, _, err) = landmarks(&[
        csv.to_str().unwrap(),
        "--template",
        vr.to_str().unwrap(),
        "--column-map",
        "vr-trackers",
        "--joint",
        "r_wrist=A,B",
    ]);
    assert!(code == Some(2) && err.contains("no marker positions, so no landmarks"), "{err}");
}

/// `--no-soft-tissue` takes every sensor as rigid: on the three-segment racing arm the refit
/// passes its acceptance test (it closes the gaps) yet moves the wrist away from the styloids,
/// so the flag is what a user of such a rig needs (docs/recordings.md).
/// `bodycal-rs calibrate` of the racing trial with `template` and `extra` flags: its exit code,
/// the subject file written to `out` (when it succeeded) and stderr.
fn calibrate_racing(
    template: &str,
    extra: &[&str],
    out: &std::path::Path,
) -> (Option<i32>, Option<serde_json::Value>, String) {
    let o = Command::new(env!("CARGO_BIN_EXE_bodycal-rs"))
        .arg("calibrate")
        .arg(data("c3d/kineticstoolkit/kinematics_racing_full.c3d"))
        .arg("--template")
        .arg(data(template))
        .args(extra)
        .arg("--out")
        .arg(out)
        .output()
        .unwrap();
    let json = o.status.success().then(|| serde_json::from_str(&std::fs::read_to_string(out).unwrap()).unwrap());
    (o.status.code(), json, String::from_utf8_lossy(&o.stderr).into_owned())
}

#[test]
fn no_soft_tissue_flag_keeps_the_plain_sensors() {
    let dir = tempfile::tempdir().unwrap();
    let models = |extra: &[&str], name: &str| -> usize {
        let (_, json, err) = calibrate_racing("templates/racing_upperarm.toml", extra, &dir.path().join(name));
        let json = json.unwrap_or_else(|| panic!("{err}"));
        json["model"]["soft_tissue"]["sensors"].as_array().map_or(0, |a| a.len())
    };
    assert!(models(&[], "default.json") > 0, "the refit is accepted on this rig by default");
    assert_eq!(models(&["--no-soft-tissue"], "rigid.json"), 0);
}

/// `--joint-fit`: the default least-gap fit and the seed's squares give different elbows on the
/// racing arm, each recorded as its placement in the subject file; a wrong value is a usage
/// error (exit 2).
#[test]
fn joint_fit_flag_chooses_the_criterion() {
    let dir = tempfile::tempdir().unwrap();
    let run = |extra: &[&str]| {
        let (code, json, err) = calibrate_racing("templates/racing_arm.toml", extra, &dir.path().join("subject.json"));
        (code, json.map(|v| v["joints"]["r_elbow"].clone()), err)
    };
    let (_, lengths, err) = run(&[]);
    let lengths = lengths.unwrap_or_else(|| panic!("{err}"));
    let (_, squares, _) = run(&["--joint-fit", "squares"]);
    let squares = squares.unwrap();
    assert_eq!(lengths["placement"], "least gap lengths (eq. 6 reweighted)", "{lengths}");
    assert_eq!(squares["placement"], "least squares (eq. 6)", "{squares}");
    let v = |j: &serde_json::Value| -> Vec<f64> {
        j["in_parent_sensor"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect()
    };
    let moved = v(&lengths).iter().zip(v(&squares)).map(|(a, b)| (a - b).powi(2)).sum::<f64>().sqrt();
    assert!(moved > 1e-3, "the elbow moved {moved} m");
    let (code, _, err) = run(&["--joint-fit", "median"]);
    assert!(code == Some(2) && err.contains("--joint-fit"), "{err}");
}

/// `--landmarks-from`: the propulsion trial has no reconstructed landmarks; the full trial's are
/// carried over as points of its clusters and listed under the tables; one that neither file
/// has is an error naming both (exit 2).
#[test]
fn landmarks_from_another_trial() {
    let file = data("c3d/kineticstoolkit/kinematics_racing_propulsion_300.c3d");
    let full = data("c3d/kineticstoolkit/kinematics_racing_full.c3d");
    let template = data("templates/racing_arm.toml");
    let (f, t, from) = (file.to_str().unwrap(), template.to_str().unwrap(), full.to_str().unwrap());
    let elbow = "--joint=r_elbow=LateralEpicondyleR,MedialEpicondyleR";
    let (code, _, err) = landmarks(&[f, "--template", t, elbow, "--replicates", "0"]);
    assert!(
        code == Some(2) && err.contains("landmark \"MedialEpicondyleR\" of joint r_elbow is not in the file"),
        "{err}"
    );
    let (code, out, err) = landmarks(&[f, "--template", t, elbow, "--replicates", "4", "--landmarks-from", from]);
    assert_eq!(code, Some(0), "{err}");
    assert!(out.contains("| r_elbow | LateralEpicondyleR+MedialEpicondyleR | bodycal | ball | 300 | "), "{out}");
    assert!(out.contains("Landmarks carried over from"), "{out}");
    assert!(out.contains("| MedialEpicondyleR | r_upperarm | 700 | 0.00 |"), "{out}");
    let (code, _, err) = landmarks(&[f, "--template", t, "--joint=r_elbow=Trochlea", "--landmarks-from", from]);
    assert!(code == Some(2) && err.contains("\"Trochlea\" is in neither"), "{err}");
}
