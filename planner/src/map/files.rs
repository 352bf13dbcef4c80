//! Reading the files a scenario names, and any other input file, safely: only a regular file
//! (a FIFO would block the reader for ever, a device would never end), and only up to a size
//! that such a file can reasonably have (a 2 GB "world file" is not one, and reading it whole
//! would take as much memory).

use std::io::Read;
use std::path::Path;

/// The most a text input (scenario, world file, GeoJSON) may hold: 16 MiB.
pub const MAX_TEXT: u64 = 16 << 20;
/// The most a plan file may hold: 512 MiB (a plan of a few million points).
pub const MAX_PLAN: u64 = 512 << 20;

/// The whole of `path`, if it is a regular file of at most `limit` bytes; otherwise an
/// `InvalidInput` error that says what it is.
pub fn read_limited(path: &Path, limit: u64) -> std::io::Result<Vec<u8>> {
    let invalid = |m: String| std::io::Error::new(std::io::ErrorKind::InvalidInput, m);
    let meta = std::fs::metadata(path)?;
    if !meta.is_file() {
        let what = if meta.is_dir() {
            "a folder"
        } else {
            "not a regular file (a FIFO, a socket or a device)"
        };
        return Err(invalid(format!("{what}: only a regular file is read")));
    }
    let too_big = || {
        invalid(format!(
            "larger than {} MiB, the most it may hold",
            limit >> 20
        ))
    };
    if meta.len() > limit {
        return Err(too_big());
    }
    let mut bytes = Vec::with_capacity(meta.len() as usize);
    std::fs::File::open(path)?
        .take(limit + 1)
        .read_to_end(&mut bytes)?;
    if bytes.len() as u64 > limit {
        return Err(too_big());
    }
    Ok(bytes)
}

/// [`read_limited`] as UTF-8 text.
pub fn read_text_limited(path: &Path, limit: u64) -> std::io::Result<String> {
    String::from_utf8(read_limited(path, limit)?).map_err(|e| {
        std::io::Error::new(
            std::io::ErrorKind::InvalidData,
            format!("not UTF-8 text: {e}"),
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A folder, a FIFO and a file over the limit are refused with what they are; a file
    /// within it is read whole.
    #[test]
    fn only_regular_files_within_the_limit_are_read() {
        let dir = std::env::temp_dir().join(format!("agcvg-files-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(&dir).unwrap();
        let e = read_limited(&dir, 10).unwrap_err();
        assert!(e.to_string().contains("a folder"), "{e}");
        let fifo = dir.join("fifo");
        let made = std::process::Command::new("mkfifo").arg(&fifo).status();
        if made.is_ok_and(|s| s.success()) {
            let e = read_limited(&fifo, 10).unwrap_err();
            assert!(e.to_string().contains("not a regular file"), "{e}");
        }
        let f = dir.join("f");
        std::fs::write(&f, b"0123456789").unwrap();
        assert_eq!(read_limited(&f, 10).unwrap(), b"0123456789");
        let e = read_limited(&f, 9).unwrap_err();
        assert!(e.to_string().contains("larger than"), "{e}");
        std::fs::write(&f, [0xff, 0xfe]).unwrap();
        assert!(read_text_limited(&f, 10).is_err());
        std::fs::remove_dir_all(&dir).ok();
    }
}
