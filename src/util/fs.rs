//! Outputs that are never half-written. A file or a folder is built at a
//! temporary path beside its final one, `.<name>.tmp-<pid>`, and renamed
//! into place: a process killed at any moment leaves either the old output
//! or the new one at the final path, never a mix. A temporary left behind by
//! a process that no longer runs is removed by the next writer of the same
//! output (and a folder it had moved aside, `.<name>.old-<pid>`, is put back
//! when the final path is empty).
use std::path::{Path, PathBuf};

/// An output that could not be written: what was being done, to which path.
#[derive(Debug, thiserror::Error)]
#[error("cannot {action} {path}: {error}")]
pub struct WriteError {
    pub action: &'static str,
    pub path: PathBuf,
    /// Shown in the message (not a `source`, so a chain prints it once).
    pub error: std::io::Error,
}

impl WriteError {
    /// A closure turning an I/O error into a `WriteError` about `path`.
    pub fn io(action: &'static str, path: &Path) -> impl FnOnce(std::io::Error) -> WriteError {
        let path = path.to_path_buf();
        move |error| WriteError { action, path, error }
    }
}

/// `dir/.<name>.<tag>-<pid>`: the temporary (tag "tmp") or moved-aside (tag
/// "old") sibling of `path` for this process.
fn sibling(path: &Path, tag: &str) -> PathBuf {
    let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_else(|| "output".into());
    path.with_file_name(format!(".{name}.{tag}-{}", std::process::id()))
}

/// The parent folder of `path` ("." for a bare name), created if missing.
fn parent_of(path: &Path) -> Result<PathBuf, WriteError> {
    let parent = match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    };
    std::fs::create_dir_all(&parent).map_err(WriteError::io("create the folder", &parent))?;
    Ok(parent)
}

/// Whether another process with this pid runs now.
fn other_process_runs(pid: u32) -> bool {
    pid != std::process::id() && Path::new(&format!("/proc/{pid}")).exists()
}

/// Removes the temporaries of `path` left by processes that no longer run (and
/// ours), and puts back a folder one of them had moved aside if the final path
/// is empty.
fn clear_stale(path: &Path) -> Result<(), WriteError> {
    let (Some(parent), Some(name)) = (path.parent(), path.file_name()) else { return Ok(()) };
    let parent = if parent.as_os_str().is_empty() { Path::new(".") } else { parent };
    let Ok(entries) = std::fs::read_dir(parent) else { return Ok(()) };
    let name = name.to_string_lossy();
    for entry in entries.flatten() {
        let file = entry.file_name().to_string_lossy().into_owned();
        let Some(rest) = file.strip_prefix(&format!(".{name}.")) else { continue };
        let Some((tag, pid)) = rest.split_once('-') else { continue };
        let Ok(pid) = pid.parse::<u32>() else { continue };
        if (tag != "tmp" && tag != "old") || other_process_runs(pid) {
            continue;
        }
        let stale = entry.path();
        if tag == "old" && !path.exists() {
            std::fs::rename(&stale, path).map_err(WriteError::io("restore the moved-aside", &stale))?;
        } else if stale.is_dir() {
            std::fs::remove_dir_all(&stale).map_err(WriteError::io("remove the stale temporary", &stale))?;
        } else {
            std::fs::remove_file(&stale).map_err(WriteError::io("remove the stale temporary", &stale))?;
        }
    }
    Ok(())
}

/// Writes `bytes` to `path` through a temporary file renamed into place.
pub fn write_file(path: &Path, bytes: impl AsRef<[u8]>) -> Result<(), WriteError> {
    parent_of(path)?;
    clear_stale(path)?;
    let tmp = sibling(path, "tmp");
    std::fs::write(&tmp, bytes).map_err(WriteError::io("write", &tmp)).inspect_err(|_| {
        let _ = std::fs::remove_file(&tmp);
    })?;
    std::fs::rename(&tmp, path).map_err(WriteError::io("rename into place", path))
}

/// How a staged folder takes the final path.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Commit {
    /// The staged folder becomes the final one; an existing final folder is
    /// moved aside first and removed once the new one is in place.
    Replace,
    /// The staged files are moved into the final folder (created if missing),
    /// each replacing a file of the same name; other files there stay.
    Merge,
}

/// A folder being built at `.<name>.tmp-<pid>` beside its final path. Dropped
/// without [`StagedDir::commit`], it is removed.
#[derive(Debug)]
pub struct StagedDir {
    final_dir: PathBuf,
    tmp_dir: PathBuf,
    committed: bool,
}

impl StagedDir {
    /// Starts staging the folder `final_dir` (made absolute): its parent is
    /// created, stale temporaries of it are cleared, an empty temporary made.
    pub fn new(final_dir: &Path) -> Result<StagedDir, WriteError> {
        let final_dir = std::path::absolute(final_dir).map_err(WriteError::io("resolve", final_dir))?;
        if final_dir.file_name().is_none() {
            let error = std::io::Error::new(std::io::ErrorKind::InvalidInput, "the path has no folder name");
            return Err(WriteError { action: "stage", path: final_dir, error });
        }
        parent_of(&final_dir)?;
        clear_stale(&final_dir)?;
        let tmp_dir = sibling(&final_dir, "tmp");
        std::fs::create_dir(&tmp_dir).map_err(WriteError::io("create the temporary folder", &tmp_dir))?;
        Ok(StagedDir { final_dir, tmp_dir, committed: false })
    }

    /// The temporary folder to write into.
    pub fn path(&self) -> &Path {
        &self.tmp_dir
    }

    /// The final folder (absolute).
    pub fn final_path(&self) -> &Path {
        &self.final_dir
    }

    /// Puts the staged folder in place; returns the final path.
    pub fn commit(mut self, how: Commit) -> Result<PathBuf, WriteError> {
        let (tmp, fin) = (self.tmp_dir.clone(), self.final_dir.clone());
        if fin.exists() && !fin.is_dir() {
            let error = std::io::Error::new(std::io::ErrorKind::AlreadyExists, "exists and is not a folder");
            return Err(WriteError { action: "replace", path: fin, error });
        }
        if !fin.exists() {
            std::fs::rename(&tmp, &fin).map_err(WriteError::io("rename into place", &fin))?;
        } else if how == Commit::Merge {
            let entries = std::fs::read_dir(&tmp).map_err(WriteError::io("list", &tmp))?;
            for entry in entries {
                let entry = entry.map_err(WriteError::io("list", &tmp))?;
                let to = fin.join(entry.file_name());
                if to.is_dir() {
                    std::fs::remove_dir_all(&to).map_err(WriteError::io("replace", &to))?;
                }
                std::fs::rename(entry.path(), &to).map_err(WriteError::io("rename into place", &to))?;
            }
            std::fs::remove_dir_all(&tmp).map_err(WriteError::io("remove the temporary folder", &tmp))?;
        } else {
            let old = sibling(&fin, "old");
            std::fs::rename(&fin, &old).map_err(WriteError::io("move aside", &fin))?;
            if let Err(error) = std::fs::rename(&tmp, &fin) {
                let _ = std::fs::rename(&old, &fin);
                return Err(WriteError { action: "rename into place", path: fin, error });
            }
            std::fs::remove_dir_all(&old).map_err(WriteError::io("remove the replaced folder", &old))?;
        }
        self.committed = true;
        Ok(fin)
    }
}

impl Drop for StagedDir {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_dir_all(&self.tmp_dir);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("beltgrasp-util-fs-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().file_name().to_string_lossy().into_owned()).collect();
        v.sort();
        v
    }

    #[test]
    fn a_staged_folder_appears_whole_or_not_at_all() {
        let root = scratch("stage");
        let out = root.join("out");
        let staged = StagedDir::new(&out).unwrap();
        assert_eq!(staged.path(), root.join(format!(".out.tmp-{}", std::process::id())));
        std::fs::write(staged.path().join("a.txt"), "1").unwrap();
        assert!(!out.exists(), "nothing at the final path before the commit");
        staged.commit(Commit::Replace).unwrap();
        assert_eq!(names(&out), ["a.txt"]);
        // Replace drops the old files; merge keeps them.
        let staged = StagedDir::new(&out).unwrap();
        std::fs::write(staged.path().join("b.txt"), "2").unwrap();
        staged.commit(Commit::Merge).unwrap();
        assert_eq!(names(&out), ["a.txt", "b.txt"]);
        let staged = StagedDir::new(&out).unwrap();
        std::fs::write(staged.path().join("c.txt"), "3").unwrap();
        staged.commit(Commit::Replace).unwrap();
        assert_eq!(names(&out), ["c.txt"]);
        // Dropped uncommitted: the temporary goes, the final folder stays.
        let staged = StagedDir::new(&out).unwrap();
        std::fs::write(staged.path().join("d.txt"), "4").unwrap();
        drop(staged);
        assert_eq!(names(&root), ["out"]);
        std::fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn temporaries_of_dead_processes_are_cleared_and_a_moved_aside_folder_restored() {
        let root = scratch("stale");
        let out = root.join("run");
        // pid 0x7fff_fffe never runs (Linux pids stop at 2^22).
        std::fs::create_dir_all(root.join(".run.tmp-2147483646/x")).unwrap();
        std::fs::create_dir_all(root.join(".run.old-2147483646")).unwrap();
        std::fs::write(root.join(".run.old-2147483646/kept.txt"), "old").unwrap();
        std::fs::write(root.join(".other.tmp-2147483646"), "not ours").unwrap();
        let staged = StagedDir::new(&out).unwrap();
        drop(staged);
        assert_eq!(names(&root), [".other.tmp-2147483646", "run"]);
        assert_eq!(names(&out), ["kept.txt"]);
        std::fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn write_file_replaces_whole_files() {
        let root = scratch("file");
        let p = root.join("sub/latest");
        write_file(&p, "update-000001").unwrap();
        write_file(&p, "update-000002").unwrap();
        assert_eq!(std::fs::read_to_string(&p).unwrap(), "update-000002");
        assert_eq!(names(&root.join("sub")), ["latest"]);
        let e = write_file(&root.join("sub/latest/x"), "no").unwrap_err();
        assert!(e.to_string().contains("sub/latest"), "{e}");
        std::fs::remove_dir_all(&root).unwrap();
    }
}
