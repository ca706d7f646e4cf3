//! A user's glTF humanoid as a [`SourceCharacter`]: its meshes read with
//! the `gltf` crate, its bones mapped to the template's H-Anim segments.
//!
//! What the character must look like (docs/character.md):
//! - glTF 2.0 (`.glb`, or `.gltf` with its buffers), Y-up, standing, in a
//!   T-pose or with the arms down (limbs are turned onto the T-pose);
//! - either rigid meshes parented under bone nodes (each piece follows its
//!   nearest mapped ancestor) or meshes skinned to a skeleton (weights are
//!   normalised; every weighted joint must map to a segment);
//! - bones named as in the built-in table below (Mixamo, RobotExpressive,
//!   Blender-style `thigh.L`, ...), or listed in `--map FILE`, or, for
//!   unnamed joints, a plain humanoid tree that [`resolve_hierarchy`] can
//!   read: a root with two legs and a spine that branches into two arms and
//!   a neck/head.
//!
//! Mapping, in this order: `--map` entries; the name table; if that leaves
//! the pelvis or a limb unmapped, the hierarchy. A bone that maps to nothing
//! moves with its nearest mapped ancestor (fingers with the hand, toes with
//! the foot). Geometry whose bones have no mapped ancestor is an error that
//! lists those bones.
//!
//! Dropped on reading (and said in the report's notes): textures and images
//! (materials keep their colour factors), morph targets, UV sets, primitives
//! that are not triangle lists.

use crate::error::{did_you_mean, Error, Result};
use crate::export::character::mesh::{self, Material, Part};
use crate::export::character::{SourceCharacter, LIMBS};
use crate::maths::{Mat3, Vec3};
use crate::subject::template::Template;
use glam::DMat4;
use std::path::Path;

/// A node of the source file's default scene.
#[derive(Clone, Debug)]
struct Node {
    name: Option<String>,
    parent: Option<usize>,
    children: Vec<usize>,
    world: DMat4,
    depth: usize,
    in_scene: bool,
}

impl Node {
    fn pos(&self) -> Vec3 {
        self.world.w_axis.truncate()
    }
}

fn label(nodes: &[Node], i: usize) -> String {
    match &nodes[i].name {
        Some(n) if !n.is_empty() => n.clone(),
        _ => format!("#{i}"),
    }
}

fn mat4(m: [[f32; 4]; 4]) -> DMat4 {
    DMat4::from_cols_array_2d(&m.map(|c| c.map(f64::from)))
}

/// Reads a user's character and binds it to the template's segments.
pub fn load(path: &Path, map: Option<&Path>, template: &Template) -> Result<SourceCharacter> {
    let place = path.display().to_string();
    let bytes = std::fs::read(path).map_err(|e| Error::io(path, e))?;
    let g = gltf::Gltf::from_slice(&bytes)
        .map_err(|e| Error::InvalidInput(format!("{place}: not a glTF 2.0 file (.glb or .gltf): {e}")))?;
    let mut buffers: Vec<Vec<u8>> = Vec::new();
    for b in g.buffers() {
        let data = match b.source() {
            gltf::buffer::Source::Bin => g.blob.clone().ok_or_else(|| {
                Error::InvalidInput(format!("{place}: buffer {} refers to a missing BIN chunk", b.index()))
            })?,
            gltf::buffer::Source::Uri(uri) => read_uri(path, uri)?,
        };
        if data.len() < b.length() {
            return Err(Error::InvalidInput(format!("{place}: buffer {} is shorter than declared", b.index())));
        }
        buffers.push(data);
    }
    let get = |b: gltf::Buffer| buffers.get(b.index()).map(|v| v.as_slice());

    // the default scene's nodes and their rest world matrices
    let scene = g
        .default_scene()
        .or_else(|| g.scenes().next())
        .ok_or_else(|| Error::InvalidInput(format!("{place}: the file has no scene")))?;
    let mut nodes: Vec<Node> = g
        .nodes()
        .map(|n| Node {
            name: n.name().map(str::to_string),
            parent: None,
            children: n.children().map(|c| c.index()).collect(),
            world: DMat4::IDENTITY,
            depth: 0,
            in_scene: false,
        })
        .collect();
    let gnodes: Vec<gltf::Node> = g.nodes().collect();
    let mut stack: Vec<(usize, Option<usize>)> = scene.nodes().map(|n| (n.index(), None)).collect();
    stack.reverse();
    while let Some((i, parent)) = stack.pop() {
        if nodes[i].in_scene {
            return Err(Error::InvalidInput(format!("{place}: node {} appears twice in the scene", label(&nodes, i))));
        }
        let local = mat4(gnodes[i].transform().matrix());
        let (pw, depth) = parent.map_or((DMat4::IDENTITY, 0), |p| (nodes[p].world, nodes[p].depth + 1));
        nodes[i].world = pw * local;
        nodes[i].parent = parent;
        nodes[i].depth = depth;
        nodes[i].in_scene = true;
        for &c in nodes[i].children.iter().rev() {
            stack.push((c, Some(i)));
        }
    }

    // meshes of the scene: rigid (no skin) and skinned
    let mut notes: Vec<String> = Vec::new();
    let mut candidate = vec![false; nodes.len()];
    struct Raw {
        node: usize,
        name: String,
        material: Option<usize>,
        positions: Vec<Vec3>,
        normals: Vec<Vec3>,
        indices: Vec<u32>,
        /// per vertex: (source joint node, weight); empty for rigid meshes
        weights: Vec<Vec<(usize, f64)>>,
    }
    let mut raws: Vec<Raw> = Vec::new();
    let mut dropped_modes = 0usize;
    let mut morphs = Vec::new();
    let mut textures = Vec::new();
    let mut weight_fixes = (0usize, f64::INFINITY, f64::NEG_INFINITY);
    let mut unweighted = 0usize;
    for gn in &gnodes {
        let i = gn.index();
        let Some(m) = gn.mesh().filter(|_| nodes[i].in_scene) else { continue };
        let skin = gn.skin();
        let joint_mats: Option<(Vec<usize>, Vec<DMat4>)> = match &skin {
            Some(sk) => {
                let joints: Vec<usize> = sk.joints().map(|j| j.index()).collect();
                for &j in &joints {
                    if !nodes[j].in_scene {
                        return Err(Error::InvalidInput(format!(
                            "{place}: joint {} of skin {} is not in the scene",
                            label(&nodes, j),
                            sk.index()
                        )));
                    }
                    candidate[j] = true;
                }
                let ibm: Vec<DMat4> = match sk.reader(get).read_inverse_bind_matrices() {
                    Some(it) => it.map(mat4).collect(),
                    None => vec![DMat4::IDENTITY; joints.len()],
                };
                if ibm.len() < joints.len() {
                    return Err(Error::InvalidInput(format!(
                        "{place}: skin {} has fewer inverse bind matrices than joints",
                        sk.index()
                    )));
                }
                let mats = joints.iter().zip(&ibm).map(|(&j, b)| nodes[j].world * *b).collect();
                Some((joints, mats))
            }
            None => {
                let mut a = nodes[i].parent;
                while let Some(p) = a {
                    candidate[p] = true;
                    a = nodes[p].parent;
                }
                if !nodes[i].children.is_empty() {
                    candidate[i] = true;
                }
                None
            }
        };
        for (k, prim) in m.primitives().enumerate() {
            if prim.mode() != gltf::mesh::Mode::Triangles {
                dropped_modes += 1;
                continue;
            }
            if prim.morph_targets().next().is_some() && !morphs.contains(&m.index()) {
                morphs.push(m.index());
            }
            let mat = prim.material();
            let pbr = mat.pbr_metallic_roughness();
            if (pbr.base_color_texture().is_some()
                || pbr.metallic_roughness_texture().is_some()
                || mat.normal_texture().is_some()
                || mat.occlusion_texture().is_some()
                || mat.emissive_texture().is_some())
                && !textures.contains(&mat.index())
            {
                textures.push(mat.index());
            }
            let r = prim.reader(get);
            let Some(pos) = r.read_positions() else { continue };
            let pos: Vec<Vec3> = pos.map(|p| Vec3::new(p[0] as f64, p[1] as f64, p[2] as f64)).collect();
            let nv = pos.len();
            let mut indices: Vec<u32> = match r.read_indices() {
                Some(ix) => ix.into_u32().collect(),
                None => (0..nv as u32).collect(),
            };
            indices.truncate(indices.len() / 3 * 3);
            if indices.iter().any(|&x| x as usize >= nv) {
                return Err(Error::InvalidInput(format!("{place}: mesh {} has indices out of range", m.index())));
            }
            let normals: Vec<Vec3> = match r.read_normals() {
                Some(n) => n.map(|n| Vec3::new(n[0] as f64, n[1] as f64, n[2] as f64)).collect(),
                None => smooth_normals(&pos, &indices),
            };
            let name = format!("{}.{k}", m.name().or(gn.name()).unwrap_or("mesh"));
            let (positions, normals, weights) = match &joint_mats {
                None => {
                    let w = nodes[i].world;
                    let n3 = Mat3::from_mat4(w).inverse().transpose();
                    if Mat3::from_mat4(w).determinant() < 0.0 {
                        for t in indices.chunks_mut(3) {
                            t.swap(1, 2);
                        }
                    }
                    let p = pos.iter().map(|&p| w.transform_point3(p)).collect();
                    let n = normals.iter().map(|&n| (n3 * n).try_normalize().unwrap_or(Vec3::Y)).collect();
                    (p, n, Vec::new())
                }
                Some((joints, mats)) => {
                    let (Some(js), Some(ws)) = (r.read_joints(0), r.read_weights(0)) else {
                        dropped_modes += 1;
                        continue;
                    };
                    let js: Vec<[u16; 4]> = js.into_u16().collect();
                    let ws: Vec<[f32; 4]> = ws.into_f32().collect();
                    if js.len() != nv || ws.len() != nv {
                        return Err(Error::InvalidInput(format!(
                            "{place}: mesh {}: JOINTS_0/WEIGHTS_0 count differs from POSITION",
                            m.index()
                        )));
                    }
                    let mut p_out = Vec::with_capacity(nv);
                    let mut n_out = Vec::with_capacity(nv);
                    let mut w_out = Vec::with_capacity(nv);
                    for v in 0..nv {
                        let mut pairs: Vec<(usize, f64)> = Vec::with_capacity(4);
                        let mut sum = 0.0;
                        for c in 0..4 {
                            let w = ws[v][c] as f64;
                            if w > 0.0 {
                                let j = js[v][c] as usize;
                                if j >= joints.len() {
                                    return Err(Error::InvalidInput(format!(
                                        "{place}: mesh {}: JOINTS_0 {j} outside the skin's {} joints",
                                        m.index(),
                                        joints.len()
                                    )));
                                }
                                pairs.push((j, w));
                                sum += w;
                            }
                        }
                        if !(sum > 0.0) {
                            unweighted += 1;
                            pairs = vec![(0, 1.0)];
                            sum = 1.0;
                        }
                        if (sum - 1.0).abs() > 1e-3 {
                            weight_fixes.0 += 1;
                            weight_fixes.1 = weight_fixes.1.min(sum);
                            weight_fixes.2 = weight_fixes.2.max(sum);
                        }
                        let mut mv = DMat4::ZERO;
                        for &(j, w) in &pairs {
                            mv += mats[j] * (w / sum);
                        }
                        p_out.push(mv.transform_point3(pos[v]));
                        let n3 = Mat3::from_mat4(mv).inverse().transpose();
                        n_out.push((n3 * normals[v]).try_normalize().unwrap_or(Vec3::Y));
                        w_out.push(pairs.iter().map(|&(j, w)| (joints[j], w / sum)).collect());
                    }
                    (p_out, n_out, w_out)
                }
            };
            raws.push(Raw { node: i, name, material: mat.index(), positions, normals, indices, weights });
        }
    }
    if raws.is_empty() {
        return Err(Error::InvalidInput(format!("{place}: the file has no triangle meshes in its scene")));
    }
    if dropped_modes > 0 {
        notes.push(format!("{dropped_modes} primitives that are not skinned triangle lists were dropped"));
    }
    if !morphs.is_empty() {
        notes.push(format!("morph targets dropped (meshes {morphs:?})"));
    }
    if !textures.is_empty() || g.images().next().is_some() {
        notes.push(format!("textures dropped: {} images; materials keep their colour factors", g.images().count()));
    }
    if weight_fixes.0 > 0 {
        notes.push(format!(
            "{} vertices' weights summed to {:.3}..{:.3}, not 1: normalised",
            weight_fixes.0, weight_fixes.1, weight_fixes.2
        ));
    }
    if unweighted > 0 {
        notes.push(format!("{unweighted} vertices without weights were bound to their skin's first joint"));
    }

    // geometry per bone: which nodes carry weight
    let mut weighted = vec![false; nodes.len()];
    for r in &raws {
        if r.weights.is_empty() {
            weighted[r.node] = true;
        }
        for vw in &r.weights {
            for &(j, _) in vw {
                weighted[j] = true;
            }
        }
    }

    // --- mapping
    let t = template;
    let mut direct: Vec<Option<usize>> = vec![None; nodes.len()];
    let mut fixed = vec![false; nodes.len()];
    if let Some(mp) = map {
        for (node, seg) in read_map(mp, &nodes, t)? {
            direct[node] = Some(seg);
            fixed[node] = true;
        }
    }
    for i in 0..nodes.len() {
        if candidate[i] && !fixed[i] {
            direct[i] = nodes[i].name.as_deref().and_then(|n| by_name(n, t));
        }
    }
    let core: Vec<usize> = std::iter::once("pelvis").chain(LIMBS).filter_map(|n| t.segment_index(n)).collect();
    let missing = |direct: &[Option<usize>]| -> Vec<String> {
        core.iter().filter(|&&s| !direct.contains(&Some(s))).map(|&s| t.segments[s].name.clone()).collect()
    };
    if !missing(&direct).is_empty() {
        let by_names = missing(&direct);
        match resolve_hierarchy(&nodes, &candidate, &weighted, t) {
            Ok(found) => {
                for i in 0..nodes.len() {
                    if !fixed[i] {
                        direct[i] = None;
                    }
                }
                for (i, s) in found {
                    if !fixed[i] {
                        direct[i] = Some(s);
                    }
                }
                let still = missing(&direct);
                if !still.is_empty() {
                    return Err(Error::InvalidInput(format!(
                        "{place}: no humanoid skeleton found: {} could not be mapped; name those bones in ⟨map⟩ FILE \
                         (TOML, `\"bone name\" = \"segment\"`, `\"#12\"` for an unnamed node)",
                        still.join(", ")
                    )));
                }
            }
            Err(why) => {
                return Err(Error::InvalidInput(format!(
                    "{place}: no humanoid skeleton found: the bone names leave {} unmapped, and the hierarchy is not a plain \
                     humanoid tree ({why}); name the bones in ⟨map⟩ FILE (TOML, `\"bone name\" = \"segment\"`, `\"#12\"` \
                     for an unnamed node; segments: {})",
                    by_names.join(", "),
                    t.segments.iter().map(|s| s.name.as_str()).collect::<Vec<_>>().join(" ")
                )));
            }
        }
    }
    // inherited segment of every node: its own, else its nearest mapped ancestor's
    let seg_of = |i: usize| -> Option<usize> {
        let mut a = Some(i);
        while let Some(x) = a {
            if let Some(s) = direct[x] {
                return Some(s);
            }
            a = nodes[x].parent;
        }
        None
    };
    let mut unmapped: Vec<usize> = Vec::new();
    for r in &raws {
        if r.weights.is_empty() {
            let owner = if candidate[r.node] { Some(r.node) } else { nodes[r.node].parent };
            if owner.and_then(seg_of).is_none() {
                unmapped.push(owner.unwrap_or(r.node));
            }
        }
    }
    for i in 0..nodes.len() {
        if weighted[i] && candidate[i] && seg_of(i).is_none() {
            unmapped.push(i);
        }
    }
    unmapped.sort_unstable();
    unmapped.dedup();
    if !unmapped.is_empty() {
        let names: Vec<String> = unmapped.iter().map(|&i| label(&nodes, i)).collect();
        return Err(Error::InvalidInput(format!(
            "{place}: these bones carry geometry but map to no H-Anim segment (and have no mapped ancestor): {}; add them \
             to ⟨map⟩ FILE (TOML, `\"{}\" = \"l_hand\"`, segments: {})",
            names.join(", "),
            names[0],
            t.segments.iter().map(|s| s.name.as_str()).collect::<Vec<_>>().join(" ")
        )));
    }

    // representative node of each segment: the highest directly mapped one
    let ns = t.segments.len();
    let mut rep: Vec<Option<usize>> = vec![None; ns];
    for i in 0..nodes.len() {
        if let Some(s) = direct[i] {
            if rep[s].is_none_or(|r| nodes[i].depth < nodes[r].depth) {
                rep[s] = Some(i);
            }
        }
    }
    // facing: the character's left from its right hip (or shoulder) to its left one
    let side_pair = [("l_thigh", "r_thigh"), ("l_upperarm", "r_upperarm")].iter().find_map(|(l, r)| {
        let (l, r) = (rep[t.segment_index(l)?]?, rep[t.segment_index(r)?]?);
        let d = nodes[l].pos() - nodes[r].pos();
        Vec3::new(d.x, 0.0, d.z).try_normalize()
    });
    let left = side_pair.unwrap_or(Vec3::X);
    let forward = left.cross(Vec3::Y);
    let h = Mat3::from_cols(left, Vec3::Y, forward).transpose();
    let joints: Vec<Option<Vec3>> = rep.iter().map(|r| r.map(|i| h * nodes[i].pos())).collect();
    let directions: Vec<Option<Vec3>> = (0..ns)
        .map(|s| {
            let c = t.primary_child(s)?;
            let d = joints[c]? - joints[s]?;
            (d.length() > 0.0).then_some(d)
        })
        .collect();

    // parts and materials
    let mut materials: Vec<Material> = Vec::new();
    let mut mat_index: Vec<(Option<usize>, usize)> = Vec::new();
    let mut parts = Vec::new();
    for r in raws {
        let mi = match mat_index.iter().find(|(k, _)| *k == r.material) {
            Some(&(_, v)) => v,
            None => {
                let m = match r.material.and_then(|k| g.materials().nth(k)) {
                    Some(m) => {
                        let pbr = m.pbr_metallic_roughness();
                        Material {
                            name: m.name().map_or_else(|| format!("material{}", materials.len()), str::to_string),
                            base_color: pbr.base_color_factor(),
                            metallic: pbr.metallic_factor(),
                            roughness: pbr.roughness_factor(),
                            double_sided: m.double_sided(),
                        }
                    }
                    None => Material::plain("default", [0.8, 0.8, 0.8]),
                };
                materials.push(m);
                mat_index.push((r.material, materials.len() - 1));
                materials.len() - 1
            }
        };
        let influences: Vec<mesh::Influence> = if r.weights.is_empty() {
            let owner = if candidate[r.node] { r.node } else { nodes[r.node].parent.expect("checked above") };
            vec![mesh::rigid(seg_of(owner).expect("checked above")); r.positions.len()]
        } else {
            r.weights
                .iter()
                .map(|vw| {
                    let pairs: Vec<(usize, f64)> =
                        vw.iter().map(|&(j, w)| (seg_of(j).expect("weighted joints are mapped"), w)).collect();
                    mesh::influence(&pairs).expect("weights sum to 1")
                })
                .collect()
        };
        parts.push(Part {
            name: r.name,
            material: mi,
            positions: r.positions.iter().map(|&p| h * p).collect(),
            normals: r.normals.iter().map(|&n| h * n).collect(),
            influences,
            indices: r.indices,
        });
    }
    let bones =
        (0..nodes.len()).filter_map(|i| direct[i].map(|s| (label(&nodes, i), t.segments[s].name.clone()))).collect();
    Ok(SourceCharacter { parts, materials, joints, directions, bones, notes })
}

/// Area-weighted vertex normals of a triangle list.
fn smooth_normals(pos: &[Vec3], indices: &[u32]) -> Vec<Vec3> {
    let mut n = vec![Vec3::ZERO; pos.len()];
    for t in indices.chunks(3) {
        let [a, b, c] = [0, 1, 2].map(|k| t[k] as usize);
        let f = (pos[b] - pos[a]).cross(pos[c] - pos[a]);
        n[a] += f;
        n[b] += f;
        n[c] += f;
    }
    n.into_iter().map(|v| v.try_normalize().unwrap_or(Vec3::Y)).collect()
}

/// A buffer's URI: a base64 `data:` URI or a file next to the glTF.
fn read_uri(path: &Path, uri: &str) -> Result<Vec<u8>> {
    if let Some(rest) = uri.strip_prefix("data:") {
        let (_, data) = rest
            .split_once(";base64,")
            .ok_or_else(|| Error::InvalidInput(format!("{}: a data URI that is not base64", path.display())))?;
        return base64(data).ok_or_else(|| Error::InvalidInput(format!("{}: invalid base64 data URI", path.display())));
    }
    let file = path.parent().unwrap_or(Path::new(".")).join(uri.replace("%20", " "));
    std::fs::read(&file).map_err(|e| Error::io(&file, e))
}

fn base64(s: &str) -> Option<Vec<u8>> {
    let mut out = Vec::with_capacity(s.len() * 3 / 4);
    let (mut acc, mut bits) = (0u32, 0u32);
    for c in s.bytes() {
        let v = match c {
            b'A'..=b'Z' => c - b'A',
            b'a'..=b'z' => c - b'a' + 26,
            b'0'..=b'9' => c - b'0' + 52,
            b'+' | b'-' => 62,
            b'/' | b'_' => 63,
            b'=' | b'\n' | b'\r' | b' ' => continue,
            _ => return None,
        } as u32;
        acc = (acc << 6) | v;
        bits += 6;
        if bits >= 8 {
            bits -= 8;
            out.push((acc >> bits) as u8);
        }
    }
    Some(out)
}

/// `--map FILE`: TOML `"bone name" = "segment"` (a segment or joint name of
/// the template; `"#N"` names node N).
fn read_map(path: &Path, nodes: &[Node], t: &Template) -> Result<Vec<(usize, usize)>> {
    let place = path.display().to_string();
    let text = std::fs::read_to_string(path).map_err(|e| Error::io(path, e))?;
    let table: toml::Table =
        toml::from_str(&text).map_err(|e| Error::InvalidInput(format!("{place}: {}", e.message())))?;
    let names: Vec<String> = (0..nodes.len()).filter(|&i| nodes[i].in_scene).map(|i| label(nodes, i)).collect();
    let mut out = Vec::new();
    for (key, value) in &table {
        let Some(v) = value.as_str() else {
            return Err(Error::InvalidInput(format!("{place}: {key:?}: the value must be a segment name (a string)")));
        };
        let node = (0..nodes.len()).find(|&i| nodes[i].in_scene && label(nodes, i) == *key).ok_or_else(|| {
            let hint = did_you_mean(key, names.iter().map(String::as_str))
                .map(|d| format!(" (did you mean {d:?}?)"))
                .unwrap_or_default();
            Error::InvalidInput(format!("{place}: bone {key:?} is not a node of the character's scene{hint}"))
        })?;
        let seg = t.segment_index(v).or_else(|| t.joint_index(v)).ok_or_else(|| {
            let all = t.segments.iter().map(|s| s.name.as_str()).chain(t.segments.iter().map(|s| s.joint.as_str()));
            let hint = did_you_mean(v, all).map(|d| format!(" (did you mean {d:?}?)")).unwrap_or_default();
            Error::InvalidInput(format!("{place}: {key:?} = {v:?}: not a segment or joint of the template{hint}"))
        })?;
        out.push((node, seg));
    }
    Ok(out)
}

/// The built-in name table: a bone's name, normalised (lower case, letters
/// and digits only, without rig prefixes such as `mixamorig:`), split into
/// its side (`Left…`, `…Left`, `….L`, `L_…`, or a trailing `L`/`R` as in
/// RobotExpressive's `UpperLegL`) and a base name.
const SIDED: &[(&str, &str)] = &[
    ("upleg", "thigh"),
    ("upperleg", "thigh"),
    ("thigh", "thigh"),
    ("leg", "calf"),
    ("lowerleg", "calf"),
    ("calf", "calf"),
    ("shin", "calf"),
    ("knee", "calf"),
    ("foot", "foot"),
    ("ankle", "foot"),
    ("shoulder", "clavicle"),
    ("clavicle", "clavicle"),
    ("collar", "clavicle"),
    ("arm", "upperarm"),
    ("upperarm", "upperarm"),
    ("forearm", "forearm"),
    ("lowerarm", "forearm"),
    ("elbow", "forearm"),
    ("hand", "hand"),
    ("wrist", "hand"),
    ("palm", "hand"),
    ("palm1", "hand"),
    ("palm2", "hand"),
    ("palm3", "hand"),
];

const CENTRE: &[(&str, &str)] = &[
    ("hips", "pelvis"),
    ("hip", "pelvis"),
    ("pelvis", "pelvis"),
    ("body", "pelvis"),
    ("spine", "l5"),
    ("spine0", "l5"),
    ("abdomen", "l5"),
    ("lowerback", "l5"),
    ("spine1", "l1"),
    ("spine2", "chest"),
    ("spine3", "chest"),
    ("chest", "chest"),
    ("upperchest", "chest"),
    ("torso1", "chest"),
    ("neck", "c7"),
    ("neck1", "c7"),
    ("neck2", "c4"),
    ("head", "skull"),
];

/// The template segment a bone name stands for, by the built-in table.
pub fn by_name(name: &str, t: &Template) -> Option<usize> {
    let seg = table_segment(name)?;
    t.segment_index(&seg)
}

/// The H-Anim segment name of a bone name by the built-in table.
pub fn table_segment(name: &str) -> Option<String> {
    let lower = name.to_lowercase();
    let mut s = lower.as_str();
    for prefix in
        ["mixamorig:", "mixamorig_", "mixamorig", "armature|", "def-", "def_", "bip001 ", "bip01 ", "bip001", "bip01"]
    {
        if let Some(r) = s.strip_prefix(prefix) {
            s = r;
        }
    }
    // explicit side markers with separators: thigh.l, thigh_l, l_thigh, l.thigh
    let mut side: Option<char> = None;
    let mut body = s.to_string();
    for (sep_side, c) in
        [(".l", 'l'), ("_l", 'l'), (" l", 'l'), ("-l", 'l'), (".r", 'r'), ("_r", 'r'), (" r", 'r'), ("-r", 'r')]
    {
        if let Some(r) = s.strip_suffix(sep_side) {
            side = Some(c);
            body = r.to_string();
            break;
        }
    }
    if side.is_none() {
        for (pre, c) in [("l_", 'l'), ("l.", 'l'), ("l ", 'l'), ("r_", 'r'), ("r.", 'r'), ("r ", 'r')] {
            if let Some(r) = s.strip_prefix(pre) {
                side = Some(c);
                body = r.to_string();
                break;
            }
        }
    }
    let norm: String = body.chars().filter(|c| c.is_ascii_alphanumeric()).collect();
    let sided = |base: &str| SIDED.iter().find(|(k, _)| *k == base).map(|(_, v)| *v);
    let centre = |base: &str| CENTRE.iter().find(|(k, _)| *k == base).map(|(_, v)| *v);
    if let Some(c) = side {
        return sided(&norm).map(|v| format!("{c}_{v}"));
    }
    for (word, c) in [("left", 'l'), ("right", 'r')] {
        if let Some(base) = norm.strip_prefix(word).or_else(|| norm.strip_suffix(word)) {
            if let Some(v) = sided(base) {
                return Some(format!("{c}_{v}"));
            }
        }
    }
    if let Some(v) = centre(&norm) {
        return Some(v.to_string());
    }
    // a bare trailing or leading L/R: UpperLegL, lthigh
    for c in ['l', 'r'] {
        if let Some(v) = norm.strip_suffix(c).and_then(sided) {
            return Some(format!("{c}_{v}"));
        }
        if let Some(v) = norm.strip_prefix(c).and_then(sided) {
            return Some(format!("{c}_{v}"));
        }
    }
    None
}

/// Maps an unnamed (or unknown) skeleton by its shape: the pelvis is the
/// highest joint with two branches reaching the floor (the legs) and one
/// going up (the spine); the spine runs up to the first joint with three or
/// more branches (the chest), whose two widest branches are the arms and
/// whose highest is the neck. An arm chain of 3 joints is upper arm,
/// forearm, hand (4: clavicle first); a leg chain of 3 is thigh, shin, foot
/// (4: toes last, moving with the foot); a neck chain ends with the head
/// (`c7`, `c4` before it); joints between pelvis and chest are `l5, l1,
/// t10`. Left is told from right by the facing (toes forward, else glTF's
/// +Z) and the side each limb lies on. `Err` says what was not found.
fn resolve_hierarchy(
    nodes: &[Node],
    candidate: &[bool],
    weighted: &[bool],
    t: &Template,
) -> std::result::Result<Vec<(usize, usize)>, String> {
    let n = nodes.len();
    // the tree of candidate joints
    let tparent: Vec<Option<usize>> = (0..n)
        .map(|i| {
            let mut a = nodes[i].parent;
            while let Some(p) = a {
                if candidate[p] {
                    return Some(p);
                }
                a = nodes[p].parent;
            }
            None
        })
        .collect();
    let mut kids: Vec<Vec<usize>> = vec![Vec::new(); n];
    for i in 0..n {
        if candidate[i] {
            if let Some(p) = tparent[i] {
                kids[p].push(i);
            }
        }
    }
    let members: Vec<usize> = (0..n).filter(|&i| candidate[i]).collect();
    if members.len() < 10 {
        return Err(format!("{} joints, a humanoid needs at least 10", members.len()));
    }
    let ys: Vec<f64> = members.iter().map(|&i| nodes[i].pos().y).collect();
    let height =
        ys.iter().copied().fold(f64::NEG_INFINITY, f64::max) - ys.iter().copied().fold(f64::INFINITY, f64::min);
    if !(height > 0.0) {
        return Err("the joints do not span any height".into());
    }
    let subtree = |root: usize| -> Vec<usize> {
        let mut out = vec![root];
        let mut k = 0;
        while k < out.len() {
            out.extend(kids[out[k]].iter().copied());
            k += 1;
        }
        out
    };
    let sub_min_y = |c: usize| subtree(c).iter().map(|&i| nodes[i].pos().y).fold(f64::INFINITY, f64::min);
    let sub_max_y = |c: usize| subtree(c).iter().map(|&i| nodes[i].pos().y).fold(f64::NEG_INFINITY, f64::max);
    let mut order = members.clone();
    order.sort_by_key(|&i| (nodes[i].depth, i));
    let mut pelvis = None;
    for &i in &order {
        if kids[i].len() < 3 {
            continue;
        }
        let y = nodes[i].pos().y;
        let mut legs: Vec<usize> = kids[i].iter().copied().filter(|&c| sub_min_y(c) < y - 0.25 * height).collect();
        let ups: Vec<usize> =
            kids[i].iter().copied().filter(|&c| !legs.contains(&c) && sub_max_y(c) > y + 0.15 * height).collect();
        if legs.len() >= 2 && !ups.is_empty() {
            legs.sort_by(|&a, &b| sub_min_y(a).total_cmp(&sub_min_y(b)).then(a.cmp(&b)));
            legs.truncate(2);
            let spine = *ups
                .iter()
                .max_by(|&&a, &&b| sub_max_y(a).total_cmp(&sub_max_y(b)).then(b.cmp(&a)))
                .expect("non-empty");
            pelvis = Some((i, legs, spine));
            break;
        }
    }
    let Some((pelvis, legs, spine_start)) = pelvis else {
        return Err("no joint with two legs reaching down and a spine going up".into());
    };
    // spine up to the chest
    let mut spine = Vec::new();
    let mut x = spine_start;
    let chest = loop {
        match kids[x].len() {
            k if k >= 3 => break x,
            1 => {
                spine.push(x);
                x = kids[x][0];
            }
            _ => return Err(format!("the spine ends at {} without branching into arms and a neck", label(nodes, x))),
        }
    };
    let cpos = nodes[chest].pos();
    let reach = |c: usize| {
        subtree(c)
            .iter()
            .map(|&i| {
                let d = nodes[i].pos() - cpos;
                (d.x * d.x + d.z * d.z).sqrt()
            })
            .fold(0.0, f64::max)
    };
    let mut branches = kids[chest].clone();
    branches.sort_by(|&a, &b| reach(b).total_cmp(&reach(a)).then(a.cmp(&b)));
    let arms = [branches[0], branches[1]];
    let neck_start = branches[2..]
        .iter()
        .copied()
        .filter(|&c| sub_max_y(c) > cpos.y)
        .max_by(|&a, &b| sub_max_y(a).total_cmp(&sub_max_y(b)).then(b.cmp(&a)))
        .ok_or("the chest has no branch going up to a head")?;
    let chain = |start: usize| -> Vec<usize> {
        let mut c = vec![start];
        let mut x = start;
        while kids[x].len() == 1 {
            x = kids[x][0];
            c.push(x);
        }
        while c.len() > 1 && !weighted[*c.last().expect("non-empty")] {
            c.pop();
        }
        c
    };
    let arm_chains = arms.map(chain);
    let leg_chains = [chain(legs[0]), chain(legs[1])];
    let neck = chain(neck_start);
    for a in &arm_chains {
        if !(3..=4).contains(&a.len()) {
            return Err(format!(
                "the arm from {} has {} joints before the hand branches, expected 3 (upper arm, forearm, hand) or 4 (with the clavicle)",
                label(nodes, a[0]),
                a.len()
            ));
        }
    }
    for l in &leg_chains {
        if !(3..=4).contains(&l.len()) {
            return Err(format!(
                "the leg from {} has {} joints, expected 3 (thigh, shin, foot) or 4 (with the toes)",
                label(nodes, l[0]),
                l.len()
            ));
        }
    }
    // facing from the feet (ankle to toes), else +Z
    let mut fwd = Vec3::ZERO;
    for l in &leg_chains {
        if l.len() == 4 {
            let d = nodes[l[3]].pos() - nodes[l[2]].pos();
            fwd += Vec3::new(d.x, 0.0, d.z);
        }
    }
    let fwd = fwd.try_normalize().unwrap_or(Vec3::Z);
    let left = Vec3::Y.cross(fwd);
    let side = |a: usize, b: usize, of: Vec3| -> std::result::Result<bool, String> {
        let (da, db) = ((nodes[a].pos() - of).dot(left), (nodes[b].pos() - of).dot(left));
        if (da - db).abs() < 1e-6 * height {
            return Err(format!("{} and {} lie on the same side", label(nodes, a), label(nodes, b)));
        }
        Ok(da > db)
    };
    let ppos = nodes[pelvis].pos();
    let legs_lr = if side(leg_chains[0][0], leg_chains[1][0], ppos)? { [0, 1] } else { [1, 0] };
    let arms_lr = if side(arm_chains[0][0], arm_chains[1][0], cpos)? { [0, 1] } else { [1, 0] };
    let mut out: Vec<(usize, usize)> = Vec::new();
    let mut put = |node: usize, seg: &str| {
        if let Some(s) = t.segment_index(seg) {
            out.push((node, s));
        }
    };
    put(pelvis, "pelvis");
    for (k, &s) in spine.iter().take(3).enumerate() {
        put(s, ["l5", "l1", "t10"][k]);
    }
    put(chest, "chest");
    for (side_name, &k) in ["l", "r"].iter().zip(&legs_lr) {
        let l = &leg_chains[k];
        for (j, stem) in ["thigh", "calf", "foot"].iter().enumerate() {
            put(l[j], &format!("{side_name}_{stem}"));
        }
    }
    for (side_name, &k) in ["l", "r"].iter().zip(&arms_lr) {
        let a = &arm_chains[k];
        let stems: &[&str] =
            if a.len() == 4 { &["clavicle", "upperarm", "forearm", "hand"] } else { &["upperarm", "forearm", "hand"] };
        for (j, stem) in stems.iter().enumerate() {
            put(a[j], &format!("{side_name}_{stem}"));
        }
    }
    let head = *neck.last().expect("non-empty");
    for (k, &x) in neck[..neck.len() - 1].iter().take(2).enumerate() {
        put(x, ["c7", "c4"][k]);
    }
    put(head, "skull");
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::table_segment;

    #[test]
    fn name_table() {
        for (name, seg) in [
            ("mixamorig:LeftUpLeg", "l_thigh"),
            ("mixamorig:RightLeg", "r_calf"),
            ("mixamorig:LeftShoulder", "l_clavicle"),
            ("mixamorig:LeftArm", "l_upperarm"),
            ("mixamorig:LeftForeArm", "l_forearm"),
            ("mixamorig:Hips", "pelvis"),
            ("mixamorig:Spine2", "chest"),
            ("UpperLegL", "l_thigh"),
            ("LowerLegR", "r_calf"),
            ("FootL", "l_foot"),
            ("ShoulderR", "r_clavicle"),
            ("UpperArmL", "l_upperarm"),
            ("LowerArmL", "l_forearm"),
            ("Palm1L", "l_hand"),
            ("Torso_1", "chest"),
            ("Head", "skull"),
            ("thigh.L", "l_thigh"),
            ("forearm_R", "r_forearm"),
            ("L_Hand", "l_hand"),
        ] {
            assert_eq!(table_segment(name).as_deref(), Some(seg), "{name}");
        }
        for name in
            ["Torso", "Head_1", "LegL_mesh", "Middle1L", "PoleTargetL", "Bone", "Shoulder", "mixamorig:LeftToeBase"]
        {
            assert_eq!(table_segment(name), None, "{name}");
        }
    }
}
