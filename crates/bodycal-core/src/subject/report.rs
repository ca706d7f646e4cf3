//! What step 1 measured on the take a subject was calibrated from: a report
//! about that take, kept beside the [`crate::subject::Subject`] (the subject
//! file carries it as the subject's figures).

/// Step-1 statistics of a joint between two sensored segments.
#[derive(Clone, Debug)]
pub struct FitStats {
    pub frames_used: usize,
    /// Singular values of `Q` (eq. 6), ascending.
    pub singular_values: [f64; 6],
    /// The rms rotation angle (degrees) each eigen-direction has seen.
    pub angles_deg: [f64; 6],
    /// Range of motion seen: twice the 99th percentile of the angle between
    /// the relative rotation and its mean (degrees).
    pub rom_deg: f64,
    /// White rotation noise of the relative rotation (degrees per axis),
    /// from second differences.
    pub noise_deg: f64,
    /// The threshold used for this joint (degrees).
    pub threshold_deg: f64,
}

/// What the calibration take showed about one joint.
#[derive(Clone, Debug, Default)]
pub struct JointReport {
    /// Step-1 statistics, for joints between two sensored segments.
    pub fit: Option<FitStats>,
    /// Rms distance between the two sides' joint estimates after step 1 (m).
    pub rms_gap_ls: Option<f64>,
    /// What to do when the take did not exercise the joint enough.
    pub advice: Option<String>,
    /// Bootstrap spread of the joint's centre (m): the larger over its two
    /// sensors' frames of the replicates' rms distance from their mean
    /// ([`crate::calibrate::bootstrap::centre_spread`]); joints between two
    /// sensored segments only.
    pub centre_spread: Option<f64>,
    /// The stated 95 % radius of the joint's centre (m): the region `eval`
    /// checks against the truth
    /// ([`crate::calibrate::bootstrap::centre_radius`]); fitted joints only,
    /// `None` for takes under four frames and in subject files written
    /// before it.
    pub centre_radius95: Option<f64>,
    /// The terms [`JointReport::centre_radius95`] was made of; kept in
    /// memory by the calibration, not in the subject file.
    pub centre_terms: Option<CentreTerms>,
}

/// The terms of a joint centre's stated 95 % radius
/// ([`crate::calibrate::bootstrap::centre_radius`]), all in m but
/// `understated`.
#[derive(Clone, Debug, PartialEq)]
pub struct CentreTerms {
    /// Rms distance of the bootstrap replicates' parent-side centres (`c_i`,
    /// eq. 5) from their mean.
    pub rms: f64,
    /// 95 % quantile of those distances.
    pub r95: f64,
    /// How much the bootstrap understates the spread for its blocks
    /// ([`crate::calibrate::bootstrap::block_factor`]).
    pub understated: f64,
    /// The joint's rms gap after step 1, as the radius took it.
    pub gap: f64,
    /// The multiple of `gap` in the radius
    /// ([`crate::calibrate::bootstrap::centre_gap_factor`]).
    pub gap_factor: f64,
    /// What the joint's placement rule leaves open
    /// ([`crate::calibrate::bootstrap::rule_spread`]).
    pub rule: f64,
}

/// Where a bone's length came from, and so which interval it is given.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LengthFrom {
    /// Both joints placed by the data (eq. 6): the bootstrap interval with
    /// the gaps' bias.
    Data,
    /// As [`LengthFrom::Data`], but a joint of the bone placed along its
    /// twist axis by the sensor-foot rule: the rule's term added.
    Rule,
    /// A joint placed by a prior: a twist axis's point at the prior bone
    /// length, a fixed joint at its prior centre, or an unsensored chain
    /// between prior ends; the interval is the prior's spread.
    Prior,
    /// A joint placed at the bone length measured on the subject
    /// (`CalibrateOptions::bone_lengths`): the measurement's interval.
    Measured,
    /// A leaf's bone, to its End Site at the sensor: no stated interval.
    EndSite,
    /// The root's bone, from the root point: no stated interval.
    Root,
}

impl LengthFrom {
    /// The name in calibration.json and the subject file.
    pub fn name(self) -> &'static str {
        match self {
            LengthFrom::Data => "data",
            LengthFrom::Rule => "rule",
            LengthFrom::Prior => "prior",
            LengthFrom::Measured => "measured",
            LengthFrom::EndSite => "end_site",
            LengthFrom::Root => "root",
        }
    }
    pub fn parse(s: &str) -> Option<LengthFrom> {
        [
            LengthFrom::Data,
            LengthFrom::Rule,
            LengthFrom::Prior,
            LengthFrom::Measured,
            LengthFrom::EndSite,
            LengthFrom::Root,
        ]
        .into_iter()
        .find(|f| f.name() == s)
    }
}

/// What the calibration states about one bone's length.
#[derive(Clone, Debug, PartialEq)]
pub struct BoneReport {
    pub from: LengthFrom,
    /// The stated 95 % interval `(lo, hi)` of the length (m)
    /// ([`crate::calibrate::bootstrap::length_interval`], or the prior's
    /// spread); `None` where none is stated (an End Site, the root, a take
    /// too short for the bootstrap's four blocks for a bone from the data).
    pub interval95: Option<(f64, f64)>,
    /// The terms of a bootstrap interval; kept in memory by the
    /// calibration, not in the subject file.
    pub terms: Option<LengthTerms>,
}

/// The terms of a bone's bootstrap interval
/// ([`crate::calibrate::bootstrap::length_interval`]), in m.
#[derive(Clone, Debug, PartialEq)]
pub struct LengthTerms {
    /// Standard deviation of the length over the replicates.
    pub std: f64,
    /// The replicates' 2.5 % and 97.5 % quantiles.
    pub lo: f64,
    pub hi: f64,
    /// The rms gaps after step 1 of the proximal and distal joints.
    pub gaps: (f64, f64),
    /// Each gap's factor in the interval
    /// ([`crate::calibrate::bootstrap::bone_gap_factors`]).
    pub gap_factors: (f64, f64),
    /// What placement rules leave open along the bone
    /// ([`crate::calibrate::bootstrap::bone_rule`]).
    pub rule: f64,
    /// The length eq. (6) corrected for the rotations' white noise adds
    /// ([`crate::calibrate::bootstrap::attenuation`], m).
    pub attenuation: f64,
}

/// What step 1 found on its take.
#[derive(Clone, Debug, Default)]
pub struct CalibrationReport {
    pub frames: usize,
    pub fps: f64,
    /// The frame whose pose defined the rest T-pose.
    pub reference_frame: usize,
    /// Indexed by segment, as [`crate::subject::Subject::joints`].
    pub joints: Vec<Option<JointReport>>,
    /// Indexed by segment: what is stated about each bone's length (empty
    /// before [`crate::calibrate::bootstrap::state_intervals`]; `None` for
    /// a bone of length 0, or in a subject file written before it).
    pub bones: Vec<Option<BoneReport>>,
    /// Samples `(frame, subject sensor)` ignored as outliers.
    pub outliers: Vec<(usize, usize)>,
    pub warnings: Vec<crate::error::Warning>,
    /// The slow offsets taken out of the calibration take's positions
    /// before the fits ([`crate::subject::offsets`]): of that take alone,
    /// so not kept in a subject file.
    pub offsets: Option<crate::subject::offsets::TakeOffsets>,
}

impl CalibrationReport {
    /// The report of the joint of segment `s` (empty for the root).
    pub fn joint(&self, s: usize) -> &JointReport {
        static NONE: JointReport = JointReport {
            fit: None,
            rms_gap_ls: None,
            advice: None,
            centre_spread: None,
            centre_radius95: None,
            centre_terms: None,
        };
        self.joints.get(s).and_then(|j| j.as_ref()).unwrap_or(&NONE)
    }
    /// What is stated about the bone of segment `s`, if anything.
    pub fn bone(&self, s: usize) -> Option<&BoneReport> {
        self.bones.get(s).and_then(|b| b.as_ref())
    }
}
