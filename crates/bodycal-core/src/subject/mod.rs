//! The calibrated person: the skeleton template and the subject file.

pub mod file;
pub mod template;
