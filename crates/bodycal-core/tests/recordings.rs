//! Real recordings in: C3D markers (kineticstoolkit's wheelchair racing and
//! basketball files, a Vicon walk), marker clusters as sensors, and the
//! SteamVR tracker log through the `vr-trackers` column map. The known values
//! were cross-checked with ezc3d 1.7 / numpy + scipy (see each test).

use bodycal_core::io::c3d::{parse_c3d, read_c3d, C3dOptions};
use bodycal_core::io::cluster::{clusters_to_take, ClusterOptions};
use bodycal_core::io::tracker::{read_tracker, ColumnMap};
use bodycal_core::io::ReadOptions;
use bodycal_core::io::{read_recording, Format};
use bodycal_core::maths::{Mat3, Vec3};
use bodycal_core::subject::template::Template;
use bodycal_core::take::Units;
use std::path::{Path, PathBuf};

fn data(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data").join(rel)
}

fn c3d(name: &str) -> PathBuf {
    data(&format!("c3d/kineticstoolkit/{name}.c3d"))
}

fn racing_arm() -> Template {
    Template::from_file(&data("templates/racing_arm.toml")).unwrap()
}

fn close(a: Vec3, b: [f64; 3]) -> bool {
    (a - Vec3::from(b)).length() < 1e-6
}

fn missing(points: &[Vec3]) -> usize {
    points.iter().filter(|p| p.is_nan()).count()
}

#[test]
fn racing_probing_trial_reads_like_ezc3d() {
    let r = read_c3d(&c3d("kinematics_racing_probing_acromion_R"), &C3dOptions::default()).unwrap();
    assert_eq!((r.labels.len(), r.frames, r.rate, r.units_scale_to_m), (41, 140, 69.5, 1.0));
    assert_eq!(&r.labels[..3], ["Probe1", "Probe2", "Probe3"]);
    assert_eq!(r.labels[40], "GloveR3");
    // ezc3d 1.7: c['data']['points'][:3, labels.index(...), frame]
    let arm = r.marker_index("ArmR1").unwrap();
    assert!(close(r.point(10, arm), [-0.7460350394248962, 1.1147468090057373, 0.07381859421730042]));
    let glove = r.marker_index("GloveR2").unwrap();
    assert!(close(r.point(77, glove), [-0.4515243470668793, 0.7876589298248291, 0.05219043418765068]));
    assert_eq!(missing(&r.points), 2); // ezc3d: 2 NaN samples
}

#[test]
fn racing_propulsion_and_basket_sprint_crops() {
    let r = read_c3d(&c3d("kinematics_racing_propulsion_300"), &C3dOptions::default()).unwrap();
    assert_eq!((r.labels.len(), r.frames), (41, 300));
    assert!((r.rate - 69.99261474609375).abs() < 1e-9);
    let arm = r.marker_index("ArmR1").unwrap();
    assert!(close(r.point(10, arm), [-0.31845957040786743, 1.20517098903656, 0.01813707873225212]));
    assert_eq!(missing(&r.points), 2734); // stored as NaN; ezc3d: 2734
                                          // OptiTrack Motive: prefixed labels, missing = residual -1 with zero coordinates
    let r = read_c3d(&c3d("kinematics_basket_sprint_1400_400"), &C3dOptions::default()).unwrap();
    assert_eq!((r.labels.len(), r.frames, r.rate), (26, 400, 120.0));
    assert_eq!(r.labels[3], "ArmL:Marker1");
    assert!(close(r.point(100, 3), [-4.156564712524414, 0.40625447034835815, 0.8618506193161011]));
    assert_eq!(missing(&r.points), 1256); // ezc3d: 1256
    assert!(r.residuals.iter().filter(|x| **x < 0.0).count() == 1256);
}

#[test]
fn vicon_walk_in_mm_with_analog_data() {
    // 96 points, 4960 analog words per frame, POINT:UNITS "mm", POINT:SCALE -0.01
    let path = c3d("walk_3");
    let r = read_c3d(&path, &C3dOptions::default()).unwrap();
    assert_eq!((r.labels.len(), r.frames, r.rate, r.units_scale_to_m), (96, 3, 100.0, 0.001));
    let at = |l: &str, f: usize| r.point(f, r.marker_index(l).unwrap()) * 1000.0;
    // ezc3d, in mm
    assert!((at("RASI", 0) - Vec3::new(109.31725311279297, 200.87742614746094, 885.2628784179688)).length() < 1e-3);
    assert!((at("RTOE", 2) - Vec3::new(72.72773742675781, 251.17498779296875, 49.018123626708984)).length() < 1e-3);
    assert_eq!(missing(&r.points), 9); // ezc3d: 9
    let mm = C3dOptions { units: Units::Mm, ..Default::default() };
    assert!(read_c3d(&path, &mm).is_ok());
    let e = read_c3d(&path, &C3dOptions { units: Units::Cm, ..Default::default() })
        .unwrap_err()
        .message_for(bodycal_core::error::Caller::Cli);
    assert!(e.ends_with("walk_3.c3d: --units cm disagrees with the file's POINT:UNITS \"mm\""), "{e}");
}

#[test]
fn truncated_c3d_is_a_clear_error_and_no_byte_flip_panics() {
    let bytes = std::fs::read(c3d("kinematics_racing_probing_acromion_R")).unwrap();
    let e = parse_c3d(&bytes[..60_000], "take.c3d", &C3dOptions::default()).unwrap_err().to_string();
    assert!(e.starts_with("take.c3d: truncated: the data section needs 91840 bytes, the file has 57952"), "{e}");
    for n in (0..4096).chain((4096..bytes.len()).step_by(331)) {
        let _ = parse_c3d(&bytes[..n], "take.c3d", &C3dOptions::default());
    }
    let mut x: u64 = 7;
    for _ in 0..3000 {
        let mut b = bytes[..2048 + 656 * 2].to_vec(); // header, parameters, two frames
        for _ in 0..3 {
            x = x.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            let i = (x >> 33) as usize % b.len();
            b[i] ^= 1 << ((x >> 29) & 7);
        }
        let _ = parse_c3d(&b, "take.c3d", &C3dOptions::default());
    }
}

#[test]
fn racing_right_arm_clusters_fit_within_a_couple_of_mm() {
    let t = racing_arm();
    assert_eq!(t.sensors(), ["r_scapula", "r_upperarm", "r_forearm", "r_hand"]);
    for (name, limits) in [
        ("kinematics_racing_propulsion_300", [2.0, 1.0, 1.0, 1.0]),
        ("kinematics_racing_probing_acromion_R", [2.0, 1.0, 1.0, 1.0]),
    ] {
        let rec = read_c3d(&c3d(name), &C3dOptions::default()).unwrap();
        let ct = clusters_to_take(&rec, &t, &ClusterOptions::default()).unwrap();
        assert_eq!(ct.take.frames, rec.frames);
        for (fit, lim) in ct.fits.iter().zip(limits) {
            let present = fit.residuals.iter().filter(|r| r.is_finite()).count();
            eprintln!(
                "{name} {}: rms {:.3} mm over {present} frames, {} full, {} too few",
                fit.segment,
                fit.rms() * 1000.0,
                fit.full_frames,
                fit.too_few
            );
            assert!(fit.rms() * 1000.0 < lim, "{name} {}: {} mm", fit.segment, fit.rms() * 1000.0);
        }
        // rotations are proper and the origin is the cluster's centroid
        let (f, s) = (20, 1);
        assert!((ct.take.rotation(f, s).determinant() - 1.0).abs() < 1e-9);
        let c: Vec3 =
            ["ArmR1", "ArmR2", "ArmR3"].iter().map(|m| rec.point(f, rec.marker_index(m).unwrap())).sum::<Vec3>() / 3.0;
        assert!((ct.take.position(f, s) - c).length() < 2e-3);
    }
}

#[test]
fn basket_sprint_four_marker_clusters() {
    let text = r#"
[[segment]]
name = "l_upperarm"
markers = ["ArmL:Marker1", "ArmL:Marker2", "ArmL:Marker3", "ArmL:Marker4"]
[[segment]]
name = "l_forearm"
parent = "l_upperarm"
joint = "l_elbow"
markers = ["ForearmL:Marker1", "ForearmL:Marker2", "ForearmL:Marker3", "ForearmL:Marker4"]
"#;
    let t = Template::from_toml_str(text, "basket.toml").unwrap();
    let rec = read_c3d(&c3d("kinematics_basket_sprint_1400_400"), &C3dOptions::default()).unwrap();
    let ct = clusters_to_take(&rec, &t, &ClusterOptions::default()).unwrap();
    for fit in &ct.fits {
        let present = fit.residuals.iter().filter(|r| r.is_finite()).count();
        eprintln!(
            "basket {}: rms {:.3} mm over {present} frames, {} full, {} too few, {} dropped, {} refused",
            fit.segment,
            fit.rms() * 1000.0,
            fit.full_frames,
            fit.too_few,
            fit.dropped_marker,
            fit.rejected
        );
        assert!(fit.rms() < 0.002, "{}: {} mm", fit.segment, fit.rms() * 1000.0);
    }
}

#[test]
fn read_recording_dispatches_by_format() {
    let t = racing_arm();
    let (take, info) =
        read_recording(&c3d("kinematics_racing_probing_acromion_R"), &ReadOptions::default(), &t, None).unwrap();
    assert_eq!(info.format, Format::C3d);
    assert_eq!(take.sensors, ["r_scapula", "r_upperarm", "r_forearm", "r_hand"]);
    assert_eq!(info.markers.as_ref().unwrap().labels.len(), 41);
    assert_eq!(info.clusters.len(), 4);
    // a template without clusters cannot read markers
    let e = read_recording(&c3d("walk_3"), &ReadOptions::default(), &Template::default_template(), None)
        .unwrap_err()
        .to_string();
    assert!(e.contains("the default template names no marker clusters") && e.contains("template --from"), "{e}");
    // a cluster marker that is not in the file
    let bad = std::fs::read_to_string(data("templates/racing_arm.toml")).unwrap().replace("GloveR3", "GloveR4");
    let bad = Template::from_toml_str(&bad, "bad.toml").unwrap();
    let e = read_recording(&c3d("kinematics_racing_probing_acromion_R"), &ReadOptions::default(), &bad, None)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("marker \"GloveR4\" of segment \"r_hand\" (the template bad.toml) is not in the file; did you mean"),
        "{e}"
    );
    // a tracker CSV without a column map says how to read it
    let csv = data("tracker6dof/vr-trackers/000_tracker_data_record.csv");
    let e = read_recording(&csv, &ReadOptions::default(), &t, None)
        .unwrap_err()
        .message_for(bodycal_core::error::Caller::Cli);
    assert!(e.contains("--column-map"), "{e}");
    let (take, info) = read_recording(&csv, &ReadOptions::default(), &t, Some(Path::new("vr-trackers"))).unwrap();
    assert_eq!(
        (info.format, info.column_map.as_deref(), take.frames),
        (Format::Tracker, Some("preset vr-trackers"), 5364)
    );
}

#[test]
fn vr_trackers_preset_loads_every_sample() {
    let csv = data("tracker6dof/vr-trackers/000_tracker_data_record.csv");
    let map = ColumnMap::resolve(Path::new("vr-trackers")).unwrap();
    let take = read_tracker(&csv, &map, &ReadOptions::default()).unwrap();
    assert_eq!((take.frames, take.fps), (5364, 90.0));
    assert_eq!(take.sensors, ["r_forearm", "r_hand"]);
    assert_eq!(take.missing_per_sensor(), [0, 0]);
    assert!(take.warnings.is_empty(), "{:?}", take.warnings);
    // numpy + scipy: p = 0.65 * M @ row[cols], R = M @ Rotation.from_quat(row[q]).as_matrix() @ M, M = diag(1, 1, -1)
    let checks = [
        (0, 0, [0.01477645, -0.0940628, -0.3303846], [-0.8405352762013071, 0.13350454847970422, -0.525049507186154]),
        (0, 1, [-0.2747498, -0.045045, -0.4247503], [-0.7867755303561578, 0.5833850836395587, -0.2016088019399237]),
        (
            2500,
            1,
            [-0.3294798, -0.06903715, -0.1970436],
            [-0.7877420611617031, 0.6150716498444483, -0.03390148424980405],
        ),
        (
            5363,
            0,
            [0.0533013, -0.34829405, -0.10163725],
            [-0.4053126306322856, -0.5746880436388185, -0.7109538128096113],
        ),
    ];
    for (f, s, p, r0) in checks {
        assert!(close(take.position(f, s), p), "frame {f} sensor {s}: {:?}", take.position(f, s));
        let r: Mat3 = take.rotation(f, s);
        assert!((r.x_axis - Vec3::from(r0)).length() < 1e-5, "frame {f} sensor {s}: {:?}", r.x_axis);
    }
    // an explicit --fps wins over the preset's assumed rate
    let take = read_tracker(&csv, &map, &ReadOptions { fps: Some(120.0), ..Default::default() }).unwrap();
    assert_eq!(take.fps, 120.0);
}

#[test]
fn wrong_column_map_names_the_line_and_column() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("track.csv");
    let lines: Vec<&str> =
        include_str!("../../../data/tracker6dof/vr-trackers/000_tracker_data_record.csv").lines().take(12).collect();
    // line 12 lost its last six fields
    let mut text = lines[..11].join("\n");
    text.push('\n');
    text.push_str(&lines[11].split(',').take(8).collect::<Vec<_>>().join(","));
    std::fs::write(&csv, text).unwrap();
    let map = ColumnMap::resolve(Path::new("vr-trackers")).unwrap();
    let e = read_tracker(&csv, &map, &ReadOptions::default()).unwrap_err().to_string();
    assert!(e.ends_with("track.csv:12: column 9 (qz of r_forearm) is missing: the line has 8 fields"), "{e}");
}
