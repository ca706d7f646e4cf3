//! `DIR/character.usda` (`--export usd`): the character and its motion as
//! UsdSkel, the skeletal animation schema of USD (film, VFX and game
//! pipelines: Houdini, Omniverse, Blender, Maya, Unreal, Apple's tools;
//! docs/formats.md, "character.usda").
//!
//! One text layer, Y-up (`upAxis`), metres (`metersPerUnit = 1`), one time
//! code per frame (`timeCodesPerSecond` = the take's rate):
//! - `/Character`, a `SkelRoot`;
//! - `/Character/Skeleton`, a `Skeleton`: the BVH's joints (paths in its
//!   hierarchy, End Sites as `JOINT_end` leaves), rest and bind transforms
//!   the rest T-pose of the glTF character (identity rotations, the BVH's
//!   OFFSETs, the root at `(0, h, 0)` with the lowest vertex on `y = 0`);
//! - `/Character/Motion`, a `SkelAnimation` bound to it: per time code every
//!   joint's translation (the root's position, the others' OFFSETs) and
//!   rotation (the BVH's), scales 1; with another `--up` the world is turned
//!   as in the glTF file ([`crate::export::character::up_rotation`]);
//! - one `Mesh` per piece of the character of `character.glb` (its joint
//!   indices and weights through `SkelBindingAPI`) with a `UsdPreviewSurface`
//!   material; none with `--character none`.
//!
//! Written by hand: the text format is plain and Pixar's own reader checks it
//! in the tests; the pure-Rust USD crates on crates.io bring a composition
//! engine this one layer does not need.

use crate::error::Result;
use crate::export::bvh::{global_rotations, rest_offsets};
use crate::export::character::{up_rotation, Mesh, RestSkeleton};
use crate::export::{Context, ExportOptions, Exporter, Needs};
use crate::maths::{Quat, Vec3};
use crate::solve::Solution;
use std::fmt::Write as _;
use std::path::Path;

pub struct Usd;

impl Exporter for Usd {
    fn name(&self) -> &'static str {
        "usd"
    }
    fn description(&self) -> &'static str {
        "character.usda: the character and its motion as UsdSkel (SkelRoot, Skeleton, SkelAnimation, skinned meshes)"
    }
    fn default_on(&self) -> bool {
        false
    }
    fn files(&self, _: &ExportOptions) -> Vec<&'static str> {
        vec!["character.usda"]
    }
    fn needs(&self) -> Needs {
        Needs { character: true, figures: false }
    }
    fn write(&self, ctx: &Context, dir: &Path) -> Result<()> {
        let mesh = ctx.character().map(|c| &c.mesh);
        let text = render(ctx.sol, mesh, up_rotation(ctx.options.character.up));
        crate::io::fs::write_atomic(&dir.join("character.usda"), text.as_bytes())
    }
}

/// Writes the USD layer at `path`, atomically, with the character of
/// `opts` (fitted here; none with `--character none`).
pub fn write(sol: &Solution, opts: &ExportOptions, path: &Path) -> Result<()> {
    let mesh = crate::export::character::render_with_mesh(sol, &opts.character)?.map(|(_, _, m)| m);
    let text = render(sol, mesh.as_ref(), up_rotation(opts.character.up));
    crate::io::fs::write_atomic(path, text.as_bytes())
}

/// A USD prim name from a joint or piece name: letters, digits and `_`,
/// not starting with a digit.
fn ident(s: &str) -> String {
    let mut out: String = s.chars().map(|c| if c.is_ascii_alphanumeric() { c } else { '_' }).collect();
    if out.is_empty() || out.starts_with(|c: char| c.is_ascii_digit()) {
        out.insert(0, '_');
    }
    out
}

/// The skeleton's joints: segments in the BVH's depth-first order, each
/// leaf's End Site after its children; the path of each, the segment of
/// each (None for an End Site), and each segment's joint index.
struct Joints {
    paths: Vec<String>,
    segment: Vec<Option<usize>>,
    /// Rest translation relative to the parent joint (the root's: its place).
    rest: Vec<Vec3>,
    index_of_segment: Vec<usize>,
}

fn joints(sol: &Solution, rest: &RestSkeleton, lift: f64) -> Joints {
    let cal = &sol.subject;
    let t = &cal.template;
    let offsets = rest_offsets(cal);
    let mut j = Joints { paths: vec![], segment: vec![], rest: vec![], index_of_segment: vec![0; t.segments.len()] };
    fn visit(s: usize, prefix: &str, sol: &Solution, rest: &RestSkeleton, offsets: &[Vec3], lift: f64, j: &mut Joints) {
        let seg = &sol.subject.template.segments[s];
        let path = if prefix.is_empty() { ident(&seg.joint) } else { format!("{prefix}/{}", ident(&seg.joint)) };
        j.index_of_segment[s] = j.paths.len();
        j.paths.push(path.clone());
        j.segment.push(Some(s));
        j.rest.push(if seg.parent.is_some() { offsets[s] } else { Vec3::new(0.0, lift, 0.0) });
        for &c in &seg.children {
            visit(c, &path, sol, rest, offsets, lift, j);
        }
        if let Some(e) = rest.ends[s] {
            j.paths.push(format!("{path}/{}", ident(&format!("{}_end", seg.joint))));
            j.segment.push(None);
            j.rest.push(e - rest.joints[s]);
        }
    }
    visit(0, "", sol, rest, &offsets, lift, &mut j);
    j
}

fn f3(v: Vec3) -> String {
    format!("({}, {}, {})", v.x as f32, v.y as f32, v.z as f32)
}

fn translate(v: Vec3) -> String {
    format!("( (1, 0, 0, 0), (0, 1, 0, 0), (0, 0, 1, 0), ({}, {}, {}, 1) )", v.x, v.y, v.z)
}

fn tokens(items: &[String]) -> String {
    let q: Vec<String> = items.iter().map(|s| format!("\"{s}\"")).collect();
    format!("[{}]", q.join(", "))
}

/// The layer's text.
pub fn render(sol: &Solution, mesh: Option<&Mesh>, u: Quat) -> String {
    let cal = &sol.subject;
    let rest = RestSkeleton::new(cal);
    let lift = mesh.map_or_else(|| -floor(&rest), |m| m.lift);
    let js = joints(sol, &rest, lift);
    let mut out = String::with_capacity(1 << 20);
    let fps = sol.fps;
    let _ = write!(
        out,
        "#usda 1.0\n(\n    defaultPrim = \"Character\"\n    doc = \"bodycal {}: {} frames\"\n    endTimeCode = {}\n    framesPerSecond = {fps}\n    metersPerUnit = 1\n    startTimeCode = 0\n    timeCodesPerSecond = {fps}\n    upAxis = \"Y\"\n)\n\n",
        env!("CARGO_PKG_VERSION"),
        sol.frames,
        sol.frames.saturating_sub(1)
    );
    out.push_str("def SkelRoot \"Character\"\n{\n");
    // skeleton: bind = rest world transforms (translations only)
    let mut world = vec![Vec3::ZERO; js.paths.len()];
    for (k, p) in js.paths.iter().enumerate() {
        let parent = p.rfind('/').map(|i| js.paths.iter().position(|q| q == &p[..i]).expect("parent path"));
        world[k] = parent.map_or(Vec3::ZERO, |q| world[q]) + js.rest[k];
    }
    let bind: Vec<String> = world.iter().map(|w| translate(*w)).collect();
    let restm: Vec<String> = js.rest.iter().map(|r| translate(*r)).collect();
    let _ = write!(
        out,
        "    def Skeleton \"Skeleton\" (\n        prepend apiSchemas = [\"SkelBindingAPI\"]\n    )\n    {{\n        uniform matrix4d[] bindTransforms = [{}]\n        uniform token[] joints = {}\n        uniform matrix4d[] restTransforms = [{}]\n        rel skel:animationSource = </Character/Motion>\n    }}\n\n",
        bind.join(", "),
        tokens(&js.paths),
        restm.join(", ")
    );
    animation(&mut out, sol, &js, u);
    if let Some(m) = mesh {
        meshes(&mut out, m, &js);
    }
    out.push_str("}\n");
    out
}

/// The lowest height of the rest skeleton (joints and End Sites), root at the origin.
fn floor(rest: &RestSkeleton) -> f64 {
    rest.joints.iter().chain(rest.ends.iter().flatten()).map(|p| p.y).fold(0.0, f64::min)
}

/// `/Character/Motion`: the segments' joints, per time code.
fn animation(out: &mut String, sol: &Solution, js: &Joints, u: Quat) {
    let cal = &sol.subject;
    let t = &cal.template;
    let offsets = rest_offsets(cal);
    let order: Vec<usize> = js.segment.iter().flatten().copied().collect();
    let paths: Vec<String> = order.iter().map(|&s| js.paths[js.index_of_segment[s]].clone()).collect();
    let _ =
        write!(out, "    def SkelAnimation \"Motion\"\n    {{\n        uniform token[] joints = {}\n", tokens(&paths));
    let mut translations = String::from("        float3[] translations.timeSamples = {\n");
    let mut rotations = String::from("        quatf[] rotations.timeSamples = {\n");
    let mut prev: Vec<Option<Quat>> = vec![None; order.len()];
    for f in 0..sol.frames {
        let fr = sol.joined_frame(f);
        let g = global_rotations(cal, fr);
        let _ = write!(translations, "            {f}: [");
        let _ = write!(rotations, "            {f}: [");
        for (k, &s) in order.iter().enumerate() {
            let (tr, q) = match t.segments[s].parent {
                None => (u * fr[s].apply(cal.segments[s].proximal), u * g[s]),
                Some(p) => (offsets[s], g[p].conjugate() * g[s]),
            };
            // the sign nearest the previous frame's (smooth interpolation)
            let mut q = q.normalize();
            if prev[k].map_or(q.w < 0.0, |p| p.dot(q) < 0.0) {
                q = -q;
            }
            prev[k] = Some(q);
            let sep = if k == 0 { "" } else { ", " };
            let _ = write!(translations, "{sep}{}", f3(tr));
            let _ = write!(rotations, "{sep}({}, {}, {}, {})", q.w as f32, q.x as f32, q.y as f32, q.z as f32);
        }
        translations.push_str("],\n");
        rotations.push_str("],\n");
    }
    translations.push_str("        }\n");
    rotations.push_str("        }\n");
    out.push_str(&rotations);
    let ones = vec!["(1, 1, 1)"; order.len()];
    let _ = writeln!(out, "        half3[] scales = [{}]", ones.join(", "));
    out.push_str(&translations);
    out.push_str("    }\n\n");
}

/// The character's pieces, skinned, and their materials.
fn meshes(out: &mut String, m: &Mesh, js: &Joints) {
    let mut names: Vec<String> = Vec::new();
    for part in &m.parts {
        let mut name = ident(&part.name);
        while names.contains(&name) {
            name.push('_');
        }
        names.push(name);
    }
    let materials: Vec<String> =
        m.materials.iter().enumerate().map(|(k, mat)| format!("{}_{k}", ident(&mat.name))).collect();
    for (part, name) in m.parts.iter().zip(&names) {
        let (lo, hi) =
            part.positions.iter().fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), p| (lo.min(*p), hi.max(*p)));
        let _ = write!(
            out,
            "    def Mesh \"{name}\" (\n        prepend apiSchemas = [\"SkelBindingAPI\", \"MaterialBindingAPI\"]\n    )\n    {{\n        float3[] extent = [{}, {}]\n",
            f3(lo),
            f3(hi)
        );
        let counts = vec!["3"; part.indices.len() / 3];
        let _ = writeln!(out, "        int[] faceVertexCounts = [{}]", counts.join(", "));
        let idx: Vec<String> = part.indices.iter().map(|i| i.to_string()).collect();
        let _ = writeln!(out, "        int[] faceVertexIndices = [{}]", idx.join(", "));
        if let Some(k) = materials.get(part.material) {
            let _ = writeln!(out, "        rel material:binding = </Character/Materials/{k}>");
        }
        let nrm: Vec<String> = part.normals.iter().map(|n| f3(*n)).collect();
        let _ = writeln!(
            out,
            "        normal3f[] normals = [{}] (\n            interpolation = \"vertex\"\n        )",
            nrm.join(", ")
        );
        let pts: Vec<String> = part.positions.iter().map(|p| f3(*p)).collect();
        let _ = writeln!(out, "        point3f[] points = [{}]", pts.join(", "));
        let (mut ji, mut jw) = (Vec::new(), Vec::new());
        for inf in &part.influences {
            for &(s, w) in inf {
                ji.push(js.index_of_segment[s].to_string());
                jw.push(format!("{}", w as f32));
            }
        }
        let _ = writeln!(out, "        matrix4d primvars:skel:geomBindTransform = {}", translate(Vec3::ZERO));
        let _ = writeln!(
            out,
            "        int[] primvars:skel:jointIndices = [{}] (\n            elementSize = 4\n            interpolation = \"vertex\"\n        )",
            ji.join(", ")
        );
        let _ = writeln!(
            out,
            "        float[] primvars:skel:jointWeights = [{}] (\n            elementSize = 4\n            interpolation = \"vertex\"\n        )",
            jw.join(", ")
        );
        let _ = writeln!(out, "        rel skel:skeleton = </Character/Skeleton>");
        out.push_str("        uniform token subdivisionScheme = \"none\"\n    }\n\n");
    }
    out.push_str("    def Scope \"Materials\"\n    {\n");
    for (mat, name) in m.materials.iter().zip(&materials) {
        let [r, g, b, a] = mat.base_color;
        let _ = write!(
            out,
            "        def Material \"{name}\"\n        {{\n            token outputs:surface.connect = </Character/Materials/{name}/Surface.outputs:surface>\n\n            def Shader \"Surface\"\n            {{\n                uniform token info:id = \"UsdPreviewSurface\"\n                color3f inputs:diffuseColor = ({r}, {g}, {b})\n                float inputs:metallic = {}\n                float inputs:opacity = {a}\n                float inputs:roughness = {}\n                token outputs:surface\n            }}\n        }}\n",
            mat.metallic,
            mat.roughness
        );
    }
    out.push_str("    }\n");
}
