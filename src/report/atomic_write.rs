//! Writing output files atomically: a reader (or a crash) never sees half a file, and an
//! existing file is replaced only once the new one is complete.

use std::io::Write;
use std::path::{Path, PathBuf};

/// Why an output could not be written.
#[derive(Debug, thiserror::Error)]
pub enum WriteError {
    /// The output path is one of the inputs (never overwrite an input).
    #[error("refusing to write {}: it is an input of this run (choose another --out)", path.display())]
    WouldOverwriteInput {
        /// The path.
        path: PathBuf,
    },
    /// I/O failed.
    #[error("cannot write {}: {source}", path.display())]
    Io {
        /// The path.
        path: PathBuf,
        /// The error.
        #[source]
        source: std::io::Error,
    },
}

/// Writes `bytes` to `path` through a temporary file in the same directory, flushed to disk
/// and renamed over `path`. Refuses when `path` is one of `inputs` (compared after
/// canonicalisation, so `./a.toml` and `a.toml` are the same file).
pub fn write_atomically(path: &Path, bytes: &[u8], inputs: &[&Path]) -> Result<(), WriteError> {
    let io = |source| WriteError::Io {
        path: path.to_path_buf(),
        source,
    };
    if let Ok(target) = path.canonicalize() {
        for input in inputs {
            if input.canonicalize().is_ok_and(|i| i == target) {
                return Err(WriteError::WouldOverwriteInput {
                    path: path.to_path_buf(),
                });
            }
        }
    }
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let mut tmp = tempfile::Builder::new()
        .prefix(".rigcal-")
        .suffix(".tmp")
        .tempfile_in(&dir)
        .map_err(io)?;
    tmp.write_all(bytes).map_err(io)?;
    tmp.as_file().sync_all().map_err(io)?;
    tmp.persist(path).map_err(|e| io(e.error))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn writes_replaces_and_refuses_inputs() {
        let dir = tempfile::tempdir().unwrap();
        let out = dir.path().join("a.calib.toml");
        write_atomically(&out, b"one", &[]).unwrap();
        write_atomically(&out, b"two", &[]).unwrap();
        assert_eq!(std::fs::read(&out).unwrap(), b"two");
        let rig = dir.path().join("rig.toml");
        std::fs::write(&rig, b"rig").unwrap();
        let same = dir.path().join(".").join("rig.toml");
        assert!(matches!(
            write_atomically(&same, b"x", &[&rig]),
            Err(WriteError::WouldOverwriteInput { .. })
        ));
        assert_eq!(std::fs::read(&rig).unwrap(), b"rig");
        // No temporary files are left behind.
        let names: Vec<_> = std::fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        assert!(names.iter().all(|n| !n.ends_with(".tmp")), "{names:?}");
    }
}
