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
    /// Samples `(frame, subject sensor)` ignored as outliers.
    pub outliers: Vec<(usize, usize)>,
    pub warnings: Vec<crate::error::Warning>,
}

impl CalibrationReport {
    /// The report of the joint of segment `s` (empty for the root).
    pub fn joint(&self, s: usize) -> &JointReport {
        static NONE: JointReport = JointReport { fit: None, rms_gap_ls: None, advice: None, centre_spread: None };
        self.joints.get(s).and_then(|j| j.as_ref()).unwrap_or(&NONE)
    }
}
