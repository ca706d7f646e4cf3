//! The XML of `model.osim` (OpenSim 4 document, version 40600): bodies,
//! joints with their offset frames and coordinates, a cylinder along each
//! bone for display, and the virtual markers.

use super::{euler_xyz, Kind, ModelJoint, Motion};
use crate::export::bvh::rest_offsets;
use crate::export::character::RestSkeleton;
use crate::export::markers::{marker_labels, MarkerOptions};
use crate::maths::{swing, Quat, Vec3};
use crate::solve::Solution;

/// A name OpenSim accepts for a component: no `\ * + / `, spaces or tabs
/// (each becomes `_`), XML-escaped.
fn esc(s: &str) -> String {
    let s: String = s.chars().map(|c| if "\\*+/".contains(c) || c.is_whitespace() { '_' } else { c }).collect();
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

/// A component path: each name as [`esc`] writes it.
fn esc_path(p: &str) -> String {
    p.split('/').map(esc).collect::<Vec<_>>().join("/")
}

fn v3(v: Vec3) -> String {
    format!("{} {} {}", v.x, v.y, v.z)
}

fn orientation(q: Quat) -> String {
    let [a, b, c] = euler_xyz(q);
    format!("{a} {b} {c}")
}

/// Appends lines with tab indentation.
struct Xml(String);

impl Xml {
    fn line(&mut self, depth: usize, text: &str) {
        for _ in 0..depth {
            self.0.push('\t');
        }
        self.0.push_str(text);
        self.0.push('\n');
    }
    fn value(&mut self, depth: usize, tag: &str, value: &str) {
        self.line(depth, &format!("<{tag}>{value}</{tag}>"));
    }
    fn offset_frame(
        &mut self,
        depth: usize,
        name: &str,
        parent: &str,
        at: Vec3,
        q: Quat,
        geometry: Option<(f64, f64)>,
    ) {
        self.line(depth, &format!("<PhysicalOffsetFrame name=\"{}\">", esc(name)));
        if let Some((radius, half)) = geometry {
            self.line(depth + 1, "<attached_geometry>");
            self.line(depth + 2, &format!("<Cylinder name=\"{}_geometry\">", esc(name)));
            self.value(depth + 3, "radius", &radius.to_string());
            self.value(depth + 3, "half_height", &half.to_string());
            self.line(depth + 2, "</Cylinder>");
            self.line(depth + 1, "</attached_geometry>");
        }
        self.value(depth + 1, "socket_parent", &esc_path(parent));
        self.value(depth + 1, "translation", &v3(at));
        self.value(depth + 1, "orientation", &orientation(q));
        self.line(depth, "</PhysicalOffsetFrame>");
    }
}

/// The model's XML.
pub fn render(sol: &Solution, joints: &[ModelJoint], motion: &Motion, markers: &MarkerOptions) -> String {
    let cal = &sol.subject;
    let t = &cal.template;
    let rest = RestSkeleton::new(cal);
    let offsets = rest_offsets(cal);
    let mut x = Xml(String::with_capacity(64 * 1024));
    x.line(0, "<?xml version=\"1.0\" encoding=\"UTF-8\" ?>");
    x.line(0, "<OpenSimDocument Version=\"40600\">");
    x.line(1, &format!("<Model name=\"{}\">", esc(&format!("bodycal {}", t.name))));
    x.value(
        2,
        "credits",
        &esc(&format!("bodycal {}: calibrated skeleton of {} frames", env!("CARGO_PKG_VERSION"), sol.frames)),
    );
    x.value(2, "length_units", "meters");
    x.value(2, "force_units", "N");
    x.value(2, "gravity", "0 -9.80665 0");
    x.line(2, "<Ground name=\"ground\" />");
    // bodies: placeholder inertia (a kinematic model), a cylinder along the bone
    x.line(2, "<BodySet name=\"bodyset\">");
    x.line(3, "<objects>");
    for j in joints {
        let seg = &t.segments[j.segment];
        let bone = rest.bone_end[j.segment].map(|e| e - rest.joints[j.segment]).filter(|b| b.length() > 1e-6);
        x.line(4, &format!("<Body name=\"{}\">", esc(&seg.name)));
        x.value(5, "mass", "1");
        x.value(5, "mass_center", &v3(bone.map_or(Vec3::ZERO, |b| b * 0.5)));
        x.value(5, "inertia", "0.01 0.01 0.01 0 0 0");
        if let Some(b) = bone {
            let len = b.length();
            x.line(5, "<components>");
            let radius = (0.08 * len).clamp(0.008, 0.03);
            x.offset_frame(
                6,
                &format!("{}_bone", seg.name),
                "..",
                b * 0.5,
                swing(Vec3::Y, b),
                Some((radius, len * 0.5)),
            );
            x.line(5, "</components>");
        }
        x.line(4, "</Body>");
    }
    x.line(3, "</objects>");
    x.line(2, "</BodySet>");
    // joints
    x.line(2, "<JointSet name=\"jointset\">");
    x.line(3, "<objects>");
    let mut k = 0;
    for j in joints {
        let seg = &t.segments[j.segment];
        let tag = match j.kind {
            Kind::Free => "FreeJoint",
            Kind::Ball => "BallJoint",
            Kind::Pin(_) => "PinJoint",
            Kind::Weld(_) => "WeldJoint",
        };
        let (parent_name, parent_path) = match seg.parent {
            Some(p) => (t.segments[p].name.clone(), format!("/bodyset/{}", t.segments[p].name)),
            None => ("ground".to_string(), "/ground".to_string()),
        };
        let (pf, cf) = (format!("{parent_name}_offset"), format!("{}_offset", seg.name));
        x.line(4, &format!("<{tag} name=\"{}\">", esc(&seg.joint)));
        x.value(5, "socket_parent_frame", &esc(&pf));
        x.value(5, "socket_child_frame", &esc(&cf));
        if !j.coordinates.is_empty() {
            x.line(5, "<coordinates>");
            for c in &j.coordinates {
                let (lo, hi) = motion.range(k);
                let translational = motion.translational[k];
                let pad = if translational { 1.0 } else { std::f64::consts::PI };
                // NOTE: the root stands on the floor in the default pose
                let default = if c.ends_with("_ty") { -floor(&rest) } else { 0.0 };
                x.line(6, &format!("<Coordinate name=\"{}\">", esc(c)));
                x.value(7, "default_value", &default.to_string());
                x.value(7, "range", &format!("{} {}", lo.min(-pad).min(default), hi.max(pad).max(default)));
                x.value(7, "clamped", "false");
                x.value(7, "locked", "false");
                x.line(6, "</Coordinate>");
                k += 1;
            }
            x.line(5, "</coordinates>");
        }
        let (at, q_parent, q_child) = match j.kind {
            Kind::Free => (Vec3::ZERO, Quat::IDENTITY, Quat::IDENTITY),
            Kind::Ball => (offsets[j.segment], Quat::IDENTITY, Quat::IDENTITY),
            Kind::Pin(q) => (offsets[j.segment], q, q),
            Kind::Weld(w) => (offsets[j.segment], w, Quat::IDENTITY),
        };
        x.line(5, "<frames>");
        x.offset_frame(6, &pf, &parent_path, at, q_parent, None);
        x.offset_frame(6, &cf, &format!("/bodyset/{}", seg.name), Vec3::ZERO, q_child, None);
        x.line(5, "</frames>");
        x.line(4, &format!("</{tag}>"));
    }
    x.line(3, "</objects>");
    x.line(2, "</JointSet>");
    // markers: the joint centres at the body origins, the sensors' origins in their segments
    x.line(2, "<MarkerSet name=\"markerset\">");
    x.line(3, "<objects>");
    let labels = marker_labels(cal, markers);
    let ns = t.segments.len();
    let mut place: Vec<(usize, Vec3)> = (0..ns).map(|s| (s, Vec3::ZERO)).collect();
    if markers.sensors {
        for (s, seg) in cal.segments.iter().enumerate() {
            if seg.sensor.is_some() {
                place.push((s, seg.rest * -seg.proximal));
            }
        }
    }
    for (label, (s, at)) in labels.iter().zip(place) {
        x.line(4, &format!("<Marker name=\"{}\">", esc(label)));
        x.value(5, "socket_parent_frame", &esc_path(&format!("/bodyset/{}", t.segments[s].name)));
        x.value(5, "location", &v3(at));
        x.value(5, "fixed", "true");
        x.line(4, "</Marker>");
    }
    x.line(3, "</objects>");
    x.line(2, "</MarkerSet>");
    x.line(1, "</Model>");
    x.line(0, "</OpenSimDocument>");
    x.0
}

/// The lowest height of the rest skeleton (joints and End Sites) with the
/// root at the origin.
fn floor(rest: &RestSkeleton) -> f64 {
    rest.joints.iter().chain(rest.ends.iter().flatten()).map(|p| p.y).fold(0.0, f64::min)
}
