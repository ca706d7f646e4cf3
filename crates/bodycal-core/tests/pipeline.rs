//! The pipeline on simulated takes with known truth (steps 1-3).

mod common;

use bodycal_core::analysis::score::{self, SCORED};
use bodycal_core::analysis::simulate::NoiseLevel;
use bodycal_core::calibrate::{calibrate, CalibrateOptions};
use bodycal_core::export::{write_outputs, ExportOptions};
use bodycal_core::io::bvh::BvhMotion;
use bodycal_core::solve::{self, NoProgress, SolveOptions};
use bodycal_core::subject::template::Template;
use bodycal_core::subject::JointKind;

const MM: f64 = 1e-3;

#[test]
fn clean_take_is_recovered_exactly() {
    let (take, truth) = common::take(&["131_01"], NoiseLevel::Clean, 3);
    let template = Template::default_template();
    let sol = solve::solve(&take, &template, &SolveOptions::default(), &NoProgress).unwrap();
    let cal = &sol.subject;

    // step 1: every determined joint centre, every frame
    let s1 = score::score_step1(cal, &sol.calibration, &take, &truth);
    for j in s1.joints.iter().filter(|j| j.scored) {
        assert!(j.p95 <= 0.1 * MM, "step 1 {}: p95 {:.4} mm", j.name, j.p95 / MM);
    }
    let kinds: Vec<(&str, JointKind)> =
        ["l_knee", "r_knee", "l_elbow", "r_elbow"].iter().map(|n| (*n, cal.joint(n).unwrap().kind)).collect();
    assert!(kinds.iter().all(|(_, k)| *k == JointKind::Hinge), "{kinds:?}");
    assert_eq!(cal.joint("l_hip").unwrap().kind, JointKind::Ball);
    assert_eq!(cal.joint("l_sternoclavicular").unwrap().kind, JointKind::Fixed);
    // bone lengths (eq. 7)
    for (name, _, err) in score::bone_length_errors(cal, &truth) {
        if name.contains("clavicle") {
            continue; // fixed joint: placed by the prior, not determined
        }
        assert!(err.abs() <= 0.1 * MM, "{name}: {:.4} mm", err / MM);
    }

    // final BVH joint centres, every frame
    let fin = score::score_solution(&sol, &truth);
    for j in fin.joints.iter().filter(|j| j.scored) {
        let s = cal.template.joint_index(&j.name).unwrap();
        let ti = truth.joint_index(&j.name).unwrap();
        let worst =
            (0..sol.frames).map(|f| (sol.joint_positions(f)[s] - truth.centre(f, ti)).length()).fold(0.0, f64::max);
        assert!(worst <= 0.5 * MM, "final {}: worst {:.4} mm", j.name, worst / MM);
    }
    // the spine and neck chains close
    assert!(sol.report.chain_gap_max <= 0.5 * MM, "chain gap {:.4} mm", sol.report.chain_gap_max / MM);
    assert!(sol.report.ends_relaxed.mean() <= 0.5 * MM);
}

/// Per-joint bounds (mm) of the final BVH, measured on this take (CMU 131_01-03,
/// 28 s, realistic noise, seed 1: l_hip 3.0, l_knee 2.5, l_ankle 4.3, r_hip 2.3, r_knee 3.9, r_ankle 3.3, l_shoulder 3.6, l_elbow 4.9, l_wrist 10.2, r_shoulder 1.8, r_elbow 2.5, r_wrist 2.8)
/// and pinned with a margin of 25 % + 1 mm.
const REALISTIC_BOUNDS_MM: [(&str, f64); 12] = [
    ("l_hip", 4.8),
    ("l_knee", 4.1),
    ("l_ankle", 6.4),
    ("r_hip", 3.9),
    ("r_knee", 5.9),
    ("r_ankle", 5.1),
    ("l_shoulder", 5.5),
    ("l_elbow", 7.1),
    ("l_wrist", 13.8),
    ("r_shoulder", 3.2),
    ("r_elbow", 4.1),
    ("r_wrist", 4.5),
];

#[test]
fn realistic_multi_clip_take_meets_pinned_bounds_and_fig5() {
    let (take, truth) = common::take(&["131_01", "131_02", "131_03"], NoiseLevel::Realistic, 1);
    let sol = solve::solve(&take, &Template::default_template(), &SolveOptions::default(), &NoProgress).unwrap();
    let fin = score::score_solution(&sol, &truth);
    for (name, bound) in REALISTIC_BOUNDS_MM {
        let j = fin.joint(name).unwrap();
        assert!(j.scored, "{name} should be scored");
        assert!(j.median <= bound * MM, "{name}: {:.2} mm > {bound} mm", j.median / MM);
    }
    // the seed's claim (Fig. 5): relaxing before joining reduces the end errors
    let (c, e) = (sol.report.ends_unrelaxed.mean(), sol.report.ends_relaxed.mean());
    assert!(e < c, "Fig. 5e {:.2} mm not below Fig. 5c {:.2} mm", e / MM, c / MM);
    assert!(sol.report.chain_gap_max <= 2.0 * MM);
    // the chains' steps: reported per frame and summed up in calibration.json
    let r = &sol.report;
    let chain_steps: Vec<u32> = sol.stats.iter().map(|s| s.chain_steps).collect();
    assert_eq!(r.chain_steps_max, *chain_steps.iter().max().unwrap());
    assert!(r.chain_steps_mean >= 1.0 && r.chain_steps_mean <= r.chain_steps_max as f64, "{}", r.chain_steps_mean);
    let json = bodycal_core::export::calibration_json::calibration_json(&sol);
    assert_eq!(json["relaxation"]["chain_steps_max"], r.chain_steps_max);
    // the neck's ends (placed by priors) come much closer than its length in
    // most frames: reported as folded; the spine's stay within 10 % of it
    let cal = &sol.subject;
    use bodycal_core::error::WarningKind;
    let folded: Vec<&String> =
        sol.warnings.iter().filter(|w| w.kind == WarningKind::BentChain).map(|w| &w.message).collect();
    assert_eq!(folded.len(), 1, "{:?}", sol.warnings);
    assert!(sol.warnings.iter().any(|w| w.kind == WarningKind::BentChain && w.joint.as_deref() == Some("vc7")));
    assert!(folded[0].starts_with("chain c7..c4 (vc7 to skullbase): its end joints, placed by the template's priors"));
    let ratio: f64 =
        folded[0].split(" frame its ends are ").nth(1).unwrap().split(' ').next().unwrap().parse().unwrap();
    let neck = 2.0 * cal.chain_bone_lengths[1];
    assert!(ratio < 90.0 && neck > 0.1, "{ratio} % of {neck} m");
}

/// A take of several minutes: the three clips six times over (20 058 frames,
/// 2.8 min), new noise each time.
fn long_take(noise: NoiseLevel, seed: u64) -> (bodycal_core::take::Take, bodycal_core::analysis::simulate::Truth) {
    let clips = ["131_01", "131_02", "131_03"].repeat(6);
    common::take(&clips, noise, seed)
}

#[test]
fn several_minute_takes_meet_the_accuracy_targets() {
    let t = Template::default_template();
    // realistic: median over the 14 joints <= 4 mm, every joint <= 10 mm
    let (take, truth) = long_take(NoiseLevel::Realistic, 1);
    let sol = solve::solve(&take, &t, &SolveOptions::default(), &NoProgress).unwrap();
    let fin = score::score_solution(&sol, &truth);
    assert!(
        fin.median() <= 4.0 * MM && fin.max() <= 10.0 * MM,
        "realistic {:.2} / {:.2} mm",
        fin.median() / MM,
        fin.max() / MM
    );
    for (name, _, err) in score::bone_length_errors(&sol.subject, &truth) {
        if !name.contains("clavicle") {
            assert!(err.abs() <= 3.0 * MM, "{name}: bone length off by {:.2} mm", err / MM);
        }
    }
    // hard: median <= 7 mm, every joint <= 15 mm, every frame produced
    let (take, truth) = long_take(NoiseLevel::Hard, 1);
    let sol = solve::solve(&take, &t, &SolveOptions::default(), &NoProgress).unwrap();
    let fin = score::score_solution(&sol, &truth);
    assert!(
        fin.median() <= 7.0 * MM && fin.max() <= 15.0 * MM,
        "hard {:.2} / {:.2} mm",
        fin.median() / MM,
        fin.max() / MM
    );
    assert_eq!(sol.frames, take.frames);
    assert!(!sol.report.filled.is_empty());
}

/// Each sensor's slow drift (3 mm rms at realistic noise) is taken out of the positions
/// relative to the others before step 2 (`solve/drift.rs`): the final BVH's joints come
/// out nearer the truth than the midpoint of their two sensors' best constant vectors
/// (the rigid reference), which carries those two sensors' drift (2.1 against 2.4 mm;
/// 2.4 against 2.4 without the filter; both before step 1 fitted the slow offsets,
/// `calibrate::offsets`, whose take step 2 now sees).
#[test]
fn the_final_bvh_beats_constant_vectors_once_the_drift_is_shared_out() {
    let (take, truth) = long_take(NoiseLevel::Realistic, 1);
    let sol = solve::solve(&take, &Template::default_template(), &SolveOptions::default(), &NoProgress).unwrap();
    let fin = score::score_solution(&sol, &truth);
    let rigid = score::score_rigid(&sol.subject, &sol.calibration, &take, &truth);
    assert!(
        fin.median() < 0.93 * rigid.median(),
        "final {:.2} mm, rigid reference {:.2} mm",
        fin.median() / MM,
        rigid.median() / MM
    );
    // the solution keeps the positions as step 1 left them (the take's slow
    // offsets out, the soft tissue compensated): only the relaxation's copy moved
    let cal = bodycal_core::Calibration { subject: sol.subject.clone(), report: sol.calibration.clone() };
    assert!(cal.report.offsets.is_some());
    let want = cal.prepare(&take).unwrap();
    let i = want.sensor_index("chest").unwrap();
    for f in [0, 1000, take.frames - 1] {
        assert_eq!(sol.prepared.position(f, i).x.to_bits(), want.position(f, i).x.to_bits(), "frame {f}");
    }
    // without the offsets: the positions as recorded, compensated
    let binding = bodycal_core::subject::bind::Binding::for_template(&sol.subject.template, &take).unwrap();
    let mut bound = binding.apply(take.clone());
    sol.subject.soft_tissue.compensate_in_place(&mut bound);
    let moved = (sol.prepared.position(1000, i) - bound.position(1000, i)).length();
    assert!(moved > 1e-6 && moved < 0.02, "the chest's offset {moved} m");
}

/// A clean take of a BVH whose zero-length hip joints (`LHipJoint`, between
/// `Hips` and the thigh) turn a few degrees, as in the Xia et al. style walks:
/// the simulated pelvis is rigid, so the hips are exact like every other joint
/// (with the BVH's moving hip centres eq. (6) put them 5-20 mm off).
#[test]
fn clean_hips_are_exact_though_the_bvh_turns_its_hip_joints() {
    use bodycal_core::analysis::simulate::{simulate, SimulateOptions};
    let mut motion = common::motion(&["131_01"]);
    for (name, side) in [("LHipJoint", 1.0), ("RHipJoint", -1.0)] {
        let j = motion.joint_index(name).unwrap();
        let s0 = motion.joints[j].channel_start;
        for f in 0..motion.frames {
            let t = f as f64;
            let zyx = [side * (-10.0 + 2.5 * (t / 23.0).sin()), 2.0 * (t / 13.0).cos(), 3.0 * (t / 9.0 + 1.0).sin()];
            motion.data[f * motion.channel_count + s0..][..3].copy_from_slice(&zyx);
        }
    }
    let opts = SimulateOptions { noise: NoiseLevel::Clean, seed: 3, ..Default::default() };
    let (take, truth) = simulate(&motion, &opts).unwrap();
    let sol = solve::solve(&take, &Template::default_template(), &SolveOptions::default(), &NoProgress).unwrap();
    let s1 = score::score_step1(&sol.subject, &sol.calibration, &take, &truth);
    let fin = score::score_solution(&sol, &truth);
    for name in ["l_hip", "r_hip", "l_knee", "r_knee"] {
        let (a, b) = (s1.joint(name).unwrap(), fin.joint(name).unwrap());
        assert!(a.scored && b.scored, "{name}");
        assert!(a.p95 <= 0.1 * MM, "step 1 {name}: p95 {:.3} mm", a.p95 / MM);
        assert!(b.median <= 0.5 * MM, "final {name}: median {:.3} mm", b.median / MM);
    }
}

#[test]
fn bvh_forward_kinematics_reproduces_the_joint_centres() {
    let (take, _) = common::take(&["131_02"], NoiseLevel::Realistic, 5);
    let sol = solve::solve(&take, &Template::default_template(), &SolveOptions::default(), &NoProgress).unwrap();
    let dir = tempfile::tempdir().unwrap();
    write_outputs(&sol, &ExportOptions::default(), dir.path()).unwrap();
    let bvh = BvhMotion::read(&dir.path().join("motion.bvh")).unwrap();
    assert_eq!(bvh.frames, take.frames);
    assert!((1.0 / bvh.frame_time - take.fps).abs() < 1e-3);
    let cal = &sol.subject;
    let (mut p, mut r) = (Vec::new(), Vec::new());
    let mut worst: f64 = 0.0;
    for f in (0..sol.frames).step_by(7) {
        bvh.forward_kinematics(f, &mut p, &mut r);
        let ours = sol.joint_positions(f);
        for (s, seg) in cal.template.segments.iter().enumerate() {
            let j = bvh.joint_index(&seg.joint).unwrap();
            worst = worst.max((p[j] - ours[s]).length());
        }
    }
    assert!(worst < 0.01 * MM, "BVH FK differs by {:.5} mm", worst / MM);
    // every scored joint name is in the file, H-Anim 1.1 names
    for n in SCORED.iter().chain(&["HumanoidRoot", "vl5", "vt1", "skullbase"]) {
        assert!(bvh.joint_index(n).is_some(), "{n}");
    }
}

#[test]
fn step1_sums_are_bitwise_independent_of_threads() {
    let (take, _) = common::take(&["131_01", "131_02", "131_03"], NoiseLevel::Hard, 2);
    let t = Template::default_template();
    let run = |n| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(n).build().unwrap();
        pool.install(|| calibrate(&take, &t, &Default::default()).unwrap())
    };
    let (a, b) = (run(1), run(2));
    for (ja, jb) in a.subject.joint_list().zip(b.subject.joint_list()) {
        assert_eq!(ja.in_parent.to_array(), jb.in_parent.to_array(), "{}", ja.name);
        assert_eq!(ja.in_child.to_array(), jb.in_child.to_array(), "{}", ja.name);
    }
}

#[test]
fn glitches_are_found_and_do_not_bias_the_fit() {
    use bodycal_core::analysis::simulate::{simulate, SimulateOptions};
    let motion = common::motion(&["131_01", "131_02", "131_03"]);
    let hard = NoiseLevel::Hard.parameters();
    let calm = bodycal_core::analysis::simulate::NoiseParameters { glitches: 0.0, ..hard.clone() };
    let run = |p| {
        simulate(
            &motion,
            &SimulateOptions { noise: NoiseLevel::Hard, parameters: Some(p), seed: 7, ..Default::default() },
        )
        .unwrap()
    };
    let (with, truth_with) = run(hard);
    let (without, truth_without) = run(calm);
    assert!(truth_with.glitches.len() > 50, "{}", truth_with.glitches.len());
    let t = Template::default_template();
    let a = solve::solve(&with, &t, &SolveOptions::default(), &NoProgress).unwrap();
    let b = solve::solve(&without, &t, &SolveOptions::default(), &NoProgress).unwrap();
    // >= 90 % of the injected glitches are among the ignored samples
    let sensors = a.subject.sensors();
    let index = |s: &str| sensors.iter().position(|l| *l == s).unwrap();
    let found = truth_with.glitches.iter().filter(|(f, s)| a.outliers.contains(&(*f, index(s)))).count();
    assert!(found * 10 >= truth_with.glitches.len() * 9, "found {found} of {}", truth_with.glitches.len());
    // and the joints with glitches are within 1.2x of the same take without them
    let (ea, eb) = (score::score_solution(&a, &truth_with), score::score_solution(&b, &truth_without));
    assert!(ea.median() <= 1.2 * eb.median(), "{:.2} vs {:.2} mm", ea.median() / MM, eb.median() / MM);
    for (ja, jb) in ea.joints.iter().zip(&eb.joints).filter(|(j, _)| j.scored) {
        assert!(
            ja.median <= 1.2 * jb.median + 0.5 * MM,
            "{}: {:.2} vs {:.2} mm",
            ja.name,
            ja.median / MM,
            jb.median / MM
        );
    }
}

#[test]
fn a_subject_calibrated_once_solves_later_takes() {
    use bodycal_core::subject::file as subject;
    let t = Template::default_template();
    // the range-of-motion take and a later take share the mounting (same seed)
    let (rom, _) = common::take(&["131_01", "131_02"], NoiseLevel::Realistic, 1);
    let (later, truth) = common::take(&["131_03"], NoiseLevel::Realistic, 1);
    let cal = calibrate(&rom, &t, &Default::default()).unwrap();
    let file = bodycal_core::export::calibration_json::subject_json(&cal);
    // through the text of the file, as the CLI does
    let doc: serde_json::Value = serde_json::from_str(&serde_json::to_string(&file).unwrap()).unwrap();
    let (subject, report) = subject::from_json(&doc, "subject.json").unwrap();
    for (a, b) in cal.subject.joint_list().zip(subject.joint_list()) {
        assert_eq!(a.in_parent, b.in_parent, "{}", a.name);
    }
    let opts = SolveOptions::default();
    let sol = solve::solve_with_subject(&later, subject.clone(), report.clone(), &opts, &NoProgress).unwrap();
    assert!(sol.warnings.is_empty(), "{:?}", sol.warnings);
    let fin = score::score_solution(&sol, &truth);
    assert!(fin.median() <= 4.0 * MM && fin.max() <= 10.0 * MM, "{:.2} / {:.2} mm", fin.median() / MM, fin.max() / MM);
    // another strapping (another seed) does not fit, and says so
    let (other, _) = common::take(&["131_03"], NoiseLevel::Realistic, 9);
    let misfit = solve::solve_with_subject(&other, subject, report, &opts, &NoProgress).unwrap();
    let misfits: Vec<_> =
        misfit.warnings.iter().filter(|w| w.kind == bodycal_core::error::WarningKind::Misfit).collect();
    assert!(
        !misfits.is_empty()
            && misfits.iter().all(|w| w.message.contains("does not fit the subject") && w.joint.is_some()),
        "{:?}",
        misfit.warnings
    );
}

/// The default template's tree between sensored segments (chains
/// skipped): (parent, child) names, sorted.
fn seed_tree() -> Vec<(String, String)> {
    let t = Template::default_template();
    let sensored_parent = |mut s: usize| loop {
        s = t.segments[s].parent.unwrap();
        if t.segments[s].sensor.is_some() {
            return s;
        }
    };
    let mut want: Vec<(String, String)> = (1..t.segments.len())
        .filter(|&s| t.segments[s].sensor.is_some())
        .map(|s| (t.segments[sensored_parent(s)].name.clone(), t.segments[s].name.clone()))
        .collect();
    want.sort();
    want
}

/// An inferred topology's edges as (parent, child) names, sorted.
fn tree_edges(
    topo: &bodycal_core::calibrate::topology::Topology,
    name: &dyn Fn(usize) -> String,
) -> Vec<(String, String)> {
    let mut got: Vec<(String, String)> = topo.edges.iter().map(|&(p, c)| (name(p), name(c))).collect();
    got.sort();
    got
}

#[test]
fn automatic_topology_recovers_the_seed_tree() {
    use bodycal_core::calibrate::topology;
    let want = seed_tree();
    // the CMU clavicles never move on the chest: {chest, l_clavicle,
    // r_clavicle} is one rigid body to the data. With the default labels the
    // default layout breaks that tie, so the whole tree is exact on every
    // take; with other labels a symmetry rule decides, which the random
    // sensor placement can defeat inside the group (every joint outside it
    // must still be exact).
    let group = ["chest", "l_clavicle", "r_clavicle"];
    for seed in 1..=10u64 {
        let noise = [NoiseLevel::Clean, NoiseLevel::Realistic, NoiseLevel::Hard][seed as usize % 3];
        let (take, _) = common::take(&["131_01", "131_02", "131_03"], noise, seed);
        let topo = topology::infer(&take).unwrap();
        let name = |i: usize| take.sensors[i].clone();
        let got = tree_edges(&topo, &name);
        assert_eq!(name(topo.root), "pelvis", "seed {seed}");
        assert_eq!(got, want, "seed {seed}");
        let groups: Vec<Vec<String>> = topo.rigid_groups.iter().map(|g| g.iter().map(|&i| name(i)).collect()).collect();
        assert!(groups.iter().any(|g| group.iter().all(|n| g.contains(&n.to_string()))), "seed {seed}: {groups:?}");
        if seed <= 4 {
            // the same take under labels the default layout does not know
            let mut renamed = take.clone();
            renamed.sensors = take.sensors.iter().map(|l| format!("s_{l}")).collect();
            let topo = topology::infer(&renamed).unwrap();
            let got = tree_edges(&topo, &name);
            assert_eq!(name(topo.root), "pelvis", "renamed, seed {seed}");
            let outside = |e: &&(String, String)| !group.contains(&e.0.as_str()) && !group.contains(&e.1.as_str());
            let g: Vec<&(String, String)> = got.iter().filter(outside).collect();
            let w: Vec<&(String, String)> = want.iter().filter(outside).collect();
            assert_eq!(g, w, "renamed, seed {seed}: joints outside the rigid group");
        }
        if seed == 1 {
            // the printed template parses, names the rigid group, and solves
            let (auto, text) = topology::auto_template(&take, bodycal_core::maths::Vec3::Y).unwrap();
            assert_eq!(auto.segments.len(), 17);
            assert!(text.contains("never rotated relative to each other"));
            let sol = solve::solve(&take, &auto, &SolveOptions::default(), &NoProgress).unwrap();
            assert_eq!(sol.frames, take.frames);
        }
    }
}

/// Clavicles that move a few degrees on the chest: the fits tell which
/// sensor carries the neck, the spine and the arms, and the tree is the
/// seed's under labels the default layout does not know (before, the length
/// term hung the skull and a clavicle from the other clavicle).
#[test]
fn automatic_topology_follows_small_clavicle_motion() {
    use bodycal_core::analysis::simulate::{simulate, SimulateOptions};
    use bodycal_core::calibrate::topology;
    let want = seed_tree();
    let motion = common::motion(&["131_01", "131_02", "131_03"]);
    // 1°: a rigid group whose rotations still tell the chest; 3-8°: none
    for (shrug_deg, seed) in [(1.0, 1), (3.0, 1), (5.0, 2), (8.0, 3)] {
        let opts = SimulateOptions { noise: NoiseLevel::Realistic, seed, shrug_deg, ..Default::default() };
        let (take, _) = simulate(&motion, &opts).expect("simulate");
        // labels of the user's own, in another order than the take's columns
        let label = |i: usize| format!("s{:02}", (i * 7) % 17 + 1);
        let mut renamed = take.clone();
        renamed.sensors = (0..take.n_sensors()).map(label).collect();
        for (what, tk) in [("default labels", &take), ("own labels", &renamed)] {
            let topo = topology::infer(tk).unwrap();
            let name = |i: usize| take.sensors[i].clone();
            let got = tree_edges(&topo, &name);
            assert_eq!(name(topo.root), "pelvis", "{what}, shrug {shrug_deg}");
            assert_eq!(got, want, "{what}, shrug {shrug_deg}");
        }
        // the rigid group's members each in the take's first column (a sensor
        // of column 0 that carried a joint once indexed a pair past the end)
        let n = take.n_sensors();
        for first in ["chest", "l_clavicle", "r_clavicle"].into_iter().filter(|_| shrug_deg == 1.0) {
            let f = take.sensor_index(first).unwrap();
            let order: Vec<usize> = std::iter::once(f).chain((0..n).filter(|&i| i != f)).collect();
            let mut moved = take.clone();
            moved.sensors = order.iter().map(|&i| take.sensors[i].clone()).collect();
            for k in 0..take.frames {
                for (to, &from) in order.iter().enumerate() {
                    moved.positions[k * n + to] = take.positions[k * n + from];
                    moved.quats[k * n + to] = take.quats[k * n + from];
                }
            }
            let topo = topology::infer(&moved).unwrap();
            let name = |i: usize| moved.sensors[i].clone();
            assert_eq!(name(topo.root), "pelvis", "{first} first");
            assert_eq!(tree_edges(&topo, &name), want, "{first} first");
        }
    }
}

/// The three clips with a 15-degree sternoclavicular motion added (CMU's
/// clavicles never move on the chest, so their lengths are otherwise a prior).
fn shrugging_take(
    noise: NoiseLevel,
    seed: u64,
    repeat: usize,
) -> (bodycal_core::take::Take, bodycal_core::analysis::simulate::Truth) {
    use bodycal_core::analysis::simulate::{simulate, SimulateOptions};
    let clips = ["131_01", "131_02", "131_03"].repeat(repeat);
    simulate(&common::motion(&clips), &SimulateOptions { noise, seed, shrug_deg: 15.0, ..Default::default() })
        .expect("simulate")
}

#[test]
fn moving_clavicles_are_measured_not_assumed() {
    let t = Template::default_template();
    let (take, truth) = shrugging_take(NoiseLevel::Realistic, 1, 6);
    let sol = solve::solve(&take, &t, &SolveOptions::default(), &NoProgress).unwrap();
    let fin = score::score_solution(&sol, &truth);
    assert!(fin.median() <= 4.0 * MM && fin.max() <= 10.0 * MM, "{:.2} / {:.2} mm", fin.median() / MM, fin.max() / MM);
    // every bone, clavicles included, within 3 mm of the truth
    let errs = score::bone_length_errors(&sol.subject, &truth);
    assert!(errs.iter().any(|e| e.0.contains("clavicle")));
    for (name, _, err) in errs {
        assert!(err.abs() <= 3.0 * MM, "{name}: bone length off by {:.2} mm", err / MM);
    }
    // the sternoclavicular joints are fitted as ball joints and scored, within 5 mm
    for side in ["l_sternoclavicular", "r_sternoclavicular"] {
        let j = sol.subject.joint(side).expect(side);
        assert_eq!(j.kind, JointKind::Ball, "{side}");
        let s = fin.joints.iter().find(|s| s.name == side).expect(side);
        assert!(s.scored && s.median <= 5.0 * MM, "{side}: {:.2} mm, scored {}", s.median / MM, s.scored);
    }
}

/// `robust::jumps_and_steps` (the glitches of `bodycal-rs info` and the outliers of sensors
/// without fitted joints): on hard takes of two spliced clips it finds the injected glitches
/// at their frames, also next to missing samples, and the splice is a step of every sensor
/// (a cut), not a glitch.
#[test]
fn jumps_and_steps_find_the_injected_glitches_and_the_splice() {
    use bodycal_core::calibrate::robust::{jumps_and_steps, RobustOptions};
    for seed in [3u64, 4] {
        let (take, truth) = common::take(&["131_01", "131_02"], NoiseLevel::Hard, seed);
        let splice = common::motion(&["131_01"]).frames;
        let (mut found, mut stepped) = (Vec::new(), 0);
        for s in 0..take.n_sensors() {
            let (glitches, steps) = jumps_and_steps(&take, s, &RobustOptions::default());
            found.extend(glitches.into_iter().map(|f| (f, take.sensors[s].clone())));
            stepped += usize::from(steps.iter().any(|&f| f + 1 >= splice && f <= splice));
        }
        let hits = truth.glitches.iter().filter(|g| found.contains(g)).count();
        let wrong = found.iter().filter(|g| !truth.glitches.contains(g)).count();
        assert!(hits * 100 >= truth.glitches.len() * 95, "seed {seed}: {hits} of {} glitches", truth.glitches.len());
        assert!(wrong * 100 <= found.len() * 5, "seed {seed}: {wrong} of {} found are not glitches", found.len());
        assert!(stepped * 4 >= take.n_sensors() * 3, "seed {seed}: the splice is a step of {stepped} sensors");
        let at_splice: Vec<_> = found.iter().filter(|(f, _)| f + 1 >= splice && *f <= splice).collect();
        assert!(at_splice.is_empty(), "seed {seed}: the splice as a glitch: {at_splice:?}");
    }
}

/// Step 1 measures the refit's gaps and keeps the reference frame's samples
/// without a compensated copy of the take: a sensor's compensated position
/// frame by frame is bit for bit the compensated take's, and a solve (the
/// take compensated in place) gives the same calibration as one on a copy.
#[test]
fn compensated_positions_are_the_compensated_takes() {
    let (take, _) = common::take(&["131_02"], NoiseLevel::Realistic, 5);
    let template = Template::default_template();
    let cal = calibrate(&take, &template, &Default::default()).unwrap();
    let st = &cal.subject.soft_tissue;
    assert!(!st.sensors.is_empty(), "no soft-tissue model kept");
    let comp = st.compensate(&take);
    let mut in_place = take.clone();
    let rms = st.compensate_in_place(&mut in_place);
    // the compensation's rms offsets: each model's offsets over its frames
    for (m, &r) in st.sensors.iter().zip(&rms) {
        let (sum, n) = (0..take.frames)
            .filter_map(|f| m.offset(&take, f))
            .fold((0.0, 0usize), |(s, n), d| (s + d.length_squared(), n + 1));
        let want = (sum / n as f64).sqrt();
        assert!(r > 0.0 && (r - want).abs() <= 1e-12 * want, "{r} vs {want}");
    }
    // the calibration's: over the take step 1 used (its glitches removed;
    // the offsets depend on the rotations and which samples are present)
    let used = st.compensate_in_place(&mut cal.prepare(&take).unwrap());
    for (m, &r) in st.sensors.iter().zip(&used) {
        assert_eq!(m.rms, r, "the calibration's rms offset is the compensation's");
    }
    let mut moved = 0;
    for f in (0..take.frames).step_by(7) {
        for s in 0..take.n_sensors() {
            let (a, b) = (comp.positions[take.idx(f, s)], st.compensated_position(&take, f, s));
            assert!(a == b || (a.x.is_nan() && b.x.is_nan()), "frame {f} sensor {s}: {a} vs {b}");
            moved += usize::from(a != take.positions[take.idx(f, s)]);
        }
    }
    assert!(moved > 0);
    let (owned, prepared) =
        bodycal_core::calibrate::calibrate_owned(take.clone(), &template, &Default::default()).unwrap();
    assert_eq!(format!("{:?}", owned.subject.joints), format!("{:?}", cal.subject.joints));
    assert_eq!(format!("{:?}", owned.report.joints), format!("{:?}", cal.report.joints));
    assert_eq!(format!("{:?}", owned.subject.segments), format!("{:?}", cal.subject.segments));
    let want = cal.prepare(&take).unwrap();
    assert!(prepared.positions.iter().zip(&want.positions).all(|(a, b)| a == b || (a.x.is_nan() && b.x.is_nan())));
}

/// The chains are relaxed in one pass in frame order, so cutting the take
/// into chunks for the sensored skeleton leaves them where one chunk puts
/// them: the neck of the default skeleton is bent (its ends come closer than
/// its length) and has more than one minimum, and a cold start at every chunk
/// fell into another one at some chunk starts (a jump of up to 180 degrees).
#[test]
fn chunks_leave_the_chains_where_one_pass_puts_them() {
    use bodycal_core::relax::{Model, RelaxOptions};
    let (take, _) = common::take(&["131_01", "131_02", "131_03"], NoiseLevel::Realistic, 1);
    let calibration = calibrate(&take, &Template::default_template(), &Default::default()).unwrap();
    let cal = &calibration.subject;
    let prepared = solve::fill::fill_missing(&calibration.prepare(&take).unwrap(), cal).0;
    let chunked = Model::new(cal, &RelaxOptions { chunk: 256, ..Default::default() });
    let whole = Model::new(cal, &RelaxOptions { chunk: take.frames, ..Default::default() });
    let (a, b) = (chunked.relax_take(&prepared, &|_| {}), whole.relax_take(&prepared, &|_| {}));
    assert!(take.frames > 10 * 256);
    let chain_segments: Vec<usize> = cal.template.chains.iter().flat_map(|c| c.segments.iter().copied()).collect();
    let mut worst: f64 = 0.0;
    for f in 0..take.frames {
        for &s in &chain_segments {
            worst = worst.max(a.pose(f, s).r.angle_between(b.pose(f, s).r).to_degrees());
        }
    }
    assert!(
        worst < 0.5,
        "a chain segment turned by {worst:.2} degrees between the chunked and the one-pass relaxation"
    );
    // the sensored skeleton: the same minimum from a cold or a warm start
    let sensored: Vec<usize> = (0..cal.segments.len()).filter(|&s| cal.segments[s].sensor.is_some()).collect();
    let moved = (0..take.frames)
        .flat_map(|f| sensored.iter().map(move |&s| (f, s)))
        .map(|(f, s)| (a.pose(f, s).t - b.pose(f, s).t).length())
        .fold(0.0, f64::max);
    // (measured 0.10 mm at most on this take: cold and warm stop within the tolerance of moves)
    assert!(moved < 0.25 * MM, "{:.4} mm", moved / MM);
}

/// The Daz hands of the CMU salsa turn about one axis, 19 degrees from the forearm (a twist):
/// step 1 finds the wrist a hinge that only the elbow can place, and the plane rule put it
/// where the axis is nearest to the elbow, the forearm 121 mm short of its 185 mm. Placed at
/// the prior forearm length scaled by the upper arm, the forearm and the wrist are within
/// 15 mm on the excerpt with 0.2 mm of white position noise (the prior's proportions, not the
/// data, limit it). Without any noise the take does place the wrist: its least-seen direction
/// turned about 0.02 degrees rms, enough for eq. (6) to be exact, and the plane rule would open
/// its gap beyond what rounding explains, so it is a ball at the least-squares centre (within
/// 1 mm).
#[test]
fn a_wrist_turning_along_the_forearm_is_not_placed_at_the_elbow() {
    for white_mm in [0.2, 0.0] {
        let (take, truth) = common::daz_take(4, white_mm);
        let t = Template::default_template();
        let cal = calibrate(&take, &t, &Default::default()).unwrap();
        let errs = score::bone_length_errors(&cal.subject, &truth);
        let s1 = score::score_step1(&cal.subject, &cal.report, &cal.prepare(&take).unwrap(), &truth);
        for side in ["l", "r"] {
            let (j, _) = cal.joint(&format!("{side}_wrist")).unwrap();
            let err = errs.iter().find(|e| e.0 == format!("{side}_forearm")).unwrap().2;
            let w = s1.joint(&format!("{side}_wrist")).unwrap();
            if white_mm > 0.0 {
                assert_eq!(j.kind, JointKind::Hinge, "{side}_wrist");
                assert!(j.placement.contains("prior bone length"), "{}", j.placement);
                assert!(err.abs() <= 15.0 * MM, "{side}_forearm off by {:.1} mm", err / MM);
                assert!(w.median <= 15.0 * MM, "{side}_wrist {:.1} mm", w.median / MM);
            } else {
                assert_eq!(j.kind, JointKind::Ball, "{side}_wrist: {}", j.placement);
                assert!(j.placement.contains("open the gap"), "{}", j.placement);
                assert!(err.abs() <= 1.0 * MM, "{side}_forearm off by {:.3} mm", err / MM);
                assert!(w.median <= 1.0 * MM, "{side}_wrist {:.3} mm", w.median / MM);
            }
        }
    }
}

/// The distance (m) at frame `f` between joint `name`'s centre as `cal`
/// places it (its vector in the parent's sensor, carried by that sensor's
/// pose in `take`) and the truth's.
fn centre_error(
    cal: &bodycal_core::calibrate::Calibration,
    take: &bodycal_core::take::Take,
    truth: &bodycal_core::analysis::simulate::Truth,
    name: &str,
    f: usize,
) -> f64 {
    let k = truth.joints.iter().position(|n| n == name).unwrap();
    let j = cal.joint(name).unwrap().0;
    let seg = cal.subject.template.segments[j.parent].sensor.clone().unwrap();
    let si = take.sensors.iter().position(|n| *n == seg).unwrap();
    let x = take.positions[take.idx(f, si)] + take.rotation_at(take.idx(f, si)) * j.in_parent;
    (x - bodycal_core::maths::Vec3::from_array(truth.centres[f][k])).length()
}

/// The CMU 131 walk with its left hand turning relative to the forearm about
/// one axis only, `tilt_deg` from the forearm bone (0: a pure pronation twist
/// about the bone, through the elbow), by up to 40 degrees; `None`: not at
/// all (a fixed wrist). The right wrist keeps the recorded motion, which
/// determines it (a ball joint).
fn left_wrist_on_one_axis(tilt_deg: Option<f64>) -> BvhMotion {
    wrists_on_one_axis(tilt_deg, &["LeftWrist"])
}

/// [`left_wrist_on_one_axis`] for the BVH joints `wrists` (`LeftWrist`,
/// `RightWrist`).
fn wrists_on_one_axis(tilt_deg: Option<f64>, wrists: &[&str]) -> BvhMotion {
    let mut m = common::motion(&["131_01"]);
    for w in wrists {
        turn_on_one_axis(&mut m, w, tilt_deg);
    }
    m
}

/// Turns BVH joint `wrist` of `m` about one axis only, as
/// [`left_wrist_on_one_axis`] describes.
fn turn_on_one_axis(m: &mut BvhMotion, wrist: &str, tilt_deg: Option<f64>) {
    use bodycal_core::export::bvh::{euler_zxy, from_euler_zxy};
    use bodycal_core::maths::Quat;
    let j = m.joint_index(wrist).unwrap();
    let names: Vec<String> = m.joints[j].channels.iter().map(|c| format!("{c:?}")).collect();
    assert_eq!(names, ["Zrotation", "Xrotation", "Yrotation"]);
    let start = m.joints[j].channel_start;
    for f in 0..m.frames {
        // the wrist's offset runs along -y of the elbow's frame: the twist axis is y,
        // tilted about x
        let zxy = match tilt_deg {
            Some(tilt) => {
                let (tilt, a) = (tilt.to_radians(), 40f64.to_radians() * (f as f64 * 0.02).sin());
                let tilted = Quat::from_rotation_x(tilt);
                euler_zxy(tilted * from_euler_zxy([0.0, 0.0, a]) * tilted.conjugate())
            }
            None => [0.0; 3],
        };
        for (k, v) in zxy.iter().enumerate() {
            m.data[f * m.channel_count + start + k] = v.to_degrees();
        }
    }
}

/// A wrist the take leaves undetermined along its axis (a twist through
/// the elbow, an axis 20 degrees from the forearm, or no motion at all)
/// while the other wrist moves about every axis: the forearm is given the
/// other side's measured forearm (scaled by the ratio of the two upper
/// arms), not the prior's proportions or the point nearest to the hand's
/// sensor. The CMU 131 subject's right arm is 5 % longer than the left in
/// both bones (forearms 184.9 and 194.4 mm).
#[test]
fn a_wrist_undetermined_along_its_axis_takes_the_other_sides_forearm() {
    use bodycal_core::analysis::simulate::{simulate, SimulateOptions};
    let t = Template::default_template();
    for (tilt, kind, rule) in [
        (Some(0.0), JointKind::Hinge, "twist-only hinge"),
        (Some(20.0), JointKind::Hinge, "twist-only hinge (axis 20 deg from the bone)"),
        (None, JointKind::Fixed, "fixed"),
    ] {
        let motion = left_wrist_on_one_axis(tilt);
        let opts = SimulateOptions { noise: NoiseLevel::Clean, seed: 3, ..Default::default() };
        let (take, truth) = simulate(&motion, &opts).unwrap();
        let cal = calibrate(&take, &t, &Default::default()).unwrap();
        let (l, _) = cal.joint("l_wrist").unwrap();
        let (r, _) = cal.joint("r_wrist").unwrap();
        assert_eq!((l.kind, r.kind), (kind, JointKind::Ball), "{tilt:?}: {} / {}", l.placement, r.placement);
        assert!(l.placement.starts_with(rule) && l.placement.contains("r_forearm"), "{tilt:?}: {}", l.placement);
        let errs = score::bone_length_errors(&cal.subject, &truth);
        let err = |b: &str| errs.iter().find(|e| e.0 == b).unwrap().2;
        assert!(err("r_forearm").abs() <= 0.1 * MM, "{tilt:?}: r_forearm {:.2} mm", err("r_forearm") / MM);
        assert!(err("l_forearm").abs() <= 2.0 * MM, "{tilt:?}: l_forearm {:+.1} mm", err("l_forearm") / MM);
        // the advice says where the length came from
        let advice = cal.report.warnings.iter().find(|w| {
            w.kind == bodycal_core::error::WarningKind::UnexercisedJoint && w.joint.as_deref() == Some("l_wrist")
        });
        let advice = advice.expect("advice for l_wrist");
        assert!(advice.message.contains("r_forearm"), "{}", advice.message);
        if kind == JointKind::Hinge {
            let s1 = score::score_step1(&cal.subject, &cal.report, &cal.prepare(&take).unwrap(), &truth);
            let w = s1.joint("l_wrist").unwrap();
            assert!(w.median <= 2.0 * MM, "{tilt:?}: l_wrist {:.1} mm", w.median / MM);
        }
    }
}

/// Both wrists of the CMU 131 walk turning about the forearm only (a pure
/// twist through the elbow), so neither side measures its forearm: each
/// wrist goes to the prior forearm length (scaled by the upper arm, 15 %
/// longer than the subject's 184.9 and 194.4 mm) truncated to where the
/// forearm and hand sensors sit along the axis. Over two mountings (seeds)
/// the forearms come out within 7 mm (measured: 0.0 / -5.4 and -6.0 /
/// -2.8 mm), each closer to the truth than the point of the axis nearest
/// to the hand's sensor (the upper bound, 9-17 mm long) and within the
/// stated half-width.
#[test]
fn wrists_that_only_twist_on_both_sides_take_the_prior_bounded_by_the_sensors() {
    use bodycal_core::analysis::simulate::{simulate, SimulateOptions};
    let t = Template::default_template();
    let motion = wrists_on_one_axis(Some(0.0), &["LeftWrist", "RightWrist"]);
    for seed in [1, 2] {
        let opts = SimulateOptions { noise: NoiseLevel::Clean, seed, ..Default::default() };
        let (take, truth) = simulate(&motion, &opts).unwrap();
        let cal = calibrate(&take, &t, &Default::default()).unwrap();
        let errs = score::bone_length_errors(&cal.subject, &truth);
        for side in ["l", "r"] {
            let (w, _) = cal.joint(&format!("{side}_wrist")).unwrap();
            assert_eq!(w.kind, JointKind::Hinge, "{side}: {}", w.placement);
            assert!(w.placement.starts_with("twist-only hinge: the prior bone length"), "{}", w.placement);
            let err = errs.iter().find(|e| e.0 == format!("{side}_forearm")).unwrap().2;
            // the hand sensor's foot: the bound the placement names, "(lo to hi mm)"
            let hi: f64 = w.placement.split(" to ").nth(1).unwrap().split(' ').next().unwrap().parse().unwrap();
            let foot = hi * MM - truth.bone_lengths[&format!("{side}_forearm")];
            assert!(err.abs() <= 7.0 * MM, "seed {seed} {side}_forearm {:+.1} mm", err / MM);
            assert!(err.abs() < foot.abs(), "seed {seed} {side}: {:+.1} vs {:+.1} mm", err / MM, foot / MM);
            let half = w.rule_half95.unwrap();
            assert!(err.abs() < half, "seed {seed} {side}: {:+.1} mm, stated {:.1}", err / MM, half / MM);
        }
    }
}

/// Both wrists of the CMU 131 walk held still (no rotation of the hands
/// relative to the forearms), arms down: each is a fixed joint at a limb's
/// end, placed on the line from its elbow to its hand's sensor at the prior
/// forearm length bounded by the two sensors (the template's prior centre
/// fitted to the whole body put them 136 and 765 mm off, where its T-pose
/// has the hands). Measured at realistic noise: wrists 52-54 mm off (the hand
/// sensor sits 3-6 cm off the bone's line), forearms +6.2 / +1.2 mm, within
/// the stated interval; with the forearms measured on the subject the bone
/// is the measurement.
#[test]
fn wrists_held_still_go_on_the_line_to_the_hand_sensors() {
    use bodycal_core::analysis::simulate::{simulate, SimulateOptions};
    use bodycal_core::subject::report::LengthFrom;
    use bodycal_core::subject::Rule;
    let t = Template::default_template();
    let realistic = SimulateOptions { noise: NoiseLevel::Realistic, ..Default::default() };
    let (take, truth) = simulate(&wrists_on_one_axis(None, &["LeftWrist", "RightWrist"]), &realistic).unwrap();
    let len = |b: &str| truth.bone_lengths[b];
    let measured =
        CalibrateOptions { bone_lengths: vec![("l_forearm".into(), len("l_forearm") + 0.004)], ..Default::default() };
    let cal = calibrate(&take, &t, &Default::default()).unwrap();
    let with = calibrate(&take, &t, &measured).unwrap();
    let wrist_error = |c: &bodycal_core::calibrate::Calibration, side: &str| {
        centre_error(c, &take, &truth, &format!("{side}_wrist"), 200)
    };
    for side in ["l", "r"] {
        let (j, _) = cal.joint(&format!("{side}_wrist")).unwrap();
        assert_eq!((j.kind, j.rule), (JointKind::Fixed, Rule::FixedLine), "{side}: {}", j.placement);
        assert_eq!(Rule::of_placement(&j.placement, &format!("{side}_elbow")), j.rule, "{}", j.placement);
        let err = wrist_error(&cal, side);
        eprintln!("{side}_wrist held still: {:.1} mm off ({})", err / MM, j.placement);
        assert!(err < 80.0 * MM, "{side}_wrist {:.1} mm", err / MM);
        let bone = format!("{side}_forearm");
        let s = t.segment_index(&bone).unwrap();
        let got = cal.subject.segments[s].length;
        let b = cal.report.bones[s].as_ref().unwrap();
        let (lo, hi) = b.interval95.expect("the bounded prior's interval");
        assert!(
            lo < len(&bone) && len(&bone) < hi,
            "{bone}: {:.1} not in {:.1}..{:.1} mm",
            len(&bone) / MM,
            lo / MM,
            hi / MM
        );
        eprintln!("{bone}: {:+.1} mm, stated {:.1}..{:.1} mm", (got - len(&bone)) / MM, lo / MM, hi / MM);
        assert!((got - len(&bone)).abs() < 10.0 * MM, "{bone}: {:+.1} mm", (got - len(&bone)) / MM);
        let advice = cal.report.warnings.iter().find(|w| w.joint.as_deref() == Some(j.name.as_str())).unwrap();
        assert!(advice.message.contains("on the line from"), "{}", advice.message);
    }
    // the left forearm measured (4 mm long): the bone is the measurement
    let s = t.segment_index("l_forearm").unwrap();
    let (j, _) = with.joint("l_wrist").unwrap();
    assert_eq!(j.rule, Rule::FixedMeasured, "{}", j.placement);
    assert_eq!(Rule::of_placement(&j.placement, "l_elbow"), j.rule, "{}", j.placement);
    let got = with.subject.segments[s].length;
    assert!((got - len("l_forearm") - 0.004).abs() < 0.5 * MM, "{:.2} mm", (got - len("l_forearm")) / MM);
    assert_eq!(with.report.bones[s].as_ref().unwrap().from, LengthFrom::Measured);
    assert!(!with.report.warnings.iter().any(|w| w.message.contains("is not used")), "{:?}", with.report.warnings);
    assert_eq!(with.joint("r_wrist").unwrap().0.rule, Rule::FixedLine);
}

/// The CMU 131 walk with `joints` held at one rotation all take long: their
/// channels set to frame `at`'s, or to zero (straight) with `None`.
fn held(joints: &[&str], at: Option<usize>) -> BvhMotion {
    held_in(common::motion(&["131_01"]), joints, at)
}

/// [`held`] on motion `m`.
fn held_in(mut m: BvhMotion, joints: &[&str], at: Option<usize>) -> BvhMotion {
    for name in joints {
        let j = m.joint_index(name).unwrap();
        let (start, n) = (m.joints[j].channel_start, m.joints[j].channels.len());
        let value: Vec<f64> = match at {
            Some(f) => m.data[f * m.channel_count + start..][..n].to_vec(),
            None => vec![0.0; n],
        };
        for f in 0..m.frames {
            m.data[f * m.channel_count + start..][..n].copy_from_slice(&value);
        }
    }
    m
}

/// Knees held straight while the hips and ankles move: each knee is a fixed
/// joint in the middle of a straight limb (both leg sensors within 8 cm of
/// the hip-ankle line), placed between the hip and the ankle in the priors'
/// proportion; the whole-body prior put them 170 and 455 mm off (measured
/// at realistic noise, frame 200: 13.1 and 9.6 mm, `-- --nocapture` prints
/// them). Held bent (both at the right knee's deepest flexion of the walk,
/// frame 757) they keep the prior, which does not depend on the knee's angle.
#[test]
fn knees_held_straight_go_between_their_hips_and_ankles() {
    use bodycal_core::analysis::simulate::{simulate, SimulateOptions};
    use bodycal_core::subject::Rule;
    let t = Template::default_template();
    let realistic = SimulateOptions { noise: NoiseLevel::Realistic, ..Default::default() };
    for (at, rule) in [(None, Rule::FixedBetween), (Some(757), Rule::FixedPrior)] {
        let (take, truth) = simulate(&held(&["LeftKnee", "RightKnee"], at), &realistic).unwrap();
        let cal = calibrate(&take, &t, &Default::default()).unwrap();
        for side in ["l", "r"] {
            let name = format!("{side}_knee");
            let (j, _) = cal.joint(&name).unwrap();
            assert_eq!((j.kind, j.rule), (JointKind::Fixed, rule), "{at:?} {side}: {}", j.placement);
            assert_eq!(Rule::of_placement(&j.placement, &format!("{side}_hip")), j.rule, "{}", j.placement);
            if rule == Rule::FixedBetween {
                let err = centre_error(&cal, &take, &truth, &name, 200);
                eprintln!("{name} held straight: {:.1} mm off ({})", err / MM, j.placement);
                assert!(err < 40.0 * MM, "{name}: {:.1} mm", err / MM);
            }
        }
        // a measured thigh does not place a bent knee at the prior: said
        if rule == Rule::FixedPrior {
            let opts = CalibrateOptions { bone_lengths: vec![("l_thigh".into(), 0.4)], ..Default::default() };
            let c2 = calibrate(&take, &t, &opts).unwrap();
            let said = "l_thigh: the measured 400 mm is not used: l_knee was placed by the rule fixed_prior";
            assert!(c2.report.warnings.iter().any(|w| w.message.starts_with(said)), "{:?}", c2.report.warnings);
            assert_eq!(c2.subject.segments[1].length, cal.subject.segments[1].length);
        }
    }
}

/// Ankles held still while the knees move (a ski boot, an ankle brace):
/// each is a fixed joint at the end of a limb straight at rest, placed
/// from its knee along the thigh's direction at the knee's most extended
/// frame, at the prior calf length (the whole-body prior put them 293-297
/// mm off, where the T-pose has the calf at the reference frame). Measured
/// at realistic noise (`-- --nocapture` prints them): 23.9 and 24.2 mm at
/// frame 200, the calves +17.8 / +22.4 mm (the prior's length); with the
/// left calf measured on the subject the bone is the measurement.
#[test]
fn ankles_held_still_go_along_the_thigh_at_the_knees_most_extended_frame() {
    use bodycal_core::analysis::simulate::{simulate, SimulateOptions};
    use bodycal_core::subject::Rule;
    let t = Template::default_template();
    let realistic = SimulateOptions { noise: NoiseLevel::Realistic, ..Default::default() };
    let (take, truth) = simulate(&held(&["LeftAnkle", "RightAnkle"], None), &realistic).unwrap();
    let len = |b: &str| truth.bone_lengths[b];
    let cal = calibrate(&take, &t, &Default::default()).unwrap();
    let measured =
        CalibrateOptions { bone_lengths: vec![("l_calf".into(), len("l_calf") + 0.004)], ..Default::default() };
    let with = calibrate(&take, &t, &measured).unwrap();
    for side in ["l", "r"] {
        let name = format!("{side}_ankle");
        let (j, _) = cal.joint(&name).unwrap();
        assert_eq!((j.kind, j.rule), (JointKind::Fixed, Rule::FixedExtended), "{side}: {}", j.placement);
        assert_eq!(Rule::of_placement(&j.placement, &format!("{side}_knee")), j.rule, "{}", j.placement);
        let err = centre_error(&cal, &take, &truth, &name, 200);
        let bone = format!("{side}_calf");
        let got = cal.subject.segments[t.segment_index(&bone).unwrap()].length;
        eprintln!(
            "{name} held still: {:.1} mm off, {bone} {:+.1} mm ({})",
            err / MM,
            (got - len(&bone)) / MM,
            j.placement
        );
        assert!(err < 60.0 * MM, "{name}: {:.1} mm", err / MM);
        let advice = cal.report.warnings.iter().find(|w| w.joint.as_deref() == Some(name.as_str())).unwrap();
        assert!(advice.message.contains("most extended frame"), "{}", advice.message);
    }
    // the left calf measured (4 mm long): the bone is the measurement, the
    // right keeps the prior
    let (j, _) = with.joint("l_ankle").unwrap();
    assert_eq!(j.rule, Rule::FixedMeasured, "{}", j.placement);
    assert_eq!(Rule::of_placement(&j.placement, "l_knee"), j.rule, "{}", j.placement);
    let got = with.subject.segments[t.segment_index("l_calf").unwrap()].length;
    assert!((got - len("l_calf") - 0.004).abs() < 0.5 * MM, "{:.2} mm", (got - len("l_calf")) / MM);
    assert!(centre_error(&with, &take, &truth, "l_ankle", 200) < 60.0 * MM);
    assert_eq!(with.joint("r_ankle").unwrap().0.rule, Rule::FixedExtended);
}

/// Hips held still while the knees move (a seated knee extension), and
/// shoulders held still with their clavicles while the elbows move (an
/// elbow curl): each is a fixed joint whose parent is rigid with the trunk,
/// placed from its child's distal joint (the knee, the elbow) in the
/// direction of the template's prior centre at the prior bone length. The
/// prior centre itself was off by the trunk's proportions along the limb
/// (`bodycal-rs eval` on the same motions, median over the frames: hips 57 /
/// 64 mm, thighs 55 / 41 mm short; shoulders 74 / 102 mm, upper arms 70 / 75
/// mm long). Measured at realistic noise at frame 200 (`-- --nocapture`
/// prints them): hips 32.3 / 55.6 mm, thighs -23.6 / -24.4 mm (the prior's
/// length); shoulders 41.0 / 66.0 mm, upper arms -29.7 / -31.9 mm. With the
/// left thigh measured on the subject the bone is the measurement (that hip
/// 25.0 mm off).
#[test]
fn hips_and_shoulders_held_still_go_from_their_knees_and_elbows() {
    use bodycal_core::analysis::simulate::{simulate, SimulateOptions};
    use bodycal_core::subject::report::LengthFrom;
    use bodycal_core::subject::Rule;
    use bodycal_core::subject::MEASURED_LENGTH;
    let t = Template::default_template();
    let realistic = SimulateOptions { noise: NoiseLevel::Realistic, ..Default::default() };
    let cases = [
        (vec!["LeftHip", "RightHip"], "hip", "thigh"),
        (vec!["LeftCollar", "RightCollar", "LeftShoulder", "RightShoulder"], "shoulder", "upperarm"),
    ];
    for (joints, joint, bone) in cases {
        let (take, truth) = simulate(&held(&joints, None), &realistic).unwrap();
        let cal = calibrate(&take, &t, &Default::default()).unwrap();
        for side in ["l", "r"] {
            let name = format!("{side}_{joint}");
            let (j, _) = cal.joint(&name).unwrap();
            assert_eq!((j.kind, j.rule), (JointKind::Fixed, Rule::FixedAnchored), "{name}: {}", j.placement);
            assert_eq!(Rule::of_placement(&j.placement, "x"), j.rule, "{}", j.placement);
            let err = centre_error(&cal, &take, &truth, &name, 200);
            let b = format!("{side}_{bone}");
            let got = cal.subject.segments[t.segment_index(&b).unwrap()].length - truth.bone_lengths[&b];
            eprintln!("{name} held still: {:.1} mm off, {b} {:+.1} mm ({})", err / MM, got / MM, j.placement);
            assert!(err < 80.0 * MM, "{name}: {:.1} mm", err / MM);
        }
    }
    let (take, truth) = simulate(&held(&["LeftHip", "RightHip"], None), &realistic).unwrap();
    let thigh = truth.bone_lengths["l_thigh"] + 0.004;
    let opts = CalibrateOptions { bone_lengths: vec![("l_thigh".into(), thigh)], ..Default::default() };
    let with = calibrate(&take, &t, &opts).unwrap();
    let (j, _) = with.joint("l_hip").unwrap();
    assert_eq!(j.rule, Rule::FixedMeasured, "{}", j.placement);
    assert_eq!(Rule::of_placement(&j.placement, "x"), j.rule, "{}", j.placement);
    let s = t.segment_index("l_thigh").unwrap();
    assert!((with.subject.segments[s].length - thigh).abs() < 0.5 * MM, "{}", with.subject.segments[s].length);
    assert_eq!(with.report.bones[s].as_ref().unwrap().from, LengthFrom::Measured);
    assert!(!with.report.warnings.iter().any(|w| w.message.contains("is not used")), "{:?}", with.report.warnings);
    let advice = with.report.warnings.iter().find(|w| w.joint.as_deref() == Some("l_hip")).unwrap();
    assert!(
        advice.message.contains("placed from l_knee") && advice.message.contains(MEASURED_LENGTH),
        "{}",
        advice.message
    );
    eprintln!("l_hip at the measured thigh: {:.1} mm off", centre_error(&with, &take, &truth, "l_hip", 200) / MM);
}

/// The first second of the CMU 131 walk (120 frames): the left upper arm
/// turns relative to the clavicle about an axis 27 degrees from its bone, a
/// hinge that only the elbow places. The plane through the elbow put the
/// shoulder at the elbow's foot on the axis, 196-205 mm off with an upper
/// arm of 112 mm, beyond its stated radius (94-106 mm; realistic noise,
/// seeds 1-3); at the prior upper-arm length from the elbow it comes 13.7 mm
/// off here (median over the frames; `-- --nocapture` prints it), within its
/// radius, the upper arm a prior whose interval holds the truth, and the
/// advice says so.
#[test]
fn a_shoulder_turning_along_its_upper_arm_goes_at_the_prior_length_from_the_elbow() {
    use bodycal_core::analysis::simulate::{simulate, SimulateOptions};
    use bodycal_core::subject::report::LengthFrom;
    use bodycal_core::subject::Rule;
    let t = Template::default_template();
    let realistic = SimulateOptions { noise: NoiseLevel::Realistic, ..Default::default() };
    let (take, truth) = simulate(&common::motion(&["131_01"]), &realistic).unwrap();
    let second = take.slice(0, 120);
    let cal = calibrate(&second, &t, &Default::default()).unwrap();
    let (j, r) = cal.joint("l_shoulder").unwrap();
    assert_eq!((j.kind, j.rule), (JointKind::Hinge, Rule::TwistChild), "{}", j.placement);
    assert_eq!(Rule::of_placement(&j.placement, "l_sternoclavicular"), j.rule, "{}", j.placement);
    let errs: Vec<f64> = (0..120).map(|f| centre_error(&cal, &take, &truth, "l_shoulder", f)).collect();
    let err = stats_median(errs);
    let radius = r.centre_radius95.unwrap();
    eprintln!("l_shoulder, 120 frames: {:.1} mm off, radius {:.1} mm ({})", err / MM, radius / MM, j.placement);
    assert!(err < 60.0 * MM && err < radius, "{:.1} mm, radius {:.1}", err / MM, radius / MM);
    let s = t.segment_index("l_upperarm").unwrap();
    let b = cal.report.bones[s].as_ref().unwrap();
    assert_eq!(b.from, LengthFrom::Prior);
    let advice = cal.report.warnings.iter().find(|w| w.joint.as_deref() == Some("l_shoulder")).unwrap();
    assert!(advice.message.contains("along its own bone"), "{}", advice.message);
    let (lo, hi) = b.interval95.unwrap();
    let truth_len = truth.bone_lengths["l_upperarm"];
    assert!(lo < truth_len && truth_len < hi, "{:.1} not in {:.1}..{:.1} mm", truth_len / MM, lo / MM, hi / MM);
    // a second and a half: the take places the shoulder itself
    let longer = calibrate(&take.slice(0, 180), &t, &Default::default()).unwrap();
    assert_eq!(longer.joint("l_shoulder").unwrap().0.rule, Rule::Data);
}

/// The median of `v`.
fn stats_median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

/// The bundled Daz excerpt of the CMU 60 salsa with its knees held straight:
/// no bone the take measures is left to scale the subject but those ending
/// at hinges placed through their proximal joint alone (the upper arms),
/// and the wrists, twisting about axes 20 degrees from the forearms, are
/// still told twist-only hinges by that scale and put at the prior length
/// bounded by the sensors, not left on their elbows' planes (175 / 180 mm).
#[test]
fn a_subject_scaled_by_its_arms_alone_still_tells_its_wrists_twist() {
    use bodycal_core::analysis::simulate::{simulate, SimulateOptions};
    use bodycal_core::subject::Rule;
    let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/daz/60_10_excerpt.bvh");
    let m = held_in(BvhMotion::read(&path).unwrap(), &["lShin", "rShin"], None);
    let o = SimulateOptions { noise: NoiseLevel::Realistic, bvh_scale: 1.0, ..Default::default() };
    let (take, truth) = simulate(&m, &o).unwrap();
    let t = Template::default_template();
    let cal = calibrate(&take, &t, &Default::default()).unwrap();
    for side in ["l", "r"] {
        assert_eq!(cal.joint(&format!("{side}_knee")).unwrap().0.rule, Rule::FixedBetween);
        let name = format!("{side}_wrist");
        let (j, _) = cal.joint(&name).unwrap();
        assert_eq!(j.rule, Rule::TwistBounded, "{name}: {}", j.placement);
        let err = centre_error(&cal, &take, &truth, &name, 20);
        assert!(err < 60.0 * MM, "{name}: {:.1} mm ({})", err / MM, j.placement);
    }
}

/// Skin that slides with a sensor's distal joint (the simulator's `distal`
/// model, the artefact alone: no noise) is taken up by a second model of the
/// sensor driven by that joint: the thighs and upper arms carry one, and the
/// refit leaves 0.63 of the rigid fit's rms gap (the proximal models alone
/// left 0.75: a distal model's ridge of 1e14, which keeps it at zero). The
/// take's slow offsets are not fitted here (`Offsets::Off`, both fits): they
/// would take up part of the skin's slow motion before the refit sees it.
#[test]
fn skin_that_follows_the_distal_joint_is_compensated() {
    use bodycal_core::analysis::simulate::{simulate, NoiseParameters, SimulateOptions, SoftTissueModel};
    let parameters = NoiseParameters { soft_tissue_mm: 15.0, ..Default::default() };
    let opts = SimulateOptions {
        noise: NoiseLevel::Clean,
        parameters: Some(parameters),
        seed: 2,
        soft_tissue_model: SoftTissueModel::Distal,
        ..Default::default()
    };
    let (take, _) = simulate(&common::motion(&["131_02"]), &opts).unwrap();
    let without = CalibrateOptions { offsets: bodycal_core::calibrate::Offsets::Off, ..Default::default() };
    let cal = calibrate(&take, &Template::default_template(), &without).unwrap();
    let st = &cal.subject.soft_tissue;
    let distal: Vec<&str> = st.sensors.iter().filter(|m| m.distal).map(|m| take.sensors[m.sensor].as_str()).collect();
    // each joint's gap after the refit against its gap with rigid sensors
    let rigid = CalibrateOptions { soft_tissue: false, ..without.clone() };
    let plain = calibrate(&take, &Template::default_template(), &rigid).unwrap();
    let gaps = |c: &bodycal_core::calibrate::Calibration| -> Vec<f64> {
        c.report.joints.iter().flatten().filter_map(|j| j.rms_gap_ls).collect()
    };
    let (after, before) = (gaps(&cal), gaps(&plain));
    assert_eq!(after.len(), before.len());
    let (a, b): (f64, f64) = (after.iter().map(|g| g * g).sum(), before.iter().map(|g| g * g).sum());
    let share = (a / b).sqrt();
    eprintln!(
        "rms gap {:.2} -> {:.2} mm: {share:.3}",
        (b / before.len() as f64).sqrt() * 1e3,
        (a / after.len() as f64).sqrt() * 1e3
    );
    assert!(share < 0.70, "the refit left {share:.2} of the gap");
    for s in ["l_thigh", "r_thigh", "l_upperarm", "r_upperarm"] {
        assert!(distal.contains(&s), "no distal model of {s}: {distal:?}");
    }
}

/// At hard noise every joint's rigid gap is over the verdict's good 8 mm,
/// which is noise, not a misfit of one joint: the thighs and upper arms
/// still take their distal models (the misfit test is relative to the
/// take's median gap).
#[test]
fn a_noisy_take_keeps_its_distal_models() {
    use bodycal_core::analysis::simulate::{simulate, SimulateOptions, SoftTissueModel};
    let opts = SimulateOptions {
        noise: NoiseLevel::Hard,
        seed: 2,
        soft_tissue_model: SoftTissueModel::Distal,
        ..Default::default()
    };
    let (take, _) = simulate(&common::motion(&["131_01", "131_02", "131_03"].repeat(2)), &opts).unwrap();
    let rigid = CalibrateOptions { soft_tissue: false, ..Default::default() };
    let plain = calibrate(&take, &Template::default_template(), &rigid).unwrap();
    let gaps: Vec<f64> = plain.report.joints.iter().flatten().filter_map(|j| j.rms_gap_ls).collect();
    assert!(gaps.iter().all(|&g| g > 0.008), "{gaps:?}");
    let cal = calibrate(&take, &Template::default_template(), &Default::default()).unwrap();
    let st = &cal.subject.soft_tissue;
    let distal: Vec<&str> = st.sensors.iter().filter(|m| m.distal).map(|m| take.sensors[m.sensor].as_str()).collect();
    for s in ["l_thigh", "r_thigh", "l_upperarm", "r_upperarm"] {
        assert!(distal.contains(&s), "no distal model of {s}: {distal:?}");
    }
}

/// Every joint's typed rule is the one its placement's words name: the
/// rules that act on it (stated intervals, length sources, advice) and the
/// report agree; a subject file keeps the rule, and one written before the
/// rule was (no `rule` key) reads the same rule from the words. On three
/// calibrations that use every rule but the mirror's: the CMU 131 walk
/// (eq. 6, the plane rule through both neighbours, fixed clavicles, the
/// chains), both its wrists made to twist through the elbow (the bounded
/// prior, the elbows through the shoulder and the wrist), and the Daz
/// salsa excerpt (twists tilted from the forearm: the bounded prior too,
/// which leaves the prior length alone, `twist_prior`, to bounds that
/// leave the prior no mass).
#[test]
fn every_joint_states_the_rule_its_placement_names() {
    use bodycal_core::analysis::simulate::{simulate, SimulateOptions};
    use bodycal_core::export::calibration_json::subject_json;
    use bodycal_core::subject::Rule;
    let t = Template::default_template();
    let realistic = SimulateOptions { noise: NoiseLevel::Realistic, ..Default::default() };
    let walk = simulate(&common::motion(&["131_01"]), &realistic).unwrap().0;
    let twisting = simulate(&wrists_on_one_axis(Some(0.0), &["LeftWrist", "RightWrist"]), &realistic).unwrap().0;
    let takes = [walk, twisting, common::daz_take(4, 0.2).0];
    let mut seen = std::collections::BTreeSet::new();
    for (k, take) in takes.iter().enumerate() {
        let cal = calibrate(take, &t, &Default::default()).unwrap();
        let rule = |n: &str| cal.joint(n).unwrap().0.rule;
        for j in cal.subject.joint_list() {
            let proximal = &t.segments[j.parent].joint;
            assert_eq!(Rule::of_placement(&j.placement, proximal), j.rule, "take {k} {}: {}", j.name, j.placement);
            seen.insert(j.rule.to_string());
        }
        match k {
            0 => {
                assert_eq!((rule("l_hip"), rule("l_knee")), (Rule::Data, Rule::PlaneBoth));
                assert_eq!(rule("l_sternoclavicular"), Rule::FixedAnchored);
            }
            1 => {
                assert_eq!((rule("l_wrist"), rule("r_wrist")), (Rule::TwistBounded, Rule::TwistBounded));
                assert_eq!((rule("l_elbow"), rule("r_elbow")), (Rule::PlaneBoth, Rule::PlaneBoth));
                assert!(cal.joint("l_elbow").unwrap().0.placement.contains("and l_wrist (weighted"));
            }
            _ => assert_eq!((rule("l_wrist"), rule("r_wrist")), (Rule::TwistBounded, Rule::TwistBounded)),
        }
        // the subject file keeps it; without it, the words give it
        let mut json = subject_json(&cal);
        let (back, _) = bodycal_core::subject::file::from_json(&json, "s.json").unwrap();
        let rules = |s: &bodycal_core::subject::Subject| s.joint_list().map(|j| j.rule).collect::<Vec<_>>();
        assert_eq!(rules(&back), rules(&cal.subject));
        for j in json["model"]["joints"].as_array_mut().unwrap() {
            j.as_object_mut().unwrap().remove("rule").unwrap();
        }
        let (old, _) = bodycal_core::subject::file::from_json(&json, "old.json").unwrap();
        assert_eq!(rules(&old), rules(&cal.subject));
        // a rule that is none is refused, naming the key
        json["model"]["joints"][0]["rule"] = serde_json::json!("guess");
        let e = bodycal_core::subject::file::from_json(&json, "bad.json").unwrap_err().to_string();
        assert!(e.contains("bad.json") && e.contains("\"rule\" \"guess\" is not one of data, plane_proximal"), "{e}");
    }
    for r in ["data", "plane_both", "twist_bounded", "fixed_anchored", "chain"] {
        assert!(seen.contains(r), "{r} not seen: {seen:?}");
    }
}

/// The Daz salsa excerpt's elbows: their hands only twist (about an axis
/// tilted from the forearm), so the plane rule first places each elbow
/// through the shoulder alone, whose plane the elbow's axis misses by the
/// arm's carrying angle (about 13 mm on this dancer); the twisting wrist's
/// plane, weighed with it, brings each elbow closer to the truth along its
/// axis than the shoulder's plane alone (measured: +13.4 -> +10.0 mm left,
/// -13.1 -> -9.8 mm right), within the half-width it states.
#[test]
fn an_elbow_whose_wrist_only_twists_is_placed_between_the_shoulders_and_the_wrists_planes() {
    use bodycal_core::subject::Rule;
    let (take, truth) = common::daz_take(8, 0.5);
    let cal = calibrate(&take, &Template::default_template(), &Default::default()).unwrap();
    let prepared = cal.prepare(&take).unwrap();
    for side in ["l", "r"] {
        let (e, _) = cal.joint(&format!("{side}_elbow")).unwrap();
        assert_eq!(e.rule, Rule::PlaneBoth, "{}", e.placement);
        let (shoulder, _) = cal.joint(&format!("{side}_shoulder")).unwrap();
        let (axis_p, _) = e.axis.unwrap();
        // the true elbow in the upper arm sensor's frame (median per axis over the frames)
        let ps = cal.subject.segments[e.parent].sensor.unwrap();
        let ti = truth.joint_index(&e.name).unwrap();
        let mut along: Vec<f64> = (0..prepared.frames.min(truth.frames))
            .filter(|&f| prepared.is_valid(f, ps))
            .map(|f| {
                axis_p.dot(prepared.rotation(f, ps).transpose() * (truth.centre(f, ti) - prepared.position(f, ps)))
            })
            .collect();
        along.sort_by(f64::total_cmp);
        let t_true = along[along.len() / 2];
        let (t_placed, t_shoulder) = (axis_p.dot(e.in_parent), axis_p.dot(shoulder.in_child));
        let (err, err_shoulder) = (t_placed - t_true, t_shoulder - t_true);
        // (`cargo test --release -p bodycal-core --test pipeline an_elbow -- --nocapture`)
        eprintln!(
            "{side}_elbow along its axis: {:+.1} mm, the shoulder's plane {:+.1} mm",
            err / MM,
            err_shoulder / MM
        );
        assert!(err_shoulder.abs() > 6.0 * MM, "{side}: the shoulder's plane alone {:+.1} mm", err_shoulder / MM);
        assert!(err.abs() < err_shoulder.abs() - 2.0 * MM, "{side}: {:+.1} vs {:+.1} mm", err / MM, err_shoulder / MM);
        assert!(
            err.abs() < e.rule_half95.unwrap(),
            "{side}: {:+.1} mm, stated {:.1}",
            err / MM,
            e.rule_half95.unwrap() / MM
        );
    }
}

/// The CMU jumps' first 300 frames at hard noise with the distal soft-tissue
/// model (a short take of the accuracy suite, `data/cmu/01_01_first300.bvh`):
/// both legs' joints are hinges, and no neighbour of the right leg's is
/// placed from the data. The right hip, one of the template's `prior_fit`
/// joints, goes to the point of its axis nearest to the prior fitted on the
/// others (it went to the thigh sensor's foot, 110 mm off), within the
/// half-width the rule states; the left hip, whose knee the left ankle
/// placed, keeps the plane rule.
#[test]
fn a_hip_that_no_neighbour_places_takes_the_fitted_prior() {
    use bodycal_core::analysis::simulate::{simulate, SimulateOptions, SoftTissueModel};
    use bodycal_core::subject::Rule;
    let opts = SimulateOptions {
        noise: NoiseLevel::Hard,
        seed: 1,
        soft_tissue_model: SoftTissueModel::Distal,
        ..Default::default()
    };
    let (take, truth) = simulate(&common::motion(&["01_01_first300"]), &opts).unwrap();
    assert_eq!(take.frames, 300);
    let sol = solve::solve(&take, &Template::default_template(), &SolveOptions::default(), &NoProgress).unwrap();
    let (r_hip, l_hip) = (sol.subject.joint("r_hip").unwrap(), sol.subject.joint("l_hip").unwrap());
    assert_eq!((r_hip.kind, r_hip.rule), (JointKind::Hinge, Rule::HingePrior), "{}", r_hip.placement);
    assert_eq!(l_hip.rule, Rule::PlaneDistal, "{}", l_hip.placement);
    let err = score::score_solution(&sol, &truth).joint("r_hip").unwrap().median;
    let half = r_hip.rule_half95.unwrap();
    assert!(err < 0.04 && err < half, "r_hip {:.1} mm, rule's half-width {:.1} mm", err / MM, half / MM);
}

/// The same take at seed 12 with the contract's soft tissue: the right ankle,
/// a hinge no neighbour places either, sits at the point of its axis nearest
/// to the foot's sensor, 54 mm off; its stated radius is the distance from
/// that sensor to the centre (a bound: the centre is on the axis), which holds
/// it (half the foot's length, 34 mm, did not).
#[test]
fn a_centre_at_its_sensors_foot_states_the_sensors_distance() {
    use bodycal_core::analysis::simulate::{simulate, SimulateOptions};
    use bodycal_core::subject::Rule;
    let opts = SimulateOptions { noise: NoiseLevel::Hard, seed: 12, ..Default::default() };
    let (take, truth) = simulate(&common::motion(&["01_01_first300"]), &opts).unwrap();
    let sol = solve::solve(&take, &Template::default_template(), &SolveOptions::default(), &NoProgress).unwrap();
    let ankle = sol.subject.joint("r_ankle").unwrap();
    assert_eq!(ankle.rule, Rule::TwistSensor, "{}", ankle.placement);
    let err = score::score_solution(&sol, &truth).joint("r_ankle").unwrap().median;
    let radius = sol.calibration.joint(ankle.child).centre_radius95.unwrap();
    let foot = sol.subject.segments[ankle.child].length;
    assert!(
        err > 0.5 * foot && err < radius,
        "r_ankle {:.1} mm, radius {:.1} mm, foot {:.1} mm",
        err / MM,
        radius / MM,
        foot / MM
    );
    assert!(radius >= ankle.in_child.length());
}

/// The rigid reference (constant vectors fitted to the truth): exact on a clean take; on a noisy
/// one it leaves the soft tissue and the drift, millimetres at every joint, and less than the
/// step-1 vectors fitted to the take leave.
#[test]
fn the_rigid_reference_leaves_what_constant_vectors_cannot_follow() {
    let template = Template::default_template();
    let (take, truth) = common::take(&["131_01"], NoiseLevel::Clean, 3);
    let sol = solve::solve(&take, &template, &SolveOptions::default(), &NoProgress).unwrap();
    let rigid = score::score_rigid(&sol.subject, &sol.calibration, &take, &truth);
    assert!(rigid.joints.iter().filter(|j| j.scored).count() >= 12);
    for j in rigid.joints.iter().filter(|j| j.scored) {
        assert!(j.p95 <= 0.01 * MM, "clean {}: p95 {:.4} mm", j.name, j.p95 / MM);
    }
    let (take, truth) = common::take(&["131_01"], NoiseLevel::Realistic, 3);
    let sol = solve::solve(&take, &template, &SolveOptions::default(), &NoProgress).unwrap();
    let rigid = score::score_rigid(&sol.subject, &sol.calibration, &take, &truth);
    let s1 = score::score_step1(&sol.subject, &sol.calibration, &take, &truth);
    for j in rigid.joints.iter().filter(|j| j.scored) {
        assert!(j.median > 0.5 * MM && j.median < 10.0 * MM, "realistic {}: {:.2} mm", j.name, j.median / MM);
    }
    assert!(rigid.median() < s1.median(), "rigid {:.2} mm, step 1 {:.2} mm", rigid.median() / MM, s1.median() / MM);
}

/// Bone lengths measured on the subject place the joints a take leaves
/// open along the bone: wrists that only twist, through the elbow (else the
/// prior bounded by the sensors) or 20 degrees off the forearm (else the
/// prior length). The bone is the measurement, stated with its half-width,
/// and the wrist comes nearer the truth; a measured bone that the take
/// measures keeps the take's length and is named in a warning; a segment
/// the template lacks, or a bone without two joints, is an error naming it.
#[test]
fn measured_bone_lengths_place_what_the_take_leaves_open() {
    use bodycal_core::analysis::simulate::{simulate, SimulateOptions};
    use bodycal_core::calibrate::MEASURED_HALF95;
    use bodycal_core::subject::report::LengthFrom;
    use bodycal_core::subject::Rule;
    let t = Template::default_template();
    let realistic = SimulateOptions { noise: NoiseLevel::Realistic, ..Default::default() };
    for tilt in [0.0, 20.0] {
        let mut errors = [0.0; 2];
        let (take, truth) =
            simulate(&wrists_on_one_axis(Some(tilt), &["LeftWrist", "RightWrist"]), &realistic).unwrap();
        let len = |b: &str| truth.bone_lengths[b];
        let thigh = len("l_thigh") + 0.05;
        let opts = CalibrateOptions {
            bone_lengths: vec![
                ("l_forearm".into(), len("l_forearm")),
                ("r_forearm".into(), len("r_forearm")),
                ("l_thigh".into(), thigh),
            ],
            ..Default::default()
        };
        let plain = calibrate(&take, &t, &Default::default()).unwrap();
        let cal = calibrate(&take, &t, &opts).unwrap();
        for side in ["l", "r"] {
            let bone = format!("{side}_forearm");
            let s = t.segment_index(&bone).unwrap();
            let (j, _) = cal.joint(&format!("{side}_wrist")).unwrap();
            assert_eq!(j.rule, Rule::TwistMeasured, "{}", j.placement);
            let (got, before) = (cal.subject.segments[s].length, plain.subject.segments[s].length);
            assert!((got - len(&bone)).abs() < 1e-6, "{bone}: {got} vs {} ({})", len(&bone), j.placement);
            // without it: the prior bounded by the sensors
            assert!((before - len(&bone)).abs() > 1.0 * MM, "{bone}: {before}");
            let b = cal.report.bones[s].as_ref().unwrap();
            assert_eq!(b.from, LengthFrom::Measured);
            let (lo, hi) = b.interval95.unwrap();
            assert!((hi - got - MEASURED_HALF95).abs() < 1e-12 && (got - lo - MEASURED_HALF95).abs() < 1e-12);
            // the wrist itself: nearer the truth than the prior put it
            let err = |c: &bodycal_core::calibrate::Calibration| {
                centre_error(c, &take, &truth, &format!("{side}_wrist"), 200)
            };
            let (with, without) = (err(&cal) / MM, err(&plain) / MM);
            eprintln!(
                "{side}_wrist, twist axis {tilt} deg off the forearm: {with:.1} mm measured, {without:.1} mm by {:?} \
                 (forearm {:+.1} mm)",
                plain.joint(&format!("{side}_wrist")).unwrap().0.rule,
                (before - len(&bone)) / MM
            );
            assert_eq!(plain.joint(&format!("{side}_wrist")).unwrap().0.rule, Rule::TwistBounded);
            assert!(with < 4.0, "{side} {tilt}: {with} mm");
            errors[0] += with;
            errors[1] += without;
        }
        // the two wrists nearer the truth than the bounded prior put them
        // (measured: 4.3 against 10.5 mm through the elbow, 4.1 against 10.1
        // at 20 degrees; the prior length alone put those 28-37 mm off)
        assert!(errors[0] < errors[1], "{tilt}: {errors:?} mm");
        // the take measures the thigh: its length kept, the measurement named
        let th = t.segment_index("l_thigh").unwrap();
        assert_eq!(cal.subject.segments[th].length, plain.subject.segments[th].length);
        assert!(
            cal.report
                .warnings
                .iter()
                .any(|w| w.message.starts_with("l_thigh: measured") && w.message.contains("kept")),
            "{:?}",
            cal.report.warnings
        );
        // a clavicle, its sternoclavicular joint fixed: placed from the
        // shoulder at the measurement
        let mut with_clavicle = opts.clone();
        with_clavicle.bone_lengths.push(("l_clavicle".into(), 0.15));
        let c2 = calibrate(&take, &t, &with_clavicle).unwrap();
        let cl = t.segment_index("l_clavicle").unwrap();
        let (sc, _) = c2.joint("l_sternoclavicular").unwrap();
        assert_eq!((sc.kind, sc.rule), (JointKind::Fixed, Rule::FixedMeasured), "{}", sc.placement);
        assert_eq!(Rule::of_placement(&sc.placement, "l5"), Rule::FixedMeasured, "{}", sc.placement);
        assert!((c2.subject.segments[cl].length - 0.15).abs() < 0.5 * MM, "{}", c2.subject.segments[cl].length);
        assert_ne!(cal.subject.segments[cl].length, c2.subject.segments[cl].length);
        assert_eq!(c2.report.bones[cl].as_ref().unwrap().from, LengthFrom::Measured);
        assert!(!c2.report.warnings.iter().any(|w| w.message.contains("is not used")), "{:?}", c2.report.warnings);
    }
    let walk = simulate(&common::motion(&["131_01"]), &realistic).unwrap().0;
    for (name, len, want) in [
        ("l_forarm", 0.25, "no segment \"l_forarm\" (did you mean l_forearm?)"),
        ("l_hand", 0.1, "l_hand: its bone does not run between two joints"),
        ("l_forearm", -0.2, "l_forearm: -0.2 m is not a bone length"),
    ] {
        let opts = CalibrateOptions { bone_lengths: vec![(name.into(), len)], ..Default::default() };
        let e = calibrate(&walk, &t, &opts).unwrap_err().to_string();
        assert!(e.contains(want) && e.contains("bone_lengths"), "{e}");
    }
}
