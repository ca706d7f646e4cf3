//! Takes with known truth: the 17 default sensors strapped onto a real BVH
//! motion with the mounting and noise model of docs/formats.md ("Simulation").

use crate::error::{Error, Result};
use crate::io::bvh::{BvhMotion, Channel};
use crate::maths::rng::Rng;
use crate::maths::{quat_from_rotvec, Mat3, Quat, Vec3};
use crate::take::Take;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// CMU BVH units in metres (docs/formats.md).
pub const CMU_UNIT: f64 = 0.056444;

/// The largest spread of proportions [`SimulateOptions::proportions_sd`]
/// takes (a factor of `exp(0.2)`, 22 %, at one standard deviation).
pub const MAX_PROPORTIONS_SD: f64 = 0.2;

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

crate::choices! {
/// One term of the noise model, left out of a simulated take (`--without`;
/// docs/formats.md, "Simulation"): what that term costs the calibration.
#[derive(Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum NoiseTerm ("without") {
    /// White position and rotation noise.
    White = "white",
    /// The slow drift of the positions.
    Drift = "drift",
    /// The soft-tissue offset and twist.
    SoftTissue = "soft-tissue",
    /// Missing samples.
    Missing = "missing",
    /// Glitches (position jumps).
    Glitches = "glitches",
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

impl NoiseParameters {
    /// These parameters with the terms `without` set to zero. Every random
    /// number of a take is drawn whatever the parameters, so a take without
    /// a term differs from the full one by that term alone.
    pub fn without(mut self, without: &[NoiseTerm]) -> NoiseParameters {
        for t in without {
            match t {
                NoiseTerm::White => (self.white_mm, self.white_deg) = (0.0, 0.0),
                NoiseTerm::Drift => self.drift_mm = 0.0,
                NoiseTerm::SoftTissue => (self.soft_tissue_mm, self.soft_tissue_twist_deg) = (0.0, 0.0),
                NoiseTerm::Missing => self.missing = 0.0,
                NoiseTerm::Glitches => self.glitches = 0.0,
            }
        }
        self
    }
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
    /// How the soft-tissue artefact followed the motion (absent: `proximal`).
    #[serde(default, skip_serializing_if = "SoftTissueModel::is_proximal")]
    pub soft_tissue_model: SoftTissueModel,
    /// The sensors' further soft-tissue directions (joint frame) of the
    /// models other than `proximal` (absent for `proximal`).
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub soft_tissue_directions: BTreeMap<String, [[f64; 3]; 3]>,
    /// Another body's proportions ([`vary_proportions`]): the spread asked
    /// for and each segment's length factor (absent: the skeleton as
    /// recorded).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub proportions: Option<Proportions>,
    /// The noise terms left out of the level's model (absent: none; the
    /// `parameters` are those left).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub without: Vec<NoiseTerm>,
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
    /// How the soft-tissue artefact follows the motion.
    pub soft_tissue_model: SoftTissueModel,
    /// Another body: the log-normal spread of each bone's length relative
    /// to the recorded skeleton's ([`vary_proportions`]); 0 = the skeleton
    /// as recorded.
    pub proportions_sd: f64,
    /// Noise terms left out of the model (of `parameters` where given,
    /// else of `noise`'s).
    pub without: Vec<NoiseTerm>,
}

impl Default for SimulateOptions {
    fn default() -> Self {
        SimulateOptions {
            noise: NoiseLevel::Realistic,
            parameters: None,
            seed: 1,
            bvh_scale: CMU_UNIT,
            shrug_deg: 0.0,
            soft_tissue_model: SoftTissueModel::Proximal,
            proportions_sd: 0.0,
            without: Vec::new(),
        }
    }
}

crate::choices! {
/// How the soft-tissue artefact follows the motion (`--soft-tissue-model`;
/// docs/formats.md "Simulation", "Soft-tissue models").
#[derive(Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SoftTissueModel ("soft_tissue_model") {
    /// The data contract's: the sine of the proximal joint's angle.
    #[default]
    Proximal = "proximal",
    /// The sine of the distal joints' angles (zero while they are still).
    Distal = "distal",
    /// Both neighbouring joints, with their product and a square.
    Both = "both",
    /// Both joints, amplitudes per segment after skin-marker studies (thigh largest).
    Literature = "literature",
    /// The contract's, and a wobbling mass: the soft tissue under each
    /// sensor rings after the segment accelerates (an impact, a landing),
    /// a damped oscillation per segment ([`WOBBLE`]) that no joint angle
    /// drives.
    Wobble = "wobble",
}
}

impl SoftTissueModel {
    pub fn name(self) -> &'static str {
        crate::options::Choice::name(self)
    }
    fn is_proximal(&self) -> bool {
        *self == SoftTissueModel::Proximal
    }
}

/// (segment, joint name in the template): the 17 sensored segments of the
/// default layout, in the order of every naming's table.
const MAP: [(&str, &str); 17] = [
    ("pelvis", "HumanoidRoot"),
    ("l_thigh", "l_hip"),
    ("l_calf", "l_knee"),
    ("l_foot", "l_ankle"),
    ("r_thigh", "r_hip"),
    ("r_calf", "r_knee"),
    ("r_foot", "r_ankle"),
    ("chest", "vt1"),
    ("skull", "skullbase"),
    ("l_clavicle", "l_sternoclavicular"),
    ("l_upperarm", "l_shoulder"),
    ("l_forearm", "l_elbow"),
    ("l_hand", "l_wrist"),
    ("r_clavicle", "r_sternoclavicular"),
    ("r_upperarm", "r_shoulder"),
    ("r_forearm", "r_elbow"),
    ("r_hand", "r_wrist"),
];

/// The sensored children of each entry of [`MAP`] (indices into it): the
/// segments across its distal joints.
const CHILDREN: [&[usize]; 17] =
    [&[1, 4], &[2], &[3], &[], &[5], &[6], &[], &[8, 9, 13], &[], &[10], &[11], &[12], &[], &[14], &[15], &[16], &[]];

/// A BVH skeleton naming: for each entry of [`MAP`], the BVH joint whose
/// rotation moves that segment (alternatives: the first present is taken).
pub struct Naming {
    pub name: &'static str,
    pub joints: [&'static [&'static str]; 17],
}

/// The namings `simulate` knows, tried in this order; the first whose 17
/// joints are all present is the skeleton's (docs/formats.md "Skeletons").
pub const NAMINGS: [Naming; 6] = [
    Naming {
        name: "cmu",
        joints: [
            &["Hips"],
            &["LeftUpLeg"],
            &["LeftLeg"],
            &["LeftFoot"],
            &["RightUpLeg"],
            &["RightLeg"],
            &["RightFoot"],
            &["Spine1"],
            &["Head"],
            &["LeftShoulder"],
            &["LeftArm"],
            &["LeftForeArm"],
            &["LeftHand"],
            &["RightShoulder"],
            &["RightArm"],
            &["RightForeArm"],
            &["RightHand"],
        ],
    },
    Naming {
        name: "cmu-131",
        joints: [
            &["Hips"],
            &["LeftHip"],
            &["LeftKnee"],
            &["LeftAnkle"],
            &["RightHip"],
            &["RightKnee"],
            &["RightAnkle"],
            &["Chest2"],
            &["Head"],
            &["LeftCollar"],
            &["LeftShoulder"],
            &["LeftElbow"],
            &["LeftWrist"],
            &["RightCollar"],
            &["RightShoulder"],
            &["RightElbow"],
            &["RightWrist"],
        ],
    },
    Naming {
        name: "daz",
        joints: [
            &["hip"],
            &["lThigh"],
            &["lShin"],
            &["lFoot"],
            &["rThigh"],
            &["rShin"],
            &["rFoot"],
            &["chest"],
            &["head"],
            &["lCollar"],
            &["lShldr"],
            &["lForeArm"],
            &["lHand"],
            &["rCollar"],
            &["rShldr"],
            &["rForeArm"],
            &["rHand"],
        ],
    },
    Naming {
        name: "biped",
        joints: [
            &["Bip01 Pelvis", "Bip01"],
            &["Bip01 L Thigh"],
            &["Bip01 L Calf"],
            &["Bip01 L Foot"],
            &["Bip01 R Thigh"],
            &["Bip01 R Calf"],
            &["Bip01 R Foot"],
            &["Bip01 Spine3", "Bip01 Spine2", "Bip01 Spine1"],
            &["Bip01 Head"],
            &["Bip01 L Clavicle"],
            &["Bip01 L UpperArm"],
            &["Bip01 L Forearm"],
            &["Bip01 L Hand"],
            &["Bip01 R Clavicle"],
            &["Bip01 R UpperArm"],
            &["Bip01 R Forearm"],
            &["Bip01 R Hand"],
        ],
    },
    Naming {
        name: "mixamo",
        joints: [
            &["mixamorig:Hips"],
            &["mixamorig:LeftUpLeg"],
            &["mixamorig:LeftLeg"],
            &["mixamorig:LeftFoot"],
            &["mixamorig:RightUpLeg"],
            &["mixamorig:RightLeg"],
            &["mixamorig:RightFoot"],
            &["mixamorig:Spine2", "mixamorig:Spine1"],
            &["mixamorig:Head"],
            &["mixamorig:LeftShoulder"],
            &["mixamorig:LeftArm"],
            &["mixamorig:LeftForeArm"],
            &["mixamorig:LeftHand"],
            &["mixamorig:RightShoulder"],
            &["mixamorig:RightArm"],
            &["mixamorig:RightForeArm"],
            &["mixamorig:RightHand"],
        ],
    },
    Naming {
        name: "bandai",
        joints: [
            &["Hips"],
            &["UpperLeg_L"],
            &["LowerLeg_L"],
            &["Foot_L"],
            &["UpperLeg_R"],
            &["LowerLeg_R"],
            &["Foot_R"],
            &["Chest"],
            &["Head"],
            &["Shoulder_L"],
            &["UpperArm_L"],
            &["LowerArm_L"],
            &["Hand_L"],
            &["Shoulder_R"],
            &["UpperArm_R"],
            &["LowerArm_R"],
            &["Hand_R"],
        ],
    },
];

/// The skeleton's naming and the BVH joint of each entry of [`MAP`]: the
/// first of [`NAMINGS`] whose joints are all present by their exact names;
/// else the first whose joints are all present by [`loose_name`] (the same
/// names in another case, with other separators, another namespace or
/// Biped number: `mixamorig1:LeftUpLeg`, `Bip001_L_Thigh`, `hips`); else
/// the same after a prefix that every joint's name shares, up to a
/// separator, is taken off (MotionBuilder's `Character1_LeftUpLeg`);
/// otherwise an error naming the closest naming's missing joints.
pub fn detect_naming(motion: &BvhMotion) -> Result<(&'static str, [usize; 17])> {
    detect_naming_spelled(motion).map(|(name, found, _)| (name, found))
}

/// [`detect_naming`] and, where the naming was found in another spelling
/// than its own, what that spelling is, for a user's summary: `None` for the
/// exact names; else the first joint whose name differs and the naming's
/// name for it (`mixamorig1:LeftUpLeg for mixamorig:LeftUpLeg`), and the
/// prefix taken off when one was (`Character1_`).
pub fn detect_naming_spelled(motion: &BvhMotion) -> Result<(&'static str, [usize; 17], Option<String>)> {
    let loose: Vec<String> = motion.joints.iter().map(|j| loose_name(&j.name)).collect();
    let prefix = shared_prefix(motion.joints.iter().map(|j| j.name.as_str()));
    let unprefixed: Vec<String> = motion.joints.iter().map(|j| loose_name(&j.name[prefix..])).collect();
    let exact = |a: &str| motion.joint_index(a);
    let by = |names: &[String], a: &str| {
        let want = loose_name(a);
        names.iter().position(|n| *n == want)
    };
    let by_loose = |a: &str| by(&loose, a);
    let by_unprefixed = |a: &str| if prefix > 0 { by(&unprefixed, a) } else { None };
    let mut best: Option<(usize, &Naming, Vec<&str>)> = None;
    for (pass, find) in [&exact as &dyn Fn(&str) -> Option<usize>, &by_loose, &by_unprefixed].into_iter().enumerate() {
        for n in &NAMINGS {
            let mut found = [0usize; 17];
            let mut missing = Vec::new();
            // the naming's name of each joint found, beside the BVH's
            let mut spelled: Vec<(&str, &str)> = Vec::new();
            for (k, alts) in n.joints.iter().enumerate() {
                match alts.iter().find_map(|a| find(a).map(|j| (j, *a))) {
                    Some((j, a)) => {
                        found[k] = j;
                        spelled.push((motion.joints[j].name.as_str(), a));
                    }
                    None => missing.push(alts[0]),
                }
            }
            if missing.is_empty() {
                let how = (pass > 0).then(|| {
                    let differs = spelled.iter().find(|(bvh, own)| bvh != own);
                    let example = differs.map(|(bvh, own)| format!("{bvh} for {own}")).unwrap_or_default();
                    match pass {
                        1 => format!("in another spelling: {example}"),
                        _ => format!(
                            "after the prefix {} that every joint shares: {example}",
                            &motion.joints[0].name[..prefix]
                        ),
                    }
                });
                return Ok((n.name, found, how));
            }
            let hits = 17 - missing.len();
            if best.as_ref().is_none_or(|b| hits > b.0) {
                best = Some((hits, n, missing));
            }
        }
    }
    let names: Vec<&str> = NAMINGS.iter().map(|n| n.name).collect();
    let mut message = format!(
        "unknown BVH skeleton: expected the joint names of one of the namings {} (docs/formats.md, Simulation)",
        names.join(", ")
    );
    if let Some((hits, n, missing)) = best.filter(|b| b.0 > 0) {
        message += &format!("; closest: {} ({hits} of 17 joints), missing {}", n.name, missing.join(", "));
    }
    Err(Error::Bvh { file: motion.origin.clone(), line: None, message })
}

/// The length in bytes of the longest prefix that every one of `names`
/// starts with and that ends in a separator (` `, `_`, `:`, `.`, `-`,
/// `|`), shorter than each name; 0 when there is none or only one name.
fn shared_prefix<'a>(names: impl Iterator<Item = &'a str>) -> usize {
    let names: Vec<&str> = names.collect();
    let (Some(first), true) = (names.first(), names.len() > 1) else { return 0 };
    let mut common = first.len();
    for n in &names[1..] {
        common = common.min(first.bytes().zip(n.bytes()).take_while(|(a, b)| a == b).count());
    }
    // back to the last separator within it, leaving every name something
    // (separators are ASCII: the cut falls between characters in every name)
    let cut = first.as_bytes()[..common].iter().rposition(|b| b" _:.-|".contains(b)).map_or(0, |k| k + 1);
    if names.iter().all(|n| n.len() > cut) {
        cut
    } else {
        0
    }
}

/// A BVH joint name as [`detect_naming`]'s second pass compares it: lower
/// case, without spaces, `_`, `-` and `.`; a namespace (`Character1:`)
/// dropped, except that every Mixamo prefix (`mixamorig:`, `mixamorig1:`,
/// `mixamorig_`) becomes `mixamorig`; a 3ds Max Biped number (`Bip001`,
/// `Bip01`) becomes `bip01`.
pub fn loose_name(name: &str) -> String {
    let lower = name.to_lowercase();
    let (space, rest) = match lower.rsplit_once(':') {
        Some((ns, rest)) => (Some(ns), rest),
        None => (None, lower.as_str()),
    };
    let squash = |s: &str| s.chars().filter(|c| !matches!(c, ' ' | '_' | '-' | '.')).collect::<String>();
    let mut out = squash(rest);
    if let Some(ns) = space.map(squash).filter(|ns| ns.starts_with("mixamorig")) {
        out = format!("{ns}{out}");
    }
    // a numbered prefix: `mixamorig1hips` -> `mixamorighips`, `bip001lthigh` -> `bip01lthigh`
    for (prefix, to) in [("mixamorig", "mixamorig"), ("bip", "bip01")] {
        if let Some(tail) = out.strip_prefix(prefix) {
            let digits = tail.chars().take_while(char::is_ascii_digit).count();
            if prefix == "mixamorig" || digits > 0 {
                out = format!("{to}{}", &tail[digits..]);
            }
        }
    }
    out
}

/// Per-segment soft-tissue amplitudes of the `literature` model at
/// `soft_tissue_mm` = 10 (mm) and twist at `soft_tissue_twist_deg` = 3
/// (degrees), in [`MAP`] order: skin-marker studies report the thigh's
/// artefact largest (up to 2-3 cm), then the upper arm's (mostly a twist
/// about the humerus) and the shank's; hands, feet and head little.
const LITERATURE: [(f64, f64); 17] = [
    (8.0, 1.0),  // pelvis (iliac crests)
    (20.0, 4.0), // l_thigh
    (10.0, 2.0), // l_calf
    (4.0, 1.0),  // l_foot
    (20.0, 4.0),
    (10.0, 2.0),
    (4.0, 1.0),
    (6.0, 1.0),  // chest
    (3.0, 1.0),  // skull
    (5.0, 1.0),  // l_clavicle
    (14.0, 6.0), // l_upperarm
    (8.0, 3.0),  // l_forearm
    (4.0, 1.0),  // l_hand
    (5.0, 1.0),
    (14.0, 6.0),
    (8.0, 3.0),
    (4.0, 1.0),
];

/// The `wobble` model's soft tissue per segment in [`MAP`] order: its
/// natural frequency (Hz) and damping ratio, a mass on a spring that the
/// bone's acceleration drives (`x'' + 2 z w x' + w^2 x = -g a`, `g` =
/// `soft_tissue_mm` / 10 mm: 1 at realistic noise, 2 at hard). Wobbling-mass
/// studies of running and landing find the thigh's and the calf's soft
/// tissue ringing at about 10-20 Hz, lightly damped; the hands, feet and
/// head carry little of it (stiff, 30 Hz).
const WOBBLE: [(f64, f64); 17] = [
    (12.0, 0.3),  // pelvis
    (10.0, 0.25), // l_thigh
    (14.0, 0.3),  // l_calf
    (30.0, 0.5),  // l_foot
    (10.0, 0.25),
    (14.0, 0.3),
    (30.0, 0.5),
    (12.0, 0.3), // chest
    (30.0, 0.5), // skull
    (20.0, 0.4), // l_clavicle
    (9.0, 0.25), // l_upperarm
    (14.0, 0.3), // l_forearm
    (30.0, 0.5), // l_hand
    (20.0, 0.4),
    (9.0, 0.25),
    (14.0, 0.3),
    (30.0, 0.5),
];

/// The displacement (m) of a wobbling mass on a spring under a sensor whose
/// undisturbed path is `path` (m, world; `None` where the sample is
/// missing, which the motion does not miss: the path is the rigid one
/// whatever is recorded), sampled at `fps`: `x'' + 2 z w x' + w^2 x = -g a`
/// with `a` the path's acceleration by central differences (held over the
/// frame), integrated with 32 semi-implicit Euler steps per frame (`w dt`
/// at most 0.05 for 30 Hz at 120 fps). Starts at rest. The tissue's
/// displacement saturates at `g` cm (`x_max tanh(|x| / x_max)`): a motion
/// clip's own jumps (a marker swap in the capture, a limb's rotation
/// flipping between frames) would otherwise drive it decimetres.
fn wobble(path: &[Vec3], fps: f64, (hz, z): (f64, f64), g: f64) -> Vec<Vec3> {
    const STEPS: usize = 32;
    let n = path.len();
    let w = 2.0 * std::f64::consts::PI * hz;
    let dt = 1.0 / (fps * STEPS as f64);
    let (mut x, mut v) = (Vec3::ZERO, Vec3::ZERO);
    let mut out = Vec::with_capacity(n);
    for f in 0..n {
        let a =
            if f == 0 || f + 1 >= n { Vec3::ZERO } else { (path[f + 1] - path[f] * 2.0 + path[f - 1]) * (fps * fps) };
        for _ in 0..STEPS {
            v += (-(a * g) - v * (2.0 * z * w) - x * (w * w)) * dt;
            x += v * dt;
        }
        let (len, x_max) = (x.length(), 0.01 * g);
        out.push(if len > 0.0 { x * (x_max * (len / x_max).tanh() / len) } else { x });
    }
    out
}

/// The soft-tissue offset (in units of `soft_tissue_mm`, joint frame) and
/// twist factor (in units of `soft_tissue_twist_deg`) of one sensor under
/// `model`: `sp` the sine of the proximal joint's angle, `sd` the mean sine of
/// the distal joints' angles, `d` the sensor's four fixed unit directions
/// (`d[0]` the contract's), `k` its entry in [`MAP`] (docs/formats.md,
/// "Soft-tissue models").
/// Returns the offset (m) and the twist (degrees).
fn soft_tissue(p: &NoiseParameters, model: SoftTissueModel, sp: f64, sd: f64, d: &[Vec3; 4], k: usize) -> (Vec3, f64) {
    let (a, t) = (p.soft_tissue_mm * 1e-3, p.soft_tissue_twist_deg);
    match model {
        // the contract's, in its own order of operations
        SoftTissueModel::Proximal | SoftTissueModel::Wobble => (d[0] * (a * sp), t * sp),
        SoftTissueModel::Distal => (d[0] * (a * sd), t * sd),
        SoftTissueModel::Both => {
            let o = d[0] * (0.5 * sp) + d[1] * (0.5 * sd) + d[2] * (0.5 * sp * sd) + d[3] * (0.5 * sp * sp);
            (o * a, t * 0.5 * (sp + sd + sp * sd))
        }
        SoftTissueModel::Literature => {
            let (la, lt) = LITERATURE[k];
            let o = (d[0] * sp + d[1] * sd) * (0.7 * la / 10.0);
            (o * a, t * 0.5 * (sp + sd) * lt / 3.0)
        }
    }
}

/// The segment's axis end: the first descendant (following first children
/// through zero-length joints) at least 1 cm away, as an offset in the
/// segment joint's rest frame; where a joint has several children whose
/// mean offset reaches that far, their mean (the Daz hands' five fingers:
/// the first child is the thumb, 29 mm towards the palm's side, which put
/// the hand sensor beside the wrist instead of along the hand; the CMU
/// hands' two children have zero offsets and are followed as before).
fn axis_of(m: &BvhMotion, j: usize, metres_per_unit: f64) -> Option<Vec3> {
    let mut cur = j;
    let mut acc = Vec3::ZERO;
    loop {
        let kids: Vec<usize> = (0..m.joints.len()).filter(|&c| m.joints[c].parent == Some(cur)).collect();
        if kids.len() > 1 {
            let mean = kids.iter().map(|&c| m.joints[c].offset).sum::<Vec3>() / kids.len() as f64;
            if (acc + mean).length() * metres_per_unit > 0.01 {
                return Some(acc + mean);
            }
        }
        let child = *kids.first()?;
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
    let (_, bvh) = detect_naming(motion)?;
    if !(0.0..=45.0).contains(&opts.shrug_deg) {
        return Err(Error::InvalidInput(format!(
            "shrug amplitude must be between 0 and 45 degrees, got {}",
            opts.shrug_deg
        )));
    }
    crate::options::check_range("bvh_scale", opts.bvh_scale, 0.0, true, 100.0, " metres per BVH unit")?;
    crate::options::check_range("proportions", opts.proportions_sd, 0.0, false, MAX_PROPORTIONS_SD, "")?;
    let varied;
    let (motion, proportions) = if opts.proportions_sd > 0.0 {
        let mut m = motion.clone();
        let p = vary_proportions(&mut m, &bvh, opts.proportions_sd, opts.seed);
        varied = m;
        (&varied, Some(p))
    } else {
        (motion, None)
    };
    let k = opts.bvh_scale;
    let params = opts.parameters.clone().unwrap_or_else(|| opts.noise.parameters()).without(&opts.without);
    let mut rng = Rng::new(opts.seed);
    let fps = 1.0 / motion.frame_time;
    let frames = motion.frames;

    // mounting
    let mut mounts = Vec::new();
    for (m, (seg, _)) in MAP.into_iter().enumerate() {
        let j = bvh[m];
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

    // the further soft-tissue directions, from a stream of their own so that
    // every model shares the contract's mounting and noise
    let mut rng_st = Rng::new(opts.seed ^ 0x5d1f_7a2c_93e4_b608);
    let dirs: Vec<[Vec3; 4]> = mounts.iter().map(|m| [m.4, rng_st.unit(), rng_st.unit(), rng_st.unit()]).collect();
    let model = opts.soft_tissue_model;

    // truth joints
    let mut truth_joints: Vec<(String, usize)> = Vec::new();
    for (k, (_, jname)) in MAP.iter().enumerate().skip(1) {
        truth_joints.push((jname.to_string(), bvh[k]));
    }
    let (lh, rh) = (bvh[1], bvh[4]);

    // the added sternoclavicular motion: (collar joint, side +1 left / -1 right)
    let shrug: Vec<(usize, f64, f64)> = if opts.shrug_deg > 0.0 {
        [(bvh[9], 1.0), (bvh[13], -1.0)].iter().map(|&(j, side)| (j, side, opts.shrug_deg.to_radians())).collect()
    } else {
        Vec::new()
    };
    let shrug = Shrug { joints: shrug, frame_time: motion.frame_time };
    let rigid = RigidLinks::new(motion, &bvh, &shrug);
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
    // the `wobble` model's undisturbed sensor paths (before the wobble,
    // drift and white noise), to be driven after the loop
    let mut rigid_paths = if model == SoftTissueModel::Wobble { vec![Vec3::ZERO; frames * s] } else { Vec::new() };
    for f in 0..frames {
        forward_kinematics(motion, f, &shrug, &mut wp, &mut wr);
        let held = rigid.apply(motion, f, &mut wp, &wr);
        let mut c = Vec::with_capacity(truth_joints.len() + 1);
        c.push(((wp[lh] + wp[rh]) * 0.5 * k).to_array());
        for (_, j) in &truth_joints {
            c.push((wp[*j] * k).to_array());
        }
        centres.push(c);
        for (i, (seg, j, pos, rot, sta_dir, axis)) in mounts.iter().enumerate() {
            let angle = match held.iter().find(|h| h.0 == *j) {
                _ if *seg == "pelvis" => 0.0,
                Some(&(_, q)) => crate::maths::angle(q),
                None => crate::maths::angle(local_rotation(motion, f, *j, &shrug)),
            };
            let sp = angle.sin();
            let jr = wr[*j];
            // the distal joints: between this segment and its sensored children
            let sd = if matches!(model, SoftTissueModel::Proximal | SoftTissueModel::Wobble) || CHILDREN[i].is_empty() {
                0.0
            } else {
                let n = CHILDREN[i].len() as f64;
                CHILDREN[i].iter().map(|&c| crate::maths::angle(jr.conjugate() * wr[bvh[c]]).sin()).sum::<f64>() / n
            };
            let _ = sta_dir;
            let (offset, twist_deg) = soft_tissue(&params, model, sp, sd, &dirs[i], i);
            let (mut p_local, mut r_local) = (*pos, *rot);
            if let Some(u) = axis {
                let twist = Quat::from_axis_angle(*u, twist_deg.to_radians());
                p_local = twist * p_local;
                r_local = twist * r_local;
            }
            p_local += offset;
            let mut p = wp[*j] * k + jr * p_local;
            let mut r = jr * r_local;
            if model == SoftTissueModel::Wobble {
                rigid_paths[f * s + i] = p;
            }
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
    if model == SoftTissueModel::Wobble {
        // added to what was recorded: every other draw is the contract's
        let g = params.soft_tissue_mm / 10.0;
        for i in 0..s {
            let path: Vec<Vec3> = (0..frames).map(|f| rigid_paths[f * s + i]).collect();
            for (f, x) in wobble(&path, fps, WOBBLE[i], g).into_iter().enumerate() {
                let p = &mut positions[f * s + i];
                if !p.x.is_nan() {
                    *p += x;
                }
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
    rigid.apply(motion, 0, &mut wp, &wr);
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
        let (ja, jb) = (bvh[a], bvh[b]);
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
        soft_tissue_model: model,
        proportions,
        without: opts.without.clone(),
        soft_tissue_directions: if model.is_proximal() {
            BTreeMap::new()
        } else {
            mounts
                .iter()
                .zip(&dirs)
                .map(|(m, d)| (m.0.to_string(), [d[1].to_array(), d[2].to_array(), d[3].to_array()]))
                .collect()
        },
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

/// The proportions of a simulated body ([`vary_proportions`]).
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct Proportions {
    /// The log-normal spread of a bone pair's factor.
    pub sd: f64,
    /// Each sensored segment's length factor (the bones that leave it).
    pub factors: BTreeMap<String, f64>,
}

/// How much of [`SimulateOptions::proportions_sd`] one side of the body
/// differs from the other by (a left and a right bone of one person differ
/// by about 1 %, their proportions between people by about 5 %).
pub const SIDE_SPREAD: f64 = 0.2;

/// Another body on the same motion: every bone's BVH offset (and a non-root
/// joint's position channels) scaled by its segment's factor, the joint
/// angles and the root's path as recorded. The bone from BVH joint `P` to
/// its child `J` belongs to the sensored segment nearest to `P` up the tree
/// (the naming's joint of `P` or of its ancestor: the thigh owns the knee's
/// offset, the pelvis the hips' and the spine's below the chest, the hand
/// its fingers). Each left-right pair of segments (and each midline one)
/// draws one factor `exp(sd z)`, each side `exp(SIDE_SPREAD sd z')` more, `z`
/// standard normal from a stream of the seed's own, so that the mounting
/// and the noise are those of the recorded body. `sd` 0 changes nothing.
pub fn vary_proportions(motion: &mut BvhMotion, bvh: &[usize; 17], sd: f64, seed: u64) -> Proportions {
    let mut factors = BTreeMap::new();
    if sd <= 0.0 {
        return Proportions { sd, factors };
    }
    let mut rng = Rng::new(seed ^ 0x2b7e_1516_28ae_d2a6);
    // one draw per kind of segment (`l_`/`r_` stripped), one more per side
    let mut kind = BTreeMap::new();
    let factor: Vec<f64> = MAP
        .iter()
        .map(|(seg, _)| {
            let k = seg.strip_prefix("l_").or_else(|| seg.strip_prefix("r_")).unwrap_or(seg);
            let common = *kind.entry(k).or_insert_with(|| (sd * rng.normal()).exp());
            let side = if k == *seg { 1.0 } else { (SIDE_SPREAD * sd * rng.normal()).exp() };
            common * side
        })
        .collect();
    for ((seg, _), f) in MAP.iter().zip(&factor) {
        factors.insert(seg.to_string(), crate::maths::round(*f, 6));
    }
    // the segment that owns each BVH joint: its own entry of the naming, or
    // its parent's owner
    let mut owner: Vec<Option<usize>> = vec![None; motion.joints.len()];
    for j in 0..motion.joints.len() {
        owner[j] = bvh
            .iter()
            .position(|&b| b == j)
            .or_else(|| motion.joints[j].parent.and_then(|p| owner.get(p).copied().flatten()));
    }
    let scale: Vec<f64> =
        motion.joints.iter().map(|jt| jt.parent.and_then(|p| owner[p]).map_or(1.0, |m| factor[m])).collect();
    for (j, f) in scale.iter().enumerate() {
        if motion.joints[j].parent.is_none() || *f == 1.0 {
            continue;
        }
        motion.joints[j].offset *= *f;
        let (start, channels) = (motion.joints[j].channel_start, motion.joints[j].channels.clone());
        for (c, ch) in channels.iter().enumerate() {
            if matches!(ch, Channel::Xposition | Channel::Yposition | Channel::Zposition) {
                for fr in 0..motion.frames {
                    motion.data[fr * motion.channel_count + start + c] *= *f;
                }
            }
        }
    }
    Proportions { sd, factors }
}

/// The template's joints between two sensored segments (the pairs of
/// [`CHILDREN`] but the chest's to the skull, which the neck chain joins) whose
/// BVH path runs through joints that rotate in the take: such a joint (the
/// `LHipJoint` of the Xia et al. style walks, between `Hips` and `LeftUpLeg`,
/// 1-3.5 degrees rms per axis) moves the child's joint centre in the parent
/// segment's frame, so that no fixed centre exists and eq. (6), exact "for an
/// ideal ball joint, rigid sensor mounting and no noise" (method.md, step 1),
/// is not (the clean hips 11-16 mm off). A body's segments are rigid: the path's
/// joints are held at their mean rotation over the take and the child's subtree
/// is translated to the centre they give, every world rotation unchanged
/// (docs/formats.md, "Simulation": rigid segments).
struct RigidLinks {
    links: Vec<Link>,
}

struct Link {
    /// The parent segment's BVH joint.
    parent: usize,
    /// The joints strictly between, top down, with their held rotations.
    path: Vec<(usize, Quat)>,
    /// The child segment's BVH joint.
    child: usize,
    /// The child's joint and every joint below it.
    subtree: Vec<usize>,
}

impl RigidLinks {
    fn new(m: &BvhMotion, bvh: &[usize; 17], shrug: &Shrug) -> RigidLinks {
        let mut links = Vec::new();
        for (k, children) in CHILDREN.iter().enumerate() {
            for &c in children.iter() {
                if (k, c) == (7, 8) {
                    continue; // chest to skull: the neck chain's joints move
                }
                let (parent, child) = (bvh[k], bvh[c]);
                let mut between = Vec::new();
                let mut cur = m.joints[child].parent;
                while let Some(j) = cur.filter(|&j| j != parent) {
                    between.push(j);
                    cur = m.joints[j].parent;
                }
                if cur != Some(parent) {
                    continue; // not below the parent: nothing to hold
                }
                between.reverse();
                let moves = |j: usize| {
                    let q0 = local_rotation(m, 0, j, shrug);
                    (1..m.frames).any(|f| local_rotation(m, f, j, shrug) != q0)
                };
                if m.frames == 0 || !between.iter().any(|&j| moves(j)) {
                    continue;
                }
                // the mean rotation: the normalised sum of the frames'
                // quaternions, signs aligned to frame 0's
                let path = between
                    .iter()
                    .map(|&j| {
                        let q0 = local_rotation(m, 0, j, shrug);
                        let mut sum = Quat::from_xyzw(0.0, 0.0, 0.0, 0.0);
                        for f in 0..m.frames {
                            let q = local_rotation(m, f, j, shrug);
                            sum += if q.dot(q0) < 0.0 { -q } else { q };
                        }
                        (j, sum.normalize())
                    })
                    .collect();
                let mut inside = vec![false; m.joints.len()];
                inside[child] = true;
                for j in child + 1..m.joints.len() {
                    inside[j] = m.joints[j].parent.is_some_and(|p| inside[p]);
                }
                let subtree = (0..m.joints.len()).filter(|&j| inside[j]).collect();
                links.push(Link { parent, path, child, subtree });
            }
        }
        RigidLinks { links }
    }

    /// Moves each link's child subtree to the centre the held path gives, top
    /// down (the parents' links come first in [`CHILDREN`]'s order); returns
    /// per link the child's joint and its rotation relative to the parent
    /// segment's held frame (its proximal joint's rotation).
    fn apply(&self, m: &BvhMotion, f: usize, positions: &mut [Vec3], rotations: &[Quat]) -> Vec<(usize, Quat)> {
        let mut proximal = Vec::with_capacity(self.links.len());
        for l in &self.links {
            let (mut p, mut r) = (positions[l.parent], rotations[l.parent]);
            for &(j, q) in &l.path {
                p += r * m.local_translation(f, j);
                r *= q;
            }
            p += r * m.local_translation(f, l.child);
            let delta = p - positions[l.child];
            for &j in &l.subtree {
                positions[j] += delta;
            }
            proximal.push((l.child, (r.conjugate() * rotations[l.child]).normalize()));
        }
        proximal
    }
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

#[cfg(test)]
mod tests {
    use super::*;

    fn cmu131() -> BvhMotion {
        let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/cmu/131_01.bvh");
        let mut m = BvhMotion::read(&path).expect("bundled CMU clip");
        // a few hundred frames keep the tests quick
        m.frames = 300;
        m.data.truncate(300 * m.channel_count);
        m
    }

    /// The CMU 131 clip with its 17 sensored joints renamed to `naming`'s
    /// first spelling and every other joint prefixed (so that no name of the
    /// CMU skeleton is left to be found).
    fn renamed(m: &BvhMotion, naming: &str) -> BvhMotion {
        let from = &NAMINGS[1];
        let to = NAMINGS.iter().find(|n| n.name == naming).expect("a naming");
        let mut out = m.clone();
        for j in &mut out.joints {
            j.name = match from.joints.iter().position(|a| a[0] == j.name) {
                Some(k) => to.joints[k][0].to_string(),
                None => format!("x_{}", j.name),
            };
        }
        out
    }

    fn opts(model: SoftTissueModel) -> SimulateOptions {
        SimulateOptions { noise: NoiseLevel::Hard, seed: 4, soft_tissue_model: model, ..Default::default() }
    }

    #[test]
    fn every_naming_simulates_the_same_take_and_truth_up_to_the_renaming() {
        let m = cmu131();
        assert_eq!(detect_naming(&m).unwrap().0, "cmu-131");
        let (take, truth) = simulate(&m, &opts(SoftTissueModel::Both)).unwrap();
        for naming in ["daz", "biped", "mixamo", "bandai"] {
            let r = renamed(&m, naming);
            assert!(r.joint_index("LeftHip").is_none() && r.joint_index("Chest2").is_none());
            assert_eq!(detect_naming(&r).unwrap().0, naming);
            let (t2, tr2) = simulate(&r, &opts(SoftTissueModel::Both)).unwrap();
            assert_eq!(t2.sensors, take.sensors);
            let bits = |v: &[Vec3]| v.iter().flat_map(|p| p.to_array().map(f64::to_bits)).collect::<Vec<_>>();
            assert_eq!(bits(&t2.positions), bits(&take.positions), "{naming}");
            let rbits = |v: &[Quat]| v.iter().flat_map(|r| r.to_array().map(f64::to_bits)).collect::<Vec<_>>();
            assert_eq!(rbits(&t2.quats), rbits(&take.quats), "{naming}");
            assert_eq!(tr2.centres, truth.centres, "{naming}");
            assert_eq!(tr2.bone_lengths, truth.bone_lengths, "{naming}");
            assert_eq!(tr2.joints, truth.joints);
            assert_eq!(tr2.glitches, truth.glitches);
            assert_eq!(tr2.soft_tissue_directions, truth.soft_tissue_directions);
            for (label, mount) in &truth.sensors {
                let m2 = &tr2.sensors[label];
                assert_eq!((m2.position, m2.rotation_wxyz), (mount.position, mount.rotation_wxyz));
                // the mount names the renamed joint
                let k = NAMINGS[1].joints.iter().position(|a| a[0] == mount.bvh_joint).unwrap();
                let to = NAMINGS.iter().find(|n| n.name == naming).unwrap();
                assert_eq!(m2.bvh_joint, to.joints[k][0]);
            }
        }
    }

    /// `m` with every joint renamed by `f`.
    fn respelled(m: &BvhMotion, f: impl Fn(&str) -> String) -> BvhMotion {
        let mut out = m.clone();
        out.joints.iter_mut().for_each(|j| j.name = f(&j.name));
        out
    }

    #[test]
    fn loose_names_ignore_case_separators_namespaces_and_numbers() {
        for (a, b) in [
            ("mixamorig:LeftUpLeg", "mixamorig1:leftupleg"),
            ("mixamorig:LeftUpLeg", "mixamorig_LeftUpLeg"),
            ("mixamorig:LeftUpLeg", "mixamorig12:Left_Up_Leg"),
            ("Bip01 L Thigh", "Bip001 L Thigh"),
            ("Bip01 L Thigh", "Bip01_L_Thigh"),
            ("Bip01", "Bip001"),
            ("UpperLeg_L", "upperleg-l"),
            ("Hips", "Character1:hips"),
            ("lThigh", "LTHIGH"),
        ] {
            assert_eq!(loose_name(a), loose_name(b), "{a} ~ {b}");
        }
        for (a, b) in [
            ("mixamorig:Hips", "Hips"),
            ("Bip01 L Thigh", "lThigh"),
            ("LeftArm", "LeftForeArm"),
            ("Bip01 Pelvis", "Bip01"),
        ] {
            assert_ne!(loose_name(a), loose_name(b), "{a} !~ {b}");
        }
        assert_eq!(shared_prefix(["Character1_Hips", "Character1_LeftUpLeg"].into_iter()), "Character1_".len());
        assert_eq!(shared_prefix(["Bip01", "Bip01 Pelvis", "Bip01 L Thigh"].into_iter()), 0);
        assert_eq!(shared_prefix(["a_b", "a_"].into_iter()), 0);
        assert_eq!(shared_prefix(["Hips"].into_iter()), 0);
        assert_eq!(shared_prefix(["über_a", "übel_b"].into_iter()), 0);
    }

    #[test]
    fn a_naming_spelled_another_way_is_found_and_simulates_the_same_take() {
        let m = cmu131();
        let bits = |t: &Take| t.positions.iter().flat_map(|p| p.to_array().map(f64::to_bits)).collect::<Vec<_>>();
        type Respell = fn(&str) -> String;
        let cases: [(&str, Respell); 5] = [
            ("mixamo", |n| n.replace("mixamorig:", "mixamorig1:")),
            ("mixamo", |n| n.replace("mixamorig:", "mixamorig_")),
            ("biped", |n| n.replace("Bip01", "Bip001").replace(' ', "_")),
            ("bandai", |n| n.to_lowercase()),
            ("daz", |n| format!("Character1_{n}")),
        ];
        for (naming, f) in cases {
            let plain = renamed(&m, naming);
            let other = respelled(&plain, f);
            assert!(NAMINGS
                .iter()
                .all(|n| n.joints.iter().any(|alts| alts.iter().all(|a| other.joint_index(a).is_none()))));
            assert_eq!(detect_naming(&other).unwrap(), detect_naming(&plain).unwrap(), "{naming}");
            // the summary's words: the exact names say nothing, another
            // spelling names its first differing joint
            assert_eq!(detect_naming_spelled(&plain).unwrap().2, None, "{naming}");
            let how = detect_naming_spelled(&other).unwrap().2.expect("another spelling");
            let (bvh, own) = how.rsplit(": ").next().unwrap().split_once(" for ").unwrap();
            assert!(plain.joint_index(own).is_some() && bvh == f(own) && bvh != own, "{naming}: {how}");
            assert_eq!(how.starts_with("after the prefix Character1_"), naming == "daz", "{how}");
            let opts = opts(SoftTissueModel::Proximal);
            let ((t1, tr1), (t2, tr2)) = (simulate(&plain, &opts).unwrap(), simulate(&other, &opts).unwrap());
            assert_eq!(bits(&t1), bits(&t2), "{naming}");
            assert_eq!(tr1.centres, tr2.centres, "{naming}");
        }
        // the exact names first: a CMU skeleton in MotionBuilder's prefix is
        // CMU, not another naming found on the way
        let mb = respelled(&renamed(&m, "cmu"), |n| format!("Character1_{n}"));
        assert_eq!(detect_naming(&mb).unwrap().0, "cmu");
    }

    #[test]
    fn an_unknown_skeleton_names_the_closest_naming_and_its_missing_joints() {
        let mut m = renamed(&cmu131(), "mixamo");
        let k = m.joint_index("mixamorig:LeftForeArm").unwrap();
        m.joints[k].name = "mixamorig:LeftElbow".into();
        let e = simulate(&m, &SimulateOptions::default()).unwrap_err().to_string();
        assert!(e.contains("unknown BVH skeleton"), "{e}");
        assert!(e.contains("closest: mixamo (16 of 17 joints), missing mixamorig:LeftForeArm"), "{e}");
    }

    #[test]
    fn the_real_daz_excerpt_is_read_as_daz() {
        let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/daz/60_10_excerpt.bvh");
        let m = BvhMotion::read(&path).unwrap();
        assert_eq!(detect_naming(&m).unwrap().0, "daz");
        let o = SimulateOptions { noise: NoiseLevel::Clean, bvh_scale: 1.0, ..Default::default() };
        let (take, truth) = simulate(&m, &o).unwrap();
        assert_eq!(take.frames, m.frames);
        // the truth's knee is the BVH's lShin joint, in metres
        let (mut wp, mut wr) = (Vec::new(), Vec::new());
        m.forward_kinematics(7, &mut wp, &mut wr);
        let knee = truth.centre(7, truth.joint_index("l_knee").unwrap());
        assert!((knee - wp[m.joint_index("lShin").unwrap()]).length() < 1e-6);
        assert_eq!(truth.sensors["l_forearm"].bvh_joint, "lForeArm");
        // a Daz forearm is 18-19 cm
        assert!((0.17..0.2).contains(&truth.bone_lengths["l_forearm"]), "{:?}", truth.bone_lengths);
    }

    /// A hand sensor sits 20-50 % along the hand's bone: on a Daz hand that
    /// bone runs to the mean of its five fingers' joints (its first child is
    /// the thumb, beside the wrist), on a CMU hand along its first child's
    /// chain (its two children have zero offsets).
    #[test]
    fn a_hand_sensor_sits_along_the_hand_towards_its_fingers() {
        let path = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data/daz/60_10_excerpt.bvh");
        let daz = BvhMotion::read(&path).unwrap();
        for (m, hand, scale) in [(&daz, "lHand", 1.0), (&daz, "rHand", 1.0), (&cmu131(), "LeftWrist", 0.056444)] {
            let h = m.joint_index(hand).unwrap();
            let kids: Vec<usize> = (0..m.joints.len()).filter(|&c| m.joints[c].parent == Some(h)).collect();
            let mean = kids.iter().map(|&c| m.joints[c].offset).sum::<Vec3>() / kids.len() as f64;
            let bone = if mean.length() * scale > 0.01 {
                assert_eq!(kids.len(), 5, "{hand}");
                mean
            } else {
                axis_of(m, kids[0], scale).unwrap()
            };
            let label = if hand.starts_with('l') || hand.starts_with("Left") { "l_hand" } else { "r_hand" };
            for seed in 1..6 {
                let o = SimulateOptions { noise: NoiseLevel::Clean, bvh_scale: scale, seed, ..Default::default() };
                let (_, truth) = simulate(m, &o).unwrap();
                let along = Vec3::from(truth.sensors[label].position).dot(bone.normalize()) / (bone.length() * scale);
                assert!((0.2..=0.5).contains(&along), "{hand}, seed {seed}: {along:.2} of the hand's bone");
            }
        }
    }

    /// The `wobble` model is the contract's take plus a wobbling mass: the
    /// same rotations and truth, positions moved by at most the bound (10
    /// mm at realistic noise), most on the fleshy segments; a damped
    /// oscillator that a step of acceleration drives rings at its frequency
    /// and settles at `-g a / w^2`.
    #[test]
    fn the_wobbling_mass_moves_the_fleshy_segments_sensors_within_its_bound() {
        let m = cmu131();
        let o = |model| SimulateOptions {
            noise: NoiseLevel::Realistic,
            seed: 2,
            soft_tissue_model: model,
            ..Default::default()
        };
        let ((a, ta), (b, tb)) =
            (simulate(&m, &o(SoftTissueModel::Proximal)).unwrap(), simulate(&m, &o(SoftTissueModel::Wobble)).unwrap());
        assert_eq!(ta.centres, tb.centres);
        let q = |t: &Take| t.quats.iter().map(|q| q.to_array().map(f64::to_bits)).collect::<Vec<_>>();
        assert_eq!(q(&a), q(&b));
        for (i, name) in a.sensors.iter().enumerate() {
            let d: Vec<f64> = (0..a.frames)
                .map(|f| (b.positions[f * a.n_sensors() + i] - a.positions[f * a.n_sensors() + i]).length())
                .filter(|d| d.is_finite())
                .collect();
            let rms = (d.iter().map(|x| x * x).sum::<f64>() / d.len() as f64).sqrt();
            let max = d.iter().cloned().fold(0.0, f64::max);
            eprintln!("{name}: wobble {:.1} mm rms, at most {:.1} mm", rms * 1e3, max * 1e3);
            assert!(max <= 0.010 + 1e-12, "{name}: {max}");
            if ["l_thigh", "r_thigh", "l_calf", "r_calf", "l_upperarm", "r_upperarm"].contains(&name.as_str()) {
                assert!((0.0008..0.004).contains(&rms), "{name}: {rms}");
            }
            if ["l_foot", "r_foot", "skull"].contains(&name.as_str()) {
                assert!(rms < 0.001, "{name}: {rms}");
            }
        }
        // a step of 10 m/s^2 from rest: the mass settles at -a / w^2 (12 Hz:
        // 1.76 mm), overshooting first (lightly damped)
        let fps = 120.0;
        let path: Vec<Vec3> = (0..240).map(|f| Vec3::X * (0.5 * 10.0 * (f as f64 / fps).powi(2))).collect();
        let x = wobble(&path, fps, (12.0, 0.3), 1.0);
        let settle = -10.0 / (2.0 * std::f64::consts::PI * 12.0f64).powi(2);
        let last = x[230].x;
        assert!((last - settle).abs() < 0.02 * settle.abs(), "{last} vs {settle}");
        let peak = x[1..60].iter().map(|v| v.x).fold(0.0, f64::min);
        assert!(peak < 1.2 * settle, "overshoot {peak} vs {settle}");
        assert!(wobble(&vec![Vec3::ONE; 50], fps, (12.0, 0.3), 1.0).iter().all(|v| *v == Vec3::ZERO));
    }

    /// Only the soft tissue: the artefact alone, seen in each sensor's joint frame.
    fn sta_only(model: SoftTissueModel, m: &BvhMotion, twist: bool) -> (Take, Truth) {
        let mut p = NoiseLevel::Realistic.parameters();
        (p.white_mm, p.white_deg, p.drift_mm) = (0.0, 0.0, 0.0);
        if !twist {
            p.soft_tissue_twist_deg = 0.0;
        }
        let o = SimulateOptions {
            noise: NoiseLevel::Realistic,
            parameters: Some(p),
            seed: 9,
            soft_tissue_model: model,
            ..Default::default()
        };
        simulate(m, &o).unwrap()
    }

    /// Per frame: the sensor's offset from its mounting in its joint's frame (m),
    /// the sine of its proximal joint's angle and the mean sine of its distal joints'.
    fn offsets(m: &BvhMotion, take: &Take, truth: &Truth, seg: &str) -> Vec<(Vec3, f64, f64)> {
        let (_, bvh) = detect_naming(m).unwrap();
        let k = MAP.iter().position(|e| e.0 == seg).unwrap();
        let i = take.sensors.iter().position(|s| s == seg).unwrap();
        let mount = &truth.sensors[seg];
        let (mut wp, mut wr) = (Vec::new(), Vec::new());
        (0..take.frames)
            .map(|f| {
                m.forward_kinematics(f, &mut wp, &mut wr);
                let j = bvh[k];
                let local = wr[j].conjugate() * (take.position(f, i) - wp[j] * truth.bvh_scale);
                let sp = crate::maths::angle(m.local_rotation(f, j)).sin();
                let sd =
                    CHILDREN[k].iter().map(|&c| crate::maths::angle(wr[j].conjugate() * wr[bvh[c]]).sin()).sum::<f64>()
                        / CHILDREN[k].len().max(1) as f64;
                (local - Vec3::from(mount.position), sp, sd)
            })
            .collect()
    }

    #[test]
    fn the_distal_model_follows_the_distal_joint_and_is_zero_when_it_is_still() {
        let m = cmu131();
        let (take, truth) = sta_only(SoftTissueModel::Distal, &m, false);
        let d = Vec3::from(truth.sensors["l_thigh"].soft_tissue_direction);
        let mut largest: f64 = 0.0;
        for (o, _, sd) in offsets(&m, &take, &truth, "l_thigh") {
            // 10 mm times the sine of the knee's angle, along the sensor's direction
            assert!((o - d * (0.01 * sd)).length() < 1e-9, "{o} vs {sd}");
            largest = largest.max(o.length());
        }
        assert!(largest > 0.005, "the knee bends in a walk: {largest}");
        // the knee held still: no artefact on the thigh, though the hip moves
        let mut still = m.clone();
        let knee = still.joint_index("LeftKnee").unwrap();
        let (s0, n) = (still.joints[knee].channel_start, still.joints[knee].channels.len());
        for f in 0..still.frames {
            still.data[f * still.channel_count + s0..][..n].fill(0.0);
        }
        let (take, truth) = sta_only(SoftTissueModel::Distal, &still, false);
        for (o, sp, _) in offsets(&still, &take, &truth, "l_thigh") {
            assert!(o.length() < 1e-9 && sp.is_finite());
        }
        // the contract's model moves the same thigh with the hip
        let (take, truth) = sta_only(SoftTissueModel::Proximal, &still, false);
        let prox = offsets(&still, &take, &truth, "l_thigh");
        assert!(prox.iter().map(|x| x.0.length()).fold(0.0, f64::max) > 0.005);
        // an end segment has no distal joint: the hand stays put
        let (take, truth) = sta_only(SoftTissueModel::Distal, &m, true);
        assert!(offsets(&m, &take, &truth, "l_hand").iter().all(|x| x.0.length() < 1e-9));
    }

    #[test]
    fn the_both_model_is_its_nonlinear_sum_of_both_joints() {
        let m = cmu131();
        let (take, truth) = sta_only(SoftTissueModel::Both, &m, false);
        for seg in ["l_calf", "r_upperarm", "chest"] {
            let d0 = Vec3::from(truth.sensors[seg].soft_tissue_direction);
            let [d1, d2, d3] = truth.soft_tissue_directions[seg].map(Vec3::from);
            let mut cross: f64 = 0.0;
            for (o, sp, sd) in offsets(&m, &take, &truth, seg) {
                let want = (d0 * (0.5 * sp) + d1 * (0.5 * sd) + d2 * (0.5 * sp * sd) + d3 * (0.5 * sp * sp)) * 0.01;
                assert!((o - want).length() < 1e-9, "{seg}: {o} vs {want}");
                cross = cross.max(sp * sd);
            }
            // in a walk the spine hardly bends: the limbs carry the check
            assert!(seg == "chest" || cross > 0.05, "{seg}: both joints move together somewhere ({cross})");
        }
    }

    #[test]
    fn the_literature_model_moves_the_thigh_most() {
        let m = cmu131();
        let (take, truth) = sta_only(SoftTissueModel::Literature, &m, false);
        let peak = |seg: &str| offsets(&m, &take, &truth, seg).iter().map(|x| x.0.length()).fold(0.0, f64::max);
        let thigh = peak("l_thigh").max(peak("r_thigh"));
        assert!((0.01..=0.03).contains(&thigh), "thigh up to 2-3 cm: {thigh}");
        for seg in ["l_calf", "r_calf", "l_forearm", "l_hand", "r_foot", "chest", "skull"] {
            assert!(peak(seg) < thigh, "{seg} {} vs thigh {thigh}", peak(seg));
        }
        let d0 = Vec3::from(truth.sensors["l_thigh"].soft_tissue_direction);
        let d1 = Vec3::from(truth.soft_tissue_directions["l_thigh"][0]);
        for (o, sp, sd) in offsets(&m, &take, &truth, "l_thigh") {
            assert!((o - (d0 * sp + d1 * sd) * (0.7 * 20.0 / 10.0 * 0.01)).length() < 1e-9);
        }
    }

    /// The clip with its zero-length hip joints (`LHipJoint`, `RHipJoint`,
    /// between `Hips` and the thighs) turning a few degrees, as the Xia et al.
    /// style walks retargeted to the CMU skeleton do.
    fn with_turning_hip_joints(m: &BvhMotion) -> BvhMotion {
        let mut out = m.clone();
        for (name, side) in [("LHipJoint", 1.0), ("RHipJoint", -1.0)] {
            let j = out.joint_index(name).unwrap();
            let s0 = out.joints[j].channel_start;
            assert_eq!(out.joints[j].channels.len(), 3);
            for f in 0..out.frames {
                let t = f as f64;
                let zyx =
                    [side * (-10.0 + 3.0 * (t / 17.0).sin()), 2.0 * (t / 11.0).cos(), 3.0 * (t / 7.0 + 1.0).sin()];
                out.data[f * out.channel_count + s0..][..3].copy_from_slice(&zyx);
            }
        }
        out
    }

    #[test]
    fn a_segment_is_rigid_though_the_bvh_turns_a_joint_inside_it() {
        let m = with_turning_hip_joints(&cmu131());
        let o = SimulateOptions { noise: NoiseLevel::Clean, ..Default::default() };
        let (take, truth) = simulate(&m, &o).unwrap();
        let (pelvis, thigh) = (0, take.sensors.iter().position(|s| s == "l_thigh").unwrap());
        let hip = truth.joint_index("l_hip").unwrap();
        // the hip centre is fixed in the pelvis sensor's frame (the BVH moves it 5-10 mm)
        let local = |f: usize| take.rotation(f, pelvis).transpose() * (truth.centre(f, hip) - take.position(f, pelvis));
        let spread = (0..take.frames).map(|f| (local(f) - local(0)).length()).fold(0.0, f64::max);
        assert!(spread < 1e-6, "hip centre moves {:.3} mm in the pelvis frame", spread * 1e3);
        // every segment keeps the BVH's world rotation, and the thigh sensor
        // its mounting about the (held) hip centre
        let (mut wp, mut wr) = (Vec::new(), Vec::new());
        let (uleg, knee) = (m.joint_index("LeftHip").unwrap(), truth.joint_index("l_knee").unwrap());
        let mount = &truth.sensors["l_thigh"];
        let (mp, mr) = (
            Vec3::from(mount.position),
            Quat::from_xyzw(
                mount.rotation_wxyz[1],
                mount.rotation_wxyz[2],
                mount.rotation_wxyz[3],
                mount.rotation_wxyz[0],
            ),
        );
        let mut moved: f64 = 0.0;
        for f in 0..take.frames {
            m.forward_kinematics(f, &mut wp, &mut wr);
            let r = Mat3::from_quat((wr[uleg] * mr).normalize());
            assert!((take.rotation(f, thigh) - r).abs().to_cols_array().iter().all(|&x| x < 1e-12), "frame {f}");
            let p = truth.centre(f, hip) + wr[uleg] * mp;
            assert!((take.position(f, thigh) - p).length() < 1e-6, "frame {f}");
            // the knee keeps its place on the thigh
            let k = truth.centre(f, knee) - truth.centre(f, hip);
            assert!(
                (k - wr[uleg] * m.joints[m.joint_index("LeftKnee").unwrap()].offset * truth.bvh_scale).length() < 1e-6
            );
            moved = moved.max((truth.centre(f, hip) - wp[uleg] * truth.bvh_scale).length());
        }
        // the legs moved by the joint's turn about its mean, a few mm
        assert!((0.002..0.02).contains(&moved), "{moved}");
        // a clip whose hip joints hold still is simulated as it always was
        let plain = cmu131();
        let (_, bvh) = detect_naming(&plain).unwrap();
        let none = Shrug { joints: Vec::new(), frame_time: plain.frame_time };
        assert!(RigidLinks::new(&plain, &bvh, &none).links.is_empty());
        assert_eq!(RigidLinks::new(&m, &bvh, &none).links.len(), 2);
    }

    #[test]
    fn the_proximal_model_writes_the_truth_file_it_always_did() {
        let (_, truth) = simulate(&cmu131(), &opts(SoftTissueModel::Proximal)).unwrap();
        let text = serde_json::to_string(&truth).unwrap();
        assert!(!text.contains("soft_tissue_model") && !text.contains("soft_tissue_directions"));
        let (_, truth) = simulate(&cmu131(), &opts(SoftTissueModel::Literature)).unwrap();
        let text = serde_json::to_string(&truth).unwrap();
        assert!(text.contains("\"soft_tissue_model\":\"literature\""));
        let back: Truth = serde_json::from_str(&text).unwrap();
        assert_eq!(back.soft_tissue_model, SoftTissueModel::Literature);
    }

    #[test]
    fn another_body_scales_each_bone_by_its_segments_factor_on_the_same_motion() {
        let base = SimulateOptions { noise: NoiseLevel::Realistic, seed: 5, ..Default::default() };
        let (take0, truth0) = simulate(&cmu131(), &base).unwrap();
        let varied = SimulateOptions { proportions_sd: 0.05, ..base.clone() };
        let (take, truth) = simulate(&cmu131(), &varied).unwrap();
        let p = truth.proportions.as_ref().expect("the factors are in the truth");
        assert_eq!(p.factors.len(), 17);
        // every bone the truth measures is its recorded length times its
        // segment's factor (the thigh owns the knee's offset, ...)
        for (bone, len) in &truth.bone_lengths {
            let f = p.factors[bone];
            assert!(
                (len - truth0.bone_lengths[bone] * f).abs() < 1e-6,
                "{bone}: {len} vs {} x {f}",
                truth0.bone_lengths[bone]
            );
        }
        // a pair's two sides share most of their factor; the body is not the recorded one
        let ratio = |a: &str, b: &str| p.factors[a] / p.factors[b];
        assert!((ratio("l_thigh", "r_thigh").ln()).abs() < 4.0 * SIDE_SPREAD * 0.05);
        assert!(p.factors.values().any(|f| (f - 1.0).abs() > 0.01), "{:?}", p.factors);
        // the same joint angles: every sensor turns as on the recorded body
        // (the mounting's and the noise's draws are the recorded body's), up
        // to the take's rounding of its quaternions (7 decimals)
        assert_eq!(take.quats.len(), take0.quats.len());
        let worst =
            take.quats.iter().zip(&take0.quats).map(|(a, b)| (a.dot(*b).abs().min(1.0)).acos()).fold(0.0, f64::max);
        assert!(worst < 1e-6, "{worst} rad");
        assert_ne!(take.positions, take0.positions);
        // the same seed, the same body; the recorded body's truth names no proportions
        let (take_again, truth_again) = simulate(&cmu131(), &varied).unwrap();
        assert_eq!((take_again.positions, truth_again.proportions), (take.positions, truth.proportions.clone()));
        let text = serde_json::to_string(&truth0).unwrap();
        assert!(!text.contains("proportions"));
        let back: Truth = serde_json::from_str(&serde_json::to_string(&truth).unwrap()).unwrap();
        assert_eq!(back.proportions, truth.proportions);
        // out of range: refused, naming the option
        for bad in [-0.1, f64::NAN, MAX_PROPORTIONS_SD * 1.5] {
            let e = simulate(&cmu131(), &SimulateOptions { proportions_sd: bad, ..base.clone() }).unwrap_err();
            assert!(e.to_string().contains("proportions⟩"), "{e}");
        }
    }

    #[test]
    fn a_take_without_noise_terms_differs_from_the_full_take_by_those_terms_alone() {
        let hard = SimulateOptions { noise: NoiseLevel::Hard, seed: 6, ..Default::default() };
        let (full, truth_full) = simulate(&cmu131(), &hard).unwrap();
        assert!(full.missing_per_sensor().iter().sum::<usize>() > 0 && !truth_full.glitches.is_empty());
        // every term left out: the clean take, bit for bit (the same mounting and draws)
        let all =
            vec![NoiseTerm::White, NoiseTerm::Drift, NoiseTerm::SoftTissue, NoiseTerm::Missing, NoiseTerm::Glitches];
        let (none, truth_none) =
            simulate(&cmu131(), &SimulateOptions { without: all.clone(), ..hard.clone() }).unwrap();
        let (clean, _) = simulate(&cmu131(), &SimulateOptions { noise: NoiseLevel::Clean, ..hard.clone() }).unwrap();
        assert_eq!((&none.positions, &none.quats), (&clean.positions, &clean.quats));
        assert_eq!(
            truth_none.parameters,
            NoiseParameters { glitch_cm: (5.0, 20.0), drift_seconds: 3.0, ..Default::default() }
        );
        assert_eq!(truth_none.without, all);
        // without the drift alone: the rotations are the full take's (the drift
        // moves positions only), the positions move by a slow offset of about
        // the level's size, the same samples are missing and glitched
        let (nodrift, truth_nd) =
            simulate(&cmu131(), &SimulateOptions { without: vec![NoiseTerm::Drift], ..hard.clone() }).unwrap();
        // (bit for bit: a missing sample is NaN in both)
        let bits = |t: &Take| t.quats.iter().flat_map(|q| q.to_array().map(f64::to_bits)).collect::<Vec<u64>>();
        assert_eq!(bits(&nodrift), bits(&full));
        assert_eq!(
            (truth_nd.glitches.clone(), truth_nd.missing_samples),
            (truth_full.glitches.clone(), truth_full.missing_samples)
        );
        let glitched: std::collections::BTreeSet<(usize, usize)> =
            truth_full.glitches.iter().map(|(f, l)| (*f, full.sensor_index(l).unwrap())).collect();
        let mut d = Vec::new();
        for f in 0..full.frames {
            for i in 0..full.n_sensors() {
                if full.is_valid(f, i) && !glitched.contains(&(f, i)) {
                    d.push((full.position(f, i) - nodrift.position(f, i)).length());
                }
            }
        }
        let rms = (d.iter().map(|x| x * x).sum::<f64>() / d.len() as f64).sqrt();
        assert!((3e-3..10e-3).contains(&rms), "drift rms {rms} m (the level: 6 mm)");
        // the terms are named in the truth; a take with none left out names none
        let text = serde_json::to_string(&truth_nd).unwrap();
        assert!(text.contains(r#""without":["drift"]"#), "{text:.200}");
        assert!(!serde_json::to_string(&truth_full).unwrap().contains("without"));
        assert_eq!("soft-tissue".parse::<NoiseTerm>().unwrap(), NoiseTerm::SoftTissue);
        let e = "jitter".parse::<NoiseTerm>().unwrap_err().to_string();
        assert!(e.contains("without") && e.contains("soft-tissue"), "{e}");
    }
}
