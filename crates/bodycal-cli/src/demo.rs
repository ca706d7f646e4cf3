//! The bundled real example of `solve --demo`: CMU subject 131's walks
//! (data/cmu/, CMU terms in data/cmu/NOTICE.txt), simulated with realistic
//! noise and seed 1.

use bodycal_core::analysis::simulate::{simulate, NoiseLevel, SimulateOptions, Truth, CMU_UNIT};
use bodycal_core::io::bvh::BvhMotion;
use bodycal_core::take::Take;

const CLIPS: [(&str, &str); 3] = [
    ("131_01.bvh", include_str!("../../../data/cmu/131_01.bvh")),
    ("131_02.bvh", include_str!("../../../data/cmu/131_02.bvh")),
    ("131_03.bvh", include_str!("../../../data/cmu/131_03.bvh")),
];

/// The bundled clips, concatenated.
pub fn motion() -> bodycal_core::Result<BvhMotion> {
    let clips =
        CLIPS.iter().map(|(name, text)| BvhMotion::parse(text, name)).collect::<bodycal_core::Result<Vec<_>>>()?;
    BvhMotion::concat(clips)
}

pub fn take() -> bodycal_core::Result<(Take, Truth)> {
    simulate(
        &motion()?,
        &SimulateOptions { noise: NoiseLevel::Realistic, seed: 1, bvh_scale: CMU_UNIT, ..Default::default() },
    )
}
