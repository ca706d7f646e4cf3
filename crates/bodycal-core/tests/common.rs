//! Shared helpers of the integration tests: the bundled CMU motions.
#![allow(dead_code)]

use bodycal_core::analysis::simulate::{self, NoiseLevel, SimulateOptions, Truth};
use bodycal_core::io::bvh::BvhMotion;
use bodycal_core::take::Take;
use std::path::PathBuf;

pub fn data(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../data").join(name)
}

pub fn motion(clips: &[&str]) -> BvhMotion {
    let paths: Vec<PathBuf> = clips.iter().map(|c| data(&format!("cmu/{c}.bvh"))).collect();
    simulate::read_motions(&paths).expect("bundled CMU motions")
}

pub fn take(clips: &[&str], noise: NoiseLevel, seed: u64) -> (Take, Truth) {
    simulate::simulate(&motion(clips), &SimulateOptions { noise, seed, ..Default::default() }).expect("simulate")
}

/// The bundled Daz salsa excerpt (metres) repeated `repeats` times, simulated with
/// `white_mm` of white noise and nothing else.
pub fn daz_take(repeats: usize, white_mm: f64) -> (Take, Truth) {
    let excerpt = simulate::read_motions(&[data("daz/60_10_excerpt.bvh")]).expect("bundled Daz excerpt");
    let motion = BvhMotion::concat(vec![excerpt; repeats]).expect("concat");
    let parameters = Some(simulate::NoiseParameters { white_mm, ..Default::default() });
    let opts = SimulateOptions { noise: NoiseLevel::Clean, parameters, bvh_scale: 1.0, ..Default::default() };
    simulate::simulate(&motion, &opts).expect("simulate")
}
