//! Small shared helpers: atomic writes, JSON number formatting.

use crate::error::{Error, Result};
use std::io::Write;
use std::path::{Path, PathBuf};

/// Writes `bytes` to `path` atomically: a temporary file in the same
/// directory, flushed and renamed over the final name, so a failed or
/// interrupted run never leaves a half-written file under that name.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<()> {
    write_atomic_with(path, |w| w.write_all(bytes))
}

/// Like [`write_atomic`], streaming: `fill` writes the content into a
/// buffered temporary file, which is then renamed over `path`.
pub fn write_atomic_with(path: &Path, fill: impl FnOnce(&mut dyn Write) -> std::io::Result<()>) -> Result<()> {
    clean_dead_parts(path);
    // removed when dropped unwritten: on an error and on an unwinding
    // interruption (crate::cancel) alike
    let tmp = Temporary { path: temp_name(path), kept: false };
    let result = (|| -> std::io::Result<()> {
        let f = std::fs::File::create(&tmp.path)?;
        let mut w = std::io::BufWriter::with_capacity(1 << 20, f);
        fill(&mut w)?;
        let f = w.into_inner().map_err(|e| e.into_error())?;
        f.sync_all()?;
        std::fs::rename(&tmp.path, path)
    })();
    match result {
        Ok(()) => {
            tmp.keep();
            Ok(())
        }
        Err(e) => Err(Error::io(path, e)),
    }
}

/// A temporary file, removed on drop unless kept.
struct Temporary {
    path: PathBuf,
    kept: bool,
}

impl Temporary {
    fn keep(mut self) {
        self.kept = true;
    }
}

impl Drop for Temporary {
    fn drop(&mut self) {
        if !self.kept {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

/// The whole file, read in pieces on the worker threads (the copy out of
/// the page cache is a large share of reading a big take). A file whose
/// length changes while it is read is read again the plain way.
#[cfg(unix)]
pub fn read_file(path: &Path) -> std::io::Result<Vec<u8>> {
    use rayon::prelude::*;
    use std::os::unix::fs::FileExt;
    const PIECE: usize = 4 << 20;
    let file = std::fs::File::open(path)?;
    let len = file.metadata()?.len();
    if len < 2 * PIECE as u64 || len > usize::MAX as u64 {
        return std::fs::read(path);
    }
    let mut buf = vec![0u8; len as usize];
    let read =
        buf.par_chunks_mut(PIECE).enumerate().try_for_each(|(k, piece)| file.read_exact_at(piece, (k * PIECE) as u64));
    let mut probe = [0u8; 1];
    match read {
        Ok(()) if file.read_at(&mut probe, len)? == 0 => Ok(buf),
        Ok(()) => std::fs::read(path),
        Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => std::fs::read(path),
        Err(e) => Err(e),
    }
}

/// The whole file.
#[cfg(not(unix))]
pub fn read_file(path: &Path) -> std::io::Result<Vec<u8>> {
    std::fs::read(path)
}

/// A number unique within this process, for temporary names: with the
/// process id, a name no other call (of this or another process) uses.
pub fn unique() -> u64 {
    static COUNTER: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);
    COUNTER.fetch_add(1, std::sync::atomic::Ordering::Relaxed)
}

/// `.NAME.PID.N.part` beside `path`, unique per call.
fn temp_name(path: &Path) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    path.with_file_name(format!(".{name}.{}.{}.part", std::process::id(), unique()))
}

/// The process id of a temporary name of [`write_atomic`] (`.NAME.PID.N.part`,
/// or `.NAME.PID.part` of earlier versions); `None` for any other name.
pub fn part_pid(name: &str) -> Option<u32> {
    let stem = name.strip_prefix('.')?.strip_suffix(".part")?;
    let (rest, last) = stem.rsplit_once('.')?;
    let last: u32 = last.parse().ok()?;
    match rest.rsplit_once('.') {
        Some((_, pid)) if !pid.is_empty() && pid.bytes().all(|b| b.is_ascii_digit()) => pid.parse().ok(),
        _ => Some(last),
    }
}

/// Removes the temporary files of earlier writes of `path` whose process
/// is gone (a killed run leaves its `.NAME.PID.N.part`); those of running
/// processes are left alone. Best effort: a directory that cannot be listed
/// is left as it is.
fn clean_dead_parts(path: &Path) {
    let (Some(dir), Some(name)) = (path.parent(), path.file_name().and_then(|n| n.to_str())) else { return };
    let dir = if dir.as_os_str().is_empty() { Path::new(".") } else { dir };
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    let prefix = format!(".{name}.");
    for e in entries.flatten() {
        let file = e.file_name();
        let Some(file) = file.to_str() else { continue };
        if !file.starts_with(&prefix) {
            continue;
        }
        // the part between the name and `.part` is `PID` or `PID.N`
        let Some(mid) = file[prefix.len()..].strip_suffix(".part") else { continue };
        if !mid.split('.').all(|x| !x.is_empty() && x.bytes().all(|b| b.is_ascii_digit())) {
            continue;
        }
        if part_pid(file).is_some_and(|pid| !pid_alive(pid)) {
            let _ = std::fs::remove_file(e.path());
        }
    }
}

/// True when process `pid` may be running: always for this process, and
/// for any process where `/proc` cannot tell.
pub fn pid_alive(pid: u32) -> bool {
    if pid == std::process::id() {
        return true;
    }
    let proc_fs = Path::new("/proc/self");
    if !proc_fs.exists() {
        return true;
    }
    Path::new("/proc").join(pid.to_string()).exists()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn temporary_names_are_unique_and_name_their_process() {
        let p = Path::new("/d/motion.bvh");
        let (a, b) = (temp_name(p), temp_name(p));
        assert_ne!(a, b);
        let name = a.file_name().unwrap().to_str().unwrap();
        assert_eq!(part_pid(name), Some(std::process::id()));
        assert_eq!(part_pid(".motion.bvh.4242.part"), Some(4242));
        assert_eq!(part_pid("motion.bvh"), None);
        assert_eq!(part_pid(".motion.bvh.part"), None);
        assert!(pid_alive(std::process::id()));
    }

    #[test]
    fn a_write_cleans_the_parts_of_dead_processes_only() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("subject.json");
        // a process id that is not running
        let dead = (400_000u32..).find(|p| !Path::new("/proc").join(p.to_string()).exists()).unwrap();
        let me = std::process::id();
        let stale = [format!(".subject.json.{dead}.3.part"), format!(".subject.json.{dead}.part")];
        let kept = [
            format!(".subject.json.{me}.999.part"), // a write of a running process
            format!(".other.json.{dead}.0.part"),   // another file's
            format!(".subject.json.x{dead}.part"),  // not a temporary name
            "notes.txt".to_string(),
        ];
        for f in stale.iter().chain(&kept) {
            std::fs::write(dir.path().join(f), b"x").unwrap();
        }
        write_atomic(&path, b"{}").unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), b"{}");
        if Path::new("/proc/self").exists() {
            for f in &stale {
                assert!(!dir.path().join(f).exists(), "{f} left behind");
            }
        }
        for f in &kept {
            assert!(dir.path().join(f).exists(), "{f} removed");
        }
    }

    #[test]
    fn read_file_gives_the_files_bytes() {
        let dir = tempfile::tempdir().unwrap();
        let mut rng = crate::maths::rng::Rng::new(3);
        // below, at and above the size read in pieces, and a last piece that is short
        for len in [0usize, 17, 8 << 20, (8 << 20) + 12_345, 21 << 20] {
            let bytes: Vec<u8> = (0..len).map(|_| rng.next_u64() as u8).collect();
            let path = dir.path().join(format!("f{len}"));
            std::fs::write(&path, &bytes).unwrap();
            assert!(read_file(&path).unwrap() == bytes, "{len} bytes");
        }
        let missing = read_file(&dir.path().join("none")).unwrap_err();
        assert_eq!(missing.kind(), std::io::ErrorKind::NotFound);
    }
}
