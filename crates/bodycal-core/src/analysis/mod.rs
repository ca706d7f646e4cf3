//! What is measured about a calibration or a solve: the bone lengths'
//! bootstrap, functional joint centres against anatomical landmarks, scores
//! against a simulation's truth, and the simulator that makes takes with
//! known truth from real BVH motions.

pub mod bootstrap;
pub mod figures;
pub mod landmarks;
pub mod score;
pub mod simulate;
