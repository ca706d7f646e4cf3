//! Real recordings checked against real anatomy: kineticstoolkit's
//! wheelchair-racing trial with its probed landmarks, the basketball sprint's
//! 4-marker elbow, the SteamVR wrist. docs/recordings.md, "Checked against
//! real anatomy", has the tables and the commands; the numbers pinned here
//! were measured with them (in comments: the measured value).

use bodycal_core::analysis::landmarks::{
    carry_landmarks, check, probe_tips, standard_fits, CheckOptions, LandmarkPair, LandmarkReport, Trial,
};
use bodycal_core::calibrate::{calibrate, CalibrateOptions, JointFit};
use bodycal_core::io::c3d::{read_c3d, C3dOptions};
use bodycal_core::io::read_recording;
use bodycal_core::io::ReadOptions;
use bodycal_core::maths::Vec3;
use bodycal_core::subject::template::Template;
use bodycal_core::subject::JointKind;
use std::path::{Path, PathBuf};

fn data(rel: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data").join(rel)
}

fn c3d(name: &str) -> PathBuf {
    data(&format!("c3d/kineticstoolkit/{name}.c3d"))
}

fn template(name: &str) -> Template {
    Template::from_file(&data(&format!("templates/{name}.toml"))).unwrap()
}

fn close(a: Vec3, b: [f64; 3]) -> bool {
    (a - Vec3::from(b)).length() < 1e-6
}

const LANDMARKS: [&str; 6] =
    ["LateralEpicondyleR", "MedialEpicondyleR", "OlecraneR", "RadialStyloidR", "UlnarStyloidR", "AcromionR"];

#[test]
fn racing_full_trial_reads_like_ezc3d_with_its_landmarks() {
    let r = read_c3d(&c3d("kinematics_racing_full"), &C3dOptions::default()).unwrap();
    assert_eq!((r.labels.len(), r.frames, r.units_scale_to_m), (46, 700, 1.0));
    assert!((r.rate - 69.99261474609375).abs() < 1e-9);
    assert_eq!(&r.labels[41..], ["AcromionR", "MedialEpicondyleR", "OlecraneR", "RadialStyloidR", "UlnarStyloidR"]);
    // every landmark in every frame
    for l in LANDMARKS {
        let m = r.marker_index(l).unwrap();
        assert!((0..r.frames).all(|f| r.point(f, m).is_finite()), "{l}");
    }
    // ezc3d 1.7: c['data']['points'][:3, labels.index(...), 123]
    let at = |l: &str| r.point(123, r.marker_index(l).unwrap());
    assert!(close(at("MedialEpicondyleR"), [-0.522974967956543, 0.9868893027305603, 0.2357558310031891]));
    assert!(close(at("RadialStyloidR"), [-0.5864843726158142, 0.7741188406944275, 0.13326911628246307]));
    assert!(close(at("LateralEpicondyleR"), [-0.4472375810146332, 0.9625439643859863, 0.25665149092674255]));
    let missing = r.points.iter().filter(|p| p.is_nan()).count();
    assert_eq!(missing, 6384); // ezc3d: 6384 NaN points (the probe is absent: 6 x 700)
}

/// The probe of the racing files (kineticstoolkit's `tests/test_kinematics_reconstruction.py`,
/// Apache-2.0): its markers in the probe's frame, whose origin is the tip (m).
const PROBE: [[f64; 3]; 6] = [
    [0.0021213, -0.0158328, 0.0864285],
    [0.0021213, 0.0158508, 0.0864285],
    [0.0020575, 0.0160096, 0.1309445],
    [0.0021213, 0.0161204, 0.1754395],
    [0.0017070, -0.0155780, 0.1753805],
    [0.0017762, -0.0156057, 0.1308888],
];

/// The full trial's landmarks are the probing trials' probe tips, fixed in
/// one cluster's frame: reproduced here to a fraction of a millimetre.
#[test]
fn probing_trials_give_the_full_trials_landmarks() {
    let t = template("racing_arm");
    let (full, info) = read_recording(&c3d("kinematics_racing_full"), &ReadOptions::default(), &t, None).unwrap();
    let frec = info.markers.unwrap();
    let local = |take: &bodycal_core::take::Take, s: usize, f: usize, x: Vec3| {
        take.rotation(f, s).transpose() * (x - take.position(f, s))
    };
    let probe: Vec<Vec3> = PROBE.iter().map(|p| Vec3::from(*p)).collect();
    let labels = ["Probe1", "Probe2", "Probe3", "Probe4", "Probe5", "Probe6"];
    // (trial, landmark, cluster sensor column, measured: tip scatter mm, distance to the full trial's landmark mm)
    for (trial, landmark, s, scatter_mm, diff_mm) in [
        ("medial_epicondyle", "MedialEpicondyleR", 1, 0.35f64, 0.01),
        ("radial_styloid", "RadialStyloidR", 2, 0.99, 0.21),
        ("ulnar_styloid", "UlnarStyloidR", 2, 0.50, 0.06),
    ] {
        let (take, info) =
            read_recording(&c3d(&format!("kinematics_racing_probing_{trial}_R")), &ReadOptions::default(), &t, None)
                .unwrap();
        let rec = info.markers.unwrap();
        let tips = probe_tips(&rec, &labels, &probe).unwrap();
        let pts: Vec<Vec3> = (0..take.frames)
            .filter(|&f| take.is_valid(f, s) && tips[f].0.is_finite())
            .map(|f| {
                assert!(tips[f].1 < 0.5e-3, "{trial} frame {f}: probe fit {} m", tips[f].1);
                local(&take, s, f, tips[f].0)
            })
            .collect();
        assert_eq!(pts.len(), 140, "{trial}: the probe is seen in every frame");
        let mean = pts.iter().copied().sum::<Vec3>() / pts.len() as f64;
        let scatter = (pts.iter().map(|p| (*p - mean).length_squared()).sum::<f64>() / pts.len() as f64).sqrt();
        // in the full trial the landmark is rigid in that cluster's frame
        let m = frec.marker_index(landmark).unwrap();
        let fl: Vec<Vec3> = (0..full.frames).map(|f| local(&full, s, f, frec.point(f, m))).collect();
        assert!(fl.iter().all(|p| (*p - fl[0]).length() < 0.05e-3), "{landmark} moves in {}", full.sensors[s]);
        let diff = (mean - fl[0]).length();
        eprintln!(
            "{trial}: tip scatter {:.2} mm, {:.2} mm from the full trial's {landmark}",
            scatter * 1e3,
            diff * 1e3
        );
        assert!(scatter * 1e3 < 2.0 * scatter_mm.max(0.5), "{trial}: scatter {} mm", scatter * 1e3);
        assert!(diff * 1e3 < diff_mm + 0.3, "{trial}: {} mm", diff * 1e3);
    }
}

fn racing_report(replicates: usize) -> LandmarkReport {
    let t = template("racing_arm");
    let (take, info) = read_recording(&c3d("kinematics_racing_full"), &ReadOptions::default(), &t, None).unwrap();
    let pairs = [
        LandmarkPair::parse("r_elbow=LateralEpicondyleR,MedialEpicondyleR").unwrap(),
        LandmarkPair::parse("r_wrist=RadialStyloidR,UlnarStyloidR").unwrap(),
    ];
    let fits = standard_fits(&CalibrateOptions::default());
    check(&take, &t, info.markers.as_ref().unwrap(), &pairs, &fits, &CheckOptions { replicates, ..Default::default() })
        .unwrap()
}

#[test]
fn racing_full_functional_vs_anatomical_centres() {
    let r = racing_report(40);
    eprintln!("{}", r.markdown());
    let mm = |fit: &str, joint: &str| r.get(fit, joint).unwrap().distance.median * 1000.0;
    // the seed's plain fit: 12.9 mm (elbow) and 23.0 mm (wrist)
    let (pe, pw) = (mm("plain eq. (6)", "r_elbow"), mm("plain eq. (6)", "r_wrist"));
    assert!((12.0..14.0).contains(&pe) && (22.0..24.0).contains(&pw), "{pe} {pw}");
    // bodycal without the soft-tissue refit: the least-gap fit and the
    // wrist's outlier rejection bring both closer (measured 11.7 and 21.4 mm),
    // with bootstrap intervals clear of the plain fit's
    let (ne, nw) = (mm("bodycal, no soft tissue", "r_elbow"), mm("bodycal, no soft tissue", "r_wrist"));
    assert!(nw < pw - 1.0 && nw < 22.0, "{nw} vs {pw}");
    assert!(ne < pe - 0.8 && ne < 12.2, "{ne} vs {pe}");
    for joint in ["r_elbow", "r_wrist"] {
        let (b, p) = (&r.get("bodycal", joint).unwrap().distance, &r.get("plain eq. (6)", joint).unwrap().distance);
        assert!(b.hi < p.lo, "{joint}: bodycal {b:?}, plain {p:?}");
    }
    // where the plain fit's difference lies (functional minus anatomical, mm):
    // elbow 9.3 lateral along the epicondyle line, wrist 13.9 towards the
    // ulna and 11.4 distal of the styloid line
    let c = |fit: &str, joint: &str, k: usize| r.get(fit, joint).unwrap().components[k].median * 1000.0;
    assert!((7.0..12.0).contains(&c("plain eq. (6)", "r_elbow", 0)));
    assert!((-17.0..-11.0).contains(&c("plain eq. (6)", "r_wrist", 0)));
    assert!((8.0..15.0).contains(&c("plain eq. (6)", "r_wrist", 1)));
    // the flexion axis (least-determined direction) vs the epicondyle line: 28.3 deg
    let angle = r.get("plain eq. (6)", "r_elbow").unwrap().axis_angle_deg.median;
    assert!((20.0..35.0).contains(&angle), "{angle}");
    for ch in &r.checks {
        for i in [&ch.distance, &ch.from_axis, &ch.along_axis, &ch.components[0], &ch.components[1]] {
            assert!(i.contains_median(), "{} {}: {i:?}", ch.fit, ch.joint);
        }
    }
    assert_eq!(r.failed_replicates, 0);
    // landmark scatter: reconstructed points are rigid in their cluster's frame,
    // the palpated lateral epicondyle moves 12.1 mm rms in the upper arm's
    let sp = |l: &str, seg: &str| {
        r.spreads.iter().find(|s| s.landmark == l && s.segment == seg).map(|s| s.rms * 1000.0).unwrap()
    };
    assert!(sp("MedialEpicondyleR", "r_upperarm") < 0.05);
    assert!(sp("RadialStyloidR", "r_forearm") < 0.05 && sp("UlnarStyloidR", "r_forearm") < 0.05);
    assert!((8.0..16.0).contains(&sp("LateralEpicondyleR", "r_upperarm")));
}

/// bodycal's default calibration against the seed's plain fit on this
/// trial: both centres closer to the anatomical ones, by the least-gap fit
/// (the elbow) and by it and the outlier rejection (the wrist).
/// The soft-tissue refit's acceptance test rejects the models here (the
/// upper arm's model, a function of the shoulder rotation, would take up the
/// skin-mounted scapula cluster's 16 mm gap and open the elbow's gap from
/// 7.3 to 10.2 mm, moving the elbow 35 mm from the epicondyles), so every
/// sensor is taken as rigid. docs/recordings.md, "Checked against real
/// anatomy".
#[test]
fn racing_full_bodycal_default_beats_the_plain_fit() {
    let r = racing_report(0);
    for joint in ["r_elbow", "r_wrist"] {
        let (b, p) = (r.get("bodycal", joint).unwrap(), r.get("plain eq. (6)", joint).unwrap());
        assert!(b.distance.median < p.distance.median - 0.8e-3, "{joint}: {:?} vs {:?}", b.distance, p.distance);
    }
    // the seed's squares with everything else of bodycal: the elbow is the plain fit's
    let squares = CalibrateOptions { joint_fit: JointFit::Squares, ..Default::default() };
    let t = template("racing_arm");
    let (take, info) = read_recording(&c3d("kinematics_racing_full"), &ReadOptions::default(), &t, None).unwrap();
    let pairs = [LandmarkPair::parse("r_elbow=LateralEpicondyleR,MedialEpicondyleR").unwrap()];
    let fits = [bodycal_core::analysis::landmarks::Fit { label: "squares".into(), options: squares }];
    let none = CheckOptions { replicates: 0, ..Default::default() };
    let sq = check(&take, &t, info.markers.as_ref().unwrap(), &pairs, &fits, &none).unwrap();
    let (s, p) = (sq.get("squares", "r_elbow").unwrap(), r.get("plain eq. (6)", "r_elbow").unwrap());
    assert!((s.distance.median - p.distance.median).abs() < 0.05e-3, "{:?} vs {:?}", s.distance, p.distance);
    // and the calibration says why its sensors are rigid
    let t = template("racing_arm");
    let (take, _) = read_recording(&c3d("kinematics_racing_full"), &ReadOptions::default(), &t, None).unwrap();
    let cal = calibrate(&take, &t, &CalibrateOptions::default()).unwrap();
    assert!(cal.subject.soft_tissue.sensors.is_empty(), "{:?}", cal.subject.soft_tissue.sensors.len());
    let w = &cal.report.warnings;
    assert!(w.iter().any(|w| w.message.contains("opened the gap of another joint")), "{w:?}");
}

/// Origin (the centroid) and axes (Gram-Schmidt on the first two edges) of
/// three markers at frame `f`: a frame of the cluster that does not depend
/// on the trial it is read from.
fn triad(rec: &bodycal_core::io::c3d::MarkerRecording, f: usize, m: [usize; 3]) -> (bodycal_core::maths::Mat3, Vec3) {
    let [a, b, c] = m.map(|i| rec.point(f, i));
    let x = (b - a).normalize();
    let z = x.cross(c - a).normalize();
    (bodycal_core::maths::Mat3::from_cols(x, z.cross(x), z), (a + b + c) / 3.0)
}

/// A held-out trial for the comparison above: the same subject's 300-frame
/// propulsion trial, with the same clusters (their reference shapes agree to
/// 0.01 mm) but no reconstructed landmarks. The full trial's medial
/// epicondyle and styloids are carried over as points fixed in the upper-arm
/// and forearm clusters (`landmarks::carry_landmarks`, as kineticstoolkit
/// reconstructed them from the probing trials; cross-checked here with the
/// clusters' marker triads); the lateral epicondyle is the trial's own skin
/// marker. bodycal's default is closer than the plain fit at both joints
/// here too (measured: elbow 11.9 against 13.2 mm, wrist 21.6 against
/// 23.3 mm), so the least-gap fit is not tuned to one recording.
#[test]
fn racing_propulsion_trial_with_the_full_trials_landmarks() {
    let t = template("racing_arm");
    let ro = ReadOptions::default();
    let (ftake, finfo) = read_recording(&c3d("kinematics_racing_full"), &ro, &t, None).unwrap();
    let (ptake, pinfo) = read_recording(&c3d("kinematics_racing_propulsion_300"), &ro, &t, None).unwrap();
    let (full, prop) = (finfo.markers.as_ref().unwrap(), pinfo.markers.as_ref().unwrap());
    assert_eq!(ptake.frames, 300);
    let pairs = [
        LandmarkPair::parse("r_elbow=LateralEpicondyleR,MedialEpicondyleR").unwrap(),
        LandmarkPair::parse("r_wrist=RadialStyloidR,UlnarStyloidR").unwrap(),
    ];
    let target = Trial { take: &ptake, markers: prop, clusters: &pinfo.clusters };
    let source = Trial { take: &ftake, markers: full, clusters: &finfo.clusters };
    let (markers, carried) = carry_landmarks(target, source, &t, &pairs).unwrap();
    let names: Vec<(&str, &str)> = carried.iter().map(|c| (c.landmark.as_str(), c.segment.as_str())).collect();
    assert_eq!(
        names,
        [("MedialEpicondyleR", "r_upperarm"), ("RadialStyloidR", "r_forearm"), ("UlnarStyloidR", "r_forearm")]
    );
    assert!(carried.iter().all(|c| c.scatter < 0.05e-3 && c.shape_difference < 0.1e-3), "{carried:?}");
    // the same points from the clusters' marker triads, independently of the take's frames
    let idx =
        |rec: &bodycal_core::io::c3d::MarkerRecording, names: [&str; 3]| names.map(|n| rec.marker_index(n).unwrap());
    for (landmark, cluster) in [
        ("MedialEpicondyleR", ["ArmR1", "ArmR2", "ArmR3"]),
        ("RadialStyloidR", ["ForearmR1", "ForearmR2", "ForearmR3"]),
        ("UlnarStyloidR", ["ForearmR1", "ForearmR2", "ForearmR3"]),
    ] {
        let (mf, mp) = (idx(full, cluster), idx(prop, cluster));
        let m = full.marker_index(landmark).unwrap();
        let locals: Vec<Vec3> = (0..full.frames)
            .map(|f| {
                let (r, o) = triad(full, f, mf);
                r.transpose() * (full.point(f, m) - o)
            })
            .filter(|p| p.is_finite())
            .collect();
        let local = locals.iter().copied().sum::<Vec3>() / locals.len() as f64;
        let mc = markers.marker_index(landmark).unwrap();
        let mut worst: f64 = 0.0;
        for f in 0..prop.frames {
            let (r, o) = triad(prop, f, mp);
            let (a, b) = (o + r * local, markers.point(f, mc));
            assert_eq!(a.is_finite(), b.is_finite(), "{landmark} frame {f}");
            if a.is_finite() {
                worst = worst.max((a - b).length());
            }
        }
        assert!(worst < 1e-3, "{landmark}: {worst} m from the triad's point");
    }
    let r = check(
        &ptake,
        &t,
        &markers,
        &pairs,
        &standard_fits(&CalibrateOptions::default()),
        &CheckOptions { replicates: 40, ..Default::default() },
    )
    .unwrap();
    eprintln!("{}", r.markdown());
    for joint in ["r_elbow", "r_wrist"] {
        let (b, p) = (r.get("bodycal", joint).unwrap(), r.get("plain eq. (6)", joint).unwrap());
        assert!(b.distance.median < p.distance.median - 0.8e-3, "{joint}: {:?} vs {:?}", b.distance, p.distance);
    }
    let mm = |fit: &str, joint: &str| r.get(fit, joint).unwrap().distance.median * 1000.0;
    assert!(
        (12.0..14.5).contains(&mm("plain eq. (6)", "r_elbow"))
            && (21.5..24.5).contains(&mm("plain eq. (6)", "r_wrist"))
    );
    // a skin marker is no point of a cluster: the propulsion trial with its
    // lateral epicondyle renamed asks for the full trial's, which moves 12 mm
    let mut renamed = prop.clone();
    let k = renamed.marker_index("LateralEpicondyleR").unwrap();
    renamed.labels[k] = "LateralEpicondyleR_".into();
    let target = Trial { take: &ptake, markers: &renamed, clusters: &pinfo.clusters };
    let err = carry_landmarks(target, source, &t, &pairs).unwrap_err().to_string();
    assert!(err.contains("kinematics_racing_full.c3d") && err.contains("\"LateralEpicondyleR\" moves 12."), "{err}");
    // and a landmark that neither trial has
    let wrong = [LandmarkPair::parse("r_elbow=MedialEpicondyleX").unwrap()];
    let err = carry_landmarks(target, source, &t, &wrong).unwrap_err().to_string();
    assert!(err.contains("\"MedialEpicondyleX\" is in neither"), "{err}");
}

#[test]
fn basket_sprint_elbow_is_a_ball_with_a_dominant_flexion() {
    let t = template("basket_arm");
    let path = c3d("kinematics_basket_sprint_1300_900");
    let (take, info) = read_recording(&path, &ReadOptions::default(), &t, None).unwrap();
    let rec = info.markers.as_ref().unwrap();
    assert_eq!((rec.labels.len(), rec.frames, rec.rate), (26, 900, 120.0));
    assert_eq!(rec.points.iter().filter(|p| p.is_nan()).count(), 4303); // ezc3d: 4303
    let m = rec.marker_index("BodyL:LateralEpicondyleL").unwrap();
    assert!(close(rec.point(60, m), [-4.257456302642822, 0.44293487071990967, 0.853924572467804])); // ezc3d
                                                                                                    // cluster residuals, rms over the fitted frames: upper arm 0.6 mm, forearm 2.3 mm
    let rms: Vec<f64> = info.clusters.iter().map(|c| c.rms() * 1000.0).collect();
    eprintln!("basket cluster rms (mm): {rms:?}");
    assert!(rms[0] < 1.0 && rms[1] < 3.0, "{rms:?}");
    let cal = calibrate(&take, &t, &CalibrateOptions::default()).unwrap();
    let (j, r) = cal.joint("l_elbow").unwrap();
    let fit = r.fit.as_ref().unwrap();
    eprintln!("basket l_elbow: {:?}, angles {:?}, rms gap {:?}", j.kind, fit.angles_deg, r.rms_gap_ls);
    // not a hinge: the forearm cluster, about 20 cm from the elbow, also
    // pronates (least-seen direction 9.3 deg rms, next 19.1 deg)
    assert_eq!(j.kind, JointKind::Ball);
    assert!(fit.angles_deg[0] > 5.0 && fit.angles_deg[0] < 0.6 * fit.angles_deg[1], "{:?}", fit.angles_deg);
    assert!(fit.rom_deg > 100.0, "{}", fit.rom_deg);
    // rms gap 17.1 mm
    assert!(r.rms_gap_ls.unwrap() < 0.020, "{:?}", r.rms_gap_ls);
}

#[test]
fn vr_trackers_wrist_offsets() {
    let t = template("vr_wrist");
    let csv = data("tracker6dof/vr-trackers/000_tracker_data_record.csv");
    let (take, _) = read_recording(&csv, &ReadOptions::default(), &t, Some(Path::new("vr-trackers"))).unwrap();
    let plain = CalibrateOptions {
        classify: false,
        robust: false,
        offsets: bodycal_core::calibrate::Offsets::Off,
        soft_tissue: false,
        joint_fit: JointFit::Squares,
        ..Default::default()
    };
    let (cal, p) = (calibrate(&take, &t, &CalibrateOptions::default()).unwrap(), calibrate(&take, &t, &plain).unwrap());
    let ((j, r), (jp, rp)) = (cal.joint("r_wrist").unwrap(), p.joint("r_wrist").unwrap());
    eprintln!("vr r_wrist bodycal: {:?} {:?} gap {:?}", j.in_parent, j.in_child, r.rms_gap_ls);
    eprintln!("vr r_wrist plain:   {:?} {:?} gap {:?}", jp.in_parent, jp.in_child, rp.rms_gap_ls);
    // plain eq. (6), also fitted with numpy in tests/test_real_vr.py: 18.9 mm rms gap,
    // the wrist 0.222 m along the lower-arm tracker's +x and 0.070 m behind the controller
    assert!(
        close_mm(jp.in_parent, [0.2220, 0.0222, 0.0013], 0.5) && close_mm(jp.in_child, [-0.0702, 0.0450, 0.0170], 0.5)
    );
    assert!((rp.rms_gap_ls.unwrap() - 0.0189).abs() < 0.0005);
    // bodycal: a ball, 30 outlier samples left out, 18.3 mm, within 2 mm of the plain fit
    assert_eq!(j.kind, JointKind::Ball);
    assert!((j.in_parent - jp.in_parent).length() < 0.002 && (j.in_child - jp.in_child).length() < 0.002);
    assert!(r.rms_gap_ls.unwrap() < rp.rms_gap_ls.unwrap());
}

fn close_mm(a: Vec3, b: [f64; 3], tol_mm: f64) -> bool {
    (a - Vec3::from(b)).length() * 1000.0 < tol_mm
}

#[test]
fn landmark_checks_name_what_is_wrong() {
    let t = template("racing_arm");
    let (take, info) = read_recording(&c3d("kinematics_racing_full"), &ReadOptions::default(), &t, None).unwrap();
    let rec = info.markers.unwrap();
    let run = |spec: &str| {
        check(&take, &t, &rec, &[LandmarkPair::parse(spec).unwrap()], &[], &CheckOptions::default())
            .unwrap_err()
            .to_string()
    };
    let e = run("r_elbow=LateralEpicondyleR,MedialEpicondylR");
    assert!(
        e.contains(
            "landmark \"MedialEpicondylR\" of joint r_elbow is not in the file; did you mean \"MedialEpicondyleR\"?"
        ),
        "{e}"
    );
    let e = run("r_knee=A,B");
    assert!(e.contains("joint \"r_knee\" is not a joint between two segments") && e.contains("r_elbow"), "{e}");
    // a take of other frames than the markers' is refused
    let short = take.slice(0, 10);
    let e = check(&short, &t, &rec, &[], &[], &CheckOptions::default()).unwrap_err().to_string();
    assert!(e.contains("the markers have 700 frames, the take 10"), "{e}");
}

/// The racing arm's soft-tissue models are tried and refused (docs/recordings.md):
/// an owned take, compensated in place for the acceptance test, must come back
/// with its plain positions, and its calibration must be the borrowed take's.
#[test]
fn a_refused_soft_tissue_refit_leaves_an_owned_take_as_it_was() {
    let t = template("racing_arm");
    let (take, _) = read_recording(&c3d("kinematics_racing_full"), &ReadOptions::default(), &t, None).unwrap();
    let opts = CalibrateOptions::default();
    let cal = calibrate(&take, &t, &opts).unwrap();
    assert!(cal.subject.soft_tissue.sensors.is_empty(), "the racing arm's models are expected to be refused");
    assert!(cal.report.warnings.iter().any(|w| w.message.contains("soft-tissue refit")), "{:?}", cal.report.warnings);
    let (owned, prepared) = bodycal_core::calibrate::calibrate_owned(take.clone(), &t, &opts).unwrap();
    assert_eq!(format!("{:?}", owned.subject.joints), format!("{:?}", cal.subject.joints));
    let want = cal.prepare(&take).unwrap();
    let same = |a: &Vec3, b: &Vec3| a == b || (a.x.is_nan() && b.x.is_nan());
    assert!(prepared.positions.iter().zip(&want.positions).all(|(a, b)| same(a, b)));
    assert!(prepared.positions.iter().zip(&take.positions).filter(|(a, b)| !same(a, b)).all(|(a, _)| a.x.is_nan()));
}

/// Where soft-tissue models are kept they explain the sliding, and the
/// refit's least squares give the joint vectors: the default then equals the
/// seed's squares exactly (the racing arm without its scapula, where the
/// refit passes its acceptance test). Where none is kept (the full racing
/// arm), the rigid fit is by the gap lengths and the refit's reason stays in
/// the warnings.
#[test]
fn the_gap_lengths_fit_only_a_rigid_calibration() {
    let t = template("racing_upperarm");
    let (take, _) = read_recording(&c3d("kinematics_racing_full"), &ReadOptions::default(), &t, None).unwrap();
    let lengths = calibrate(&take, &t, &CalibrateOptions::default()).unwrap();
    let squares =
        calibrate(&take, &t, &CalibrateOptions { joint_fit: JointFit::Squares, ..Default::default() }).unwrap();
    assert!(!lengths.subject.soft_tissue.sensors.is_empty());
    for (a, b) in lengths.subject.joint_list().zip(squares.subject.joint_list()) {
        assert_eq!((a.in_parent, a.in_child, &a.placement), (b.in_parent, b.in_child, &b.placement), "{}", a.name);
    }
    let t = template("racing_arm");
    let (take, _) = read_recording(&c3d("kinematics_racing_full"), &ReadOptions::default(), &t, None).unwrap();
    let cal = calibrate(&take, &t, &CalibrateOptions::default()).unwrap();
    let elbow = cal.joint("r_elbow").unwrap();
    assert_eq!(elbow.0.placement, "least gap lengths (eq. 6 reweighted)");
    assert!(cal.subject.soft_tissue.sensors.is_empty());
    assert_eq!(
        cal.report.warnings.iter().filter(|w| w.message.starts_with("soft-tissue refit")).count(),
        1,
        "{:?}",
        cal.report.warnings
    );
}

/// `--offsets auto` fits slow offsets only to a take that may drift: a C3D's
/// marker clusters and the SteamVR preset's trackers (`drift = false`, both
/// optical) are calibrated on their positions as recorded; `on` fits them
/// anyway, a few millimetres at most on these recordings.
#[test]
fn optical_takes_get_no_slow_offsets_unless_asked() {
    use bodycal_core::calibrate::Offsets;
    let t = template("racing_arm");
    let (take, _) = read_recording(&c3d("kinematics_racing_full"), &ReadOptions::default(), &t, None).unwrap();
    assert!(take.drift_free);
    assert!(calibrate(&take, &t, &CalibrateOptions::default()).unwrap().report.offsets.is_none());
    // written as a take NPZ (its clusters' frames), it stays optical
    let dir = tempfile::tempdir().unwrap();
    let npz = dir.path().join("racing.npz");
    bodycal_core::write_take(&take, &npz).unwrap();
    let back = bodycal_core::read_take(&npz, &ReadOptions::default()).unwrap();
    assert!(back.drift_free, "the NPZ keeps the mark");
    assert!(calibrate(&back, &t, &CalibrateOptions::default()).unwrap().report.offsets.is_none());
    let on = calibrate(&take, &t, &CalibrateOptions { offsets: Offsets::On, ..Default::default() }).unwrap();
    let rms = on.report.offsets.as_ref().expect("offsets fitted when asked").rms();
    assert!(rms.iter().all(|&r| r < 5e-3) && rms.iter().any(|&r| r > 1e-4), "{rms:?}");
    let vr = template("vr_wrist");
    let csv = data("tracker6dof/vr-trackers/000_tracker_data_record.csv");
    let (take, _) = read_recording(&csv, &ReadOptions::default(), &vr, Some(Path::new("vr-trackers"))).unwrap();
    assert!(take.drift_free, "the preset says drift = false");
    assert!(calibrate(&take, &vr, &CalibrateOptions::default()).unwrap().report.offsets.is_none());
}
