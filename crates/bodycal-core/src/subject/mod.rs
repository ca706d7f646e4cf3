//! The calibrated person: what step 1 finds about a body, independent of
//! any take. A [`Subject`] is keyed by segment names and sensor labels: its
//! sensor indices count the template's sensors in segment order
//! ([`Subject::sensors`]), never a take's columns. A take is put into that
//! order by a [`bind::Binding`], the only way a subject meets a take.
//! What the calibration take showed (frames used, reference frame,
//! outliers, per-joint gaps, warnings) is a [`report::CalibrationReport`]
//! kept beside it.

pub mod bind;
pub mod file;
pub mod report;
pub mod soft_tissue;
pub mod template;

use crate::maths::{Quat, Vec3};
use soft_tissue::SoftTissue;
use template::Template;

/// How a joint's relative rotation was classified (docs/formats.md,
/// "calibration.json").
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum JointKind {
    Ball,
    Hinge,
    Fixed,
}

impl JointKind {
    pub fn name(self) -> &'static str {
        match self {
            JointKind::Ball => "ball",
            JointKind::Hinge => "hinge",
            JointKind::Fixed => "fixed",
        }
    }

    /// Directions of eq. (6) the kind leaves undetermined: none for a ball,
    /// the hinge axis, all three for a fixed joint.
    pub fn undetermined(self) -> usize {
        match self {
            JointKind::Ball => 0,
            JointKind::Hinge => 1,
            JointKind::Fixed => 3,
        }
    }

    pub fn parse(s: &str) -> Option<JointKind> {
        match s {
            "ball" => Some(JointKind::Ball),
            "hinge" => Some(JointKind::Hinge),
            "fixed" => Some(JointKind::Fixed),
            _ => None,
        }
    }
}

/// One joint of the template (the proximal joint of segment `child`).
#[derive(Clone, Debug)]
pub struct JointCal {
    pub name: String,
    pub parent: usize,
    pub child: usize,
    pub kind: JointKind,
    /// How the centre was placed (human readable, for the report).
    pub placement: String,
    /// The joint in the parent segment's frame (seed `c_i`).
    pub in_parent: Vec3,
    /// The joint in the child segment's frame (seed `l_j`).
    pub in_child: Vec3,
    /// Hinge axis in the parent / child frame (unit), hinges only.
    pub axis: Option<(Vec3, Vec3)>,
}

/// Geometry of a segment in its own frame (the sensor frame for sensored
/// segments; for chain bones a frame with the proximal joint at the origin
/// and the bone along +z).
#[derive(Clone, Debug)]
pub struct SegmentCal {
    pub name: String,
    /// The segment's sensor, as an index into [`Subject::sensors`].
    pub sensor: Option<usize>,
    /// Proximal joint (the root point for the root).
    pub proximal: Vec3,
    /// Child joints: (child segment, point).
    pub distal: Vec<(usize, Vec3)>,
    /// The End Site of a leaf segment: its sensor's origin.
    pub end: Option<Vec3>,
    /// The child segment along the bone's own axis (see
    /// [`Template::primary_child`]).
    pub primary: Option<usize>,
    /// Bone length (m): proximal joint to the primary child joint or End
    /// Site (seed eq. 7 where both are fitted joints).
    pub length: f64,
    /// Rest rotation: segment frame -> canonical rest axes of the T-pose.
    pub rest: Quat,
}

impl SegmentCal {
    /// The point where the primary bone axis ends.
    pub fn primary_end(&self) -> Option<Vec3> {
        match self.primary {
            Some(c) => self.distal.iter().find(|(s, _)| *s == c).map(|(_, p)| *p),
            None => self.end,
        }
    }
}

/// A calibrated person: template, bones, joint vectors, joint kinds and
/// axes, soft-tissue models and rest pose.
#[derive(Clone, Debug)]
pub struct Subject {
    pub template: Template,
    pub segments: Vec<SegmentCal>,
    /// Indexed by segment; `None` for the root.
    pub joints: Vec<Option<JointCal>>,
    /// Bone length of each chain (indexed as `template.chains`).
    pub chain_bone_lengths: Vec<f64>,
    /// Scale of the subject relative to the template's priors.
    pub prior_scale: f64,
    /// The up axis of the calibration take (unit).
    pub up: Vec3,
    /// Soft-tissue models of the limb sensors (empty when off).
    pub soft_tissue: SoftTissue,
}

impl Subject {
    /// The sensor labels in the subject's order: the template's sensored
    /// segments in segment order. [`SegmentCal::sensor`] and the soft-tissue
    /// models index this list, and a bound take's columns follow it.
    pub fn sensors(&self) -> Vec<&str> {
        self.template.sensors()
    }

    /// The sensored joints (between two sensored segments) as (parent
    /// sensor, child sensor) pairs, with the number of directions each
    /// leaves undetermined.
    pub fn sensor_pairs(&self) -> (Vec<(usize, usize)>, Vec<usize>) {
        self.fitted_joints()
            .map(|j| {
                let (i, k) = self.joint_sensors(j).expect("a fitted joint joins two sensors");
                ((i, k), j.kind.undetermined())
            })
            .unzip()
    }

    /// The sensors on both sides of `j`, if both segments carry one.
    pub fn joint_sensors(&self, j: &JointCal) -> Option<(usize, usize)> {
        Some((self.segments[j.parent].sensor?, self.segments[j.child].sensor?))
    }

    /// The joints fitted by step 1: those between two sensored segments.
    pub fn fitted_joints(&self) -> impl Iterator<Item = &JointCal> {
        self.joint_list().filter(|j| self.joint_sensors(j).is_some())
    }

    pub fn joint(&self, name: &str) -> Option<&JointCal> {
        self.joints.iter().flatten().find(|j| j.name == name)
    }

    /// Joints in segment order (root excluded).
    pub fn joint_list(&self) -> impl Iterator<Item = &JointCal> {
        self.joints.iter().flatten()
    }

    pub fn is_chain(&self, s: usize) -> bool {
        self.template.segments[s].chain.is_some()
    }
}
