//! bodycal-core: automatic body calibration for motion capture.
//!
//! The seed's steps, one module each: [`lstsq`] (sensor-to-joint vectors,
//! seed eqs. 1-7), [`relax`] (spring model, eqs. 8-19), [`connect`] (joining
//! and joint angles, 3.2.4) and the writers ([`bvh`]). Inputs: [`take`]
//! (+ [`take_csv`], [`npz`]), [`template`]; test data: [`simulate`] from
//! real BVH motions read by [`bvh_read`].

pub mod bootstrap;
pub mod bvh;
pub mod bvh_read;
pub mod c3d;
pub mod calibration;
pub mod character;
pub mod cluster;
pub mod connect;
pub mod error;
pub mod export;
pub mod gltf_out;
pub mod landmarks;
pub mod lstsq;
pub mod math;
pub mod mesh;
pub mod npz;
pub mod pipeline;
pub mod recording;
pub mod relax;
pub mod report;
pub mod rig_map;
pub mod rng;
pub mod robust;
pub mod score;
pub mod simulate;
pub mod sta;
pub mod subject;
pub mod svg;
pub mod take;
pub mod take_csv;
pub mod template;
pub mod topology;
pub mod tracker;
pub mod util;

pub use error::{Error, Result};
