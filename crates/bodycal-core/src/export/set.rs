//! The outputs of a run as one set (docs/formats.md, "The output set").
//!
//! A run writes every file of its set into a staging directory inside the
//! output directory, `DIR/.bodycal-staging.PID.N/` (the same file system, so
//! that moving a file in is a rename), and only once all of them are
//! written moves them in: a failed run (a full disk, a bad number caught
//! before a write) leaves `DIR` as it was. The move itself:
//!
//! 1. the new marker's text is written into the staging directory, and
//!    `DIR/.bodycal-run.pending` (naming the staging directory) is written;
//! 2. the old marker `DIR/.bodycal-run` is removed, each file is renamed in,
//!    files of the set that this run does not write are removed;
//! 3. the new marker is renamed in, the pending marker and the staging
//!    directory are removed.
//!
//! Between 1 and 3 a crash leaves files of two runs in `DIR`; the pending
//! marker says so, and the next run into `DIR` (or
//! [`recover`]) completes the move from the staging directory, where every
//! file not yet moved is complete. The marker `DIR/.bodycal-run` lists the
//! set's files and their sizes (no time: the outputs stay reproducible);
//! [`status`] compares it with the directory. Leftovers of runs that died
//! (staging directories and `.NAME.PID.N.part` files whose process is gone)
//! are removed by the next run into `DIR`.

use crate::error::{Error, Result};
use crate::io::fs::{part_pid, pid_alive, unique, write_atomic};
use std::path::{Path, PathBuf};

/// The marker of a complete set.
pub const MARKER: &str = ".bodycal-run";
/// The marker of a move under way.
pub const PENDING: &str = ".bodycal-run.pending";
const STAGING: &str = ".bodycal-staging.";
const HEADER: &str = "bodycal-run/1";

/// Every file name a run can put in its set: the registry's exporters with
/// any options, and the files the CLI adds (`template.toml` of
/// `--template auto`, `take.csv` and `truth.json` of `--demo`, `take.csv`
/// and `live.bvh` of `stream --record`). A file of
/// the set that a run does not write is removed from `DIR`; no other file
/// of `DIR` is touched.
pub fn set_names() -> Vec<&'static str> {
    let all = super::ExportOptions {
        extra: super::optional_names().into_iter().map(String::from).collect(),
        ..Default::default()
    };
    let mut names: Vec<&'static str> = super::registry().iter().flat_map(|e| e.files(&all)).collect();
    names.extend(["template.toml", "take.csv", "truth.json", "live.bvh"]);
    names
}

/// An I/O error about `path`: not a directory, `text` saying why it matters.
fn dir_error(path: &Path, text: &str) -> Error {
    Error::Io { path: path.to_path_buf(), source: std::io::Error::new(std::io::ErrorKind::NotADirectory, text) }
}

/// Checks that `dir` can hold the outputs before any work: a directory (or
/// one that can be created: its nearest existing parent is a directory)
/// where a file can be written. Nothing is created.
pub fn check_dir(dir: &Path) -> Result<()> {
    let cannot = "cannot write the outputs here";
    let mut probe_in = dir.to_path_buf();
    loop {
        match std::fs::metadata(&probe_in) {
            Ok(m) if m.is_dir() => break,
            Ok(_) => return Err(dir_error(&probe_in, &format!("{cannot}: not a directory"))),
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => {
                let parent = match probe_in.parent() {
                    Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
                    _ => PathBuf::from("."),
                };
                if parent == probe_in {
                    return Err(Error::io(dir, e));
                }
                probe_in = parent;
            }
            Err(e) if e.kind() == std::io::ErrorKind::NotADirectory => {
                return Err(dir_error(&probe_in, &format!("{cannot}: a part of the path is not a directory")))
            }
            Err(e) => {
                return Err(Error::Io {
                    path: probe_in,
                    source: std::io::Error::new(e.kind(), format!("{cannot}: {e}")),
                })
            }
        }
    }
    let probe = probe_in.join(format!(".bodycal-probe.{}.{}", std::process::id(), unique()));
    match std::fs::File::create(&probe) {
        Ok(_) => {
            let _ = std::fs::remove_file(&probe);
            Ok(())
        }
        Err(e) => {
            Err(Error::Io { path: probe_in.clone(), source: std::io::Error::new(e.kind(), format!("{cannot}: {e}")) })
        }
    }
}

/// Checks, before any work, that the single output file `path` can be
/// written: not a directory, in a directory that [`check_dir`] accepts.
pub fn check_file(path: &Path) -> Result<()> {
    if path.is_dir() {
        return Err(Error::Io {
            path: path.to_path_buf(),
            source: std::io::Error::new(std::io::ErrorKind::IsADirectory, "cannot write the output here: a directory"),
        });
    }
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => check_dir(p),
        _ => check_dir(Path::new(".")),
    }
}

/// One run's outputs on their way into `DIR`: write them into
/// [`OutputSet::path`], then [`OutputSet::commit`]. Dropped without a
/// commit, the staging directory is removed and `DIR` is as it was.
pub struct OutputSet {
    dir: PathBuf,
    stage: PathBuf,
    done: bool,
}

impl OutputSet {
    /// Checks `dir`, creates it if needed, completes or clears what earlier
    /// runs left ([`recover`]) and makes this run's staging directory.
    pub fn begin(dir: &Path) -> Result<OutputSet> {
        check_dir(dir)?;
        std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
        recover(dir)?;
        let stage = dir.join(format!("{STAGING}{}.{}", std::process::id(), unique()));
        std::fs::create_dir(&stage).map_err(|e| Error::io(&stage, e))?;
        Ok(OutputSet { dir: dir.to_path_buf(), stage, done: false })
    }

    /// Where this run writes its files.
    pub fn path(&self) -> &Path {
        &self.stage
    }

    /// The output directory.
    pub fn dir(&self) -> &Path {
        &self.dir
    }

    /// Runs `write` on [`OutputSet::path`]; a file error names the file by
    /// its final path in `DIR` (`DIR/motion.bvh: No space left on device`).
    pub fn write<T>(&self, write: impl FnOnce(&Path) -> Result<T>) -> Result<T> {
        write(&self.stage).map_err(|e| match e {
            Error::Io { path, source } => Error::Io { path: self.final_path(path), source },
            Error::NotFound { path, source } => Error::NotFound { path: self.final_path(path), source },
            e => e,
        })
    }

    fn final_path(&self, path: PathBuf) -> PathBuf {
        match path.strip_prefix(&self.stage) {
            Ok(rest) => self.dir.join(rest),
            Err(_) => path,
        }
    }

    /// Moves the staged files into `DIR` as one set (the module's steps);
    /// returns their final paths in the order of [`set_names`].
    pub fn commit(mut self) -> Result<Vec<PathBuf>> {
        let mut files: Vec<(String, u64)> = Vec::new();
        for entry in std::fs::read_dir(&self.stage).map_err(|e| Error::io(&self.stage, e))? {
            let entry = entry.map_err(|e| Error::io(&self.stage, e))?;
            let name = entry.file_name().to_string_lossy().into_owned();
            let meta = entry.metadata().map_err(|e| Error::io(&entry.path(), e))?;
            if meta.is_file() && !name.starts_with('.') {
                files.push((name, meta.len()));
            }
        }
        files.sort();
        let text = marker_text(&files);
        write_atomic(&self.stage.join(MARKER), text.as_bytes())?;
        // the staged set is on disk before the move begins; the move itself
        // (renames in one directory) is kept short, the directory synced after it
        sync_dir(&self.stage);
        sync_dir(&self.dir);
        let stage_name = self.stage.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        write_atomic(&self.dir.join(PENDING), format!("{stage_name}\n").as_bytes())?;
        // from here on the staging directory is kept whatever happens: the
        // next run completes the move from it
        self.done = true;
        finish_move(&self.dir, &self.stage)?;
        let names = set_names();
        let mut order: Vec<&String> = files.iter().map(|(n, _)| n).collect();
        order.sort_by_key(|n| (names.iter().position(|k| k == n).unwrap_or(names.len()), n.as_str()));
        Ok(order.into_iter().map(|n| self.dir.join(n)).collect())
    }
}

impl Drop for OutputSet {
    fn drop(&mut self) {
        if !self.done {
            let _ = std::fs::remove_dir_all(&self.stage);
        }
    }
}

fn marker_text(files: &[(String, u64)]) -> String {
    let mut text = format!("{HEADER}\n");
    for (name, size) in files {
        text.push_str(&format!("{name} {size}\n"));
    }
    text
}

/// The files and sizes a marker lists; `None` when it is not one.
fn parse_marker(text: &str) -> Option<Vec<(String, u64)>> {
    let mut lines = text.lines();
    if lines.next()? != HEADER {
        return None;
    }
    lines
        .map(|l| {
            let (name, size) = l.rsplit_once(' ')?;
            Some((name.to_string(), size.parse().ok()?))
        })
        .collect()
}

fn sync_dir(dir: &Path) {
    if let Ok(f) = std::fs::File::open(dir) {
        let _ = f.sync_all();
    }
}

/// Steps 2 and 3 of the move from `stage` (whose marker is written) into `dir`.
fn finish_move(dir: &Path, stage: &Path) -> Result<()> {
    let text = std::fs::read_to_string(stage.join(MARKER)).map_err(|e| Error::io(&stage.join(MARKER), e))?;
    let files = parse_marker(&text)
        .ok_or_else(|| Error::Internal(format!("{}: not a bodycal marker", stage.join(MARKER).display())))?;
    // the old marker goes first: from here on DIR is marked as changing
    let old = dir.join(MARKER);
    let previous = std::fs::read_to_string(&old).ok().and_then(|t| parse_marker(&t)).unwrap_or_default();
    match std::fs::remove_file(&old) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => return Err(Error::io(&old, e)),
    }
    for (name, _) in &files {
        let from = stage.join(name);
        // a file already moved by an interrupted run is in place
        if from.exists() {
            std::fs::rename(&from, dir.join(name)).map_err(|e| Error::io(&dir.join(name), e))?;
        }
    }
    let keep = |n: &str| files.iter().any(|(f, _)| f == n);
    let stale = set_names().into_iter().map(String::from).chain(previous.into_iter().map(|(n, _)| n));
    for name in stale {
        if !keep(&name) && is_plain_name(&name) {
            match std::fs::remove_file(dir.join(&name)) {
                Ok(()) => {}
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                Err(e) => return Err(Error::io(&dir.join(&name), e)),
            }
        }
    }
    std::fs::rename(stage.join(MARKER), &old).map_err(|e| Error::io(&old, e))?;
    let pending = dir.join(PENDING);
    match std::fs::remove_file(&pending) {
        Ok(()) => {}
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
        Err(e) => return Err(Error::io(&pending, e)),
    }
    let _ = std::fs::remove_dir_all(stage);
    sync_dir(dir);
    Ok(())
}

/// A name of a file directly in `DIR` (never a path elsewhere, whatever a
/// marker says).
fn is_plain_name(name: &str) -> bool {
    !name.is_empty() && name != "." && name != ".." && !name.contains('/') && !name.contains('\\')
}

/// The process id of a staging directory's name.
fn staging_pid(name: &str) -> Option<u32> {
    name.strip_prefix(STAGING)?.split('.').next()?.parse().ok()
}

/// Completes an interrupted move into `dir` and removes what dead runs left
/// (staging directories, `.part` files); a run still alive is left alone.
pub fn recover(dir: &Path) -> Result<()> {
    let pending = dir.join(PENDING);
    if let Ok(text) = std::fs::read_to_string(&pending) {
        let name = text.trim();
        let alive = staging_pid(name).is_none_or(pid_alive);
        if !alive {
            let stage = dir.join(name);
            if is_plain_name(name) && stage.join(MARKER).exists() {
                finish_move(dir, &stage)?;
            } else {
                // the marker was moved in: only the pending marker was left
                let _ = std::fs::remove_file(&pending);
            }
        }
    }
    let Ok(entries) = std::fs::read_dir(dir) else { return Ok(()) };
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        if let Some(pid) = staging_pid(&name) {
            if !pid_alive(pid) {
                let _ = std::fs::remove_dir_all(entry.path());
            }
        } else if let Some(pid) = part_pid(&name) {
            if !pid_alive(pid) {
                let _ = std::fs::remove_file(entry.path());
            }
        }
    }
    Ok(())
}

/// What an output directory holds.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum SetStatus {
    /// A complete set: its marker matches the files.
    Complete { files: Vec<(String, u64)> },
    /// A move was interrupted (or is under way, `running`): the next run
    /// into the directory completes it.
    Interrupted { running: bool },
    /// The marker names files that are missing or of another size (changed
    /// after the run).
    Changed { differences: Vec<String> },
    /// No marker: not an output directory of this version.
    NoSet,
}

/// The status of the output directory `dir`, and the leftovers of dead runs
/// it holds (removed by the next run).
pub fn status(dir: &Path) -> Result<(SetStatus, Vec<String>)> {
    let meta = std::fs::metadata(dir).map_err(|e| Error::io(dir, e))?;
    if !meta.is_dir() {
        return Err(dir_error(dir, "not an output directory"));
    }
    let mut litter = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(|e| Error::io(dir, e))?.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        let pid = staging_pid(&name).or_else(|| part_pid(&name));
        if pid.is_some_and(|p| !pid_alive(p)) {
            litter.push(name);
        }
    }
    litter.sort();
    if let Ok(text) = std::fs::read_to_string(dir.join(PENDING)) {
        let running = staging_pid(text.trim()).is_some_and(pid_alive);
        return Ok((SetStatus::Interrupted { running }, litter));
    }
    let Ok(text) = std::fs::read_to_string(dir.join(MARKER)) else { return Ok((SetStatus::NoSet, litter)) };
    let files = parse_marker(&text)
        .ok_or_else(|| Error::InvalidInput(format!("{}: not a bodycal marker", dir.join(MARKER).display())))?;
    let mut differences = Vec::new();
    for (name, size) in &files {
        match std::fs::metadata(dir.join(name)) {
            Ok(m) if m.len() == *size => {}
            Ok(m) => differences.push(format!("{name}: {} bytes, the run wrote {size}", m.len())),
            Err(_) => differences.push(format!("{name}: missing")),
        }
    }
    Ok((
        if differences.is_empty() { SetStatus::Complete { files } } else { SetStatus::Changed { differences } },
        litter,
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stage(dir: &Path, files: &[(&str, &str)]) -> OutputSet {
        let set = OutputSet::begin(dir).unwrap();
        for (n, t) in files {
            std::fs::write(set.path().join(n), t).unwrap();
        }
        set
    }

    fn listing(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> =
            std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        v.sort();
        v
    }

    #[test]
    fn a_set_replaces_the_previous_one_whole() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path().join("out");
        stage(&dir, &[("motion.bvh", "a"), ("character.glb", "gg"), ("notes.txt", "x")]).commit().unwrap();
        std::fs::write(dir.join("mine.txt"), "user").unwrap();
        let (st, litter) = status(&dir).unwrap();
        assert!(matches!(st, SetStatus::Complete { .. }), "{st:?}");
        assert!(litter.is_empty());
        // the second run writes no character: the old one goes, a user's file stays
        let written = stage(&dir, &[("motion.bvh", "bb")]).commit().unwrap();
        assert_eq!(written, vec![dir.join("motion.bvh")]);
        assert_eq!(listing(&dir), [MARKER, "mine.txt", "motion.bvh"]);
        assert_eq!(std::fs::read_to_string(dir.join(MARKER)).unwrap(), "bodycal-run/1\nmotion.bvh 2\n");
        // a run that fails (dropped) leaves the set as it was
        let failed = stage(&dir, &[("motion.bvh", "ccc")]);
        drop(failed);
        assert_eq!(listing(&dir), [MARKER, "mine.txt", "motion.bvh"]);
        assert_eq!(std::fs::read_to_string(dir.join("motion.bvh")).unwrap(), "bb");
        std::fs::write(dir.join("motion.bvh"), "changed").unwrap();
        assert!(matches!(status(&dir).unwrap().0, SetStatus::Changed { .. }));
    }

    #[test]
    fn an_interrupted_move_is_completed_by_the_next_run() {
        let tmp = tempfile::tempdir().unwrap();
        let dir = tmp.path();
        stage(dir, &[("motion.bvh", "old"), ("report.html", "old")]).commit().unwrap();
        // a dead run (no such process) had staged its set and begun the move
        let dead = 999_999_999u32;
        let stage_dir = dir.join(format!("{STAGING}{dead}.0"));
        std::fs::create_dir(&stage_dir).unwrap();
        std::fs::write(stage_dir.join("report.html"), "new!").unwrap();
        std::fs::write(stage_dir.join(MARKER), "bodycal-run/1\nmotion.bvh 4\nreport.html 4\n").unwrap();
        std::fs::write(dir.join(".motion.bvh.999999999.3.part"), "half").unwrap();
        std::fs::write(dir.join("motion.bvh"), "new!").unwrap(); // moved before the crash
        std::fs::remove_file(dir.join(MARKER)).unwrap();
        std::fs::write(dir.join(PENDING), format!("{STAGING}{dead}.0\n")).unwrap();
        let (st, litter) = status(dir).unwrap();
        assert_eq!(st, SetStatus::Interrupted { running: false });
        assert_eq!(litter.len(), 2, "{litter:?}");
        recover(dir).unwrap();
        assert_eq!(listing(dir), [MARKER, "motion.bvh", "report.html"]);
        assert!(matches!(status(dir).unwrap().0, SetStatus::Complete { .. }));
        assert_eq!(std::fs::read_to_string(dir.join("report.html")).unwrap(), "new!");
    }

    #[test]
    fn unusable_directories_are_refused_before_any_work() {
        let tmp = tempfile::tempdir().unwrap();
        let file = tmp.path().join("f");
        std::fs::write(&file, "").unwrap();
        let e = check_dir(&file).unwrap_err();
        assert!(e.to_string().contains("not a directory"), "{e}");
        assert!(e.to_string().starts_with(&file.display().to_string()), "{e}");
        let e = check_dir(&file.join("sub")).unwrap_err();
        assert!(e.to_string().contains("not a directory"), "{e}");
        assert!(check_dir(&tmp.path().join("new/deeper")).is_ok());
        assert!(!tmp.path().join("new").exists(), "the check creates nothing");
        assert!(check_file(&tmp.path().join("new/s.json")).is_ok());
        assert!(check_file(tmp.path()).unwrap_err().to_string().contains("a directory"));
        assert!(check_file(&file.join("s.json")).unwrap_err().to_string().contains("not a directory"));
    }
}
