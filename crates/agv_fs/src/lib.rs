//! Atomic file output: the one way agvtool writes a file or a directory
//! (logs, frame tables, calibration sets, summaries).
//!
//! **Invariant: the destination holds either its old content or the
//! complete new content** — never a truncated or half-written one, whatever
//! fails while writing (an error, a panic, an unfinished handle dropped).
//!
//! How: the new content goes to a temporary file beside the destination
//! (same directory, hence same file system; named `.<name>.<random>.tmp`),
//! is synced to disk, and is then renamed over the destination — a single
//! atomic step on POSIX file systems. Until that rename the destination is
//! not touched; if anything fails before it, or the [`AtomicFile`] is
//! dropped without [`AtomicFile::commit`], the temporary file is removed.
//! Only a killed process can leave a `.<name>.*.tmp` file behind, and even
//! then the destination is intact. New files get the permissions
//! `File::create` would give them (0o666 less the umask), not the 0o600 of
//! a private temporary file.
//!
//! Directories ([`AtomicDir`], e.g. a calibration set) are filled in a
//! temporary directory beside the target and swapped in by two renames:
//! the old directory is moved aside, the new one into place, then the old
//! one is removed. A failure of the second rename moves the old one back.
//! A directory cannot be replaced in one atomic rename, so a process
//! killed between the two renames leaves the target absent and the old
//! content in `.<name>.*.old/old`: never a mix of the two.
#![cfg_attr(not(test), deny(clippy::unwrap_used, clippy::expect_used, clippy::panic))]

use std::fs::File;
use std::io::{self, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};

use tempfile::{Builder, NamedTempFile, TempDir};

/// Why an atomic write failed. The destination is unchanged in every case
/// but [`AtomicError::RemoveOld`] (the new content is in place, the old
/// copy could not be deleted).
#[derive(Debug, thiserror::Error)]
pub enum AtomicError {
    #[error("{target}: the path has no file name")]
    NoFileName { target: PathBuf },
    #[error("cannot create a temporary file beside {target}")]
    Create {
        target: PathBuf,
        #[source]
        source: io::Error,
    },
    #[error("cannot write the new content of {target}")]
    Write {
        target: PathBuf,
        #[source]
        source: io::Error,
    },
    #[error("cannot sync the new content of {target} to disk")]
    Sync {
        target: PathBuf,
        #[source]
        source: io::Error,
    },
    #[error("cannot move the old {target} aside")]
    MoveAside {
        target: PathBuf,
        #[source]
        source: io::Error,
    },
    #[error("cannot move the new content into {target}")]
    Persist {
        target: PathBuf,
        #[source]
        source: io::Error,
    },
    #[error("{target} is written, but its old content in {old} could not be removed")]
    RemoveOld {
        target: PathBuf,
        old: PathBuf,
        #[source]
        source: io::Error,
    },
}

/// The directory the temporary sits in (`.` for a bare file name) and the
/// prefix of its name (`.<name>.`).
fn place(target: &Path) -> Result<(&Path, String), AtomicError> {
    let name = target
        .file_name()
        .ok_or_else(|| AtomicError::NoFileName { target: target.to_path_buf() })?;
    let dir = match target.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    };
    Ok((dir, format!(".{}.", name.to_string_lossy())))
}

fn builder<'a>(prefix: &'a str, suffix: &'static str) -> Builder<'a, 'static> {
    let mut b = Builder::new();
    b.prefix(prefix).suffix(suffix);
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        // As File::create: the umask applies.
        b.permissions(std::fs::Permissions::from_mode(0o666));
    }
    b
}

/// A file being written that replaces `target` on [`commit`](Self::commit)
/// and vanishes if dropped before. Implements [`Write`] and [`Seek`].
pub struct AtomicFile {
    target: PathBuf,
    temp: NamedTempFile,
}

impl std::fmt::Debug for AtomicFile {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("AtomicFile")
            .field("target", &self.target)
            .field("temp", &self.temp.path())
            .finish()
    }
}

impl AtomicFile {
    /// Start the new content of `target`, in a temporary file beside it.
    pub fn create(target: impl Into<PathBuf>) -> Result<Self, AtomicError> {
        let target = target.into();
        let (dir, prefix) = place(&target)?;
        let temp = builder(&prefix, ".tmp")
            .tempfile_in(dir)
            .map_err(|source| AtomicError::Create { target: target.clone(), source })?;
        Ok(Self { target, temp })
    }

    /// The destination.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// The temporary file (for error messages).
    pub fn temp_path(&self) -> &Path {
        self.temp.path()
    }

    /// The temporary file itself.
    pub fn file_mut(&mut self) -> &mut File {
        self.temp.as_file_mut()
    }

    /// Sync the new content and rename it over the destination.
    pub fn commit(mut self) -> Result<(), AtomicError> {
        let target = self.target;
        let file = self.temp.as_file_mut();
        if let Err(source) = file.flush() {
            return Err(AtomicError::Write { target, source });
        }
        if let Err(source) = file.sync_all() {
            return Err(AtomicError::Sync { target, source });
        }
        // On failure the returned handle is dropped, removing the file.
        self.temp
            .persist(&target)
            .map(drop)
            .map_err(|e| AtomicError::Persist { target, source: e.error })
    }
}

impl Write for AtomicFile {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        self.temp.write(buf)
    }

    fn write_all(&mut self, buf: &[u8]) -> io::Result<()> {
        self.temp.write_all(buf)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.temp.flush()
    }
}

impl Seek for AtomicFile {
    fn seek(&mut self, pos: SeekFrom) -> io::Result<u64> {
        self.temp.seek(pos)
    }
}

/// Replace `target` with what `write` puts into the file it is given.
/// An error of `write` (or of the file system) leaves `target` untouched
/// and no temporary file behind.
pub fn write_atomic<E: From<AtomicError>>(
    target: &Path,
    write: impl FnOnce(&mut File) -> Result<(), E>,
) -> Result<(), E> {
    let mut file = AtomicFile::create(target)?;
    write(file.file_mut())?;
    Ok(file.commit()?)
}

/// Replace `target` with `bytes`.
pub fn write_bytes_atomic(target: &Path, bytes: &[u8]) -> Result<(), AtomicError> {
    write_atomic(target, |f| {
        f.write_all(bytes)
            .map_err(|source| AtomicError::Write { target: target.to_path_buf(), source })
    })
}

/// A directory being filled that replaces `target` on
/// [`commit`](Self::commit) and is removed if dropped before.
#[derive(Debug)]
pub struct AtomicDir {
    target: PathBuf,
    temp: TempDir,
}

impl AtomicDir {
    /// Start the new content of directory `target`, in a temporary
    /// directory beside it (the parent must exist).
    pub fn create(target: impl Into<PathBuf>) -> Result<Self, AtomicError> {
        let target = target.into();
        let (dir, prefix) = place(&target)?;
        let temp = Builder::new()
            .prefix(&prefix)
            .suffix(".tmp")
            .tempdir_in(dir)
            .map_err(|source| AtomicError::Create { target: target.clone(), source })?;
        Ok(Self { target, temp })
    }

    /// The destination.
    pub fn target(&self) -> &Path {
        &self.target
    }

    /// The directory to write the new content into.
    pub fn path(&self) -> &Path {
        self.temp.path()
    }

    /// Swap the new directory in (see the module doc). The files in it
    /// must already be synced (e.g. written with `File::sync_all`).
    pub fn commit(self) -> Result<(), AtomicError> {
        let AtomicDir { target, temp } = self;
        let (dir, prefix) = place(&target)?;
        let aside = if target.symlink_metadata().is_ok() {
            let holder = Builder::new()
                .prefix(&prefix)
                .suffix(".old")
                .tempdir_in(dir)
                .map_err(|source| AtomicError::Create { target: target.clone(), source })?;
            let old = holder.path().join("old");
            std::fs::rename(&target, &old)
                .map_err(|source| AtomicError::MoveAside { target: target.clone(), source })?;
            Some((holder, old))
        } else {
            None
        };
        if let Err(source) = std::fs::rename(temp.path(), &target) {
            if let Some((_, old)) = &aside {
                let _ = std::fs::rename(old, &target);
            }
            // `temp` (the new content) and the holder are removed on drop.
            return Err(AtomicError::Persist { target, source });
        }
        // The new content is the target now: nothing to clean up.
        let _ = temp.keep();
        if let Some((holder, _)) = aside {
            let old = holder.path().to_path_buf();
            holder.close().map_err(|source| AtomicError::RemoveOld { target, old, source })?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Names in `dir` other than `keep`.
    fn others(dir: &Path, keep: &[&str]) -> Vec<String> {
        let mut names: Vec<String> = std::fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| !keep.contains(&n.as_str()))
            .collect();
        names.sort();
        names
    }

    #[derive(Debug)]
    enum TestError {
        Atomic(#[allow(dead_code)] AtomicError),
        Writer,
    }

    impl From<AtomicError> for TestError {
        fn from(e: AtomicError) -> Self {
            TestError::Atomic(e)
        }
    }

    #[test]
    fn a_failing_writer_leaves_the_old_file_untouched_and_no_temp_file() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("out.csv");
        std::fs::write(&target, b"old content").unwrap();
        let result = write_atomic(&target, |f| {
            f.write_all(b"half of the new").unwrap();
            Err(TestError::Writer)
        });
        assert!(matches!(result, Err(TestError::Writer)), "{result:?}");
        assert_eq!(std::fs::read(&target).unwrap(), b"old content");
        assert_eq!(others(dir.path(), &["out.csv"]), Vec::<String>::new());
    }

    #[test]
    fn a_successful_write_replaces_the_file_and_leaves_nothing_else() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("out.csv");
        std::fs::write(&target, b"old content that is longer").unwrap();
        write_bytes_atomic(&target, b"new").unwrap();
        assert_eq!(std::fs::read(&target).unwrap(), b"new");
        assert_eq!(others(dir.path(), &["out.csv"]), Vec::<String>::new());
        // A new file appears only complete.
        let fresh = dir.path().join("fresh.txt");
        write_bytes_atomic(&fresh, b"x").unwrap();
        assert_eq!(std::fs::read(&fresh).unwrap(), b"x");
    }

    #[test]
    fn an_unfinished_handle_leaves_no_trace() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("run.mcap");
        {
            let mut f = AtomicFile::create(&target).unwrap();
            f.write_all(b"partial").unwrap();
            let name = f.temp_path().file_name().unwrap().to_string_lossy().into_owned();
            assert!(name.starts_with(".run.mcap.") && name.ends_with(".tmp"), "{name}");
            assert!(!target.exists());
        }
        assert_eq!(others(dir.path(), &[]), Vec::<String>::new());
    }

    #[test]
    fn errors_name_the_target() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("no/such/dir/out.csv");
        let e = write_bytes_atomic(&target, b"x").unwrap_err();
        assert!(matches!(e, AtomicError::Create { .. }), "{e:?}");
        assert!(e.to_string().contains("no/such/dir/out.csv"), "{e}");
        assert!(std::error::Error::source(&e).is_some());
        assert!(matches!(
            write_bytes_atomic(Path::new("/"), b"x"),
            Err(AtomicError::NoFileName { .. })
        ));
    }

    #[cfg(unix)]
    #[test]
    fn new_files_get_the_permissions_of_file_create() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().unwrap();
        let reference = dir.path().join("reference");
        File::create(&reference).unwrap();
        let target = dir.path().join("atomic");
        write_bytes_atomic(&target, b"x").unwrap();
        let mode = |p: &Path| std::fs::metadata(p).unwrap().permissions().mode() & 0o777;
        assert_eq!(mode(&target), mode(&reference));
    }

    #[test]
    fn a_directory_is_swapped_whole_or_not_at_all() {
        let dir = tempfile::tempdir().unwrap();
        let target = dir.path().join("set");
        std::fs::create_dir(&target).unwrap();
        std::fs::write(target.join("a.csv"), b"old a").unwrap();
        std::fs::write(target.join("gone.csv"), b"old only").unwrap();

        // Dropped before commit: the old set stays, the temporary goes.
        {
            let d = AtomicDir::create(&target).unwrap();
            std::fs::write(d.path().join("a.csv"), b"new a").unwrap();
        }
        assert_eq!(std::fs::read(target.join("a.csv")).unwrap(), b"old a");
        assert_eq!(others(dir.path(), &["set"]), Vec::<String>::new());

        // Committed: exactly the new set, nothing left beside it.
        let d = AtomicDir::create(&target).unwrap();
        std::fs::write(d.path().join("a.csv"), b"new a").unwrap();
        d.commit().unwrap();
        assert_eq!(std::fs::read(target.join("a.csv")).unwrap(), b"new a");
        assert!(!target.join("gone.csv").exists());
        assert_eq!(others(dir.path(), &["set"]), Vec::<String>::new());

        // A new target appears whole.
        let fresh = dir.path().join("fresh");
        let d = AtomicDir::create(&fresh).unwrap();
        std::fs::write(d.path().join("b.csv"), b"b").unwrap();
        d.commit().unwrap();
        assert_eq!(std::fs::read(fresh.join("b.csv")).unwrap(), b"b");
    }
}
