//! Writing the files the commands make: whole or not at all (a temporary file beside the
//! target, synced, then renamed over it), and never through a symbolic link (a link planted
//! where a plan or a record goes would have the command overwrite whatever it points at).
//! [`check_output`] says before any work starts whether a path can take the output.

use std::io::Write;
use std::path::Path;

fn invalid(m: &str) -> std::io::Error {
    std::io::Error::new(std::io::ErrorKind::InvalidInput, m.to_string())
}

/// Whether `path` can be written by [`write_atomic`]: not a symbolic link, not a folder, in a
/// folder that exists. `-` (stdout) always can.
pub fn check_output(path: &Path) -> std::io::Result<()> {
    if crate::is_stdio(path) {
        return Ok(());
    }
    if let Ok(m) = std::fs::symlink_metadata(path) {
        if m.file_type().is_symlink() {
            return Err(invalid(
                "is a symbolic link: an output is never written through one",
            ));
        }
        if m.is_dir() {
            return Err(invalid("is a folder: give a file name"));
        }
        if !m.is_file() {
            return Err(invalid(
                "is not a regular file (a FIFO or a device): give a file name",
            ));
        }
    }
    let dir = parent(path);
    if !dir.is_dir() {
        return Err(invalid(&format!(
            "its folder {} does not exist",
            dir.display()
        )));
    }
    Ok(())
}

fn parent(path: &Path) -> &Path {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d,
        _ => Path::new("."),
    }
}

/// Writes `bytes` to `path` whole or not at all (stdout for `-`), never through a symbolic
/// link: a temporary file beside it, synced, renamed over it.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> std::io::Result<()> {
    if crate::is_stdio(path) {
        let mut out = std::io::stdout().lock();
        out.write_all(bytes)?;
        return out.flush();
    }
    check_output(path)?;
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    let tmp = parent(path).join(format!(".{name}.{}.tmp", std::process::id()));
    let written = (|| {
        let mut f = std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A symbolic link, a folder and a missing folder are refused before anything is
    /// written, and the link's target is kept; a file is replaced whole, with no temporary
    /// file left beside it.
    #[test]
    fn outputs_are_whole_and_never_through_a_link() {
        let dir = std::env::temp_dir().join(format!("agcvg-out-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let target = dir.join("target");
        std::fs::write(&target, "keep me").unwrap();
        let link = dir.join("plan.json");
        #[cfg(unix)]
        {
            std::os::unix::fs::symlink(&target, &link).unwrap();
            let e = write_atomic(&link, b"x").unwrap_err();
            assert!(e.to_string().contains("symbolic link"), "{e}");
            assert_eq!(std::fs::read_to_string(&target).unwrap(), "keep me");
            std::fs::remove_file(&link).unwrap();
        }
        assert!(check_output(&dir).is_err());
        assert!(check_output(&dir.join("nowhere/plan.json")).is_err());
        write_atomic(&link, b"one").unwrap();
        write_atomic(&link, b"two").unwrap();
        assert_eq!(std::fs::read_to_string(&link).unwrap(), "two");
        let names: Vec<_> = std::fs::read_dir(&dir).unwrap().collect();
        assert_eq!(names.len(), 2, "a temporary file was left: {names:?}");
        std::fs::remove_dir_all(&dir).ok();
    }
}
