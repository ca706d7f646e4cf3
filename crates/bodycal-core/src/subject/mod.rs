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
pub mod offsets;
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

crate::choices! {
/// The rule that placed a joint's centre, for the code that acts on it (the
/// stated intervals, the length's source, the advice, the later rules);
/// [`JointCal::placement`] says the same in words (docs/method.md, "How
/// undetermined joints are placed").
pub enum Rule ("rule") {
    /// Eq. (6) or its least-gap refit: the data.
    Data = "data",
    /// A hinge where its axis meets the plane through its parent's proximal joint.
    PlaneProximal = "plane_proximal",
    /// A hinge where its axis meets the plane through its child's distal joint.
    PlaneDistal = "plane_distal",
    /// A hinge between the planes through both neighbours (their mean, or
    /// their precision-weighted mean when the distal one is a twist-only
    /// hinge: [`JointCal::rule_half95`] holds its half-width).
    PlaneBoth = "plane_both",
    /// A twist-only hinge at the other side's bone length.
    TwistMirror = "twist_mirror",
    /// A twist-only hinge at the bone length measured on the subject
    /// (`CalibrateOptions::bone_lengths`; [`JointCal::rule_half95`] holds
    /// its half-width).
    TwistMeasured = "twist_measured",
    /// A twist-only hinge at the prior bone length.
    TwistPrior = "twist_prior",
    /// A twist-only hinge at the prior bone length bounded by its two
    /// sensors ([`JointCal::rule_half95`] holds its half-width).
    TwistBounded = "twist_bounded",
    /// A twist-only hinge at the point of its axis nearest to the child's sensor.
    TwistSensor = "twist_sensor",
    /// A hinge whose axis runs along its child's bone (an upper arm that
    /// mostly twisted, in a take of a second) that only the child's distal
    /// joint places: the point of its axis at the prior bone length from
    /// that joint ([`JointCal::rule_half95`] holds the prior's half-width
    /// along the axis).
    TwistChild = "twist_child",
    /// A hinge that no neighbouring centre places, one of the template's
    /// `prior_fit` joints: the point of its axis nearest to its prior fitted
    /// to the subject on the other `prior_fit` joints
    /// ([`JointCal::rule_half95`] holds its half-width).
    HingePrior = "hinge_prior",
    /// A fixed joint at the template's prior centre.
    FixedPrior = "fixed_prior",
    /// A fixed joint at the other side's bone length: on the line of
    /// [`Rule::FixedLine`] at a limb's end, else in the prior's direction.
    FixedMirror = "fixed_mirror",
    /// A fixed joint at a limb's end (a wrist held still) on the line from
    /// its parent's proximal joint to its child's sensor, at the prior bone
    /// length bounded by the two sensors ([`JointCal::rule_half95`] holds
    /// its half-width along the line).
    FixedLine = "fixed_line",
    /// A fixed joint on that line, in [`Rule::FixedExtended`]'s direction,
    /// or from its child's distal joint in [`Rule::FixedAnchored`]'s, at the
    /// bone length measured on the subject (`CalibrateOptions::bone_lengths`).
    FixedMeasured = "fixed_measured",
    /// A fixed joint in a limb's middle (a knee held straight while the
    /// ankle moves) at the two prior bone lengths between its neighbours.
    FixedBetween = "fixed_between",
    /// A fixed joint at a limb's far end (an ankle held still) along its
    /// grandparent's bone as it was at the take's most extended frame of
    /// its parent's hinge, at the prior bone length.
    FixedExtended = "fixed_extended",
    /// A fixed joint at a limb's near end (a hip held still while the knee
    /// moves) whose parent is rigid with the trunk: from its child's distal
    /// joint in the direction of the template's prior centre, at the prior
    /// bone length.
    FixedAnchored = "fixed_anchored",
    /// A joint of an unsensored chain (its ends at priors, equal bones).
    Chain = "chain",
}
}

impl Rule {
    /// A twist-only hinge's rule.
    pub fn is_twist(self) -> bool {
        matches!(
            self,
            Rule::TwistMirror | Rule::TwistMeasured | Rule::TwistPrior | Rule::TwistBounded | Rule::TwistSensor
        )
    }

    /// A centre placed at a bone length measured on the subject.
    pub fn is_measured(self) -> bool {
        matches!(self, Rule::TwistMeasured | Rule::FixedMeasured)
    }

    /// The plane rule's neighbours: (the parent's proximal joint, the child's
    /// distal joint); `None` for other rules.
    pub fn planes(self) -> Option<(bool, bool)> {
        match self {
            Rule::PlaneProximal => Some((true, false)),
            Rule::PlaneDistal => Some((false, true)),
            Rule::PlaneBoth => Some((true, true)),
            _ => None,
        }
    }

    /// The rule of a subject file written before the rule was (its
    /// placement text, in the wording of the rules that wrote it; `proximal`
    /// the name of the parent's proximal joint, which a plane through one
    /// neighbour may name).
    pub fn of_placement(text: &str, proximal: &str) -> Rule {
        let twist = text.starts_with("twist-only");
        if twist && text.contains(MEASURED_LENGTH) {
            Rule::TwistMeasured
        } else if twist && text.contains("the other side's bone length") {
            Rule::TwistMirror
        } else if twist && text.contains("bounded along the axis") {
            Rule::TwistBounded
        } else if twist && text.contains("prior bone length") {
            Rule::TwistPrior
        } else if twist {
            Rule::TwistSensor
        } else if text.starts_with(TWIST_CHILD) {
            Rule::TwistChild
        } else if text.starts_with("hinge: the point of the axis nearest to the prior") {
            Rule::HingePrior
        } else if let Some(names) = text.strip_prefix("hinge: axis meets the plane through ") {
            if names.contains(" and ") {
                Rule::PlaneBoth
            } else if names.split(' ').next() == Some(proximal) {
                Rule::PlaneProximal
            } else {
                Rule::PlaneDistal
            }
        } else if text.starts_with("fixed:") && text.contains(MEASURED_LENGTH) {
            Rule::FixedMeasured
        } else if text.starts_with("fixed:") && text.contains("the other side's bone length") {
            Rule::FixedMirror
        } else if text.starts_with("fixed:") && text.contains(FIXED_LINE) {
            Rule::FixedLine
        } else if text.starts_with("fixed: between") {
            Rule::FixedBetween
        } else if text.starts_with(FIXED_ALONG) {
            Rule::FixedExtended
        } else if text.starts_with(FIXED_ANCHORED) {
            Rule::FixedAnchored
        } else if text.starts_with("fixed:") {
            Rule::FixedPrior
        } else if text.starts_with("chain") {
            Rule::Chain
        } else {
            Rule::Data
        }
    }
}

/// How a placement names a bone length measured on the subject.
pub const MEASURED_LENGTH: &str = "the measured bone length";

/// How a [`Rule::TwistChild`] placement begins.
pub const TWIST_CHILD: &str = "hinge turning along its child's bone";

/// How a [`Rule::FixedAnchored`] placement begins.
pub const FIXED_ANCHORED: &str = "fixed: from";

/// How a [`Rule::FixedExtended`] placement begins.
pub const FIXED_ALONG: &str = "fixed: along";

/// How a fixed joint's placement names [`Rule::FixedLine`]'s line.
pub const FIXED_LINE: &str = "on the line from";

/// One joint of the template (the proximal joint of segment `child`).
#[derive(Clone, Debug)]
pub struct JointCal {
    pub name: String,
    pub parent: usize,
    pub child: usize,
    pub kind: JointKind,
    /// How the centre was placed (human readable, for the report).
    pub placement: String,
    /// The rule that placed it ([`JointCal::placement`] in words).
    pub rule: Rule,
    /// The joint in the parent segment's frame (seed `c_i`).
    pub in_parent: Vec3,
    /// The joint in the child segment's frame (seed `l_j`).
    pub in_child: Vec3,
    /// Hinge axis in the parent / child frame (unit), hinges only.
    pub axis: Option<(Vec3, Vec3)>,
    /// The 95 % half-width (m) along the hinge axis that the rule which
    /// placed the centre states of itself (the prior bounded by the two
    /// sensors; the weighted planes of a hinge whose distal joint is a
    /// twist-only hinge; a plane-rule hinge weighed with the take's own
    /// centre along its axis; [`crate::calibrate::bootstrap::rule_spread`]
    /// reads it); None for every other placement, and in a subject read from a file
    /// (whose stated intervals are read with it, not recomputed).
    pub rule_half95: Option<f64>,
    /// The share of its plane neighbours' own rule errors that reaches this
    /// centre ([`crate::calibrate::bootstrap::rule_spread`] adds that much
    /// of their terms): 1 for the plane rule's point, `1 - k` once the take
    /// moved it `k` of the way to its own centre, 0 where
    /// [`JointCal::rule_half95`] already holds them (the weighted planes).
    pub carried_share: f64,
}

impl JointCal {
    /// A fixed joint placed from its child's distal joint at the bone
    /// length measured on the subject ([`Rule::FixedMeasured`] in
    /// [`Rule::FixedAnchored`]'s direction): the measurement is the length
    /// of the bone below it, not above.
    pub fn measured_from_distal(&self) -> bool {
        self.rule == Rule::FixedMeasured && self.placement.starts_with(FIXED_ANCHORED)
    }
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

    /// The last line of defence before a subject is written (a subject file,
    /// `calibration.json`, any output made from it): its geometry is finite.
    /// A failure is a bug: an internal error naming the field.
    pub fn check_finite(&self) -> crate::error::Result<()> {
        let bad = |what: String| {
            Err(crate::error::Error::Internal(format!("a non-finite number in {what}; no output was written")))
        };
        for seg in &self.segments {
            let mut points = std::iter::once(seg.proximal).chain(seg.distal.iter().map(|(_, p)| *p)).chain(seg.end);
            if !(seg.length.is_finite() && seg.rest.is_finite()) || points.any(|p| !p.is_finite()) {
                return bad(format!("the geometry of segment {:?}", seg.name));
            }
        }
        for j in self.joint_list() {
            let axis_ok = j.axis.is_none_or(|(a, b)| a.is_finite() && b.is_finite());
            if !(j.in_parent.is_finite() && j.in_child.is_finite() && axis_ok) {
                return bad(format!("joint {:?}", j.name));
            }
        }
        if let Some(c) = self.chain_bone_lengths.iter().position(|l| !l.is_finite()) {
            return bad(format!("the bone length of chain {c}"));
        }
        if !(self.prior_scale.is_finite() && self.up.is_finite()) {
            return bad("the subject's scale or up axis".into());
        }
        Ok(())
    }

    /// Checks the subject against its own template before it is used: one
    /// entry per segment, joint and chain, the template's names and tree,
    /// and every number finite and plausible (lengths positive and under
    /// [`template::MAX_LENGTH_M`], vectors under it, axes and quaternions of
    /// unit length). `place` names the file in the message, each problem
    /// names its key.
    pub fn check(&self, place: &str) -> crate::error::Result<()> {
        use template::{check_vector, MAX_LENGTH_M};
        let err = |key: String, what: String| crate::error::Error::InvalidInput(format!("{place}: {key}: {what}"));
        let t = &self.template;
        if self.segments.len() != t.segments.len() {
            return Err(err(
                "segments".into(),
                format!("{} entries, its template has {} segments", self.segments.len(), t.segments.len()),
            ));
        }
        let length = |key: String, x: f64| -> crate::error::Result<()> {
            if x.is_finite() && x > 0.0 && x < MAX_LENGTH_M {
                Ok(())
            } else {
                Err(err(
                    key,
                    format!("{}: expected a length above 0 and under {MAX_LENGTH_M} m", crate::options::number(x)),
                ))
            }
        };
        let vector = |key: String, v: Vec3| check_vector(v, "").map_err(|m| err(key, m.trim_start().to_string()));
        let n = crate::options::number;
        let unit = |key: String, v: Vec3| -> crate::error::Result<()> {
            if v.is_finite() && (v.length() - 1.0).abs() < 1e-3 {
                Ok(())
            } else {
                Err(err(key, format!("[{}, {}, {}] is not a unit vector", n(v.x), n(v.y), n(v.z))))
            }
        };
        for (s, (seg, ts)) in self.segments.iter().zip(&t.segments).enumerate() {
            let key = |k: &str| format!("segments[{s}] ({:?}).{k}", ts.name);
            if seg.name != ts.name {
                return Err(err(key("name"), format!("{:?}, its template names this segment {:?}", seg.name, ts.name)));
            }
            vector(key("proximal"), seg.proximal)?;
            length(key("length"), seg.length)?;
            let mut children: Vec<usize> = seg.distal.iter().map(|(c, _)| *c).collect();
            children.sort_unstable();
            let mut expected = ts.children.clone();
            expected.sort_unstable();
            if children != expected {
                return Err(err(key("distal"), "its children differ from the template's".into()));
            }
            for (c, p) in &seg.distal {
                vector(format!("{} ({:?})", key("distal"), t.segments[*c].name), *p)?;
            }
            match (seg.end, ts.children.is_empty()) {
                (Some(e), _) => vector(key("end"), e)?,
                (None, true) => return Err(err(key("end"), "missing: a leaf segment needs its End Site".into())),
                (None, false) => {}
            }
            if seg.primary.is_some_and(|c| !ts.children.contains(&c)) {
                return Err(err(key("primary"), "not a child of the segment".into()));
            }
            if !(seg.rest.is_finite() && (seg.rest.length() - 1.0).abs() < 1e-3) {
                return Err(err(key("rest"), "not a rotation".into()));
            }
        }
        for (s, ts) in t.segments.iter().enumerate() {
            let key = |k: &str| format!("joints ({:?}).{k}", ts.joint);
            match (&self.joints[s], ts.parent) {
                (None, None) => {}
                (Some(_), None) => return Err(err(key("child"), "the root has no joint".into())),
                (None, Some(_)) => return Err(err(key("child"), "missing".into())),
                (Some(j), Some(parent)) => {
                    if j.parent != parent || j.child != s {
                        return Err(err(key("parent"), "does not join the template's segments".into()));
                    }
                    vector(key("in_parent"), j.in_parent)?;
                    vector(key("in_child"), j.in_child)?;
                    match (j.kind, j.axis) {
                        (JointKind::Hinge, None) => {
                            return Err(err(key("axis"), "missing: a hinge needs its axis".into()))
                        }
                        (_, Some((a, b))) => {
                            unit(key("axis"), a)?;
                            unit(key("axis"), b)?;
                        }
                        _ => {}
                    }
                }
            }
        }
        if self.chain_bone_lengths.len() != t.chains.len() {
            return Err(err(
                "chain_bone_lengths".into(),
                format!("{} entries, its template has {} chains", self.chain_bone_lengths.len(), t.chains.len()),
            ));
        }
        for (c, &l) in self.chain_bone_lengths.iter().enumerate() {
            length(format!("chain_bone_lengths[{c}]"), l)?;
        }
        if !(self.prior_scale.is_finite() && self.prior_scale > 0.0 && self.prior_scale < 100.0) {
            return Err(err(
                "prior_scale".into(),
                format!("{}: expected a positive scale under 100", crate::options::number(self.prior_scale)),
            ));
        }
        unit("up".into(), self.up)?;
        let n = self.sensors().len();
        for (k, m) in self.soft_tissue.sensors.iter().enumerate() {
            let key = format!("soft_tissue.sensors[{k}]");
            let finite = m.mean.is_finite()
                && m.feature_mean.iter().all(|x| x.is_finite())
                && m.b.iter().all(|b| b.is_finite())
                && m.rms.is_finite();
            if !finite || m.sensor >= n || m.across >= n || m.segment >= t.segments.len() {
                return Err(err(key, "not a usable soft-tissue model (a number is not finite)".into()));
            }
        }
        Ok(())
    }
}
