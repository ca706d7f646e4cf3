//! The character (seed section 4): a glTF 2.0 skinned character sized from
//! the calibrated bones, with the solved motion (`DIR/character.glb`).

use crate::error::Result;
use crate::math::Vec3;
use crate::pipeline::Solution;
use std::path::{Path, PathBuf};

/// Which character to write.
#[derive(Clone, Debug, Default, PartialEq)]
pub enum Character {
    /// A segmented body built from the calibration.
    #[default]
    Default,
    /// No `character.glb`.
    None,
    /// A user's glTF humanoid (.glb).
    File(PathBuf),
}

#[derive(Clone, Debug)]
pub struct CharacterOptions {
    pub character: Character,
    /// A bone-name map for a user's character (`--map FILE`).
    pub map: Option<PathBuf>,
    /// The input's up axis (glTF is Y-up).
    pub up: Vec3,
}

impl Default for CharacterOptions {
    fn default() -> Self {
        CharacterOptions { character: Character::Default, map: None, up: Vec3::Y }
    }
}

/// Writes the character; `Ok(false)` when none is asked for.
pub fn write(_sol: &Solution, opts: &CharacterOptions, _path: &Path) -> Result<bool> {
    match opts.character {
        Character::None => Ok(false),
        // NOTE: not written yet (issue: the character).
        _ => Ok(false),
    }
}
