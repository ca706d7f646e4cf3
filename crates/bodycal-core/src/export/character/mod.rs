//! The character (seed section 4): a glTF 2.0 skinned character sized from
//! the calibrated bones, with the solved motion (`DIR/character.glb`).
//!
//! - **Skeleton**: one node per template segment, named with its joint
//!   (`HumanoidRoot`, `l_hip`, ...) and parented as the template, plus an
//!   End Site leaf (`l_wrist_end`, ...) per leaf; rest translations are the
//!   BVH's OFFSETs ([`bvh::rest_offsets`], [`bvh::end_offsets`]), rest
//!   rotations identity: the BVH's T-pose, up +Y, facing +Z. In the rest
//!   pose the root stands at `(0, h, 0)` with the lowest vertex on `y = 0`.
//! - **Animation**: per frame, the root's translation (the BVH's position
//!   channels) and every joint's local rotation (the BVH's), LINEAR, times
//!   `frame / fps`. glTF is Y-up: for `--up` other than `+y` the whole world
//!   is turned by the fixed rotation `U` taking the up axis to +Y ([`up_rotation`]):
//!   `U` applies to the root's translation and rotation only (the rest
//!   skeleton is already in the canonical Y-up axes).
//! - **Meshes**: [`Character::Default`] builds a segmented body from the
//!   calibration (see [`default_character`]); [`Character::File`] reads a
//!   user's glTF humanoid ([`crate::export::character::rig_map`]). Either way the pieces are
//!   then sized and placed by seed section 4 ([`fit`]) and bound to the
//!   skeleton.

pub(crate) mod glb;
pub mod mesh;
pub(crate) mod rig_map;

use crate::error::{Error, Result};
use crate::export::bvh;
use crate::maths::round;
use crate::maths::{swing, Quat, Vec3};
use crate::solve::Solution;
use crate::subject::Subject;
use glb::{Motion, Skeleton};
use mesh::{Material, Part, Shape};
use serde_json::{json, Value};
use std::path::{Path, PathBuf};

pub use crate::options::Character;

#[derive(Clone, Debug)]
pub struct CharacterOptions {
    pub character: Character,
    /// A bone-name map for a user's character (`--map FILE`).
    pub map: Option<PathBuf>,
    /// The input's up axis (glTF is Y-up).
    pub up: Vec3,
}

impl Default for CharacterOptions {
    fn default() -> Self {
        CharacterOptions { character: Character::Default, map: None, up: Vec3::Y }
    }
}

/// The 8 limb pieces of seed section 4, by segment name.
pub const LIMBS: [&str; 8] =
    ["l_upperarm", "l_forearm", "l_thigh", "l_calf", "r_upperarm", "r_forearm", "r_thigh", "r_calf"];

/// Size correction of one limb piece.
#[derive(Clone, Debug, PartialEq)]
pub struct LimbFit {
    pub segment: String,
    /// The calibrated bone length (m).
    pub bone_length: f64,
    /// Bounding-sphere diameter of the piece as modelled (the source file's units).
    pub diameter: f64,
    /// `bone_length / diameter`: the piece's scale.
    pub ratio: f64,
    /// Bounding-sphere diameter of the piece scaled by its ratio (m): the bone length.
    pub diameter_fitted: f64,
    /// Bounding-sphere diameter of the piece as written (m): the same for a
    /// rigid piece; a skinned piece's vertices that blend with the
    /// neighbouring bones near the joints move it a little.
    pub diameter_written: f64,
}

/// What [`write_with_report`] did: the size ratios of seed section 4 and the
/// mesh's figures (for `calibration.json`, [`CharacterReport::to_json`]).
#[derive(Clone, Debug, PartialEq)]
pub struct CharacterReport {
    /// `"default"` or the user's file.
    pub source: String,
    /// The limb pieces found, in [`LIMBS`] order.
    pub limbs: Vec<LimbFit>,
    /// Limbs without a piece (scaled by the mean ratio instead).
    pub limbs_missing: Vec<String>,
    /// Mean of the limb ratios: the scale of every other piece.
    pub mean_ratio: f64,
    /// The user's bones and the segment each one drives (`(bone, segment)`).
    pub bones: Vec<(String, String)>,
    /// Notes on what was dropped or repaired (textures, morph targets, weights).
    pub notes: Vec<String>,
    pub vertices: usize,
    pub triangles: usize,
    pub joints: usize,
    pub frames: usize,
    /// Size of the written file (bytes).
    pub bytes: usize,
}

impl CharacterReport {
    /// `(segment, ratio)` of the limb pieces, then `("mean", mean ratio)`.
    pub fn size_ratios(&self) -> Vec<(String, f64)> {
        let mut v: Vec<(String, f64)> = self.limbs.iter().map(|l| (l.segment.clone(), l.ratio)).collect();
        v.push(("mean".into(), self.mean_ratio));
        v
    }

    /// The `character` section of `calibration.json`.
    pub fn to_json(&self) -> Value {
        let limbs: serde_json::Map<String, Value> = self
            .limbs
            .iter()
            .map(|l| {
                (
                    l.segment.clone(),
                    json!({
                        "bone_length": round(l.bone_length, 9),
                        "sphere_diameter": round(l.diameter, 9),
                        "ratio": round(l.ratio, 9),
                        "sphere_diameter_fitted": round(l.diameter_fitted, 9),
                        "sphere_diameter_written": round(l.diameter_written, 9),
                    }),
                )
            })
            .collect();
        json!({
            "file": "character.glb",
            "source": self.source,
            "size_ratios": limbs,
            "limbs_missing": self.limbs_missing,
            "mean_ratio": round(self.mean_ratio, 9),
            "bones": self.bones.iter().map(|(b, s)| json!([b, s])).collect::<Vec<_>>(),
            "notes": self.notes,
            "vertices": self.vertices,
            "triangles": self.triangles,
            "joints": self.joints,
            "frames": self.frames,
        })
    }
}

/// `DIR/character.glb`: the character sized from the bones (seed section
/// 4) and animated by the motion.
pub struct Glb;

impl crate::export::Exporter for Glb {
    fn name(&self) -> &'static str {
        "character"
    }
    fn description(&self) -> &'static str {
        "character.glb: a glTF 2.0 skinned character sized from the bones, with the motion"
    }
    fn default_on(&self) -> bool {
        true
    }
    fn files(&self, opts: &crate::export::ExportOptions) -> Vec<&'static str> {
        match opts.character.character {
            Character::None => vec![],
            _ => vec!["character.glb"],
        }
    }
    fn needs(&self) -> crate::export::Needs {
        crate::export::Needs { character: true, figures: false }
    }
    fn write(&self, ctx: &crate::export::Context, dir: &Path) -> Result<()> {
        match ctx.character() {
            Some(c) => crate::io::fs::write_atomic(&dir.join("character.glb"), &c.glb),
            None => Ok(()),
        }
    }
}

/// Writes the character atomically and says what it did; `Ok(None)` when
/// none is asked for. Nothing is written on error.
pub fn write_with_report(sol: &Solution, opts: &CharacterOptions, path: &Path) -> Result<Option<CharacterReport>> {
    let Some((bytes, mut report)) = render(sol, opts)? else { return Ok(None) };
    crate::io::fs::write_atomic(path, &bytes)?;
    report.bytes = bytes.len();
    Ok(Some(report))
}

/// The GLB bytes of the character and its report; `None` for [`Character::None`].
pub fn render(sol: &Solution, opts: &CharacterOptions) -> Result<Option<(Vec<u8>, CharacterReport)>> {
    Ok(render_with_mesh(sol, opts)?.map(|(glb, report, _)| (glb, report)))
}

/// The character's pieces as written into the GLB (for other formats of
/// the same character, such as USD).
#[derive(Clone, Debug)]
pub struct Mesh {
    /// Sized and placed, in the rest space of [`RestSkeleton`] lifted by
    /// `lift` (the root at `(0, lift, 0)`, the lowest vertex on `y = 0`);
    /// influences by segment.
    pub parts: Vec<Part>,
    pub materials: Vec<Material>,
    pub lift: f64,
}

/// [`render`] and the [`Mesh`] it wrote.
pub fn render_with_mesh(sol: &Solution, opts: &CharacterOptions) -> Result<Option<(Vec<u8>, CharacterReport, Mesh)>> {
    let cal = &sol.subject;
    let rest = RestSkeleton::new(cal);
    let (source, label) = match &opts.character {
        Character::None => return Ok(None),
        Character::Default => (default_character(cal, &rest), "default".to_string()),
        Character::File(p) => {
            (crate::export::character::rig_map::load(p, opts.map.as_deref(), &cal.template)?, p.display().to_string())
        }
    };
    let fitted = fit(cal, &rest, &source)?;
    let mut parts = fitted.parts;
    // stand the rest pose on y = 0
    let floor = parts.iter().flat_map(|p| p.positions.iter()).map(|p| p.y).fold(f64::INFINITY, f64::min);
    let lift = if floor.is_finite() { -floor } else { 0.0 };
    for p in &mut parts {
        for v in &mut p.positions {
            v.y += lift;
        }
    }
    let (skeleton, joint_of_segment) = skeleton(cal, &rest, Vec3::new(0.0, lift, 0.0));
    let motion = motion(sol, opts.up, &joint_of_segment);
    let generator = format!("bodycal {}", env!("CARGO_PKG_VERSION"));
    let frames = motion.times.len();
    let bytes = glb::render(&skeleton, &joint_of_segment, &parts, &source.materials, motion, &generator)?;
    let report = CharacterReport {
        source: label,
        limbs: fitted.limbs,
        limbs_missing: fitted.limbs_missing,
        mean_ratio: fitted.mean_ratio,
        bones: source.bones.clone(),
        notes: source.notes.clone(),
        vertices: parts.iter().map(|p| p.positions.len()).sum(),
        triangles: parts.iter().map(|p| p.indices.len() / 3).sum(),
        joints: skeleton.names.len(),
        frames,
        bytes: bytes.len(),
    };
    Ok(Some((bytes, report, Mesh { parts, materials: source.materials.clone(), lift })))
}

/// Checks a user's character before anything is solved or written: reads
/// the file and maps its bones to `template`'s segments (the errors of
/// [`write`] for a bad file, `--map` or unmapped bones). `Ok` for the
/// default character and for none.
pub fn check(opts: &CharacterOptions, template: &crate::subject::template::Template) -> Result<()> {
    match &opts.character {
        Character::File(p) => crate::export::character::rig_map::load(p, opts.map.as_deref(), template).map(|_| ()),
        _ => Ok(()),
    }
}

/// The rotation taking the input's up axis to glTF's +Y: identity for +y,
/// 180° about X for -y, otherwise the smallest rotation (+z: `(x, y, z) ->
/// (x, z, -y)`; +x: `(x, y, z) -> (-y, x, z)`).
pub fn up_rotation(up: Vec3) -> Quat {
    let u = up.normalize();
    if u.dot(Vec3::Y) > 1.0 - 1e-12 {
        Quat::IDENTITY
    } else if u.dot(Vec3::Y) < -1.0 + 1e-12 {
        Quat::from_rotation_x(std::f64::consts::PI)
    } else {
        swing(u, Vec3::Y)
    }
}

/// The rest T-pose of the calibrated skeleton with the root at the origin
/// (canonical axes: +x the subject's left, +y up, +z forward).
#[derive(Clone, Debug)]
pub struct RestSkeleton {
    /// World position of each segment's proximal joint (the root point for the root).
    pub joints: Vec<Vec3>,
    /// World position of each leaf's End Site.
    pub ends: Vec<Option<Vec3>>,
    /// Where each segment's bone ends: its primary child's joint or End Site.
    pub bone_end: Vec<Option<Vec3>>,
}

impl RestSkeleton {
    pub fn new(cal: &Subject) -> RestSkeleton {
        let offsets = bvh::rest_offsets(cal);
        let ends = bvh::end_offsets(cal);
        let t = &cal.template;
        let mut joints = vec![Vec3::ZERO; cal.segments.len()];
        for s in 0..joints.len() {
            if let Some(p) = t.segments[s].parent {
                joints[s] = joints[p] + offsets[s];
            }
        }
        let ends: Vec<Option<Vec3>> = ends.iter().enumerate().map(|(s, e)| e.map(|e| joints[s] + e)).collect();
        let bone_end = (0..joints.len())
            .map(|s| match cal.segments[s].primary {
                Some(c) => Some(joints[c]),
                None => ends[s],
            })
            .collect();
        RestSkeleton { joints, ends, bone_end }
    }

    /// Centre and length of a segment's bone.
    pub fn bone(&self, s: usize) -> Option<(Vec3, f64)> {
        self.bone_end[s].map(|e| ((self.joints[s] + e) * 0.5, (e - self.joints[s]).length()))
    }
}

/// The glTF skeleton: segments in the BVH's depth-first order, each
/// followed by its subtree, End Sites after a leaf's children; and the skin
/// joint (node) index of each segment.
fn skeleton(cal: &Subject, rest: &RestSkeleton, root_at: Vec3) -> (Skeleton, Vec<u16>) {
    let ns = cal.segments.len();
    let mut sk = Skeleton { names: Vec::new(), parents: Vec::new(), rest: Vec::new() };
    let mut node_of = vec![0u16; ns];
    fn visit(
        s: usize,
        parent: Option<usize>,
        cal: &Subject,
        rest: &RestSkeleton,
        root_at: Vec3,
        sk: &mut Skeleton,
        node_of: &mut [u16],
    ) {
        let seg = &cal.template.segments[s];
        let me = sk.names.len();
        node_of[s] = me as u16;
        sk.names.push(seg.joint.clone());
        sk.parents.push(parent);
        sk.rest.push(match seg.parent {
            Some(p) => rest.joints[s] - rest.joints[p],
            None => root_at,
        });
        for &c in &seg.children {
            visit(c, Some(me), cal, rest, root_at, sk, node_of);
        }
        if let Some(e) = rest.ends[s] {
            sk.names.push(format!("{}_end", seg.joint));
            sk.parents.push(Some(me));
            sk.rest.push(e - rest.joints[s]);
        }
    }
    visit(0, None, cal, rest, root_at, &mut sk, &mut node_of);
    (sk, node_of)
}

/// The solved motion as glTF keyframes: the root's translation and every
/// segment's local rotation (the BVH's), in glTF's Y-up world; the
/// rotations made frame by frame as the file is filled.
fn motion<'a>(sol: &'a Solution, up: Vec3, node_of: &[u16]) -> Motion<'a> {
    let cal = &sol.subject;
    let t = &cal.template;
    let ns = cal.segments.len();
    let u = up_rotation(up);
    let frames = sol.frames;
    let mut times = Vec::with_capacity(frames);
    let mut root_translation = Vec::with_capacity(frames);
    for f in 0..frames {
        times.push((f as f64 / sol.fps) as f32);
        let fr = sol.joined_frame(f);
        root_translation.push(u * fr[0].apply(cal.segments[0].proximal));
    }
    let mut order: Vec<usize> = (0..ns).collect();
    order.sort_by_key(|&s| node_of[s]);
    let nodes = order.iter().map(|&s| node_of[s] as usize).collect();
    // each segment's previous keyframe, for the sign continuity
    let mut last: Vec<Option<Quat>> = vec![None; ns];
    let keyframes = move |f: usize, row: &mut [[f32; 4]]| {
        let g = bvh::global_rotations(cal, sol.joined_frame(f));
        for (c, &s) in order.iter().enumerate() {
            let mut q = match t.segments[s].parent {
                None => u * g[s],
                Some(p) => g[p].conjugate() * g[s],
            }
            .normalize();
            if let Some(prev) = last[s] {
                if prev.dot(q) < 0.0 {
                    q = -q;
                }
            } else if q.w < 0.0 {
                q = -q;
            }
            last[s] = Some(q);
            row[c] = [q.x as f32, q.y as f32, q.z as f32, q.w as f32];
        }
    };
    Motion { times, root_translation, nodes, keyframes: Box::new(keyframes) }
}

/// A character before the size correction: its pieces in canonical axes
/// (+x left, +y up, +z forward; the source file's units), every vertex bound
/// to the template's segments.
#[derive(Clone, Debug)]
pub struct SourceCharacter {
    pub parts: Vec<Part>,
    pub materials: Vec<Material>,
    /// Where the character has each segment's proximal joint (same axes and units).
    pub joints: Vec<Option<Vec3>>,
    /// The direction of each limb's bone in the character as modelled.
    pub directions: Vec<Option<Vec3>>,
    /// `(bone, segment)` of a user's character.
    pub bones: Vec<(String, String)>,
    pub notes: Vec<String>,
}

/// The sized and placed pieces (rest space of [`RestSkeleton`]).
pub struct Fitted {
    pub parts: Vec<Part>,
    pub limbs: Vec<LimbFit>,
    pub limbs_missing: Vec<String>,
    pub mean_ratio: f64,
}

/// The segment each vertex belongs to: its largest weight.
fn dominant(inf: &mesh::Influence) -> usize {
    inf[0].0
}

/// A piece's transform `x -> to + r * k (x - from)`.
#[derive(Clone, Copy, Debug)]
struct Xf {
    from: Vec3,
    to: Vec3,
    r: Quat,
    k: f64,
}

/// A vertex (and its normal) moved by the weight-blend of its segments' transforms.
fn blend(xf: &[Option<Xf>], inf: &mesh::Influence, p: Vec3, n: Vec3) -> (Vec3, Vec3) {
    let (mut po, mut no, mut wsum) = (Vec3::ZERO, Vec3::ZERO, 0.0);
    for &(s, w) in inf.iter().filter(|e| e.1 > 0.0) {
        let Some(x) = xf[s].as_ref() else { continue };
        po += (x.to + x.r * ((p - x.from) * x.k)) * w;
        no += (x.r * n) * w;
        wsum += w;
    }
    (po / wsum, no)
}

/// Seed section 4 on a character: the bounding spheres of the 8 limb pieces
/// (the vertices whose largest weight is that limb's segment), the ratio of
/// bone length to sphere diameter for each, those pieces scaled by their
/// own ratio and every other piece by the mean ratio. A limb piece is placed
/// with its sphere centre on its bone's centre. Every other piece keeps its
/// sphere centre's offset from its segment's proximal joint, scaled by the
/// mean ratio: hands, feet and the head have no second joint in the
/// calibration (their bones end at the sensors), and a torso hanging from
/// the pelvis would otherwise be pushed down to the hips.
///
/// A limb modelled in another pose (arms down, A-pose) is first turned by
/// the smallest rotation taking its bone as modelled onto the T-pose's;
/// hands and feet turn with their forearm and shin. A vertex weighted to
/// several segments is moved by the weight-blend of their transforms (not
/// by its dominant segment's alone, which would crack the mesh); such
/// blending near the joints changes a skinned limb piece's written size a
/// little ([`LimbFit::diameter_written`]).
pub fn fit(cal: &Subject, rest: &RestSkeleton, src: &SourceCharacter) -> Result<Fitted> {
    let t = &cal.template;
    let ns = cal.segments.len();
    // the piece of each segment
    let mut pieces: Vec<Vec<Vec3>> = vec![Vec::new(); ns];
    for part in &src.parts {
        for (p, inf) in part.positions.iter().zip(&part.influences) {
            pieces[dominant(inf)].push(*p);
        }
    }
    let spheres: Vec<Option<mesh::Sphere>> =
        pieces.iter().map(|p| (!p.is_empty()).then(|| mesh::bounding_sphere(p))).collect();
    let limb_index: Vec<Option<usize>> = LIMBS.iter().map(|n| t.segment_index(n)).collect();
    let is_limb = |s: usize| limb_index.contains(&Some(s));
    let mut ratio: Vec<Option<f64>> = vec![None; ns];
    let mut limbs_missing = Vec::new();
    for (k, name) in LIMBS.iter().enumerate() {
        let Some(s) = limb_index[k] else { continue };
        match (spheres[s], rest.bone(s)) {
            (Some(sp), Some((_, len))) if sp.radius > 0.0 && len > 0.0 => ratio[s] = Some(len / sp.diameter()),
            _ => limbs_missing.push(name.to_string()),
        }
    }
    let found: Vec<f64> = ratio.iter().flatten().copied().collect();
    if found.is_empty() {
        return Err(Error::InvalidInput(
            "the character has none of the 8 limb pieces (upper arms, forearms, thighs, shins) that seed section 4 sizes it by"
                .into(),
        ));
    }
    let mean_ratio = found.iter().sum::<f64>() / found.len() as f64;

    // the turn of each segment onto the T-pose
    let mut turn = vec![Quat::IDENTITY; ns];
    for s in 0..ns {
        let parent = t.segments[s].parent;
        turn[s] = if is_limb(s) {
            let target = rest.bone_end[s].map(|e| e - rest.joints[s]);
            match (src.directions[s], target) {
                (Some(d), Some(e)) if d.length() > 0.0 && e.length() > 0.0 => swing(d, e),
                _ => parent.map_or(Quat::IDENTITY, |p| turn[p]),
            }
        } else if t.is_leaf(s) {
            parent.map_or(Quat::IDENTITY, |p| turn[p])
        } else {
            Quat::IDENTITY
        };
    }
    // per-segment transform x -> to + r * k (x - from)
    let transforms = |scale: &[Option<f64>]| -> Vec<Option<Xf>> {
        let mut xf: Vec<Option<Xf>> = vec![None; ns];
        for s in 0..ns {
            let k = scale[s].unwrap_or(mean_ratio);
            xf[s] = match (spheres[s], src.joints[s]) {
                (Some(sp), _) if scale[s].is_some() => {
                    let (centre, _) = rest.bone(s).expect("limbs with a ratio have a bone");
                    Some(Xf { from: sp.centre, to: centre, r: turn[s], k })
                }
                (Some(sp), Some(j)) => {
                    Some(Xf { from: sp.centre, to: rest.joints[s] + turn[s] * ((sp.centre - j) * k), r: turn[s], k })
                }
                (Some(sp), None) => Some(Xf { from: sp.centre, to: sp.centre, r: turn[s], k }),
                (None, Some(j)) => Some(Xf { from: j, to: rest.joints[s], r: turn[s], k }),
                (None, None) => None,
            };
        }
        // segments without a transform move with their nearest ancestor that has one
        for s in 0..ns {
            if xf[s].is_none() {
                let mut a = t.segments[s].parent;
                while let Some(p) = a {
                    if xf[p].is_some() {
                        break;
                    }
                    a = t.segments[p].parent;
                }
                xf[s] = a.and_then(|p| xf[p]);
            }
        }
        xf
    };
    let xf = transforms(&ratio);
    let mut parts = Vec::with_capacity(src.parts.len());
    for part in &src.parts {
        let mut out = part.clone();
        for (i, inf) in part.influences.iter().enumerate() {
            let (p, n) = blend(&xf, inf, part.positions[i], part.normals[i]);
            if !p.is_finite() {
                return Err(Error::Internal(format!("vertex {i} of {} is bound to nothing", part.name)));
            }
            out.positions[i] = p;
            out.normals[i] = n.try_normalize().unwrap_or(Vec3::Y);
        }
        parts.push(out);
    }
    // the limb pieces, scaled by their own transform and as written
    let mut scaled: Vec<Vec<Vec3>> = vec![Vec::new(); ns];
    let mut written: Vec<Vec<Vec3>> = vec![Vec::new(); ns];
    for (part, out) in src.parts.iter().zip(&parts) {
        for (i, inf) in part.influences.iter().enumerate() {
            let d = dominant(inf);
            if let (Some(_), Some(x)) = (ratio[d], xf[d].as_ref()) {
                scaled[d].push(x.to + x.r * ((part.positions[i] - x.from) * x.k));
                written[d].push(out.positions[i]);
            }
        }
    }
    let limbs = LIMBS
        .iter()
        .zip(&limb_index)
        .filter_map(|(name, s)| {
            let s = (*s)?;
            Some(LimbFit {
                segment: name.to_string(),
                bone_length: rest.bone(s)?.1,
                diameter: spheres[s]?.diameter(),
                ratio: ratio[s]?,
                diameter_fitted: mesh::bounding_sphere(&scaled[s]).diameter(),
                diameter_written: mesh::bounding_sphere(&written[s]).diameter(),
            })
        })
        .collect();
    Ok(Fitted { parts, limbs, limbs_missing, mean_ratio })
}

/// Proportions of the default character (fractions of a bone length, or of
/// the stature `H` estimated from the legs: `H = (thigh + shin) / 0.49`,
/// Drillis and Contini's segment fractions).
pub mod proportions {
    /// Limb radius / bone length (rounded cylinders, tips on the joints).
    pub const UPPER_ARM: f64 = 0.15;
    pub const FOREARM: f64 = 0.12;
    pub const THIGH: f64 = 0.16;
    pub const SHIN: f64 = 0.12;
    pub const CLAVICLE: f64 = 0.18;
    /// Leg length (hip to ankle) / stature.
    pub const LEG: f64 = 0.49;
    /// Hand length / forearm length, foot length / shin length.
    pub const HAND: f64 = 0.75;
    pub const FOOT: f64 = 0.62;
    /// Ankle height above the sole / shin length.
    pub const ANKLE: f64 = 0.16;
    /// Head semi-axes (width, height, depth) / stature.
    pub const HEAD: [f64; 3] = [0.045, 0.065, 0.055];
    /// Neck radius / stature.
    pub const NECK: f64 = 0.03;
    /// Spine semi-axes (left-right, front-back) / stature: lumbar, thoracic.
    pub const LUMBAR: [f64; 2] = [0.075, 0.055];
    pub const THORAX: [f64; 2] = [0.085, 0.06];
}

/// The default character: a segmented mannequin built from the calibrated
/// skeleton's rest pose, one piece per segment bound rigidly to it
/// (left side blue, right side red, the rest grey):
/// - upper arms, forearms, thighs, shins and clavicles: rounded cylinders
///   from joint to joint, radius a fixed fraction of the bone length
///   ([`proportions`]); their bounding sphere is exactly the bone, so their
///   size ratio is 1;
/// - spine and neck segments: rounded elliptic cylinders along their bones;
/// - pelvis, chest, head, hands and feet: ellipsoids (the hand along the
///   forearm, the foot forward from the ankle down to the sole).
pub fn default_character(cal: &Subject, rest: &RestSkeleton) -> SourceCharacter {
    use proportions as P;
    let t = &cal.template;
    let ns = cal.segments.len();
    let len = |s: usize| rest.bone(s).map_or(0.0, |b| b.1);
    let by_name = |n: &str| t.segment_index(n);
    let legs: Vec<f64> = ["l", "r"]
        .iter()
        .filter_map(|side| Some(len(by_name(&format!("{side}_thigh"))?) + len(by_name(&format!("{side}_calf"))?)))
        .collect();
    let stature = if legs.is_empty() {
        1.75 * cal.prior_scale.clamp(0.3, 3.0)
    } else {
        legs.iter().sum::<f64>() / legs.len() as f64 / P::LEG
    };
    let materials = vec![
        Material::plain("centre", [0.78, 0.78, 0.74]),
        Material::plain("left", [0.30, 0.52, 0.86]),
        Material::plain("right", [0.86, 0.36, 0.30]),
    ];
    let mut parts: Vec<Part> = materials
        .iter()
        .enumerate()
        .map(|(i, m)| Part {
            name: m.name.clone(),
            material: i,
            positions: Vec::new(),
            normals: Vec::new(),
            influences: Vec::new(),
            indices: Vec::new(),
        })
        .collect();
    let limb_radius = |name: &str| -> Option<f64> {
        let stem = name.get(2..)?;
        Some(match stem {
            "upperarm" => P::UPPER_ARM,
            "forearm" => P::FOREARM,
            "thigh" => P::THIGH,
            "calf" => P::SHIN,
            "clavicle" => P::CLAVICLE,
            _ => return None,
        })
    };
    for s in 0..ns {
        let seg_t = &t.segments[s];
        let name = seg_t.name.as_str();
        let j = rest.joints[s];
        let end = rest.bone_end[s];
        let parent_dir =
            seg_t.parent.and_then(|p| rest.bone_end[p].map(|e| e - rest.joints[p])).and_then(|d| d.try_normalize());
        let shape: Option<Shape> = if let (Some(f), Some(e)) = (limb_radius(name), end) {
            let r = f * (e - j).length();
            Some(mesh::rounded_cylinder(j, e, Vec3::Z, r, r, 0.5 * r))
        } else if seg_t.parent.is_none() {
            // pelvis: spans the hips, up towards its bone's end
            let hips: Vec<Vec3> =
                seg_t.children.iter().map(|&c| rest.joints[c]).filter(|p| p.y < j.y + 0.02 * stature).collect();
            let half_width = hips.iter().map(|p| (p.x - j.x).abs()).fold(0.06 * stature, f64::max) + 0.045 * stature;
            let up = end.map_or(0.08 * stature, |e| (e.y - j.y).max(0.04 * stature));
            let c = j + Vec3::new(0.0, 0.35 * up, -0.005 * stature);
            Some(mesh::ellipsoid(
                c,
                [Vec3::X, Vec3::Y, Vec3::Z],
                [half_width, 0.5 * up + 0.03 * stature, 0.06 * stature],
            ))
        } else if seg_t.chain.is_some() {
            let e = end.unwrap_or(j + Vec3::Y * 0.05 * stature);
            let above_root = seg_t.chain.is_some_and(|c| t.chains[c].top == 0);
            let [rx, rz] = if !above_root {
                [P::NECK, P::NECK]
            } else if t.chains[seg_t.chain.unwrap()].segments.last() == Some(&s) {
                P::THORAX
            } else {
                P::LUMBAR
            };
            let (rx, rz) = (rx * stature, rz * stature);
            Some(mesh::rounded_cylinder(j, e, Vec3::X, rx, rz, 0.3 * rx.min(rz)))
        } else if t.is_leaf(s) {
            let parent_len = seg_t.parent.map_or(0.0, len);
            let parent_name = seg_t.parent.map_or("", |p| t.segments[p].name.as_str());
            if parent_name.ends_with("forearm") {
                let d = parent_dir.unwrap_or(Vec3::X);
                let l = P::HAND * parent_len;
                Some(mesh::ellipsoid(j + d * (0.5 * l), frame_along(d, Vec3::Y), [0.08 * l, 0.22 * l, 0.5 * l]))
            } else if parent_name.ends_with("calf") {
                let l = P::FOOT * parent_len;
                let h = P::ANKLE * parent_len;
                let c = j + Vec3::new(0.0, -0.5 * h, 0.25 * l);
                Some(mesh::ellipsoid(c, [Vec3::X, Vec3::Y, Vec3::Z], [0.19 * l, 0.55 * h, 0.56 * l]))
            } else if name == "skull" || seg_t.joint == "skullbase" {
                let [a, b, c] = P::HEAD.map(|f| f * stature);
                let centre = j + Vec3::new(0.0, 0.02 * stature, 0.012 * stature);
                Some(mesh::ellipsoid(centre, [Vec3::X, Vec3::Y, Vec3::Z], [a, b, c]))
            } else {
                let e = end.unwrap_or(j + Vec3::Y * 0.05 * stature);
                let l = (e - j).length().max(0.02 * stature);
                let d = (e - j).try_normalize().unwrap_or(Vec3::Y);
                Some(mesh::ellipsoid((j + e) * 0.5, frame_along(d, Vec3::X), [0.25 * l, 0.25 * l, 0.5 * l]))
            }
        } else if seg_t.children.len() >= 2 {
            // chest: spans its children's joints (neck and clavicles)
            let pts: Vec<Vec3> = seg_t.children.iter().map(|&c| rest.joints[c]).chain([j]).collect();
            let half_width = pts.iter().map(|p| (p.x - j.x).abs()).fold(0.0, f64::max) + 0.05 * stature;
            let c = j + Vec3::new(0.0, -0.02 * stature, 0.005 * stature);
            Some(mesh::ellipsoid(c, [Vec3::X, Vec3::Y, Vec3::Z], [half_width, 0.05 * stature, 0.065 * stature]))
        } else {
            end.filter(|e| (*e - j).length() > 1e-6).map(|e| {
                let r = 0.12 * (e - j).length();
                mesh::rounded_cylinder(j, e, Vec3::Z, r, r, 0.5 * r)
            })
        };
        let Some(shape) = shape else { continue };
        let side = if name.starts_with("l_") {
            1
        } else if name.starts_with("r_") {
            2
        } else {
            0
        };
        parts[side].push_shape(&shape, s);
    }
    let directions = (0..ns).map(|s| rest.bone_end[s].map(|e| e - rest.joints[s])).collect();
    SourceCharacter {
        parts,
        materials,
        joints: rest.joints.iter().map(|&j| Some(j)).collect(),
        directions,
        bones: Vec::new(),
        notes: Vec::new(),
    }
}

/// Right-handed orthonormal axes with the third along `d` and the first as
/// close as possible to `hint`.
fn frame_along(d: Vec3, hint: Vec3) -> [Vec3; 3] {
    let z = d.normalize();
    let mut x = hint - z * hint.dot(z);
    if x.length_squared() < 1e-12 {
        x = z.any_orthonormal_vector();
    }
    let x = x.normalize();
    [x, z.cross(x), z]
}
