//! bodycal-core: automatic body calibration for motion capture.
//!
//! The folders follow the method (Kondoh, Saito and Nakajima): [`io`] reads
//! takes and recordings, [`calibrate`] is step 1 (sensor-to-joint vectors,
//! seed eqs. 1-7), [`relax`] step 2 (the spring model, eqs. 8-19), [`solve`]
//! the whole-take solve with the joining of 3.2.4, [`export`] the outputs
//! (BVH, calibration JSON, glTF character of section 4, report), and
//! [`analysis`] what is measured about a solve (bootstrap, landmarks,
//! scoring, simulation). [`subject`] is the calibrated person, [`take`] a
//! recording in memory, [`maths`] the shared numerics. [`live`] solves a
//! subject frame by frame as the samples arrive.

pub mod analysis;
pub mod calibrate;
pub mod cancel;
pub mod error;
pub mod export;
pub mod io;
pub mod live;
pub mod maths;
pub mod options;
pub mod relax;
pub mod solve;
pub mod subject;
pub mod take;

#[cfg(test)]
mod fuzz_tests;

// The facade: what a program needs to read a take, calibrate, solve and
// write the outputs.
pub use calibrate::{calibrate, CalibrateOptions, Calibration};
pub use error::{Error, ErrorKind, Result, Warning, WarningKind};
pub use export::{write_outputs, ExportOptions};
pub use io::{read_recording, read_take, write_take, ReadOptions};
pub use solve::{solve, solve_with_subject, Solution, SolveOptions};
pub use subject::{template::Template, Subject};
pub use take::Take;
