//! Takes with known truth: the 17 default sensors strapped onto a real BVH
//! motion with the mounting and noise model of docs/formats.md ("Simulation").

use crate::error::{Error, Result};
use crate::io::bvh::BvhMotion;
use crate::maths::rng::Rng;
use crate::maths::{quat_from_rotvec, Mat3, Quat, Vec3};
use crate::take::Take;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// CMU BVH units in metres (docs/formats.md).
pub const CMU_UNIT: f64 = 0.056444;

crate::choices! {
/// The noise model of a simulated take (`--noise`; docs/formats.md, "Simulation").
#[derive(Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum NoiseLevel ("noise") {
    Clean = "clean",
    Realistic = "realistic",
    Hard = "hard",
}
}

impl NoiseLevel {
    pub fn name(self) -> &'static str {
        crate::options::Choice::name(self)
    }
    /// The noise model of docs/formats.md for this level.
    pub fn parameters(self) -> NoiseParameters {
        match self {
            NoiseLevel::Clean => NoiseParameters::default(),
            NoiseLevel::Realistic => NoiseParameters {
                white_mm: 1.5,
                white_deg: 0.4,
                soft_tissue_mm: 10.0,
                soft_tissue_twist_deg: 3.0,
                drift_mm: 3.0,
                drift_seconds: 3.0,
                missing: 0.0,
                glitches: 0.0,
                glitch_cm: (5.0, 20.0),
            },
            NoiseLevel::Hard => NoiseParameters {
                white_mm: 3.0,
                white_deg: 0.8,
                soft_tissue_mm: 20.0,
                soft_tissue_twist_deg: 6.0,
                drift_mm: 6.0,
                drift_seconds: 3.0,
                missing: 0.01,
                glitches: 0.002,
                glitch_cm: (5.0, 20.0),
            },
        }
    }
}

/// The noise model (docs/formats.md "Simulation").
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct NoiseParameters {
    /// White position noise, rms of the 3-D displacement (mm); per axis
    /// `white_mm / sqrt(3)`.
    pub white_mm: f64,
    /// White rotation noise, rms rotation angle (degrees); per axis
    /// `white_deg / sqrt(3)`.
    pub white_deg: f64,
    /// Soft-tissue offset amplitude (mm), times the sine of the proximal
    /// joint's angle, in a random direction fixed per sensor.
    pub soft_tissue_mm: f64,
    /// Soft-tissue twist about the bone (degrees), times the same factor.
    pub soft_tissue_twist_deg: f64,
    /// Slow drift, rms of the 3-D offset (mm), an Ornstein-Uhlenbeck process
    /// per axis with standard deviation `drift_mm / sqrt(3)`.
    pub drift_mm: f64,
    /// Correlation time of the drift (s).
    pub drift_seconds: f64,
    /// Probability of a missing sample.
    pub missing: f64,
    /// Probability of a glitch sample (a position jump).
    pub glitches: f64,
    /// Glitch jump range (cm).
    pub glitch_cm: (f64, f64),
}

/// How one sensor was strapped on.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Mount {
    /// The BVH joint whose rotation moves the sensor's segment.
    pub bvh_joint: String,
    /// Sensor origin in that joint's frame (m).
    pub position: [f64; 3],
    /// Sensor orientation in that joint's frame (w, x, y, z).
    pub rotation_wxyz: [f64; 4],
    /// Unit direction of the soft-tissue offset (joint frame).
    pub soft_tissue_direction: [f64; 3],
}

/// The truth of a simulated take.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct Truth {
    pub format: String,
    pub motions: Vec<String>,
    pub noise: NoiseLevel,
    pub parameters: NoiseParameters,
    pub seed: u64,
    pub fps: f64,
    pub frames: usize,
    /// Metres per BVH unit.
    pub bvh_scale: f64,
    /// Amplitude (degrees) of the added sternoclavicular motion (0: none).
    #[serde(default)]
    pub shrug_deg: f64,
    pub sensors: BTreeMap<String, Mount>,
    /// True bone lengths (m): segment name -> length.
    pub bone_lengths: BTreeMap<String, f64>,
    /// Names of the joints in `centres` (H-Anim names of the template).
    pub joints: Vec<String>,
    /// True joint centres per frame (m), `centres[frame][joint]`.
    pub centres: Vec<Vec<[f64; 3]>>,
    /// Samples replaced by a glitch: (frame, sensor).
    pub glitches: Vec<(usize, String)>,
    /// Number of missing samples.
    pub missing_samples: usize,
}

impl Truth {
    pub fn read(path: &Path) -> Result<Truth> {
        let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
        serde_json::from_str(&text).map_err(|e| Error::InvalidInput(format!("{}:{}: {}", path.display(), e.line(), e)))
    }
    pub fn write(&self, path: &Path) -> Result<()> {
        let text = serde_json::to_string(self).map_err(|e| Error::Internal(e.to_string()))?;
        crate::io::fs::write_atomic(path, text.as_bytes())
    }
    pub fn joint_index(&self, name: &str) -> Option<usize> {
        self.joints.iter().position(|j| j == name)
    }
    pub fn centre(&self, frame: usize, joint: usize) -> Vec3 {
        Vec3::from(self.centres[frame][joint])
    }
}

/// Options of the simulator.
#[derive(Clone, Debug)]
pub struct SimulateOptions {
    pub noise: NoiseLevel,
    /// Overrides the noise model of `noise` (experiments, tests).
    pub parameters: Option<NoiseParameters>,
    pub seed: u64,
    /// Metres per BVH unit.
    pub bvh_scale: f64,
    /// Amplitude (degrees) of a sternoclavicular motion added to the
    /// clavicles (elevation and protraction, slow sines), for motions whose
    /// clavicles never move (CMU's); 0 = the motion as recorded.
    pub shrug_deg: f64,
}

impl Default for SimulateOptions {
    fn default() -> Self {
        SimulateOptions { noise: NoiseLevel::Realistic, parameters: None, seed: 1, bvh_scale: CMU_UNIT, shrug_deg: 0.0 }
    }
}

/// (segment, sensor label, joint name in the template, BVH joint names by
/// dialect: [CMU 01/delfem2, CMU 131]).
const MAP: [(&str, &str, [&str; 2]); 17] = [
    ("pelvis", "HumanoidRoot", ["Hips", "Hips"]),
    ("l_thigh", "l_hip", ["LeftUpLeg", "LeftHip"]),
    ("l_calf", "l_knee", ["LeftLeg", "LeftKnee"]),
    ("l_foot", "l_ankle", ["LeftFoot", "LeftAnkle"]),
    ("r_thigh", "r_hip", ["RightUpLeg", "RightHip"]),
    ("r_calf", "r_knee", ["RightLeg", "RightKnee"]),
    ("r_foot", "r_ankle", ["RightFoot", "RightAnkle"]),
    ("chest", "vt1", ["Spine1", "Chest2"]),
    ("skull", "skullbase", ["Head", "Head"]),
    ("l_clavicle", "l_sternoclavicular", ["LeftShoulder", "LeftCollar"]),
    ("l_upperarm", "l_shoulder", ["LeftArm", "LeftShoulder"]),
    ("l_forearm", "l_elbow", ["LeftForeArm", "LeftElbow"]),
    ("l_hand", "l_wrist", ["LeftHand", "LeftWrist"]),
    ("r_clavicle", "r_sternoclavicular", ["RightShoulder", "RightCollar"]),
    ("r_upperarm", "r_shoulder", ["RightArm", "RightShoulder"]),
    ("r_forearm", "r_elbow", ["RightForeArm", "RightElbow"]),
    ("r_hand", "r_wrist", ["RightHand", "RightWrist"]),
];

/// The segment's axis end: the first descendant (following first children
/// through zero-length joints) at least 1 cm away, as an offset in the
/// segment joint's rest frame.
fn axis_of(m: &BvhMotion, j: usize, metres_per_unit: f64) -> Option<Vec3> {
    let mut cur = j;
    let mut acc = Vec3::ZERO;
    loop {
        let child = m.joints.iter().position(|c| c.parent == Some(cur))?;
        acc += m.joints[child].offset;
        if acc.length() * metres_per_unit > 0.01 {
            return Some(acc);
        }
        cur = child;
    }
}

/// Straps the default 17 sensors onto a BVH motion (clips of one skeleton
/// may be concatenated first) and adds the noise of `opts.noise`.
pub fn simulate(motion: &BvhMotion, opts: &SimulateOptions) -> Result<(Take, Truth)> {
    let dialect = if motion.joint_index("LeftCollar").is_some() {
        1
    } else if motion.joint_index("LeftUpLeg").is_some() {
        0
    } else {
        return Err(Error::Bvh {
            file: motion.origin.clone(),
            line: None,
            message: "unknown BVH skeleton: expected CMU joint names (LeftUpLeg/LeftArm or LeftHip/LeftCollar)".into(),
        });
    };
    let joint_of = |name: &str| {
        motion.joint_index(name).ok_or_else(|| Error::Bvh {
            file: motion.origin.clone(),
            line: None,
            message: format!("the skeleton has no joint {name:?}"),
        })
    };
    if !(0.0..=45.0).contains(&opts.shrug_deg) {
        return Err(Error::InvalidInput(format!(
            "shrug amplitude must be between 0 and 45 degrees, got {}",
            opts.shrug_deg
        )));
    }
    crate::options::check_range("bvh_scale", opts.bvh_scale, 0.0, true, 100.0, " metres per BVH unit")?;
    let k = opts.bvh_scale;
    let params = opts.parameters.clone().unwrap_or_else(|| opts.noise.parameters());
    let mut rng = Rng::new(opts.seed);
    let fps = 1.0 / motion.frame_time;
    let frames = motion.frames;

    // mounting
    let mut mounts = Vec::new();
    for (seg, _, names) in MAP {
        let j = joint_of(names[dialect])?;
        let axis = axis_of(motion, j, k).map(|a| a * k);
        let (pos, axis_unit) = match (seg, axis) {
            ("pelvis" | "chest", _) | (_, None) => (rng.unit() * rng.range(0.08, 0.12), None),
            (_, Some(a)) => {
                let frac = if matches!(seg, "l_hand" | "r_hand" | "l_foot" | "r_foot" | "skull") {
                    rng.range(0.2, 0.5)
                } else {
                    rng.range(0.3, 0.7)
                };
                let u = a.normalize();
                let mut perp = rng.unit();
                perp = (perp - u * perp.dot(u)).normalize();
                (a * frac + perp * rng.range(0.03, 0.06), Some(u))
            }
        };
        let rot = rng.rotation();
        let sta_dir = rng.unit();
        mounts.push((seg, j, pos, rot, sta_dir, axis_unit));
    }

    // truth joints
    let mut truth_joints: Vec<(String, usize)> = Vec::new();
    for (seg, jname, names) in MAP.iter().skip(1) {
        let _ = seg;
        truth_joints.push((jname.to_string(), joint_of(names[dialect])?));
    }
    let (lh, rh) = (joint_of(MAP[1].2[dialect])?, joint_of(MAP[4].2[dialect])?);

    // the added sternoclavicular motion: (collar joint, side +1 left / -1 right)
    let shrug: Vec<(usize, f64, f64)> = if opts.shrug_deg > 0.0 {
        [(MAP[9].2[dialect], 1.0), (MAP[13].2[dialect], -1.0)]
            .iter()
            .map(|&(name, side)| joint_of(name).map(|j| (j, side, opts.shrug_deg.to_radians())))
            .collect::<Result<_>>()?
    } else {
        Vec::new()
    };
    let shrug = Shrug { joints: shrug, frame_time: motion.frame_time };
    let s = mounts.len();
    let mut positions = vec![Vec3::ZERO; frames * s];
    let mut rotations = vec![Mat3::IDENTITY; frames * s];
    let mut centres = Vec::with_capacity(frames);
    let mut wp = Vec::new();
    let mut wr = Vec::new();
    let drift_a = (-1.0 / (fps * params.drift_seconds.max(1e-9))).exp();
    let drift_b = (1.0 - drift_a * drift_a).sqrt();
    // amplitudes are rms of the 3-D quantity: per axis / sqrt(3)
    let per_axis = 1.0 / 3f64.sqrt();
    let drift_sigma = params.drift_mm * 1e-3 * per_axis;
    let white_sigma = params.white_mm * 1e-3 * per_axis;
    let white_rot = params.white_deg.to_radians() * per_axis;
    let mut drift: Vec<Vec3> =
        (0..s).map(|_| Vec3::new(rng.normal(), rng.normal(), rng.normal()) * drift_sigma).collect();
    let mut glitches = Vec::new();
    let mut missing = 0usize;
    for f in 0..frames {
        forward_kinematics(motion, f, &shrug, &mut wp, &mut wr);
        let mut c = Vec::with_capacity(truth_joints.len() + 1);
        c.push(((wp[lh] + wp[rh]) * 0.5 * k).to_array());
        for (_, j) in &truth_joints {
            c.push((wp[*j] * k).to_array());
        }
        centres.push(c);
        for (i, (seg, j, pos, rot, sta_dir, axis)) in mounts.iter().enumerate() {
            let angle = if *seg == "pelvis" { 0.0 } else { crate::maths::angle(local_rotation(motion, f, *j, &shrug)) };
            let factor = angle.sin();
            let (mut p_local, mut r_local) = (*pos, *rot);
            if let Some(u) = axis {
                let twist = Quat::from_axis_angle(*u, (params.soft_tissue_twist_deg * factor).to_radians());
                p_local = twist * p_local;
                r_local = twist * r_local;
            }
            p_local += *sta_dir * (params.soft_tissue_mm * 1e-3 * factor);
            let jr = wr[*j];
            let mut p = wp[*j] * k + jr * p_local;
            let mut r = jr * r_local;
            // drift (Ornstein-Uhlenbeck), white noise
            drift[i] =
                drift[i] * drift_a + Vec3::new(rng.normal(), rng.normal(), rng.normal()) * (drift_sigma * drift_b);
            p += drift[i];
            p += Vec3::new(rng.normal(), rng.normal(), rng.normal()) * white_sigma;
            let wn = Vec3::new(rng.normal(), rng.normal(), rng.normal()) * white_rot;
            r = quat_from_rotvec(wn) * r;
            let idx = f * s + i;
            // NOTE: every random number is drawn whatever the parameters, so
            // takes that differ only in one noise term share all the others
            let (u_glitch, jump_dir, jump) =
                (rng.uniform(), rng.unit(), rng.range(params.glitch_cm.0, params.glitch_cm.1));
            let u_missing = rng.uniform();
            if u_glitch < params.glitches {
                p += jump_dir * (jump * 0.01);
                glitches.push((f, seg.to_string()));
            }
            if u_missing < params.missing {
                positions[idx] = Vec3::NAN;
                rotations[idx] = Mat3::NAN;
                missing += 1;
            } else {
                positions[idx] = p;
                rotations[idx] = Mat3::from_quat(r.normalize());
            }
        }
    }
    let sensors: Vec<String> = mounts.iter().map(|m| m.0.to_string()).collect();
    let origin = format!("simulated from {}", motion.origin);
    let mut take = Take::new(sensors.clone(), fps, positions, rotations, &origin)?;
    take.mark_missing();

    // bone lengths from the rest offsets of the truth joints
    let mut bone_lengths = BTreeMap::new();
    motion.forward_kinematics(0, &mut wp, &mut wr);
    let pairs = [
        ("l_thigh", 1, 2),
        ("l_calf", 2, 3),
        ("r_thigh", 4, 5),
        ("r_calf", 5, 6),
        ("l_clavicle", 9, 10),
        ("l_upperarm", 10, 11),
        ("l_forearm", 11, 12),
        ("r_clavicle", 13, 14),
        ("r_upperarm", 14, 15),
        ("r_forearm", 15, 16),
    ];
    for (name, a, b) in pairs {
        let ja = joint_of(MAP[a].2[dialect])?;
        let jb = joint_of(MAP[b].2[dialect])?;
        bone_lengths.insert(name.to_string(), crate::maths::round((wp[jb] - wp[ja]).length() * k, 9));
    }
    let mut joints = vec!["HumanoidRoot".to_string()];
    joints.extend(truth_joints.iter().map(|(n, _)| n.clone()));
    let sensors_map = mounts
        .iter()
        .map(|(seg, j, pos, rot, sta, _)| {
            (
                seg.to_string(),
                Mount {
                    bvh_joint: motion.joints[*j].name.clone(),
                    position: pos.to_array(),
                    rotation_wxyz: [rot.w, rot.x, rot.y, rot.z],
                    soft_tissue_direction: sta.to_array(),
                },
            )
        })
        .collect();
    let truth = Truth {
        format: "bodycal-truth/1".into(),
        motions: motion.origin.split('+').map(|s| s.to_string()).collect(),
        noise: opts.noise,
        parameters: params,
        seed: opts.seed,
        fps,
        frames,
        bvh_scale: k,
        sensors: sensors_map,
        bone_lengths,
        shrug_deg: opts.shrug_deg,
        joints,
        centres: centres
            .into_iter()
            .map(|fr| fr.into_iter().map(|p| p.map(|x| crate::maths::round(x, 7))).collect())
            .collect(),
        glitches,
        missing_samples: missing,
    };
    Ok((take, truth))
}

/// Sternoclavicular motion added to the collar joints.
struct Shrug {
    /// (joint, side, amplitude in radians)
    joints: Vec<(usize, f64, f64)>,
    frame_time: f64,
}

impl Shrug {
    /// Elevation about the forward axis and protraction about the vertical,
    /// slow sines of different periods (2.9 s and 2.1 s).
    fn extra(&self, f: usize, j: usize) -> Option<Quat> {
        let &(_, side, a) = self.joints.iter().find(|x| x.0 == j)?;
        let t = f as f64 * self.frame_time;
        let tau = std::f64::consts::TAU;
        let elevation = a * (tau * t / 2.9).sin();
        let protraction = 0.6 * a * (tau * t / 2.1 + 1.0).sin();
        Some(Quat::from_rotation_z(side * elevation) * Quat::from_rotation_y(-side * protraction))
    }
}

fn local_rotation(m: &BvhMotion, f: usize, j: usize, shrug: &Shrug) -> Quat {
    let q = m.local_rotation(f, j);
    shrug.extra(f, j).map_or(q, |e| (q * e).normalize())
}

/// The BVH's forward kinematics with the added motion.
fn forward_kinematics(m: &BvhMotion, f: usize, shrug: &Shrug, positions: &mut Vec<Vec3>, rotations: &mut Vec<Quat>) {
    if shrug.joints.is_empty() {
        return m.forward_kinematics(f, positions, rotations);
    }
    positions.clear();
    rotations.clear();
    for (j, jt) in m.joints.iter().enumerate() {
        let (r, t) = (local_rotation(m, f, j, shrug), m.local_translation(f, j));
        let (p, q) = match jt.parent {
            Some(p) if p < j => (positions[p] + rotations[p] * t, rotations[p] * r),
            _ => (t, r),
        };
        positions.push(p);
        rotations.push(q);
    }
}

/// Reads and concatenates BVH clips of one skeleton.
pub fn read_motions(paths: &[impl AsRef<Path>]) -> Result<BvhMotion> {
    let clips = paths.iter().map(|p| BvhMotion::read(p.as_ref())).collect::<Result<Vec<_>>>()?;
    BvhMotion::concat(clips)
}
