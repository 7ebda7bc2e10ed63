//! Atomic file output: everything is written to a temporary file beside the target
//! and renamed over it only when complete, so an interrupted or failed run leaves either the
//! previous file or the new one, never half of one.

use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use crate::core::error::{ErrorKind, Position, Result, TelemetryError};

/// A file being written; [`AtomicFile::commit`] makes it visible under its final name.
/// Dropped without commit, the temporary file is removed.
pub struct AtomicFile {
    target: PathBuf,
    tmp: PathBuf,
    writer: Option<BufWriter<File>>,
}

impl AtomicFile {
    pub fn create(target: &Path) -> Result<Self> {
        let dir = target
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        let name = target
            .file_name()
            .ok_or_else(|| TelemetryError::new(target, Position::File, ErrorKind::NotAFilePath))?;
        let tmp = dir.join(format!(
            ".{}.tmp-{}",
            name.to_string_lossy(),
            std::process::id()
        ));
        // Messages name the target: the temporary file is an implementation detail.
        let file =
            File::create(&tmp).map_err(|e| TelemetryError::io(target, "cannot create", e))?;
        Ok(Self {
            target: target.to_path_buf(),
            tmp,
            writer: Some(BufWriter::with_capacity(1 << 20, file)),
        })
    }

    /// Take the buffered writer out (for libraries that want to own it); hand the file back
    /// with [`AtomicFile::commit_file`].
    pub fn take(&mut self) -> BufWriter<File> {
        self.writer.take().expect("writer is present until commit")
    }

    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Finish, sync and rename into place.
    pub fn commit_file(self, w: BufWriter<File>) -> Result<()> {
        self.stage_file(w)?.commit()
    }
}

/// Complete temporary files, synced, waiting for their renames ([`Staged::commit`]); dropped
/// uncommitted, they are removed. Staging several files and then committing them together keeps
/// the window in which a kill leaves a mix of old and new files to the renames alone.
pub struct Staged {
    /// In commit order: a temporary file to rename onto its target, or (no temporary file) a
    /// target to remove.
    steps: Vec<(Option<PathBuf>, PathBuf)>,
}

impl Staged {
    /// A commit that removes `target` if it is there.
    pub fn removal(target: &Path) -> Self {
        Self {
            steps: vec![(None, target.to_path_buf())],
        }
    }

    /// `self`'s steps, then `next`'s, in one commit.
    pub fn then(mut self, mut next: Staged) -> Self {
        self.steps.append(&mut next.steps);
        self
    }

    pub fn commit(mut self) -> Result<()> {
        for (tmp, target) in self.steps.iter_mut() {
            match tmp.take() {
                Some(t) => {
                    if let Err(e) = std::fs::rename(&t, &*target) {
                        let _ = std::fs::remove_file(&t);
                        return Err(TelemetryError::io(target, "cannot rename into place", e));
                    }
                }
                None => match std::fs::remove_file(&*target) {
                    Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
                        return Err(TelemetryError::io(target, "cannot remove", e));
                    }
                    _ => {}
                },
            }
        }
        Ok(())
    }
}

impl Drop for Staged {
    fn drop(&mut self) {
        for t in self.steps.iter().filter_map(|(tmp, _)| tmp.as_ref()) {
            let _ = std::fs::remove_file(t);
        }
    }
}

impl AtomicFile {
    /// Finish writing and sync, but do not rename yet.
    pub fn stage_file(mut self, w: BufWriter<File>) -> Result<Staged> {
        let file = w
            .into_inner()
            .map_err(|e| TelemetryError::io(&self.target, "write failed", e.into_error()))?;
        file.sync_all()
            .map_err(|e| TelemetryError::io(&self.target, "sync failed", e))?;
        Ok(self.staged())
    }

    /// [`Self::stage_file`] for writers that own the file: sync through another handle.
    pub fn stage_synced(mut self, handle: &File) -> Result<Staged> {
        handle
            .sync_all()
            .map_err(|e| TelemetryError::io(&self.target, "sync failed", e))?;
        Ok(self.staged())
    }

    fn staged(&mut self) -> Staged {
        Staged {
            steps: vec![(Some(std::mem::take(&mut self.tmp)), self.target.clone())],
        }
    }

    /// Remove temporary files that a killed run left beside `target`.
    pub fn remove_stale(target: &Path) {
        let (Some(dir), Some(name)) = (target.parent(), target.file_name()) else {
            return;
        };
        let dir = if dir.as_os_str().is_empty() {
            Path::new(".")
        } else {
            dir
        };
        let prefix = format!(".{}.tmp-", name.to_string_lossy());
        if let Ok(entries) = std::fs::read_dir(dir) {
            for e in entries.flatten() {
                let file = e.file_name().to_string_lossy().into_owned();
                let Some(pid) = file.strip_prefix(&prefix) else {
                    continue;
                };
                // Another process writing into the same directory owns a live temporary file.
                if pid.parse::<u32>().is_ok_and(|p| !process_alive(p)) {
                    let _ = std::fs::remove_file(e.path());
                }
            }
        }
    }
}

/// Whether process `pid` exists. Where `/proc` is not available, every process is taken to be
/// alive, so that nothing another run may still write is removed.
fn process_alive(pid: u32) -> bool {
    let proc = Path::new("/proc");
    !proc.join("self").exists() || proc.join(pid.to_string()).exists()
}

impl Drop for AtomicFile {
    fn drop(&mut self) {
        if !self.tmp.as_os_str().is_empty() {
            let _ = std::fs::remove_file(&self.tmp);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::Write;

    fn write_all(target: &Path, bytes: &[u8]) {
        let mut f = AtomicFile::create(target).unwrap();
        let mut w = f.take();
        w.write_all(bytes).unwrap();
        f.commit_file(w).unwrap()
    }

    /// Only the temporary files of processes that are gone are stale: two runs writing into one
    /// directory leave each other's files alone.
    #[test]
    fn stale_means_the_writer_is_gone() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("summary.json");
        let live = dir
            .path()
            .join(format!(".summary.json.tmp-{}", std::process::id()));
        let dead = dir.path().join(".summary.json.tmp-4294967294");
        let other = dir.path().join(".summary.json.tmp-notapid");
        for p in [&live, &dead, &other] {
            std::fs::write(p, b"x").unwrap();
        }
        AtomicFile::remove_stale(&target);
        assert!(live.exists(), "a live writer's file stays");
        assert!(!dead.exists(), "a dead writer's file goes");
        assert!(other.exists(), "not ours: left alone");
    }

    #[test]
    fn uncommitted_file_leaves_previous_content() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("a.csv");
        write_all(&p, b"old");
        {
            let mut f = AtomicFile::create(&p).unwrap();
            let mut w = f.take();
            w.write_all(b"new but unfinished").unwrap();
            drop(w);
            // dropped without commit
        }
        assert_eq!(std::fs::read(&p).unwrap(), b"old");
        assert_eq!(
            std::fs::read_dir(dir.path()).unwrap().count(),
            1,
            "temporary file removed"
        );
        write_all(&p, b"new");
        assert_eq!(std::fs::read(&p).unwrap(), b"new");
    }
}
