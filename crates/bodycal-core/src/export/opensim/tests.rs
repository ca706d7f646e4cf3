use super::*;
use crate::maths::quat_from_rotvec;

#[test]
fn xyz_angles_round_trip_and_stay_continuous() {
    for v in [Vec3::new(0.3, -0.2, 1.1), Vec3::new(-2.5, 0.4, 0.1), Vec3::new(0.0, 1.5, 0.0)] {
        let q = quat_from_rotvec(v);
        assert!(from_euler_xyz(euler_xyz(q)).dot(q).abs() > 1.0 - 1e-12, "{v:?}");
        // the equivalent triple chosen for continuity is the same rotation
        let e = near_of(euler_xyz(q), Some([4.0, 2.0, -4.0]));
        assert!(from_euler_xyz(e).dot(q).abs() > 1.0 - 1e-12, "{v:?}");
    }
}

#[test]
fn a_pin_follows_its_bone_about_the_axis() {
    let q = crate::maths::swing(Vec3::Z, Vec3::new(-1.0, 0.02, 0.0));
    let axis = q * Vec3::Z;
    let b = Vec3::new(0.0, -0.4, 0.0);
    let bone = Some(b);
    // a pure hinge rotation: its angle; with an off-axis part: the angle that
    // brings the bone's end closest
    assert!((pin_angle(q, Quat::from_axis_angle(axis, 1.1), bone) - 1.1).abs() < 1e-12);
    let off = Quat::from_axis_angle(Vec3::new(0.0, 0.0, 1.0), 0.03) * Quat::from_axis_angle(axis, -0.7);
    let a = pin_angle(q, off, bone);
    let end = |r: Quat| r * b;
    let dist = |a: f64| (end(Quat::from_axis_angle(axis, a)) - end(off)).length();
    assert!(dist(a) <= dist(a + 1e-4) && dist(a) <= dist(a - 1e-4));
    assert!((a + 0.7).abs() < 0.05);
}

#[test]
fn model_and_motion_of_a_take() {
    let (_, sol) = crate::export::markers::tests::solved_with_gaps(240);
    let joints = model_joints(&sol);
    let kinds = |k: fn(&Kind) -> bool| joints.iter().filter(|j| k(&j.kind)).count();
    assert_eq!(kinds(|k| matches!(k, Kind::Free)), 1);
    assert_eq!(
        kinds(|k| matches!(k, Kind::Pin(_))),
        sol.subject.joint_list().filter(|j| j.kind == JointKind::Hinge).count()
    );
    assert_eq!(
        kinds(|k| matches!(k, Kind::Weld(_))),
        sol.subject.joint_list().filter(|j| j.kind == JointKind::Fixed).count()
    );
    let m = coordinates(&sol, &joints, Quat::IDENTITY);
    assert_eq!(m.frames(), sol.frames);
    assert_eq!(
        &m.names[..6],
        [
            "HumanoidRoot_rx",
            "HumanoidRoot_ry",
            "HumanoidRoot_rz",
            "HumanoidRoot_tx",
            "HumanoidRoot_ty",
            "HumanoidRoot_tz"
        ]
    );
    assert!(m.names.contains(&"l_knee_angle".to_string()) && m.names.contains(&"l_hip_rz".to_string()));
    // the root's coordinates: its position and the BVH's world rotation
    let n = m.names.len();
    for f in [0, 150] {
        let fr = sol.joined_frame(f);
        let v = &m.values[f * n..f * n + 6];
        assert!((Vec3::new(v[3], v[4], v[5]) - fr[0].apply(sol.subject.segments[0].proximal)).length() < 1e-12);
        let g = global_rotations(&sol.subject, fr)[0];
        assert!(from_euler_xyz([v[0], v[1], v[2]]).dot(g).abs() > 1.0 - 1e-12);
    }
    // continuous: no jump of more than 0.5 rad between frames, but where
    // Euler angles must (the middle angle within 10 degrees of ±90) or the
    // joint itself turned fast (more than 0.1 rad in a frame)
    let local = crate::export::arrays::local_rotations(&sol);
    let dfs = crate::export::bvh::dfs_order(&sol.subject);
    let mut k = 0;
    for j in &joints {
        let s = j.segment;
        let ns = sol.segments();
        for c in 0..j.coordinates.len() {
            for f in 1..m.frames() {
                let jump = (m.values[f * n + k + c] - m.values[(f - 1) * n + k + c]).abs();
                if jump < 0.5 {
                    continue;
                }
                let turn = crate::maths::angle(local[(f - 1) * ns + s].conjugate() * local[f * ns + s]);
                let locked =
                    |f: usize| matches!(j.kind, Kind::Ball | Kind::Free) && m.values[f * n + k + 1].cos().abs() < 0.18;
                assert!(turn > 0.1 || locked(f) || locked(f - 1), "{} at {f}: {jump}", j.coordinates[c]);
            }
        }
        k += j.coordinates.len();
    }
    assert_eq!(dfs.len(), joints.len());
    let mut mot = Vec::new();
    write_mot(&m, &mut mot).unwrap();
    let text = String::from_utf8(mot).unwrap();
    let lines: Vec<&str> = text.lines().collect();
    assert_eq!(
        lines[..6],
        ["motion", "version=1", "nRows=240", &format!("nColumns={}", n + 1), "inDegrees=yes", "endheader"]
    );
    assert!(lines[6].starts_with("time\tHumanoidRoot_rx\t"));
    assert_eq!(lines.len(), 7 + 240);
    let xml = model::render(&sol, &joints, &m, &Default::default());
    for tag in [
        "<FreeJoint name=\"HumanoidRoot\">",
        "<PinJoint name=\"l_knee\">",
        "<WeldJoint name=\"l_sternoclavicular\">",
        "<BallJoint name=\"l_hip\">",
        "<Marker name=\"l_wrist\">",
    ] {
        assert!(xml.contains(tag), "{tag}");
    }
}
