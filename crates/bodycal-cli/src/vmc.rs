//! The VMC protocol (OSC 1.0 over UDP, the convention of VR full-body
//! tracking tools) in and out: docs/formats.md "Live: VMC".
//!
//! In: `/VMC/Ext/Tra/Pos`, `/VMC/Ext/Hmd/Pos`, `/VMC/Ext/Con/Pos` (serial,
//! position, quaternion x y z w) in Unity's left-handed axes (+y up), one
//! frame per OSC bundle. Out: a bundle per frame of `/VMC/Ext/Root/Pos`,
//! `/VMC/Ext/Bone/Pos` for the Unity humanoid bones, `/VMC/Ext/OK` and
//! `/VMC/Ext/T`.
//!
//! NOTE: Unity's axes are a mirror image of a right-handed frame. A take's
//! world comes in mirrored in z (`(x, y, z) -> (x, y, -z)`, the mirror a
//! VMC sender applies to a right-handed tracking space), and goes out the
//! same way. A bone's local rotation is relative to the rest T-pose, whose
//! canonical axes are +x the subject's left, +y up, +z forward; a Unity
//! humanoid's are +x its right, so local rotations are mirrored in x. The
//! Hips, which carry the world rotation, get both: `M_z G M_x`.

use bodycal_core::maths::{Pose, Quat, Vec3};
use bodycal_core::subject::Subject;
use rosc::{OscBundle, OscMessage, OscPacket, OscTime, OscType};

/// Unity humanoid bone -> H-Anim segment of the default template. A
/// segment between two of them (t10 below the upper chest, c4 below the
/// head) is folded into the bone above it.
pub const BONES: [(&str, &str); 20] = [
    ("Hips", "pelvis"),
    ("Spine", "l5"),
    ("Chest", "l1"),
    ("UpperChest", "chest"),
    ("Neck", "c7"),
    ("Head", "skull"),
    ("LeftShoulder", "l_clavicle"),
    ("LeftUpperArm", "l_upperarm"),
    ("LeftLowerArm", "l_forearm"),
    ("LeftHand", "l_hand"),
    ("RightShoulder", "r_clavicle"),
    ("RightUpperArm", "r_upperarm"),
    ("RightLowerArm", "r_forearm"),
    ("RightHand", "r_hand"),
    ("LeftUpperLeg", "l_thigh"),
    ("LeftLowerLeg", "l_calf"),
    ("LeftFoot", "l_foot"),
    ("RightUpperLeg", "r_thigh"),
    ("RightLowerLeg", "r_calf"),
    ("RightFoot", "r_foot"),
];

/// A right-handed world vector in Unity's axes (and back: a mirror).
pub fn world_to_unity(v: Vec3) -> Vec3 {
    Vec3::new(v.x, v.y, -v.z)
}

/// A rotation of the right-handed world in Unity's axes (`M_z R M_z`; the
/// same both ways).
pub fn world_rotation_to_unity(q: Quat) -> Quat {
    Quat::from_xyzw(-q.x, -q.y, q.z, q.w)
}

/// A rest-relative local rotation in a Unity humanoid's axes (`M_x L M_x`).
pub fn local_to_unity(q: Quat) -> Quat {
    Quat::from_xyzw(q.x, -q.y, -q.z, q.w)
}

/// One sample of a received frame.
pub struct Sample {
    pub serial: String,
    pub position: Vec3,
    /// `(w, x, y, z)`, right-handed.
    pub wxyz: [f64; 4],
}

/// A decoded bundle.
pub struct Frame {
    /// The bundle's time tag (`None`: "immediately") as a 64-bit NTP time.
    pub timetag: Option<u64>,
    /// `/VMC/Ext/T`, seconds.
    pub time: Option<f64>,
    pub samples: Vec<Sample>,
}

/// What a packet held.
pub enum Decoded {
    Frame(Frame),
    /// Not an OSC packet, or truncated.
    Malformed,
    /// A tracker message outside a bundle (no frame to put it in).
    Unbundled,
}

fn ntp(t: OscTime) -> Option<u64> {
    let v = ((t.seconds as u64) << 32) | t.fractional as u64;
    (v != 1).then_some(v)
}

/// Decodes one UDP datagram.
pub fn decode(bytes: &[u8]) -> Decoded {
    let packet = match rosc::decoder::decode_udp(bytes) {
        Ok(([], p)) => p,
        _ => return Decoded::Malformed,
    };
    match packet {
        OscPacket::Bundle(b) => {
            let mut frame = Frame { timetag: ntp(b.timetag), time: None, samples: Vec::new() };
            if collect(&b.content, &mut frame).is_err() {
                return Decoded::Malformed;
            }
            Decoded::Frame(frame)
        }
        OscPacket::Message(m) if is_tracker(&m.addr) => Decoded::Unbundled,
        // other messages (blendshapes, settings) carry no sensor pose
        OscPacket::Message(_) => Decoded::Frame(Frame { timetag: None, time: None, samples: Vec::new() }),
    }
}

fn is_tracker(addr: &str) -> bool {
    matches!(addr, "/VMC/Ext/Tra/Pos" | "/VMC/Ext/Hmd/Pos" | "/VMC/Ext/Con/Pos")
}

/// The tracker samples and the time of a bundle's content (nested bundles
/// flattened); Err for a tracker message of the wrong shape.
fn collect(content: &[OscPacket], frame: &mut Frame) -> Result<(), ()> {
    for p in content {
        match p {
            OscPacket::Bundle(b) => collect(&b.content, frame)?,
            OscPacket::Message(m) if is_tracker(&m.addr) => frame.samples.push(sample(m).ok_or(())?),
            OscPacket::Message(m) if m.addr == "/VMC/Ext/T" => frame.time = m.args.first().and_then(number),
            OscPacket::Message(_) => {}
        }
    }
    Ok(())
}

fn number(a: &OscType) -> Option<f64> {
    match a {
        OscType::Float(x) => Some(*x as f64),
        OscType::Double(x) => Some(*x),
        _ => None,
    }
}

/// serial, px, py, pz, qx, qy, qz, qw (Unity axes) -> a right-handed sample.
fn sample(m: &OscMessage) -> Option<Sample> {
    let serial = match m.args.first()? {
        OscType::String(s) => s.clone(),
        _ => return None,
    };
    let v: Vec<f64> = m.args.get(1..8)?.iter().map(number).collect::<Option<_>>()?;
    let p = world_to_unity(Vec3::new(v[0], v[1], v[2]));
    let q = world_rotation_to_unity(Quat::from_xyzw(v[3], v[4], v[5], v[6]));
    Some(Sample { serial, position: p, wxyz: [q.w, q.x, q.y, q.z] })
}

/// The bones a subject's template can drive: (Unity name, segment, the
/// segment of the nearest driven ancestor), and each bone's rest offset
/// from that ancestor in Unity's axes.
pub struct Rig {
    bones: Vec<(&'static str, usize, Option<usize>, Vec3)>,
    rest_inv: Vec<Quat>,
    proximal: Vec<Vec3>,
    /// Rotates the subject's up axis onto +y (world side).
    up: Quat,
}

impl Rig {
    pub fn new(subject: &Subject) -> Rig {
        let t = &subject.template;
        let driven: Vec<Option<&'static str>> =
            t.segments.iter().map(|s| BONES.iter().find(|(_, seg)| *seg == s.name).map(|(b, _)| *b)).collect();
        // rest joint positions (canonical axes): the rest offsets summed from the root
        let offsets = bodycal_core::export::bvh::rest_offsets(subject);
        let mut at = vec![Vec3::ZERO; t.segments.len()];
        for s in 0..t.segments.len() {
            at[s] = t.segments[s].parent.map_or(Vec3::ZERO, |p| at[p]) + offsets[s];
        }
        let mut bones = Vec::new();
        for (s, name) in driven.iter().enumerate() {
            let Some(name) = name else { continue };
            let mut p = t.segments[s].parent;
            while let Some(q) = p.filter(|&q| driven[q].is_none()) {
                p = t.segments[q].parent;
            }
            let offset = p.map_or(Vec3::ZERO, |p| at[s] - at[p]);
            bones.push((*name, s, p, Vec3::new(-offset.x, offset.y, offset.z)));
        }
        let rest_inv = subject.segments.iter().map(|s| s.rest.conjugate()).collect();
        let proximal = subject.segments.iter().map(|s| s.proximal).collect();
        Rig { bones, rest_inv, proximal, up: bodycal_core::maths::swing(subject.up, Vec3::Y) }
    }

    /// The bundle of one joined frame (segment poses) at `time` seconds.
    pub fn bundle(&self, joined: &[Pose], time: f64) -> Vec<u8> {
        let g = |s: usize| (joined[s].r * self.rest_inv[s]).normalize();
        let msg = |addr: &str, args: Vec<OscType>| OscPacket::Message(OscMessage { addr: addr.into(), args });
        let pose_args = |name: &str, p: Vec3, q: Quat| {
            vec![
                OscType::String(name.into()),
                OscType::Float(p.x as f32),
                OscType::Float(p.y as f32),
                OscType::Float(p.z as f32),
                OscType::Float(q.x as f32),
                OscType::Float(q.y as f32),
                OscType::Float(q.z as f32),
                OscType::Float(q.w as f32),
            ]
        };
        // the avatar's root stays at the origin: the Hips carry the world pose
        let mut content = vec![msg("/VMC/Ext/Root/Pos", pose_args("root", Vec3::ZERO, Quat::IDENTITY))];
        for &(name, s, parent, offset) in &self.bones {
            let (p, q) = match parent {
                None => {
                    // the root point: the BVH's position channels
                    let world = self.up * joined[s].apply(self.proximal[s]);
                    // M_z (U G) M_x = R_y(180) · M_x (U G) M_x
                    let q = Quat::from_xyzw(0.0, 1.0, 0.0, 0.0) * local_to_unity((self.up * g(s)).normalize());
                    (world_to_unity(world), q)
                }
                Some(p) => (offset, local_to_unity((g(p).conjugate() * g(s)).normalize())),
            };
            content.push(msg("/VMC/Ext/Bone/Pos", pose_args(name, p, q)));
        }
        content.push(msg("/VMC/Ext/OK", vec![OscType::Int(1)]));
        content.push(msg("/VMC/Ext/T", vec![OscType::Float(time as f32)]));
        let packet = OscPacket::Bundle(OscBundle { timetag: OscTime { seconds: 0, fractional: 1 }, content });
        rosc::encoder::encode(&packet).expect("a bundle of messages encodes")
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use bodycal_core::maths::{quat_from_rotvec, Mat3};

    /// The quaternion mirrors are the mirror matrices' `M R M`.
    #[test]
    fn the_axis_changes_are_the_mirrors() {
        let q = quat_from_rotvec(Vec3::new(0.3, -1.1, 0.7));
        let r = Mat3::from_quat(q);
        let (mz, mx) = (Mat3::from_diagonal(Vec3::new(1.0, 1.0, -1.0)), Mat3::from_diagonal(Vec3::new(-1.0, 1.0, 1.0)));
        let close = |a: Mat3, b: Mat3| (a - b).to_cols_array().iter().all(|x| x.abs() < 1e-12);
        assert!(close(Mat3::from_quat(world_rotation_to_unity(q)), mz * r * mz));
        assert!(close(Mat3::from_quat(local_to_unity(q)), mx * r * mx));
        // the Hips: M_z G M_x
        let hips = Quat::from_xyzw(0.0, 1.0, 0.0, 0.0) * local_to_unity(q);
        assert!(close(Mat3::from_quat(hips), mz * r * mx));
        let v = Vec3::new(0.1, 0.2, 0.3);
        assert_eq!(world_to_unity(world_to_unity(v)), v);
    }

    #[test]
    fn bundles_decode_and_bad_packets_are_malformed() {
        let msg = |addr: &str, args: Vec<OscType>| OscPacket::Message(OscMessage { addr: addr.into(), args });
        let mut args = vec![OscType::String("LHR-1".into())];
        args.extend([1.0f32, 2.0, 3.0, 0.0, 0.0, 0.0, 1.0].map(OscType::Float));
        let b = OscPacket::Bundle(OscBundle {
            timetag: OscTime { seconds: 5, fractional: 7 },
            content: vec![msg("/VMC/Ext/Tra/Pos", args.clone()), msg("/VMC/Ext/T", vec![OscType::Float(0.5)])],
        });
        let bytes = rosc::encoder::encode(&b).unwrap();
        let Decoded::Frame(f) = decode(&bytes) else { panic!("a frame") };
        assert_eq!(f.timetag, Some((5u64 << 32) | 7));
        assert_eq!(f.time, Some(0.5));
        assert_eq!(f.samples.len(), 1);
        assert_eq!(f.samples[0].position, Vec3::new(1.0, 2.0, -3.0));
        assert_eq!(f.samples[0].wxyz, [1.0, -0.0, -0.0, 0.0]);
        for bad in [&bytes[..bytes.len() - 3], &b"garbage"[..], &[][..]] {
            assert!(matches!(decode(bad), Decoded::Malformed));
        }
        // a tracker message of the wrong shape spoils its bundle; one outside a bundle has no frame
        let short = OscPacket::Bundle(OscBundle {
            timetag: OscTime { seconds: 0, fractional: 1 },
            content: vec![msg("/VMC/Ext/Tra/Pos", args[..4].to_vec())],
        });
        assert!(matches!(decode(&rosc::encoder::encode(&short).unwrap()), Decoded::Malformed));
        let lone = rosc::encoder::encode(&msg("/VMC/Ext/Tra/Pos", args)).unwrap();
        assert!(matches!(decode(&lone), Decoded::Unbundled));
    }
}
