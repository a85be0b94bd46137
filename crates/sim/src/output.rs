//! A run's output folder, written all-or-nothing.
//!
//! [`OutputDir::claim`] is called before anything is simulated: it refuses a folder that is
//! not an earlier rauv output (so `--out .` cannot wipe a user's files), takes an exclusive
//! lock beside it (a second run into the same folder fails at once instead of mixing its
//! files with the first's) and creates a staging folder beside it, which proves the place
//! writable. Outputs go into the staging folder; [`OutputDir::commit`] swaps it in for the
//! old folder with renames. A run that fails or is killed before the commit leaves the old
//! folder as it was (and at most a hidden `.NAME.staging-PID` folder), never a half-written
//! or mixed one.

use std::fs::File;
use std::path::{Path, PathBuf};

use crate::error::SimError;

/// The file that marks a folder as rauv's output (and so replaceable by the next run).
pub const MARKER_FILE: &str = ".rauv-output";

/// A claimed output folder: locked, with a staging folder to write into.
#[derive(Debug)]
pub struct OutputDir {
    target: PathBuf,
    staging: PathBuf,
    committed: bool,
    // Held for the claim's lifetime; the OS releases it if the process dies.
    _lock: File,
}

fn io_error(path: &Path, e: std::io::Error) -> SimError {
    SimError::Io {
        path: path.to_path_buf(),
        message: e.to_string(),
    }
}

/// `parent/.NAME.SUFFIX`: a hidden sibling of the target folder.
fn sibling(target: &Path, suffix: &str) -> PathBuf {
    let name = target
        .file_name()
        .map_or_else(|| "out".into(), |n| n.to_string_lossy().into_owned());
    target.with_file_name(format!(".{name}.{suffix}"))
}

impl OutputDir {
    /// Claims `target` for one run (see the module documentation).
    pub fn claim(target: &Path) -> Result<Self, SimError> {
        let target = if target.file_name().is_none() {
            // `--out .` or `--out dir/..`: name the folder itself so that siblings are found.
            std::path::absolute(target).map_err(|e| io_error(target, e))?
        } else {
            target.to_path_buf()
        };
        let parent = target
            .parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        if parent.exists() && !parent.is_dir() {
            return Err(SimError::Io {
                path: parent.to_path_buf(),
                message: "a file, not a folder: the output folder cannot be made in it".into(),
            });
        }
        std::fs::create_dir_all(parent).map_err(|e| io_error(parent, e))?;
        check_replaceable(&target)?;
        let lock_path = sibling(&target, "lock");
        let lock = File::create(&lock_path).map_err(|e| io_error(&lock_path, e))?;
        if let Err(e) = lock.try_lock() {
            return Err(match e {
                std::fs::TryLockError::WouldBlock => SimError::OutputInUse { path: target },
                std::fs::TryLockError::Error(e) => io_error(&lock_path, e),
            });
        }
        let staging = sibling(&target, &format!("staging-{}", std::process::id()));
        if staging.exists() {
            std::fs::remove_dir_all(&staging).map_err(|e| io_error(&staging, e))?;
        }
        std::fs::create_dir(&staging).map_err(|e| io_error(&staging, e))?;
        Ok(Self {
            target,
            staging,
            committed: false,
            _lock: lock,
        })
    }

    /// Where to write the outputs until [`OutputDir::commit`].
    pub fn staging(&self) -> &Path {
        &self.staging
    }

    /// The folder the outputs will be in.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// Puts the staged outputs in place of the target folder.
    pub fn commit(mut self) -> Result<PathBuf, SimError> {
        let marker = self.staging.join(MARKER_FILE);
        std::fs::write(
            &marker,
            "written by rauv; the next run into this folder replaces it\n",
        )
        .map_err(|e| io_error(&marker, e))?;
        let old = sibling(&self.target, &format!("old-{}", std::process::id()));
        let had_old = self.target.exists();
        if had_old {
            std::fs::rename(&self.target, &old).map_err(|e| io_error(&self.target, e))?;
        }
        std::fs::rename(&self.staging, &self.target).map_err(|e| io_error(&self.target, e))?;
        self.committed = true;
        if had_old {
            std::fs::remove_dir_all(&old).map_err(|e| io_error(&old, e))?;
        }
        Ok(self.target.clone())
    }
}

impl Drop for OutputDir {
    fn drop(&mut self) {
        if !self.committed {
            // Best effort: a staging folder left behind is hidden and never read.
            let _ = std::fs::remove_dir_all(&self.staging);
        }
    }
}

/// Whether a folder entry is a file a run writes (an output of a rauv without the marker
/// file, from before it existed, is recognised by its files).
fn is_run_output(entry: &std::fs::DirEntry) -> bool {
    let name = entry.file_name().to_string_lossy().into_owned();
    let kind_ok = entry.file_type().is_ok_and(|t| t.is_file());
    let data = ["summary.json", "map.json"].contains(&name.as_str());
    kind_ok && (data || name.ends_with(".csv") || name.ends_with(".svg"))
}

/// A folder may be replaced when it does not exist, is empty, holds rauv's marker, or
/// holds nothing but the files a run writes.
fn check_replaceable(target: &Path) -> Result<(), SimError> {
    match std::fs::read_dir(target) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::NotADirectory => Err(SimError::OutputNotOurs {
            path: target.to_path_buf(),
            reason: "it is a file".into(),
        }),
        Err(e) => Err(io_error(target, e)),
        Ok(entries) => {
            let only_outputs = entries.flatten().all(|e| is_run_output(&e));
            if only_outputs || target.join(MARKER_FILE).is_file() {
                Ok(())
            } else {
                Err(SimError::OutputNotOurs {
                    path: target.to_path_buf(),
                    reason: format!(
                        "it holds files a run does not write, and no {MARKER_FILE} file"
                    ),
                })
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("rauv-output-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn files(dir: &Path) -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        names.sort();
        names
    }

    #[test]
    fn a_commit_replaces_the_whole_folder() {
        let root = scratch("replace");
        let target = root.join("run");
        let first = OutputDir::claim(&target).unwrap();
        std::fs::write(first.staging().join("a.csv"), "1").unwrap();
        first.commit().unwrap();
        let second = OutputDir::claim(&target).unwrap();
        std::fs::write(second.staging().join("b.csv"), "2").unwrap();
        // Until the commit the old run is what is there, whole.
        assert_eq!(files(&target), [MARKER_FILE, "a.csv"]);
        second.commit().unwrap();
        assert_eq!(files(&target), [MARKER_FILE, "b.csv"]);
        // Only the folder and its lock file are left beside it.
        assert_eq!(files(&root), [".run.lock", "run"]);
        std::fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn a_run_dropped_before_its_commit_leaves_the_old_folder() {
        let root = scratch("drop");
        let target = root.join("run");
        std::fs::create_dir(&target).unwrap();
        std::fs::write(target.join("old.csv"), "1").unwrap();
        std::fs::write(target.join(MARKER_FILE), "").unwrap();
        let claim = OutputDir::claim(&target).unwrap();
        std::fs::write(claim.staging().join("new.csv"), "2").unwrap();
        drop(claim);
        assert_eq!(files(&target), [MARKER_FILE, "old.csv"]);
        assert_eq!(files(&root), [".run.lock", "run"]);
        std::fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn a_folder_in_use_or_not_ours_is_refused() {
        let root = scratch("refuse");
        let target = root.join("run");
        let held = OutputDir::claim(&target).unwrap();
        let err = OutputDir::claim(&target).unwrap_err();
        assert!(matches!(err, SimError::OutputInUse { .. }), "{err}");
        drop(held);
        OutputDir::claim(&target).unwrap();
        std::fs::create_dir(&target).unwrap();
        // An older run's folder (no marker) is recognised by its files alone.
        std::fs::write(target.join("summary.json"), "{}").unwrap();
        std::fs::write(target.join("dynamic.csv"), "t_s\n").unwrap();
        drop(OutputDir::claim(&target).unwrap());
        std::fs::write(target.join("thesis.tex"), "mine").unwrap();
        let err = OutputDir::claim(&target).unwrap_err();
        assert!(err.to_string().contains("no .rauv-output file"), "{err}");
        assert_eq!(
            files(&target),
            ["dynamic.csv", "summary.json", "thesis.tex"]
        );
        let file = root.join("plain-file");
        std::fs::write(&file, "x").unwrap();
        assert!(OutputDir::claim(&file)
            .unwrap_err()
            .to_string()
            .contains("is a file"));
        std::fs::remove_dir_all(&root).unwrap();
    }
}
