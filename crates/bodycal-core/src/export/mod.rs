//! The outputs of a solve: the BVH, the calibration JSON, the glTF
//! character (seed section 4), the HTML report, and arrays for front ends.

pub mod arrays;
pub mod bvh;
pub mod character;
pub mod report;
