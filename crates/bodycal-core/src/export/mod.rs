//! The outputs of a solve, each an [`Exporter`] in one [`registry`] that the
//! CLI and Python loop over: the BVH, `calibration.json`, the glTF character
//! (seed section 4), the HTML report, and the formats asked for by name
//! (`--export NAME`, Python's `export=[...]`): the joint positions as a CSV
//! table, virtual markers as TRC and C3D, an OpenSim model and its motion,
//! the character as UsdSkel. A new output format is one file here implementing
//! [`Exporter`] and one line in [`registry`] (and its section in
//! docs/formats.md).
//!
//! Exporters share what several of them need ([`Context`]): the character
//! (its meshes for the glTF file, its size ratios for `calibration.json`)
//! and the report's figures ([`crate::analysis::figures`]), computed once
//! before the exporters that need them, while the others write.

pub mod arrays;
pub mod bvh;
pub mod c3d;
pub mod calibration_json;
pub mod character;
pub mod markers;
pub mod opensim;
pub mod positions_csv;
pub mod report;
pub mod set;
pub mod trc;
pub mod usd;

use crate::analysis::figures::ReportFigures;
use crate::error::{Error, Result};
use crate::solve::Solution;
use rayon::prelude::*;
use std::path::{Path, PathBuf};

/// Options of the outputs.
#[derive(Clone, Debug, Default)]
pub struct ExportOptions {
    pub bvh_units: bvh::BvhUnits,
    /// The glTF character (`DIR/character.glb`).
    pub character: character::CharacterOptions,
    /// The HTML report (`DIR/report.html`).
    pub report: report::ReportOptions,
    /// Formats written beyond the default ones, by [`Exporter::name`].
    pub extra: Vec<String>,
    /// The virtual markers of `markers.trc` and `markers.c3d`.
    pub markers: markers::MarkerOptions,
}

/// What an exporter needs computed before it writes.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Needs {
    /// The fitted character ([`Context::character`]).
    pub character: bool,
    /// The report's figures ([`Context::figures`]).
    pub figures: bool,
}

/// One output format.
pub trait Exporter: Sync {
    /// The format's name (`--export NAME`).
    fn name(&self) -> &'static str;
    /// One line for the help texts.
    fn description(&self) -> &'static str;
    /// Written by every solve (unless its options switch it off), rather
    /// than only when asked for by name.
    fn default_on(&self) -> bool;
    /// The files it writes into the output directory with these options;
    /// empty when it writes none (`--character none`).
    fn files(&self, opts: &ExportOptions) -> Vec<&'static str>;
    fn needs(&self) -> Needs {
        Needs::default()
    }
    /// Writes its files into `dir` (each atomically).
    fn write(&self, ctx: &Context, dir: &Path) -> Result<()>;
}

/// Every output format, in the order their files are listed.
pub fn registry() -> &'static [&'static dyn Exporter] {
    &[
        &bvh::Bvh,
        &calibration_json::CalibrationJson,
        &character::Glb,
        &report::Html,
        &positions_csv::PositionsCsv,
        &trc::Trc,
        &c3d::C3d,
        &opensim::Osim,
        &usd::Usd,
    ]
}

/// The exporter called `name`.
pub fn find(name: &str) -> Option<&'static dyn Exporter> {
    registry().iter().copied().find(|e| e.name() == name)
}

/// The names of the formats written only when asked for.
pub fn optional_names() -> Vec<&'static str> {
    registry().iter().filter(|e| !e.default_on()).map(|e| e.name()).collect()
}

impl ExportOptions {
    /// Checks the names of [`ExportOptions::extra`], and that a bone-name
    /// map (`--map`) exists and has a glTF character to apply to (with the
    /// default character or none it would be ignored).
    pub fn check(&self) -> Result<()> {
        if let Some(map) = &self.character.map {
            // a missing file said as the system says it, naming the file
            std::fs::metadata(map).map_err(|e| Error::io(map, e))?;
            if !matches!(self.character.character, crate::options::Character::File(_)) {
                return Err(Error::option(
                    "map",
                    format!(
                        "{}: a bone-name map names the bones of a glTF character (⟨character⟩ PATH.glb), but the character is {}: \
                         the map would be ignored; give the character it maps, or leave ⟨map⟩ out",
                        map.display(),
                        self.character.character
                    ),
                ));
            }
        }
        for name in &self.extra {
            if find(name).is_none() {
                return Err(Error::InvalidInput(format!(
                    "unknown export format {name:?}: expected one of {}",
                    optional_names().join(", ")
                )));
            }
        }
        Ok(())
    }

    /// The exporters these options write.
    pub fn exporters(&self) -> Vec<&'static dyn Exporter> {
        registry()
            .iter()
            .copied()
            .filter(|e| e.default_on() || self.extra.iter().any(|n| n == e.name()))
            .filter(|e| !e.files(self).is_empty())
            .collect()
    }
}

/// The fitted character: its GLB bytes and what the fit did.
pub struct FittedCharacter {
    pub glb: Vec<u8>,
    pub report: character::CharacterReport,
    /// Its pieces, for the other formats of the same character.
    pub mesh: character::Mesh,
}

/// What the exporters of one solve share.
pub struct Context<'a> {
    pub sol: &'a Solution,
    pub options: &'a ExportOptions,
    character: Option<FittedCharacter>,
    figures: Option<ReportFigures>,
}

impl<'a> Context<'a> {
    /// The context with what `needs` asks for computed.
    pub fn new(sol: &'a Solution, options: &'a ExportOptions, needs: Needs) -> Result<Context<'a>> {
        let (character, figures) = rayon::join(
            || -> Result<Option<FittedCharacter>> {
                if !needs.character {
                    return Ok(None);
                }
                Ok(character::render_with_mesh(sol, &options.character)?.map(|(glb, mut report, mesh)| {
                    report.bytes = glb.len();
                    FittedCharacter { glb, report, mesh }
                }))
            },
            || needs.figures.then(|| crate::analysis::figures::report_figures(sol, options.report.frame)),
        );
        Ok(Context { sol, options, character: character?, figures })
    }

    /// The fitted character; `None` with `--character none` (or when no
    /// exporter asked for it).
    pub fn character(&self) -> Option<&FittedCharacter> {
        self.character.as_ref()
    }

    /// The report's figures.
    pub fn figures(&self) -> Result<&ReportFigures> {
        self.figures.as_ref().ok_or_else(|| Error::Internal("the report's figures were not computed".into()))
    }
}

/// Writes the outputs of `sol` that `opts` asks for into `dir` (created if
/// needed) as one set ([`set`]): `dir` holds the previous complete set until
/// every new file is written, then the new one; returns the files written.
pub fn write_outputs(sol: &Solution, opts: &ExportOptions, dir: &Path) -> Result<Vec<PathBuf>> {
    opts.check()?;
    let out = set::OutputSet::begin(dir)?;
    out.write(|stage| write_files(sol, opts, stage))?;
    out.commit()
}

/// Writes the files of the outputs into `dir` as they are (no set: the
/// caller's [`set::OutputSet::path`]); returns the files written. The
/// exporters that need nothing shared write while the character and the
/// figures are computed.
pub fn write_files(sol: &Solution, opts: &ExportOptions, dir: &Path) -> Result<Vec<PathBuf>> {
    opts.check()?;
    sol.check_finite()?;
    let exporters = opts.exporters();
    let needs = |e: &&dyn Exporter| e.needs() != Needs::default();
    let (plain, shared): (Vec<_>, Vec<_>) = exporters.iter().copied().partition(|e| !needs(e));
    let all = Needs {
        character: shared.iter().any(|e| e.needs().character),
        figures: shared.iter().any(|e| e.needs().figures),
    };
    let (a, b) = rayon::join(
        || -> Result<()> {
            let ctx = Context { sol, options: opts, character: None, figures: None };
            plain.par_iter().try_for_each(|e| {
                crate::cancel::check();
                e.write(&ctx, dir)
            })
        },
        || -> Result<()> {
            if shared.is_empty() {
                return Ok(());
            }
            let ctx = Context::new(sol, opts, all)?;
            shared.par_iter().try_for_each(|e| {
                crate::cancel::check();
                e.write(&ctx, dir)
            })
        },
    );
    a?;
    b?;
    Ok(exporters.iter().flat_map(|e| e.files(opts)).map(|f| dir.join(f)).collect())
}
