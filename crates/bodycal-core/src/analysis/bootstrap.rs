//! Spread of the bone lengths and joint centres, and the stated 95 %
//! intervals of `eval`: computed once per calibration by the block bootstrap
//! of step 1 ([`crate::calibrate::bootstrap`], where they live) and kept in
//! its report ([`crate::subject::report::JointReport::centre_radius95`],
//! [`crate::subject::report::CalibrationReport::bones`]); this module names
//! them for what is measured about a solve.

pub use crate::calibrate::bootstrap::{
    attenuation, axial_ratio, block_factor, bone_gap_factors, bone_gap_terms, bone_gaps, bone_lengths, bone_rule,
    centre_gap_factor, centre_radius, joint_centres, joint_gap_factor, length_from, length_interval, length_move,
    rule_spread, short_bone_factor, BoneSpread, JointSpread, BONE_OFFSET_EXPONENT, CENTRE_GAP_BIAS, CENTRE_GAP_FLOOR,
    CENTRE_OFFSET_ANGLE, GAP_BIAS, OFFSET_SECONDS, PRIOR_SPREAD, REPLICATES, SENSOR_FOOT_FRACTION,
    SHORT_BONE_GAP_FACTOR,
};
