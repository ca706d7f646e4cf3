//! A live session against the whole-take solve of the same subject: equal
//! within the relaxation's tolerance on a complete take, and apart only in
//! the filled frames on a take with dropouts and glitches.

mod common;

use bodycal_core::analysis::simulate::NoiseLevel;
use bodycal_core::calibrate::{calibrate, CalibrateOptions, Calibration};
use bodycal_core::live::{Session, SessionOptions};
use bodycal_core::maths::{Mat3, Quat, Vec3};
use bodycal_core::solve::{self, NoProgress, Solution, SolveOptions};
use bodycal_core::subject::template::Template;
use bodycal_core::take::Take;

const MM: f64 = 1e-3;

/// The subject, calibrated on the first clip.
fn subject() -> Calibration {
    let (take, _) = common::take(&["131_01"], NoiseLevel::Realistic, 7);
    calibrate(&take, &Template::default_template(), &CalibrateOptions::default()).unwrap()
}

/// Per frame: largest joint-position difference (m) and local-rotation
/// difference (degrees) between the session and the solve, and whether the
/// session filled any sample there.
fn run(cal: &Calibration, take: &Take, opts: &SessionOptions) -> (Solution, Vec<(f64, f64, bool, bool)>) {
    let sol =
        solve::solve_with_subject(take, cal.subject.clone(), cal.report.clone(), &SolveOptions::default(), &NoProgress)
            .unwrap();
    let labels: Vec<&str> = take.sensors.iter().map(String::as_str).collect();
    let mut session = Session::new(cal.subject.clone(), &cal.report, &labels, take.fps, opts).unwrap();
    let local = bodycal_core::export::arrays::local_rotations(&sol);
    let ns = sol.segments();
    let n = take.n_sensors();
    let mut out = Vec::new();
    for f in 0..take.frames {
        let pose = session
            .push_take_quats(&take.positions[f * n..(f + 1) * n], &take.quats[f * n..(f + 1) * n], None)
            .unwrap();
        assert!(pose.solved, "frame {f}");
        let batch = sol.joint_positions(f);
        let dp = pose.joint_positions.iter().zip(&batch).map(|(a, b)| (*a - *b).length()).fold(0.0, f64::max);
        let dr = pose
            .local_rotations
            .iter()
            .zip(&local[f * ns..(f + 1) * ns])
            .map(|(a, b)| angle_deg(*a, *b))
            .fold(0.0, f64::max);
        let same = pose.joint_positions == batch && pose.local_rotations == local[f * ns..(f + 1) * ns];
        out.push((dp, dr, !pose.filled.is_empty(), same));
    }
    (sol, out)
}

fn angle_deg(a: Quat, b: Quat) -> f64 {
    2.0 * a.dot(b).abs().min(1.0).acos().to_degrees()
}

#[test]
fn a_session_is_the_take_solve_frame_by_frame() {
    let cal = subject();
    let (take, _) = common::take(&["131_02"], NoiseLevel::Realistic, 7);
    let (sol, diffs) = run(&cal, &take, &SessionOptions::default());
    assert!(sol.report.filled.is_empty() && sol.outliers.is_empty(), "the take is complete");
    for (f, &(_, _, filled, same)) in diffs.iter().enumerate() {
        assert!(!filled, "frame {f}: the session filled a sample of a complete take");
        // the take's chunks restart cold at the same frames: the same arithmetic
        assert!(same, "frame {f}: the session's pose is not the take's");
    }
    // warm at every frame instead: the hands' and feet's free roll (see
    // `Model::relax_next`) keeps the frame before's, not the sensor's
    let mut opts = SessionOptions::default();
    opts.relax.chunk = usize::MAX;
    let (_, diffs) = run(&cal, &take, &opts);
    let (mut worst_p, mut worst_r) = (0.0f64, 0.0f64);
    for (f, &(dp, dr, _, same)) in diffs.iter().enumerate() {
        assert!(dp <= 0.05 * MM, "frame {f}: joint positions {:.4} mm apart", dp / MM);
        assert!(dr <= 0.5, "frame {f}: local rotations {dr:.4} degrees apart");
        assert_eq!(same, f < 256, "frame {f}");
        (worst_p, worst_r) = (worst_p.max(dp), worst_r.max(dr));
    }
    eprintln!(
        "warm throughout vs the take's chunks, {} frames: {:.5} mm, {:.4} degrees at most",
        take.frames,
        worst_p / MM,
        worst_r
    );
}

#[test]
fn dropouts_and_glitches_change_only_the_filled_frames() {
    let cal = subject();
    let (mut take, _) = common::take(&["131_02"], NoiseLevel::Realistic, 7);
    let s = |l: &str| take.sensor_index(l).unwrap();
    let (forearm, shin, head, chest) = (s("l_forearm"), s("r_calf"), s("skull"), s("chest"));
    // a forearm out for 40 frames, a shin for 3, and single-frame jumps of
    // 8-15 cm (the head has no fitted joint: the jump rule)
    let mut dropped = Vec::new();
    for (sensor, frames) in [(forearm, 300..340), (shin, 700..703)] {
        for f in frames {
            let i = take.idx(f, sensor);
            take.positions[i] = Vec3::NAN;
            take.quats[i] = bodycal_core::maths::Quat::NAN;
            dropped.push((f, sensor));
        }
    }
    let glitches = [(450, shin, 0.12), (520, head, 0.15), (610, chest, 0.08), (900, forearm, 0.1)];
    for &(f, sensor, d) in &glitches {
        let i = take.idx(f, sensor);
        take.positions[i] += Vec3::new(d * 0.6, -d * 0.64, d * 0.48);
    }
    let (sol, diffs) = run(&cal, &take, &SessionOptions::default());
    // the take's rule finds the same glitches
    let own = cal.subject.sensors();
    let subject_sensor = |i: usize| own.iter().position(|&l| l == take.sensors[i]).unwrap();
    for &(f, sensor, _) in &glitches {
        let k = subject_sensor(sensor);
        assert!(sol.outliers.contains(&(f, k)), "the take's solve missed the glitch at {f}, sensor {k}");
    }
    let batch_filled: std::collections::BTreeSet<usize> = sol.report.filled.iter().map(|&(f, _)| f).collect();
    let mut filled_frames = 0;
    let (mut worst_p, mut worst_r, mut worst_filled) = (0.0f64, 0.0f64, 0.0f64);
    for (f, &(dp, dr, filled, same)) in diffs.iter().enumerate() {
        assert_eq!(filled, batch_filled.contains(&f), "frame {f}: filled by one solve only");
        if f < 300 {
            assert!(same, "frame {f}: before the first dropout");
        }
        if filled {
            filled_frames += 1;
            worst_filled = worst_filled.max(dp);
            continue;
        }
        // (the relaxation's tolerance, from warm starts that followed the
        // filled frames': 0.06 mm and 0.12 degrees in the first frame after the
        // forearm's dropout, under 0.05 in the others)
        assert!(dp <= 0.1 * MM, "frame {f}: joint positions {:.4} mm apart", dp / MM);
        assert!(dr <= 0.2, "frame {f}: local rotations {dr:.4} degrees apart");
        worst_p = worst_p.max(dp);
        worst_r = worst_r.max(dr);
    }
    assert_eq!(filled_frames, 40 + 3 + glitches.len());
    // a hold is no interpolation: the filled frames do differ
    assert!(worst_filled > 0.05 * MM);
    eprintln!(
        "with dropouts and glitches: {:.5} mm, {:.5} degrees at most outside the {filled_frames} filled frames; up to {:.2} mm in them",
        worst_p / MM,
        worst_r,
        worst_filled / MM
    );
}

#[test]
fn unknown_labels_are_ignored_and_missing_ones_refused() {
    let cal = subject();
    let mut labels: Vec<&str> = cal.subject.sensors();
    labels.push("left_controller");
    let s = Session::new(cal.subject.clone(), &cal.report, &labels, 120.0, &SessionOptions::default()).unwrap();
    assert_eq!(s.warnings().len(), 1);
    assert!(s.warnings()[0].message.contains("left_controller"), "{:?}", s.warnings());
    labels.retain(|l| *l != "l_hand");
    let e = Session::new(cal.subject.clone(), &cal.report, &labels, 120.0, &SessionOptions::default()).err().unwrap();
    assert!(e.to_string().contains("\"l_hand\""), "{e}");
}

#[test]
fn a_frame_with_nothing_to_hold_is_unsolved_and_the_next_one_is() {
    let cal = subject();
    let (take, _) = common::take(&["131_01"], NoiseLevel::Realistic, 7);
    let labels: Vec<&str> = take.sensors.iter().map(String::as_str).collect();
    let mut session =
        Session::new(cal.subject.clone(), &cal.report, &labels, take.fps, &SessionOptions::default()).unwrap();
    let n = take.n_sensors();
    let nan = (vec![Vec3::NAN; n], vec![Mat3::NAN; n]);
    assert!(!session.push(&nan.0, &nan.1, None).unwrap().solved);
    // one sensor missing from the start: held in the rest pose by its neighbour
    let mut p = take.positions[..n].to_vec();
    p[take.sensor_index("l_hand").unwrap()] = Vec3::NAN;
    let pose = session.push(&p, &take.rotation_matrices()[..n], Some(0.5)).unwrap();
    assert!(pose.solved && pose.time == 0.5 && pose.frame == 1);
    assert_eq!(pose.filled, vec![cal.subject.sensors().iter().position(|&s| s == "l_hand").unwrap()]);
    assert!(pose.joint_positions.iter().all(|p| p.is_finite()));
    // a frame of the wrong width is an error, not a panic
    assert!(session.push(&p[1..], &take.rotation_matrices()[1..n], None).is_err());
    // samples beyond any body, their gaps beyond the numbers: the frame is
    // not solved (never solved into NaN), and the next one is, afresh
    let far: Vec<Vec3> = (0..n).map(|i| Vec3::splat(if i % 2 == 0 { 1e308 } else { -1e308 })).collect();
    let pose = session.push(&far, &take.rotation_matrices()[..n], None).unwrap();
    assert!(!pose.solved && !pose.rejected.is_empty());
    let pose = session.push(&take.positions[n..2 * n], &take.rotation_matrices()[n..2 * n], None).unwrap();
    assert!(pose.solved && pose.joint_positions.iter().all(|p| p.is_finite()));
}

#[test]
fn rehearsals_between_frames_change_no_pose() {
    let cal = subject();
    let (mut take, _) = common::take(&["131_02"], NoiseLevel::Realistic, 7);
    let take_len = take.frames.min(700);
    take = take.slice(0, take_len);
    // a forearm out for 30 frames and a jump: the hold's and the glitch
    // test's memories are part of what a rehearsal must leave alone
    let forearm = take.sensor_index("l_forearm").unwrap();
    for f in 200..230 {
        let i = take.idx(f, forearm);
        take.positions[i] = Vec3::NAN;
        take.quats[i] = Quat::NAN;
    }
    let i = take.idx(400, forearm);
    take.positions[i] += Vec3::new(0.06, -0.064, 0.048);
    let labels: Vec<&str> = take.sensors.iter().map(String::as_str).collect();
    let opts = SessionOptions::default();
    let mut plain = Session::new(cal.subject.clone(), &cal.report, &labels, take.fps, &opts).unwrap();
    let mut rehearsed = Session::new(cal.subject.clone(), &cal.report, &labels, take.fps, &opts).unwrap();
    rehearsed.rehearse(); // before any frame: nothing to rehearse
    let n = take.n_sensors();
    let (mut filled, mut rejected) = (0, 0);
    for f in 0..take.frames {
        let (p, q) = (&take.positions[f * n..(f + 1) * n], &take.quats[f * n..(f + 1) * n]);
        let a = plain.push_take_quats(p, q, None).unwrap().clone();
        // none, one or three rehearsals before the next frame
        for _ in 0..[0, 1, 3][f % 3] {
            rehearsed.rehearse();
        }
        let b = rehearsed.push_take_quats(p, q, None).unwrap().clone();
        filled += usize::from(!b.filled.is_empty());
        rejected += usize::from(!b.rejected.is_empty());
        assert_eq!(a.frame, b.frame);
        assert_eq!(a.joint_positions, b.joint_positions, "frame {f}");
        assert_eq!(a.local_rotations, b.local_rotations, "frame {f}");
        assert_eq!(a.root_translation, b.root_translation, "frame {f}");
        assert_eq!((a.steps, a.chain_steps, &a.filled, &a.rejected), (b.steps, b.chain_steps, &b.filled, &b.rejected));
        assert_eq!(a.gaps, b.gaps, "frame {f}");
        rehearsed.rehearse();
        // the pose returned last is still the frame's, not the rehearsal's
        assert_eq!(rehearsed.last().joint_positions, a.joint_positions, "frame {f}");
        assert_eq!(rehearsed.frames(), f + 1);
    }
    assert!(filled >= 30 && rejected >= 1, "the take exercised the hold ({filled}) and the glitch test ({rejected})");
}
