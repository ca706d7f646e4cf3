//! The glTF 2.0 binary writer of `character.glb`: a skeleton of nodes, one
//! skinned mesh bound to it, and one animation. The document is a
//! [`gltf_json::Root`] serialised by serde (fixed field order, no
//! timestamps: the same input gives the same bytes), packed into the GLB
//! container by [`gltf::binary::Glb`].
//!
//! Layout: nodes `0..joints` are the skeleton (the root joint first, every
//! parent before its children), all of them skin joints in that order; the
//! last node holds the mesh and the skin and sits at the scene root (glTF
//! ignores a skinned mesh node's own transform). Every buffer view starts
//! on a 4-byte boundary; accessors are tightly packed.

use crate::error::{Error, Result};
use crate::export::character::mesh::{Material, Part};
use crate::maths::Vec3;
use gltf_json as json;
use json::validation::{Checked::Valid, USize64};
use std::collections::BTreeMap;

/// The skeleton: joint nodes in file order.
#[derive(Clone, Debug)]
pub struct Skeleton {
    pub names: Vec<String>,
    /// Parent node of each node (`None` for the root, node 0 only).
    pub parents: Vec<Option<usize>>,
    /// Rest local translation of each node (metres, glTF axes); rest
    /// rotations are identity and scales 1.
    pub rest: Vec<Vec3>,
}

impl Skeleton {
    /// World positions of the nodes in the rest pose.
    pub fn rest_world(&self) -> Vec<Vec3> {
        let mut w = vec![Vec3::ZERO; self.names.len()];
        for i in 0..w.len() {
            w[i] = self.rest[i] + self.parents[i].map_or(Vec3::ZERO, |p| w[p]);
        }
        w
    }
}

/// The animation: keyframe times, the root node's translation and the
/// local rotation of the animated nodes, one value per keyframe.
pub struct Motion<'a> {
    pub times: Vec<f32>,
    pub root_translation: Vec<Vec3>,
    /// The animated nodes, in channel order.
    pub nodes: Vec<usize>,
    /// Fills one keyframe's rotation of every channel (x, y, z, w, as glTF
    /// stores them); called for every frame in order, and written straight
    /// into the binary chunk (a long take's keyframes are most of the file).
    pub keyframes: Box<Keyframes<'a>>,
}

/// Fills frame `f`'s rotation of every channel (x, y, z, w).
pub type Keyframes<'a> = dyn FnMut(usize, &mut [[f32; 4]]) + 'a;

/// Appends byte data as 4-byte aligned buffer views.
struct Bin {
    data: Vec<u8>,
    root: json::Root,
}

impl Bin {
    /// Appends `len` zero bytes at a 4-byte boundary, to be filled in place;
    /// returns their offset.
    fn reserve(&mut self, len: usize) -> usize {
        let offset = self.align();
        self.data.resize(offset + len, 0);
        offset
    }

    /// Pads the buffer to a 4-byte boundary; returns its length.
    fn align(&mut self) -> usize {
        while self.data.len() % 4 != 0 {
            self.data.push(0);
        }
        self.data.len()
    }

    /// An accessor (no bounds) over `len` bytes already in the buffer at
    /// `offset` (4-byte aligned).
    fn accessor_at(
        &mut self,
        offset: usize,
        len: usize,
        count: usize,
        component: json::accessor::ComponentType,
        type_: json::accessor::Type,
    ) -> json::Index<json::Accessor> {
        let view = self.view_at(offset, len, None);
        self.accessor_of(view, count, component, type_, None)
    }

    fn view(&mut self, bytes: &[u8], target: Option<json::buffer::Target>) -> json::Index<json::buffer::View> {
        let offset = self.align();
        self.data.extend_from_slice(bytes);
        self.view_at(offset, bytes.len(), target)
    }

    /// A buffer view of `len` bytes at `offset` of the buffer.
    fn view_at(
        &mut self,
        offset: usize,
        len: usize,
        target: Option<json::buffer::Target>,
    ) -> json::Index<json::buffer::View> {
        self.root.push(json::buffer::View {
            buffer: json::Index::new(0),
            byte_length: USize64(len as u64),
            byte_offset: Some(USize64(offset as u64)),
            byte_stride: None,
            name: None,
            target: target.map(Valid),
            extensions: None,
            extras: Default::default(),
        })
    }

    #[allow(clippy::too_many_arguments)]
    fn accessor(
        &mut self,
        bytes: &[u8],
        count: usize,
        component: json::accessor::ComponentType,
        type_: json::accessor::Type,
        minmax: Option<(Vec<f32>, Vec<f32>)>,
        target: Option<json::buffer::Target>,
    ) -> json::Index<json::Accessor> {
        let view = self.view(bytes, target);
        self.accessor_of(view, count, component, type_, minmax)
    }

    fn accessor_of(
        &mut self,
        view: json::Index<json::buffer::View>,
        count: usize,
        component: json::accessor::ComponentType,
        type_: json::accessor::Type,
        minmax: Option<(Vec<f32>, Vec<f32>)>,
    ) -> json::Index<json::Accessor> {
        let (min, max) = match minmax {
            Some((lo, hi)) => (Some(json::serialize::to_value(lo).ok()).flatten(), json::serialize::to_value(hi).ok()),
            None => (None, None),
        };
        self.root.push(json::Accessor {
            buffer_view: Some(view),
            byte_offset: None,
            count: USize64(count as u64),
            component_type: Valid(json::accessor::GenericComponentType(component)),
            extensions: None,
            extras: Default::default(),
            type_: Valid(type_),
            min,
            max,
            name: None,
            normalized: false,
            sparse: None,
        })
    }
}

/// Little-endian bytes of `n` f32 values.
fn f32s(n: usize, values: impl IntoIterator<Item = f32>) -> Vec<u8> {
    let mut out = Vec::with_capacity(n * 4);
    for v in values {
        out.extend_from_slice(&v.to_le_bytes());
    }
    out
}

/// Component-wise min and max of `n`-vectors.
fn bounds(values: &[f32], n: usize) -> (Vec<f32>, Vec<f32>) {
    let mut lo = vec![f32::INFINITY; n];
    let mut hi = vec![f32::NEG_INFINITY; n];
    for c in values.chunks(n) {
        for k in 0..n {
            lo[k] = lo[k].min(c[k]);
            hi[k] = hi[k].max(c[k]);
        }
    }
    (lo, hi)
}

/// Weights in `f32` summing to 1 as closely as `f32` allows (the largest
/// takes the rounding), with joint indices for JOINTS_0.
fn skin_attributes(part: &Part, joint_of_segment: &[u16]) -> (Vec<u8>, Vec<u8>) {
    let mut joints = Vec::with_capacity(part.influences.len() * 8);
    let mut weights = Vec::with_capacity(part.influences.len() * 16);
    for inf in &part.influences {
        let mut w = inf.map(|(_, w)| w as f32);
        w[0] = 1.0 - (w[1] + w[2] + w[3]);
        for (k, &(s, _)) in inf.iter().enumerate() {
            let j = if w[k] > 0.0 || k == 0 { joint_of_segment[s] } else { 0 };
            joints.extend_from_slice(&j.to_le_bytes());
            weights.extend_from_slice(&w[k].to_le_bytes());
        }
    }
    (joints, weights)
}

/// Renders the GLB bytes. `joint_of_segment[s]` is the skin joint (node) of
/// segment `s`, the index the parts' influences use.
pub fn render(
    skeleton: &Skeleton,
    joint_of_segment: &[u16],
    parts: &[Part],
    materials: &[Material],
    mut motion: Motion,
    generator: &str,
) -> Result<Vec<u8>> {
    use json::accessor::{ComponentType as C, Type as T};
    use json::buffer::Target;
    let root = json::Root {
        asset: json::Asset {
            version: "2.0".into(),
            generator: Some(generator.into()),
            copyright: None,
            min_version: None,
            extensions: None,
            extras: Default::default(),
        },
        ..Default::default()
    };
    // the binary chunk's size, known up to the 4-byte alignments
    let mesh_bytes: usize =
        parts.iter().map(|p| p.positions.len() * (12 + 12 + 8 + 16) + p.indices.len() * 4 + 16).sum();
    let anim_bytes = motion.times.len() * (4 + 12 + 16 * motion.nodes.len()) + 4 * (motion.nodes.len() + 2);
    let mut b = Bin { data: Vec::with_capacity(mesh_bytes + anim_bytes + skeleton.names.len() * 64 + 64), root };
    let n = skeleton.names.len();

    // skeleton nodes
    let mut children: Vec<Vec<json::Index<json::Node>>> = vec![Vec::new(); n];
    for (i, p) in skeleton.parents.iter().enumerate() {
        if let Some(p) = *p {
            children[p].push(json::Index::new(i as u32));
        }
    }
    for ((name, &t), kids) in skeleton.names.iter().zip(&skeleton.rest).zip(children.iter_mut()).take(n) {
        let node = json::Node {
            name: Some(name.clone()),
            translation: (t != Vec3::ZERO).then_some([t.x as f32, t.y as f32, t.z as f32]),
            children: (!kids.is_empty()).then(|| std::mem::take(kids)),
            ..Default::default()
        };
        b.root.push(node);
    }

    // materials
    for m in materials {
        b.root.push(json::Material {
            name: Some(m.name.clone()),
            double_sided: m.double_sided,
            pbr_metallic_roughness: json::material::PbrMetallicRoughness {
                base_color_factor: json::material::PbrBaseColorFactor(m.base_color),
                metallic_factor: json::material::StrengthFactor(m.metallic),
                roughness_factor: json::material::StrengthFactor(m.roughness),
                ..Default::default()
            },
            ..Default::default()
        });
    }

    // mesh primitives
    let mut primitives = Vec::new();
    for part in parts.iter().filter(|p| !p.indices.is_empty()) {
        let pos: Vec<f32> = part.positions.iter().flat_map(|p| [p.x as f32, p.y as f32, p.z as f32]).collect();
        let nrm: Vec<f32> = part.normals.iter().flat_map(|v| [v.x as f32, v.y as f32, v.z as f32]).collect();
        let count = part.positions.len();
        let a_pos = b.accessor(
            &f32s(pos.len(), pos.iter().copied()),
            count,
            C::F32,
            T::Vec3,
            Some(bounds(&pos, 3)),
            Some(Target::ArrayBuffer),
        );
        let a_nrm = b.accessor(&f32s(nrm.len(), nrm), count, C::F32, T::Vec3, None, Some(Target::ArrayBuffer));
        let (joints, weights) = skin_attributes(part, joint_of_segment);
        let a_jnt = b.accessor(&joints, count, C::U16, T::Vec4, None, Some(Target::ArrayBuffer));
        let a_wgt = b.accessor(&weights, count, C::F32, T::Vec4, None, Some(Target::ArrayBuffer));
        let idx: Vec<u8> = part.indices.iter().flat_map(|i| i.to_le_bytes()).collect();
        let a_idx = b.accessor(&idx, part.indices.len(), C::U32, T::Scalar, None, Some(Target::ElementArrayBuffer));
        let mut attributes = BTreeMap::new();
        attributes.insert(Valid(json::mesh::Semantic::Positions), a_pos);
        attributes.insert(Valid(json::mesh::Semantic::Normals), a_nrm);
        attributes.insert(Valid(json::mesh::Semantic::Joints(0)), a_jnt);
        attributes.insert(Valid(json::mesh::Semantic::Weights(0)), a_wgt);
        primitives.push(json::mesh::Primitive {
            attributes,
            extensions: None,
            extras: Default::default(),
            indices: Some(a_idx),
            material: (part.material < materials.len()).then(|| json::Index::new(part.material as u32)),
            mode: Valid(json::mesh::Mode::Triangles),
            targets: None,
        });
    }
    if primitives.is_empty() {
        return Err(Error::Internal("the character has no triangles".into()));
    }
    let mesh = b.root.push(json::Mesh {
        name: Some("body".into()),
        primitives,
        weights: None,
        extensions: None,
        extras: Default::default(),
    });

    // skin: every skeleton node is a joint; inverse bind matrices = inverse
    // rest world matrices (pure translations: rest rotations are identity)
    let world = skeleton.rest_world();
    let ibm: Vec<f32> = world
        .iter()
        .flat_map(|w| {
            let mut m = [0.0f32; 16];
            m[0] = 1.0;
            m[5] = 1.0;
            m[10] = 1.0;
            m[15] = 1.0;
            m[12] = -w.x as f32;
            m[13] = -w.y as f32;
            m[14] = -w.z as f32;
            m
        })
        .collect();
    let a_ibm = b.accessor(&f32s(ibm.len(), ibm), n, C::F32, T::Mat4, None, None);
    let skin = b.root.push(json::Skin {
        extensions: None,
        extras: Default::default(),
        inverse_bind_matrices: Some(a_ibm),
        joints: (0..n).map(|i| json::Index::new(i as u32)).collect(),
        name: Some("skeleton".into()),
        skeleton: Some(json::Index::new(0)),
    });
    let mesh_node = b.root.push(json::Node {
        name: Some("character".into()),
        mesh: Some(mesh),
        skin: Some(skin),
        ..Default::default()
    });
    let scene = b.root.push(json::Scene {
        extensions: None,
        extras: Default::default(),
        name: Some("bodycal".into()),
        nodes: vec![json::Index::new(0), mesh_node],
    });
    b.root.scene = Some(scene);

    // animation
    let frames = motion.times.len();
    if frames > 0 {
        let t0 = motion.times[0];
        let t1 = *motion.times.last().expect("non-empty");
        let a_time = b.accessor(
            &f32s(motion.times.len(), motion.times.iter().copied()),
            frames,
            C::F32,
            T::Scalar,
            Some((vec![t0], vec![t1])),
            None,
        );
        let mut samplers = Vec::new();
        let mut channels = Vec::new();
        let mut channel = |node: usize, path: json::animation::Property, output: json::Index<json::Accessor>| {
            let s = json::Index::new(samplers.len() as u32);
            samplers.push(json::animation::Sampler {
                extensions: None,
                extras: Default::default(),
                input: a_time,
                interpolation: Valid(json::animation::Interpolation::Linear),
                output,
            });
            channels.push(json::animation::Channel {
                sampler: s,
                target: json::animation::Target {
                    extensions: None,
                    extras: Default::default(),
                    node: json::Index::new(node as u32),
                    path: Valid(path),
                },
                extensions: None,
                extras: Default::default(),
            });
        };
        let tr = f32s(
            3 * motion.root_translation.len(),
            motion.root_translation.iter().flat_map(|p| [p.x as f32, p.y as f32, p.z as f32]),
        );
        let a_tr = b.accessor(&tr, frames, C::F32, T::Vec3, None, None);
        channel(0, json::animation::Property::Translation, a_tr);
        // the channels' keyframes, filled in place frame by frame: channel
        // `c`'s frame `f` at `start + (c * frames + f) * 16`
        let start = b.reserve(16 * frames * motion.nodes.len());
        let mut row = vec![[0f32; 4]; motion.nodes.len()];
        for f in 0..frames {
            (motion.keyframes)(f, &mut row);
            for (c, q) in row.iter().enumerate() {
                let at = start + (c * frames + f) * 16;
                for (k, v) in q.iter().enumerate() {
                    b.data[at + 4 * k..at + 4 * k + 4].copy_from_slice(&v.to_le_bytes());
                }
            }
        }
        for (c, &node) in motion.nodes.iter().enumerate() {
            let a = b.accessor_at(start + c * frames * 16, 16 * frames, frames, C::F32, T::Vec4);
            channel(node, json::animation::Property::Rotation, a);
        }
        b.root.push(json::Animation {
            extensions: None,
            extras: Default::default(),
            channels,
            name: Some("solved motion".into()),
            samplers,
        });
    }

    b.align();
    b.root.push(json::Buffer {
        byte_length: USize64(b.data.len() as u64),
        name: None,
        uri: None,
        extensions: None,
        extras: Default::default(),
    });
    let text = json::serialize::to_vec(&b.root).map_err(|e| Error::Internal(format!("glTF JSON: {e}")))?;
    // the GLB container (glTF 2.0 section 4.4): the 12-byte header, the JSON
    // chunk padded with spaces, the BIN chunk (already 4-byte aligned); put in
    // front of the binary data where it lies, rather than the data copied
    // behind it (a long take's character would be in memory twice)
    let json_len = text.len().next_multiple_of(4);
    let total = 12 + 8 + json_len + 8 + b.data.len();
    let too_long = |what: usize| {
        u32::try_from(what).map_err(|_| Error::Internal(format!("GLB: {total} bytes, more than a GLB holds")))
    };
    let mut head = Vec::with_capacity(28 + json_len);
    head.extend_from_slice(b"glTF");
    head.extend_from_slice(&2u32.to_le_bytes());
    head.extend_from_slice(&too_long(total)?.to_le_bytes());
    head.extend_from_slice(&too_long(json_len)?.to_le_bytes());
    head.extend_from_slice(b"JSON");
    head.extend_from_slice(&text);
    head.resize(20 + json_len, b' ');
    head.extend_from_slice(&too_long(b.data.len())?.to_le_bytes());
    head.extend_from_slice(b"BIN\0");
    let mut glb = b.data;
    glb.splice(0..0, head);
    Ok(glb)
}
