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
use std::path::{Component, Path, PathBuf};

use crate::error::SimError;

/// The file that marks a folder as rauv's output (and so replaceable by the next run).
pub const MARKER_FILE: &str = ".rauv-output";

/// A claimed output folder: locked, with a staging folder to write into.
#[derive(Debug)]
pub struct OutputDir {
    target: PathBuf,
    staging: PathBuf,
    kind: OutputKind,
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

/// What writes an output folder: a folder of one kind is never replaced by another's run
/// (a sweep into a run's folder would delete its CSVs).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum OutputKind {
    /// `rauv sim`: summary.json, CSVs, figures.
    Sim,
    /// `rauv sweep`: sweep.csv.
    Sweep,
    /// `rauv map`: map.json, figures.
    Map,
}

impl OutputKind {
    /// The marker file's contents for this kind.
    fn marker(self) -> &'static str {
        match self {
            Self::Sim => "rauv sim output: the next `rauv sim` into this folder replaces it\n",
            Self::Sweep => {
                "rauv sweep output: the next `rauv sweep` into this folder replaces it\n"
            }
            Self::Map => "rauv map output: the next `rauv map` into this folder replaces it\n",
        }
    }

    fn name(self) -> &'static str {
        match self {
            Self::Sim => "rauv sim",
            Self::Sweep => "rauv sweep",
            Self::Map => "rauv map",
        }
    }
}

/// `target` with a trailing `.` removed and its parent resolved (symbolic links, `..`), so
/// that every spelling of one folder takes the same lock.
fn normalise(target: &Path) -> Result<PathBuf, SimError> {
    let mut path = target.to_path_buf();
    while path.file_name().is_none() && path.components().next_back() == Some(Component::CurDir) {
        path.pop();
    }
    let (Some(name), Some(parent)) = (path.file_name(), path.parent()) else {
        return Err(SimError::Io {
            path: target.to_path_buf(),
            message: "not a folder name to write into (name the folder itself)".into(),
        });
    };
    let parent = if parent.as_os_str().is_empty() {
        Path::new(".")
    } else {
        parent
    };
    if parent.exists() && !parent.is_dir() {
        return Err(SimError::Io {
            path: parent.to_path_buf(),
            message: "a file, not a folder: the output folder cannot be made in it".into(),
        });
    }
    std::fs::create_dir_all(parent).map_err(|e| io_error(parent, e))?;
    let parent = parent.canonicalize().map_err(|e| io_error(parent, e))?;
    Ok(parent.join(name))
}

impl OutputDir {
    /// Claims `target` for one run of `kind` (see the module documentation).
    pub fn claim(target: &Path, kind: OutputKind) -> Result<Self, SimError> {
        let given = target;
        let target = normalise(given)?;
        if target
            .symlink_metadata()
            .is_ok_and(|m| m.file_type().is_symlink())
        {
            return Err(SimError::OutputNotOurs {
                path: given.to_path_buf(),
                reason: "it is a symbolic link; give the folder it points to".into(),
            });
        }
        check_replaceable(&target, kind)?;
        let lock_path = sibling(&target, "lock");
        let lock = File::create(&lock_path).map_err(|e| io_error(&lock_path, e))?;
        if let Err(e) = lock.try_lock() {
            return Err(match e {
                std::fs::TryLockError::WouldBlock => SimError::OutputInUse { path: target },
                std::fs::TryLockError::Error(e) => io_error(&lock_path, e),
            });
        }
        // Holding the lock, any staging or old folder of this target is a killed run's.
        remove_leftovers(&target)?;
        let staging = sibling(&target, &format!("staging-{}", std::process::id()));
        std::fs::create_dir(&staging).map_err(|e| io_error(&staging, e))?;
        Ok(Self {
            target,
            staging,
            kind,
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
        std::fs::write(&marker, self.kind.marker()).map_err(|e| io_error(&marker, e))?;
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

/// Removes the hidden staging and old folders a killed run of `target` left beside it.
fn remove_leftovers(target: &Path) -> Result<(), SimError> {
    let (Some(parent), Some(name)) = (target.parent(), target.file_name()) else {
        return Ok(());
    };
    let prefixes = ["staging-", "old-"].map(|s| format!(".{}.{s}", name.to_string_lossy()));
    let entries = std::fs::read_dir(parent).map_err(|e| io_error(parent, e))?;
    for entry in entries.flatten() {
        let file = entry.file_name().to_string_lossy().into_owned();
        if prefixes.iter().any(|p| file.starts_with(p.as_str())) {
            let path = entry.path();
            std::fs::remove_dir_all(&path).map_err(|e| io_error(&path, e))?;
        }
    }
    Ok(())
}

/// A folder may be replaced by a run of `kind` when it does not exist, is empty, or holds
/// the marker of a run of the same kind.
fn check_replaceable(target: &Path, kind: OutputKind) -> Result<(), SimError> {
    let not_ours = |reason: String| SimError::OutputNotOurs {
        path: target.to_path_buf(),
        reason,
    };
    match std::fs::read_dir(target) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(()),
        Err(e) if e.kind() == std::io::ErrorKind::NotADirectory => {
            Err(not_ours("it is a file".into()))
        }
        Err(e) => Err(io_error(target, e)),
        Ok(mut entries) => {
            if entries.next().is_none() {
                return Ok(());
            }
            match std::fs::read_to_string(target.join(MARKER_FILE)) {
                Ok(marker) if marker == kind.marker() => Ok(()),
                Ok(marker) => Err(not_ours(format!(
                    "it holds another command's outputs ({}), which a {} run would delete",
                    marker.split(':').next().unwrap_or("?"),
                    kind.name()
                ))),
                Err(_) => Err(not_ours(format!(
                    "it is not empty and has no {MARKER_FILE} file"
                ))),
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
        let first = OutputDir::claim(&target, OutputKind::Sim).unwrap();
        std::fs::write(first.staging().join("a.csv"), "1").unwrap();
        first.commit().unwrap();
        let second = OutputDir::claim(&target, OutputKind::Sim).unwrap();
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
        std::fs::write(target.join(MARKER_FILE), OutputKind::Sim.marker()).unwrap();
        let claim = OutputDir::claim(&target, OutputKind::Sim).unwrap();
        std::fs::write(claim.staging().join("new.csv"), "2").unwrap();
        drop(claim);
        assert_eq!(files(&target), [MARKER_FILE, "old.csv"]);
        assert_eq!(files(&root), [".run.lock", "run"]);
        std::fs::remove_dir_all(&root).unwrap();
    }

    /// Regressions from a user trial: a sweep deleted a run's folder, a symbolic link was
    /// replaced by a folder, `DIR/.` failed only after simulating, and killed runs left
    /// their staging folders for good.
    #[test]
    fn kinds_links_dots_and_leftovers() {
        let root = scratch("kinds");
        let target = root.join("run");
        OutputDir::claim(&target, OutputKind::Sim)
            .unwrap()
            .commit()
            .unwrap();
        let err = OutputDir::claim(&target, OutputKind::Sweep).unwrap_err();
        assert!(
            err.to_string()
                .contains("another command's outputs (rauv sim output)"),
            "{err}"
        );
        let link = root.join("link");
        std::os::unix::fs::symlink(&target, &link).unwrap();
        let err = OutputDir::claim(&link, OutputKind::Sim).unwrap_err();
        assert!(err.to_string().contains("symbolic link"), "{err}");
        let dotted = OutputDir::claim(&target.join("."), OutputKind::Sim).unwrap();
        assert_eq!(dotted.target(), target.canonicalize().unwrap());
        drop(dotted);
        std::fs::create_dir(root.join(".run.staging-1")).unwrap();
        std::fs::create_dir(root.join(".run.old-2")).unwrap();
        let claim = OutputDir::claim(&target, OutputKind::Sim).unwrap();
        let mut left = files(&root);
        left.retain(|f| f.starts_with(".run.") && f != ".run.lock");
        assert_eq!(left, [format!(".run.staging-{}", std::process::id())]);
        drop(claim);
        std::fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn a_folder_in_use_or_not_ours_is_refused() {
        let root = scratch("refuse");
        let target = root.join("run");
        let held = OutputDir::claim(&target, OutputKind::Sim).unwrap();
        let err = OutputDir::claim(&target, OutputKind::Sim).unwrap_err();
        assert!(matches!(err, SimError::OutputInUse { .. }), "{err}");
        drop(held);
        OutputDir::claim(&target, OutputKind::Sim).unwrap();
        std::fs::create_dir(&target).unwrap();
        // Files named as a run's are not enough: without the marker the folder is the user's.
        std::fs::write(target.join("summary.json"), "{}").unwrap();
        std::fs::write(target.join("dynamic.csv"), "t_s\n").unwrap();
        let err = OutputDir::claim(&target, OutputKind::Sim).unwrap_err();
        assert!(err.to_string().contains("no .rauv-output file"), "{err}");
        assert_eq!(files(&target), ["dynamic.csv", "summary.json"]);
        let file = root.join("plain-file");
        std::fs::write(&file, "x").unwrap();
        assert!(OutputDir::claim(&file, OutputKind::Sim)
            .unwrap_err()
            .to_string()
            .contains("is a file"));
        std::fs::remove_dir_all(&root).unwrap();
    }
}
