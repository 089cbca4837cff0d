//! Writing an output file (issue 30 class 5): complete or not at all, and never over what is
//! not a regular file.
//!
//! Every writer of the project (`import-urdf -o`, `export-urdf -o`, `simulate --out`) goes
//! through [`write_atomic`]:
//! - the target must be absent or a regular file: a symbolic link is refused (neither
//!   replaced by a file nor written through: the user gives the path they mean), and so is a
//!   device node, a FIFO, a socket or a directory (`-o /dev/null` as root would otherwise
//!   replace `/dev/null` with a regular file);
//! - the text goes to a temporary file created beside the target with `O_EXCL` (never
//!   following a link, never reusing a file someone else made), synced, then renamed over
//!   the target; an existing target's permissions are kept;
//! - on every error (a full disk, a file-size limit, a failed rename) the temporary file is
//!   removed and the target is left as it was.
//!
//! The target is checked twice, before the temporary file is written and just before the
//! rename; between the second check and the rename a concurrent process could still swap in
//! a link, and then the rename replaces the link itself, never what it points to.

use std::fmt;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};

/// Why an output file was not written (the target is as it was, no temporary file is left).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct WriteError {
    /// The target's path.
    pub path: PathBuf,
    /// What went wrong.
    pub message: String,
}

impl fmt::Display for WriteError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}", self.path.display(), self.message)
    }
}

impl std::error::Error for WriteError {}

/// Write `contents` to `path` atomically (see the module doc): `path` absent or a regular
/// file, through a temporary file in its directory and a rename.
pub fn write_atomic(path: &Path, contents: &[u8]) -> Result<(), WriteError> {
    let fail = |message: String| WriteError {
        path: path.to_path_buf(),
        message,
    };
    let name = path
        .file_name()
        .ok_or_else(|| fail("not a file name".into()))?;
    let keep = check_target(path).map_err(fail)?;
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let (tmp, mut file) = create_temporary(&dir, &name.to_string_lossy()).map_err(fail)?;
    let written = file
        .write_all(contents)
        .and_then(|()| file.sync_all())
        .map_err(|e| format!("cannot write {}: {e}", tmp.display()))
        .and_then(|()| match keep {
            Some(p) => std::fs::set_permissions(&tmp, p)
                .map_err(|e| format!("cannot set the permissions of {}: {e}", tmp.display())),
            None => Ok(()),
        })
        .and_then(|()| check_target(path).map(|_| ()))
        .and_then(|()| std::fs::rename(&tmp, path).map_err(|e| format!("cannot rename: {e}")));
    drop(file);
    written.map_err(|e| {
        // Ours (created with O_EXCL): removing it can touch nothing else.
        let _ = std::fs::remove_file(&tmp);
        fail(e)
    })
}

/// Check that `path` is absent or a regular file; its permissions when it is one.
fn check_target(path: &Path) -> Result<Option<std::fs::Permissions>, String> {
    match std::fs::symlink_metadata(path) {
        Ok(m) if m.file_type().is_symlink() => {
            let to = std::fs::read_link(path)
                .map(|t| format!(" (to {})", t.display()))
                .unwrap_or_default();
            Err(format!(
                "is a symbolic link{to}: not replaced and not written through; give the path \
                 of the file itself"
            ))
        }
        Ok(m) if m.is_file() => Ok(Some(m.permissions())),
        Ok(m) => Err(format!(
            "is {}, not a regular file: left as it is (write to a file's path; without the \
             option the output goes to standard output)",
            kind(&m.file_type())
        )),
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Ok(None),
        Err(e) => Err(e.to_string()),
    }
}

/// What a file that is not a regular file is, for the error.
fn kind(t: &std::fs::FileType) -> &'static str {
    #[cfg(unix)]
    {
        use std::os::unix::fs::FileTypeExt;
        if t.is_char_device() {
            return "a character device";
        }
        if t.is_block_device() {
            return "a block device";
        }
        if t.is_fifo() {
            return "a FIFO";
        }
        if t.is_socket() {
            return "a socket";
        }
    }
    if t.is_dir() {
        "a directory"
    } else {
        "not a regular file"
    }
}

/// A new temporary file beside the target, `.NAME.PID-N.tmp`, created with `O_EXCL`.
fn create_temporary(dir: &Path, name: &str) -> Result<(PathBuf, std::fs::File), String> {
    static NEXT: AtomicU64 = AtomicU64::new(0);
    let mut last = String::new();
    for _ in 0..64 {
        let n = NEXT.fetch_add(1, Ordering::Relaxed);
        let tmp = dir.join(format!(".{name}.{}-{n}.tmp", std::process::id()));
        match std::fs::File::create_new(&tmp) {
            Ok(f) => return Ok((tmp, f)),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => {
                last = format!("{} exists", tmp.display());
            }
            Err(e) => return Err(format!("cannot create {}: {e}", tmp.display())),
        }
    }
    Err(format!(
        "no temporary file name free in {} ({last})",
        dir.display()
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("flebot-output-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    fn leftovers(d: &Path) -> Vec<String> {
        std::fs::read_dir(d)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .filter(|n| n.ends_with(".tmp"))
            .collect()
    }

    #[test]
    fn writes_and_replaces_a_regular_file_keeping_its_mode() {
        let d = scratch("regular");
        let p = d.join("out.txt");
        write_atomic(&p, b"one").unwrap();
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            std::fs::set_permissions(&p, std::fs::Permissions::from_mode(0o640)).unwrap();
        }
        write_atomic(&p, b"two").unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), b"two");
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let mode = std::fs::metadata(&p).unwrap().permissions().mode() & 0o777;
            assert_eq!(mode, 0o640);
        }
        assert!(leftovers(&d).is_empty());
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[cfg(unix)]
    #[test]
    fn refuses_links_devices_fifos_and_directories() {
        let d = scratch("refuse");
        let victim = d.join("victim.txt");
        std::fs::write(&victim, b"keep").unwrap();
        let link = d.join("link.txt");
        std::os::unix::fs::symlink(&victim, &link).unwrap();
        let dangling = d.join("dangling.txt");
        std::os::unix::fs::symlink(d.join("nowhere"), &dangling).unwrap();
        let fifo = d.join("fifo");
        let made = std::process::Command::new("mkfifo").arg(&fifo).status();
        let mut targets = vec![
            (link.clone(), "symbolic link"),
            (dangling.clone(), "symbolic link"),
            (d.clone(), "a directory"),
        ];
        if made.is_ok_and(|s| s.success()) {
            targets.push((fifo.clone(), "a FIFO"));
        }
        // A character device of our own (/dev/null's numbers), where the system allows it
        // (root): never the system's, which a regression would replace.
        let device = d.join("null");
        let node = std::process::Command::new("mknod")
            .args([device.to_str().unwrap(), "c", "1", "3"])
            .status();
        if node.is_ok_and(|s| s.success()) {
            targets.push((device.clone(), "a character device"));
        }
        for (t, what) in &targets {
            let e = write_atomic(t, b"overwritten").unwrap_err();
            assert!(e.message.contains(what), "{}: {e}", t.display());
        }
        assert_eq!(std::fs::read(&victim).unwrap(), b"keep");
        assert!(std::fs::symlink_metadata(&link)
            .unwrap()
            .file_type()
            .is_symlink());
        assert!(!d.join("nowhere").exists());
        assert!(leftovers(&d).is_empty());
        std::fs::remove_dir_all(&d).unwrap();
    }

    #[test]
    fn a_missing_directory_is_an_error_with_nothing_left() {
        let d = scratch("missing");
        let e = write_atomic(&d.join("no/such/dir/out.txt"), b"x").unwrap_err();
        assert!(e.message.contains("cannot create"), "{e}");
        assert!(leftovers(&d).is_empty());
        std::fs::remove_dir_all(&d).unwrap();
    }
}
