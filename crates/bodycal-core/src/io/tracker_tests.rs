use super::*;
use crate::maths::quat_from_rotvec;

fn map(text: &str) -> ColumnMap {
    ColumnMap::from_toml_str(text, "map.toml").unwrap()
}

fn err(text: &str, csv: &str, opts: &ReadOptions) -> String {
    parse_tracker(csv, "track.csv", &map(text), opts).unwrap_err().to_string()
}

const NAMED: &str = r#"
time = "t"
time_units = "ms"
units = "mm"
[[sensor]]
label = "hand"
position = ["X", "Y", "Z"]
quaternion = ["qw", "qx", "qy", "qz"]
quaternion_order = "wxyz"
"#;

#[test]
fn named_columns_time_and_units() {
    let csv = "t,X,Y,Z,qw,qx,qy,qz\n0,1000,0,0,1,0,0,0\n10,1010,,0,1,0,0,0\n20,1020,0,0,0.7071068,0.7071068,0,0\n";
    let take = parse_tracker(csv, "track.csv", &map(NAMED), &ReadOptions::default()).unwrap();
    assert_eq!((take.frames, take.sensors.clone()), (3, vec!["hand".to_string()]));
    assert!((take.fps - 100.0).abs() < 1e-9);
    assert!((take.position(2, 0) - Vec3::new(1.02, 0.0, 0.0)).length() < 1e-12);
    assert!(!take.is_valid(1, 0)); // an empty field: missing
    assert!((take.rotation(2, 0) * Vec3::Y - Vec3::Z).length() < 1e-6); // 90° about x
}

#[test]
fn left_handed_files_are_mirrored() {
    let text = r#"
header = false
rate = 50.0
handedness = "left"
[[sensor]]
label = "b"
position = [1, 2, 3]
quaternion = [4, 5, 6, 7]
quaternion_order = "xyzw"
"#;
    let q = quat_from_rotvec(Vec3::new(0.3, -0.4, 0.5));
    let csv = format!("0.1,0.2,0.3,{},{},{},{}\n", q.x, q.y, q.z, q.w); // no final newline needed either
    let take = parse_tracker(&csv, "track.csv", &map(text), &ReadOptions::default()).unwrap();
    assert!((take.position(0, 0) - Vec3::new(0.1, 0.2, -0.3)).length() < 1e-12);
    let m = Mat3::from_diagonal(Vec3::new(1.0, 1.0, -1.0));
    let want = m * Mat3::from_quat(q) * m;
    assert!(take.rotation(0, 0).abs_diff_eq(want, 1e-12));
    // the quaternion rule of the module doc: (w, -x, -y, z)
    assert!(take.rotation(0, 0).abs_diff_eq(Mat3::from_quat(Quat::from_xyzw(-q.x, -q.y, q.z, q.w)), 1e-12));
    assert!((take.rotation(0, 0).determinant() - 1.0).abs() < 1e-12);
}

#[test]
fn euler_columns_in_matrix_product_order() {
    let text = r#"
header = false
rate = 10.0
delimiter = "whitespace"
[[sensor]]
label = "s"
position = [1, 2, 3]
euler = [4, 5, 6]
euler_order = "ZYX"
angles = "deg"
rotation = "world_to_sensor"
"#;
    let take = parse_tracker("0 0 0   30 -20 10\n", "track.csv", &map(text), &ReadOptions::default()).unwrap();
    let d = std::f64::consts::PI / 180.0;
    let r = Mat3::from_rotation_z(30.0 * d) * Mat3::from_rotation_y(-20.0 * d) * Mat3::from_rotation_x(10.0 * d);
    assert!(take.rotation(0, 0).abs_diff_eq(r.transpose(), 1e-12));
}

#[test]
fn errors_name_the_line_and_the_column() {
    let text = r#"
header = false
rate = 10.0
[[sensor]]
label = "hand"
position = [1, 2, 3]
quaternion = [6, 7, 8, 9]
quaternion_order = "xyzw"
"#;
    let ok = "0,0,0,x,x,0,0,0,1\n";
    let e = err(text, &format!("{ok}{ok}0,0,0,x,x,0,0,0\n"), &ReadOptions::default());
    assert_eq!(e, "track.csv:3: column 9 (qw of hand) is missing: the line has 8 fields");
    let e = err(text, "0,0,zero,x,x,0,0,0,1\n", &ReadOptions::default());
    assert_eq!(e, "track.csv:1: column 3 (z of hand): \"zero\" is not a number");
    let e = err(&NAMED.replace("\"qx\"", "\"QX\""), "t,X,Y,Z,qw,qx,qy,qz\n", &ReadOptions::default());
    assert!(e.starts_with("map.toml: column \"QX\" (qx of hand) is not in the header of track.csv:1"), "{e}");
    assert!(e.contains("did you mean \"qx\""), "{e}");
    let e = err(&text.replace("rate = 10.0", ""), ok, &ReadOptions::default());
    assert!(e.contains("no time column and no rate"), "{e}");
    let e = err(
        NAMED,
        "t,X,Y,Z,qw,qx,qy,qz\n0,0,0,0,1,0,0,0\n",
        &ReadOptions { units: Units::Cm, fps: None, ..Default::default() },
    );
    assert_eq!(e, "map.toml: ⟨units⟩ cm disagrees with the column map's units = \"mm\"");
    let e =
        ColumnMap::from_toml_str("[[sensor]]\nlabel = \"a\"\npositon = [1, 2, 3]\n", "m.toml").unwrap_err().to_string();
    assert!(e.starts_with("m.toml:3:"), "{e}");
    // a column that is neither a number nor a name is said so, at its line
    let bad = |t: &str| ColumnMap::from_toml_str(t, "m.toml").unwrap_err().to_string();
    let e = bad("[[sensor]]\nlabel = \"a\"\nposition = [1.5, 2, 3]\n");
    assert!(e.starts_with("m.toml:3: invalid type: floating point `1.5`, expected a column: its number (1 for the first) or its header name"), "{e}");
    assert!(!e.contains("untagged"), "{e}");
    let e = bad(&text.replace("rate = 10.0", "rate = 1e-300"));
    assert_eq!(e, "m.toml: rate 1e-300: expected 0.01 to 100000 frames per second");
    let e = bad(&text.replace("rate = 10.0", "rate = 10.0\nscale = inf"));
    assert_eq!(e, "m.toml: scale inf: expected a positive number of metres per unit, at most 1000");
}

#[test]
fn presets_parse_and_unknown_names_say_what_exists() {
    for (name, _) in PRESETS {
        let m = ColumnMap::resolve(Path::new(name)).unwrap();
        assert_eq!(m.origin, format!("preset {name}"));
    }
    let e = ColumnMap::resolve(Path::new("vr-tracker")).unwrap_err().to_string();
    assert!(e.contains("presets: vr-trackers"), "{e}");
}
