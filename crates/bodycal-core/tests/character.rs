//! character.glb (seed section 4): read back with the gltf crate and
//! compared with the BVH's forward kinematics, the size correction, the
//! user's characters in ../shared/data/gltf (copied to data/gltf), errors.

mod common;

use bodycal_core::analysis::simulate::NoiseLevel;
use bodycal_core::export::character::mesh;
use bodycal_core::export::character::{self, Character, CharacterOptions, CharacterReport, LIMBS};
use bodycal_core::maths::{Quat, Vec3};
use bodycal_core::solve::{self, NoProgress, Solution, SolveOptions};
use bodycal_core::subject::template::Template;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

const MM: f64 = 1e-3;

/// A short realistic take (CMU 131_01, 500 frames), solved once.
fn solution() -> &'static Solution {
    static SOL: OnceLock<Solution> = OnceLock::new();
    SOL.get_or_init(|| {
        let (take, _) = common::take(&["131_01"], NoiseLevel::Realistic, 3);
        let take = take.slice(0, 500);
        solve::solve(&take, &Template::default_template(), &SolveOptions::default(), &NoProgress).unwrap()
    })
}

fn asset(name: &str) -> PathBuf {
    common::data(&format!("gltf/{name}"))
}

fn opts(character: Character) -> CharacterOptions {
    CharacterOptions { character, ..Default::default() }
}

fn write(sol: &Solution, o: &CharacterOptions) -> (tempfile::TempDir, PathBuf, CharacterReport) {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("character.glb");
    let report = character::write_with_report(sol, o, &path).unwrap().expect("a character");
    (dir, path, report)
}

/// One primitive: positions, joints, weights.
type Prim = (Vec<Vec3>, Vec<[u16; 4]>, Vec<[f32; 4]>);

/// The file as a client reads it: nodes, rest transforms, animation samples.
struct Readback {
    names: Vec<String>,
    parents: Vec<Option<usize>>,
    rest_t: Vec<Vec3>,
    rest_r: Vec<Quat>,
    /// per node: translation / rotation keyframes
    anim_t: Vec<Option<Vec<Vec3>>>,
    anim_r: Vec<Option<Vec<Quat>>>,
    times: Vec<f32>,
    skin_joints: Vec<usize>,
    ibm: Vec<[[f32; 4]; 4]>,
    prims: Vec<Prim>,
    scene_roots: Vec<usize>,
    mesh_node: usize,
}

fn read_back(path: &Path) -> Readback {
    let bytes = std::fs::read(path).unwrap();
    let g = gltf::Gltf::from_slice(&bytes).expect("valid glTF");
    let blob = g.blob.clone().unwrap();
    let get = |_b: gltf::Buffer| Some(blob.as_slice());
    let n = g.nodes().count();
    let mut parents = vec![None; n];
    for node in g.nodes() {
        for c in node.children() {
            parents[c.index()] = Some(node.index());
        }
    }
    let v = |a: [f32; 3]| Vec3::new(a[0] as f64, a[1] as f64, a[2] as f64);
    let q = |a: [f32; 4]| Quat::from_xyzw(a[0] as f64, a[1] as f64, a[2] as f64, a[3] as f64);
    let (mut rest_t, mut rest_r) = (Vec::new(), Vec::new());
    for node in g.nodes() {
        let (t, r, s) = node.transform().decomposed();
        assert_eq!(s, [1.0, 1.0, 1.0]);
        rest_t.push(v(t));
        rest_r.push(q(r));
    }
    let mut anim_t = vec![None; n];
    let mut anim_r = vec![None; n];
    let anims: Vec<gltf::Animation> = g.animations().collect();
    assert_eq!(anims.len(), 1);
    let mut times = Vec::new();
    for ch in anims[0].channels() {
        assert_eq!(ch.sampler().interpolation(), gltf::animation::Interpolation::Linear);
        let r = ch.reader(get);
        times = r.read_inputs().unwrap().collect();
        let node = ch.target().node().index();
        match r.read_outputs().unwrap() {
            gltf::animation::util::ReadOutputs::Translations(t) => anim_t[node] = Some(t.map(v).collect()),
            gltf::animation::util::ReadOutputs::Rotations(rs) => anim_r[node] = Some(rs.into_f32().map(q).collect()),
            _ => panic!("unexpected channel"),
        }
    }
    let skin = g.skins().next().unwrap();
    let skin_joints: Vec<usize> = skin.joints().map(|j| j.index()).collect();
    let ibm: Vec<[[f32; 4]; 4]> = skin.reader(get).read_inverse_bind_matrices().unwrap().collect();
    let mesh_node = g.nodes().find(|n| n.mesh().is_some()).unwrap();
    assert_eq!(mesh_node.skin().unwrap().index(), 0);
    let mut prims = Vec::new();
    for p in mesh_node.mesh().unwrap().primitives() {
        let r = p.reader(get);
        prims.push((
            r.read_positions().unwrap().map(v).collect(),
            r.read_joints(0).unwrap().into_u16().collect(),
            r.read_weights(0).unwrap().into_f32().collect(),
        ));
    }
    Readback {
        names: g.nodes().map(|n| n.name().unwrap_or("").to_string()).collect(),
        parents,
        rest_t,
        rest_r,
        anim_t,
        anim_r,
        times,
        skin_joints,
        ibm,
        prims,
        scene_roots: g.default_scene().unwrap().nodes().map(|n| n.index()).collect(),
        mesh_node: mesh_node.index(),
    }
}

impl Readback {
    fn node(&self, name: &str) -> usize {
        self.names.iter().position(|n| n == name).unwrap_or_else(|| panic!("no node {name}"))
    }
    /// World positions of every node at keyframe `f` (rest pose for `None`).
    fn world(&self, f: Option<usize>) -> Vec<Vec3> {
        let n = self.names.len();
        let mut pos = vec![Vec3::ZERO; n];
        let mut rot = vec![Quat::IDENTITY; n];
        let mut done = vec![false; n];
        fn go(rb: &Readback, i: usize, f: Option<usize>, pos: &mut [Vec3], rot: &mut [Quat], done: &mut [bool]) {
            if done[i] {
                return;
            }
            let t = f.and_then(|f| rb.anim_t[i].as_ref().map(|a| a[f])).unwrap_or(rb.rest_t[i]);
            let r = f.and_then(|f| rb.anim_r[i].as_ref().map(|a| a[f])).unwrap_or(rb.rest_r[i]);
            let (pp, pr) = match rb.parents[i] {
                Some(p) => {
                    go(rb, p, f, pos, rot, done);
                    (pos[p], rot[p])
                }
                None => (Vec3::ZERO, Quat::IDENTITY),
            };
            pos[i] = pp + pr * t;
            rot[i] = pr * r;
            done[i] = true;
        }
        for i in 0..n {
            go(self, i, f, &mut pos, &mut rot, &mut done);
        }
        pos
    }
    /// Rest positions of the mesh's vertices by the skin joint of their largest weight.
    fn pieces(&self) -> Vec<Vec<Vec3>> {
        let mut out = vec![Vec::new(); self.skin_joints.len()];
        for (p, j, w) in &self.prims {
            for k in 0..p.len() {
                let best = (0..4).max_by(|&a, &b| w[k][a].total_cmp(&w[k][b]).then(b.cmp(&a))).unwrap();
                out[j[k][best] as usize].push(p[k]);
            }
        }
        out
    }
}

/// Largest distance (m) between the glTF's joint centres and the BVH's
/// (sol.joint_positions: the BVH's forward kinematics, tested in
/// tests/pipeline.rs), over the frames `frames`, with the world turned by `u`.
fn largest_joint_difference(sol: &Solution, rb: &Readback, u: Quat, frames: impl Iterator<Item = usize>) -> f64 {
    let cal = &sol.subject;
    let mut worst: f64 = 0.0;
    for f in frames {
        let w = rb.world(Some(f));
        let ours = sol.joint_positions(f);
        for (s, seg) in cal.template.segments.iter().enumerate() {
            worst = worst.max((w[rb.node(&seg.joint)] - u * ours[s]).length());
        }
        for (s, p) in bodycal_core::solve::join::end_sites(cal, sol.joined_frame(f)) {
            let name = format!("{}_end", cal.template.segments[s].joint);
            worst = worst.max((w[rb.node(&name)] - u * p).length());
        }
    }
    worst
}

#[test]
fn default_character_reads_back_with_the_bvh_skeleton_and_motion() {
    let sol = solution();
    let cal = &sol.subject;
    let (_dir, path, report) = write(sol, &opts(Character::Default));
    let rb = read_back(&path);
    // nodes: every joint of the BVH, End Sites, the mesh node at the scene root
    let ends = cal.segments.iter().filter(|s| s.end.is_some()).count();
    assert_eq!(rb.names.len(), cal.segments.len() + ends + 1);
    for seg in &cal.template.segments {
        let i = rb.node(&seg.joint);
        match seg.parent {
            Some(p) => assert_eq!(rb.parents[i], Some(rb.node(&cal.template.segments[p].joint))),
            None => assert_eq!(rb.parents[i], None),
        }
    }
    assert_eq!(rb.node("HumanoidRoot"), 0);
    assert!(rb.names.contains(&"l_wrist_end".to_string()) && rb.names.contains(&"skullbase_end".to_string()));
    assert_eq!(rb.scene_roots, vec![0, rb.mesh_node]);
    assert_eq!(rb.parents[rb.mesh_node], None);
    // skin: every skeleton node a joint; IBMs invert the rest world matrices
    assert_eq!(rb.skin_joints.len(), rb.names.len() - 1);
    assert_eq!(rb.ibm.len(), rb.skin_joints.len());
    let rest = rb.world(None);
    for (k, &j) in rb.skin_joints.iter().enumerate() {
        let m = rb.ibm[k];
        let t = Vec3::new(m[3][0] as f64, m[3][1] as f64, m[3][2] as f64);
        assert!((t + rest[j]).length() < 1e-6, "IBM of {}", rb.names[j]);
        assert!(rb.rest_r[j].angle_between(Quat::IDENTITY) < 1e-9);
    }
    // rest offsets are the BVH's
    let offsets = bodycal_core::export::bvh::rest_offsets(cal);
    for (s, seg) in cal.template.segments.iter().enumerate().skip(1) {
        assert!((rb.rest_t[rb.node(&seg.joint)] - offsets[s]).length() < 1e-6, "{}", seg.joint);
    }
    // the rest pose stands on y = 0
    let lowest = rb.prims.iter().flat_map(|p| p.0.iter()).map(|p| p.y).fold(f64::INFINITY, f64::min);
    assert!(lowest.abs() < 1e-6, "lowest vertex {lowest}");
    // animation: one keyframe per frame at f / fps, strictly increasing
    assert_eq!(rb.times.len(), sol.frames);
    assert_eq!(report.frames, sol.frames);
    for (f, t) in rb.times.iter().enumerate() {
        assert!((*t as f64 - f as f64 / sol.fps).abs() < 1e-5);
    }
    assert!(rb.times.windows(2).all(|w| w[1] > w[0]));
    // node transforms at a few frames vs the BVH's forward kinematics
    let worst = largest_joint_difference(sol, &rb, Quat::IDENTITY, (0..sol.frames).step_by(37));
    eprintln!("largest glTF - BVH joint difference: {:.5} mm", worst / MM);
    assert!(worst <= 0.1 * MM, "glTF vs BVH: {:.4} mm", worst / MM);
    // sizes: each limb piece's bounding sphere spans its bone
    assert_eq!(report.limbs.len(), 8);
    let pieces = rb.pieces();
    let rest_sk = character::RestSkeleton::new(cal);
    for limb in LIMBS {
        let s = cal.template.segment_index(limb).unwrap();
        let j = rb.skin_joints.iter().position(|&n| n == rb.node(&cal.template.segments[s].joint)).unwrap();
        let d = mesh::bounding_sphere(&pieces[j]).diameter();
        let len = rest_sk.bone(s).unwrap().1;
        assert!((d / len - 1.0).abs() <= 0.01, "{limb}: sphere {d:.4} m, bone {len:.4} m");
        assert!((len - cal.segments[s].length).abs() < 1e-9);
    }
    for (_, r) in report.size_ratios() {
        assert!((r - 1.0).abs() < 1e-6, "default ratios are 1: {r}");
    }
}

#[test]
fn up_axis_turns_the_world_into_y_up() {
    let sol = solution();
    let up = Vec3::Z;
    let (_dir, path, _) = write(sol, &CharacterOptions { up, ..opts(Character::Default) });
    let rb = read_back(&path);
    let u = character::up_rotation(up);
    assert!((u * Vec3::Z - Vec3::Y).length() < 1e-12 && (u * Vec3::Y - Vec3::NEG_Z).length() < 1e-12);
    let worst = largest_joint_difference(sol, &rb, u, [0, 111, 333].into_iter());
    assert!(worst <= 0.1 * MM, "{:.4} mm", worst / MM);
    for up in [Vec3::X, Vec3::NEG_X, Vec3::NEG_Y, Vec3::NEG_Z, Vec3::Y] {
        assert!((character::up_rotation(up) * up - Vec3::Y).length() < 1e-12, "{up:?}");
    }
}

#[test]
fn output_is_deterministic_for_any_thread_count() {
    let sol = solution();
    let run = |threads| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| character::render(sol, &opts(Character::File(asset("CesiumMan.glb")))).unwrap().unwrap().0)
    };
    let a = run(1);
    assert_eq!(a, run(2));
    let d = || character::render(sol, &opts(Character::Default)).unwrap().unwrap().0;
    assert_eq!(d(), d());
    assert!(character::render(sol, &opts(Character::None)).unwrap().is_none());
}

#[test]
fn robot_expressive_is_sized_by_its_limbs() {
    let sol = solution();
    let cal = &sol.subject;
    let (_dir, path, report) = write(sol, &opts(Character::File(asset("RobotExpressive.glb"))));
    let rb = read_back(&path);
    assert_eq!(report.limbs.len(), 8, "missing: {:?}", report.limbs_missing);
    // the bones it maps (feet parented for IK, palms as the hand)
    for (bone, seg) in [
        ("UpperLegL", "l_thigh"),
        ("FootL", "l_foot"),
        ("Palm1L", "l_hand"),
        ("Body", "pelvis"),
        ("LowerArmR", "r_forearm"),
    ] {
        assert!(report.bones.contains(&(bone.to_string(), seg.to_string())), "{bone} -> {seg}");
    }
    let rest_sk = character::RestSkeleton::new(cal);
    let pieces = rb.pieces();
    for limb in &report.limbs {
        let s = cal.template.segment_index(&limb.segment).unwrap();
        let j = rb.skin_joints.iter().position(|&n| n == rb.node(&cal.template.segments[s].joint)).unwrap();
        let d = mesh::bounding_sphere(&pieces[j]).diameter();
        let len = rest_sk.bone(s).unwrap().1;
        assert!((limb.ratio - len / limb.diameter).abs() < 1e-12);
        assert!((limb.diameter_fitted / len - 1.0).abs() < 1e-9, "{}: scaled piece", limb.segment);
        assert!((limb.diameter_written - d).abs() < 1e-5, "{}: the report measures the file", limb.segment);
        // the rigid pieces (upper arms, thighs, shins) as written; the forearms are
        // in the skinned hand meshes, their wrist vertices blend with the hand's
        let bound = if limb.segment.ends_with("forearm") { 0.05 } else { 0.01 };
        assert!((d / len - 1.0).abs() <= bound, "{}: sphere {d:.4} m, bone {len:.4} m", limb.segment);
    }
    // node scales 100 and 0.23 are folded in: the mean ratio makes a human-sized robot
    assert!(report.mean_ratio > 0.1 && report.mean_ratio < 1.0, "{}", report.mean_ratio);
    let worst = largest_joint_difference(sol, &rb, Quat::IDENTITY, [0, 250, 499].into_iter());
    assert!(worst <= 0.1 * MM);
    let ys: Vec<f64> = rb.prims.iter().flat_map(|p| p.0.iter()).map(|p| p.y).collect();
    let height = ys.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    assert!(height > 1.2 && height < 3.0, "robot height {height:.2} m");
}

#[test]
fn skinned_characters_with_unnamed_joints_map_by_hierarchy() {
    let sol = solution();
    for name in ["RiggedFigure.glb", "CesiumMan.glb"] {
        let (_dir, path, report) = write(sol, &opts(Character::File(asset(name))));
        eprintln!("{name}: ratios {:?}, notes {:?}", report.size_ratios(), report.notes);
        assert_eq!(report.limbs.len(), 8, "{name}");
        let segs: Vec<&str> = report.bones.iter().map(|b| b.1.as_str()).collect();
        for s in ["pelvis", "chest", "skull", "l_thigh", "r_calf", "l_upperarm", "r_forearm", "l_hand", "r_foot"] {
            assert!(segs.contains(&s), "{name}: {s} not mapped: {:?}", report.bones);
        }
        // the left thigh is on the left (+x in bodycal's rest pose)
        let rb = read_back(&path);
        let rest = rb.world(None);
        let pieces = rb.pieces();
        let j = |joint: &str| rb.skin_joints.iter().position(|&n| n == rb.node(joint)).unwrap();
        let centre = |k: usize| pieces[k].iter().copied().sum::<Vec3>() / pieces[k].len().max(1) as f64;
        assert!(centre(j("l_hip")).x > 0.0 && centre(j("r_hip")).x < 0.0, "{name}: thighs on their sides");
        assert!(centre(j("l_shoulder")).x > rest[rb.node("l_shoulder")].x, "{name}: left arm along +x");
        assert!(report.notes.iter().any(|n| n.contains("normalised")), "{name}: {:?}", report.notes);
        for (_, _, w) in &rb.prims {
            for wk in w {
                assert!((wk.iter().sum::<f32>() - 1.0).abs() < 1e-6);
            }
        }
    }
}

#[test]
fn bad_character_files_are_clear_errors() {
    let sol = solution();
    let dir = tempfile::tempdir().unwrap();
    let err = |o: CharacterOptions| {
        character::render(sol, &o).expect_err("an error").message_for(bodycal_core::error::Caller::Cli)
    };
    // not a glTF
    let p = dir.path().join("not.glb");
    std::fs::write(&p, "hello").unwrap();
    let e = err(opts(Character::File(p.clone())));
    assert!(e.contains("not a glTF 2.0 file") && e.contains("not.glb"), "{e}");
    // a glTF without a humanoid: one triangle
    let p = dir.path().join("triangle.gltf");
    let tri: Vec<u8> = [0f32, 0., 0., 1., 0., 0., 0., 1., 0.].iter().flat_map(|v| v.to_le_bytes()).collect();
    let b64 = base64(&tri);
    std::fs::write(
        &p,
        format!(
            r#"{{"asset":{{"version":"2.0"}},"scene":0,"scenes":[{{"nodes":[0]}}],"nodes":[{{"mesh":0,"name":"tri"}}],
"meshes":[{{"primitives":[{{"attributes":{{"POSITION":0}}}}]}}],
"accessors":[{{"bufferView":0,"componentType":5126,"count":3,"type":"VEC3","min":[0,0,0],"max":[1,1,0]}}],
"bufferViews":[{{"buffer":0,"byteLength":36}}],
"buffers":[{{"byteLength":36,"uri":"data:application/octet-stream;base64,{b64}"}}]}}"#
        ),
    )
    .unwrap();
    let e = err(opts(Character::File(p)));
    assert!(e.contains("no humanoid skeleton found") && e.contains("--map"), "{e}");
    // unmapped bones: RobotExpressive with its left foot piece hung under the IK pole target
    let bytes = std::fs::read(asset("RobotExpressive.glb")).unwrap();
    let glb = gltf::binary::Glb::from_slice(&bytes).unwrap();
    let mut root: gltf_json::Root = gltf_json::deserialize::from_slice(&glb.json).unwrap();
    let find = |root: &gltf_json::Root, n: &str| root.nodes.iter().position(|x| x.name.as_deref() == Some(n)).unwrap();
    let (foot, piece, pole) = (find(&root, "FootL"), find(&root, "FootL_1"), find(&root, "PoleTargetL"));
    root.nodes[foot].children.as_mut().unwrap().retain(|c| c.value() != piece);
    root.nodes[pole].children.as_mut().unwrap().push(gltf_json::Index::new(piece as u32));
    let json = gltf_json::serialize::to_vec(&root).unwrap();
    let out = gltf::binary::Glb { header: glb.header, json: json.into(), bin: glb.bin.clone() }.to_vec().unwrap();
    let p = dir.path().join("robot.glb");
    std::fs::write(&p, out).unwrap();
    let e = err(opts(Character::File(p.clone())));
    assert!(e.contains("map to no H-Anim segment") && e.contains("PoleTargetL"), "{e}");
    // the same error before anything is solved (front ends check first)
    let t = Template::default_template();
    let e2 = character::check(&opts(Character::File(p.clone())), &t)
        .unwrap_err()
        .message_for(bodycal_core::error::Caller::Cli);
    assert_eq!(e, e2);
    assert!(character::check(&opts(Character::Default), &t).is_ok());
    // ... which --map repairs
    let map = dir.path().join("map.toml");
    std::fs::write(&map, "PoleTargetL = \"l_foot\"\n").unwrap();
    let o = CharacterOptions { map: Some(map.clone()), ..opts(Character::File(p.clone())) };
    assert!(character::render(sol, &o).unwrap().is_some());
    // a map naming a bone that is not there, or a segment that does not exist
    std::fs::write(&map, "PoleTargetX = \"l_foot\"\n").unwrap();
    let e = err(CharacterOptions { map: Some(map.clone()), ..opts(Character::File(p.clone())) });
    assert!(e.contains("\"PoleTargetX\" is not a node") && e.contains("PoleTargetL"), "{e}");
    std::fs::write(&map, "PoleTargetL = \"l_fot\"\n").unwrap();
    let e = err(CharacterOptions { map: Some(map), ..opts(Character::File(p)) });
    assert!(e.contains("not a segment or joint") && e.contains("l_foot"), "{e}");
    // nothing is written on error
    let out = dir.path().join("character.glb");
    assert!(character::write_with_report(sol, &opts(Character::File(dir.path().join("not.glb"))), &out).is_err());
    assert!(!out.exists());
}

fn base64(data: &[u8]) -> String {
    const T: &[u8; 64] = b"ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789+/";
    let mut s = String::new();
    for c in data.chunks(3) {
        let b = [c[0], *c.get(1).unwrap_or(&0), *c.get(2).unwrap_or(&0)];
        let v = (b[0] as u32) << 16 | (b[1] as u32) << 8 | b[2] as u32;
        for k in 0..4 {
            if k <= c.len() {
                s.push(T[(v >> (18 - 6 * k)) as usize & 63] as char);
            } else {
                s.push('=');
            }
        }
    }
    s
}

/// A partial skeleton from a real recording: the kineticstoolkit racing arm (scapula,
/// upper arm, forearm, glove clusters of a C3D file) solves into every output, the BVH and the
/// glTF rooted at the topmost segment's joint with the template's joint names, the same motion
/// in both, and a root bone of non-zero length (the root prior placed on the subject).
#[test]
fn partial_arm_skeleton_from_a_c3d_file_writes_every_output() {
    use bodycal_core::io::bvh::BvhMotion;
    let template = Template::from_file(&common::data("templates/racing_arm.toml")).unwrap();
    let file = common::data("c3d/kineticstoolkit/kinematics_racing_full.c3d");
    let (take, _) = bodycal_core::io::read_recording(&file, &Default::default(), &template, None).unwrap();
    let sol = solve::solve(&take, &template, &SolveOptions::default(), &NoProgress).unwrap();
    let dir = tempfile::tempdir().unwrap();
    let written =
        bodycal_core::export::write_outputs(&sol, &bodycal_core::export::ExportOptions::default(), dir.path()).unwrap();
    let names: Vec<String> = written.iter().map(|p| p.file_name().unwrap().to_string_lossy().into_owned()).collect();
    assert_eq!(names, ["motion.bvh", "calibration.json", "character.glb", "report.html"]);

    // BVH: ROOT = the scapula's joint, then the chain down to the wrist's End Site
    let bvh = BvhMotion::read(&dir.path().join("motion.bvh")).unwrap();
    let joints: Vec<&str> = bvh.joints.iter().map(|j| j.name.as_str()).collect();
    assert_eq!(joints, ["r_acromioclavicular", "r_shoulder", "r_elbow", "r_wrist", "r_wrist_end"]);
    assert_eq!(bvh.frames, 700);
    assert_eq!(bvh.joints[0].channels.len(), 6);
    // the scapula bone: acromioclavicular to glenohumeral, 5-20 cm
    let scapula = bvh.joints[1].offset.length();
    assert!((0.05..0.2).contains(&scapula), "scapula bone {scapula} m");
    assert!((scapula - sol.subject.segments[0].length).abs() < 1e-6);
    // the file's forward kinematics are the solution's joint centres
    let (mut pos, mut rot) = (Vec::new(), Vec::new());
    let mut worst: f64 = 0.0;
    for f in (0..bvh.frames).step_by(7) {
        bvh.forward_kinematics(f, &mut pos, &mut rot);
        for (s, p) in sol.joint_positions(f).iter().enumerate() {
            worst = worst.max((pos[s] - *p).length());
        }
    }
    assert!(worst < 0.01 * MM, "BVH vs solution: {:.4} mm", worst / MM);

    // glTF: the same hierarchy and motion
    let rb = read_back(&dir.path().join("character.glb"));
    assert_eq!(rb.node("r_acromioclavicular"), 0);
    assert_eq!(rb.parents[0], None);
    for (child, parent) in [("r_shoulder", "r_acromioclavicular"), ("r_elbow", "r_shoulder"), ("r_wrist", "r_elbow")] {
        assert_eq!(rb.parents[rb.node(child)], Some(rb.node(parent)));
    }
    assert_eq!(rb.times.len(), 700);
    let worst = largest_joint_difference(&sol, &rb, Quat::IDENTITY, (0..sol.frames).step_by(37));
    assert!(worst <= 0.1 * MM, "glTF vs BVH: {:.4} mm", worst / MM);
    // every bone carries a piece of the default character
    let pieces = rb.pieces();
    for seg in &sol.subject.template.segments {
        let j = rb.skin_joints.iter().position(|&n| n == rb.node(&seg.joint)).unwrap();
        assert!(!pieces[j].is_empty(), "no mesh on {}", seg.joint);
    }

    // the report: the arm's joints in its table, no full-body-only content missing a joint
    let html = std::fs::read_to_string(dir.path().join("report.html")).unwrap();
    for j in ["r_shoulder", "r_elbow", "r_wrist"] {
        assert!(html.contains(j), "{j} not in the report");
    }
    assert!(!html.contains("NaN"), "the report prints NaN");
}

/// The root bone of an arm rig without its scapula: started on the line from the elbow
/// through the upper-arm cluster at the priors' distance, its length is the humerus that the
/// full arm (scapula cluster included) fits functionally, within 3 cm, and it points through
/// the cluster. Where it ends is a guess (the cluster sits 24 degrees off the humerus here:
/// the shoulder lands some 13 cm from the functional one), so that is not asserted.
#[test]
fn partial_root_without_a_parent_sensor_points_through_its_sensor() {
    let file = common::data("c3d/kineticstoolkit/kinematics_racing_full.c3d");
    let calibrate = |name: &str| {
        let template = Template::from_file(&common::data(&format!("templates/{name}.toml"))).unwrap();
        let (take, _) = bodycal_core::io::read_recording(&file, &Default::default(), &template, None).unwrap();
        bodycal_core::calibrate::calibrate(&take, &template, &Default::default()).unwrap()
    };
    let (full, arm) = (calibrate("racing_arm"), calibrate("racing_upperarm"));
    // racing_arm: r_scapula, r_upperarm, ...; racing_upperarm: r_upperarm, r_forearm, ...
    let (len_full, len_arm) = (full.subject.segments[1].length, arm.subject.segments[0].length);
    assert!((len_arm - len_full).abs() < 0.03, "upper arm {len_arm} m vs {len_full} m");
    // proximal, elbow and the sensor's origin on one line, the sensor between them
    let elbow = arm.subject.joints[1].as_ref().unwrap().in_parent;
    let (to_root, to_sensor) = (arm.subject.segments[0].proximal - elbow, -elbow);
    assert!(to_root.normalize().dot(to_sensor.normalize()) > 1.0 - 1e-9);
    assert!(to_root.length() > to_sensor.length());
}
