//! Reading a rig file from disk: size limit, UTF-8, parse, validate. The only I/O of the
//! `config` room is reading this one file.

use std::io::Read;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::diagnostic::{Diagnostic, Diagnostics};
use super::parse::parse_rig;
use super::rig::RigFile;
use super::validate::validate_rig;

/// Largest rig file read, bytes (16 MiB): real rig files are a few kilobytes, so anything
/// bigger is not a rig file and is refused before it is read into memory.
pub const MAX_RIG_FILE_BYTES: u64 = 16 * 1024 * 1024;

/// Why a rig file could not be loaded.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum LoadError {
    /// The file could not be opened or read (missing, a directory, no permission).
    #[error("cannot read rig file `{}`: {source}", path.display())]
    Io {
        /// The rig file as given.
        path: PathBuf,
        /// The operating-system error.
        #[source]
        source: std::io::Error,
    },
    /// The file was read but is not a valid rig file; every problem found.
    #[error("{0}")]
    Invalid(Diagnostics),
}

impl LoadError {
    /// The diagnostics, for an invalid rig file.
    pub fn diagnostics(&self) -> Option<&Diagnostics> {
        match self {
            LoadError::Invalid(d) => Some(d),
            LoadError::Io { .. } => None,
        }
    }
}

/// A parsed and validated rig file with what later stages need to point back into it.
#[derive(Debug, Clone)]
pub struct LoadedRig {
    /// The rig file path as given (relative paths stay relative, for stable messages).
    pub path: PathBuf,
    /// The folder data paths are relative to: the rig file's parent folder.
    pub base_dir: PathBuf,
    /// The rig file's text (spans index into it).
    pub text: Arc<str>,
    /// The rig as written.
    pub rig: RigFile,
}

impl LoadedRig {
    /// `rel` resolved against the rig file's folder (absolute paths stay as they are).
    pub fn resolve(&self, rel: &str) -> PathBuf {
        self.base_dir.join(rel)
    }

    /// A diagnostic pointing at `span` of this rig file, for later stages (`plan`, `solve`)
    /// that find a problem with a value of the rig file.
    pub fn diagnostic(&self, span: Option<Range<usize>>, message: impl Into<String>) -> Diagnostic {
        Diagnostic::new(&self.path, Some(self.text.clone()), span, message)
    }
}

/// The parent folder of `path`, `.` for a bare file name.
fn base_dir_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

/// A diagnostic without text or place.
fn whole_file(path: &Path, message: String, help: &str) -> LoadError {
    LoadError::Invalid(Diagnostics::new(
        path,
        vec![Diagnostic::new(path, None, None, message).with_help(help)],
    ))
}

/// Parses and validates rig-file `text` that came from `path` (no I/O).
pub fn load_str(path: &Path, text: &str) -> Result<LoadedRig, LoadError> {
    if text.trim().is_empty() {
        return Err(whole_file(
            path,
            "the rig file is empty".into(),
            "a rig file starts with `version = 1` and `name = \"…\"`, then its sensors; see rigs/ for examples",
        ));
    }
    let text: Arc<str> = text.into();
    let rig = parse_rig(path, &text).map_err(|d| LoadError::Invalid(Diagnostics::new(path, d)))?;
    let problems = validate_rig(path, &text, &rig);
    if !problems.is_empty() {
        return Err(LoadError::Invalid(Diagnostics::new(path, problems)));
    }
    Ok(LoadedRig {
        path: path.to_path_buf(),
        base_dir: base_dir_of(path),
        text,
        rig,
    })
}

/// Reads, parses and validates the rig file at `path`.
///
/// Errors: [`LoadError::Io`] when the file cannot be read (missing, a directory);
/// [`LoadError::Invalid`] with every problem found otherwise (too large, not UTF-8, empty,
/// syntax, types, unknown keys, semantic checks).
pub fn load(path: impl AsRef<Path>) -> Result<LoadedRig, LoadError> {
    let path = path.as_ref();
    let io = |source| LoadError::Io {
        path: path.to_path_buf(),
        source,
    };
    let meta = std::fs::metadata(path).map_err(io)?;
    if meta.is_dir() {
        return Err(io(std::io::Error::new(
            std::io::ErrorKind::IsADirectory,
            "is a directory, not a rig file",
        )));
    }
    let file = std::fs::File::open(path).map_err(io)?;
    let mut bytes = Vec::new();
    // Read at most one byte past the limit: a huge file is never read into memory.
    file.take(MAX_RIG_FILE_BYTES + 1)
        .read_to_end(&mut bytes)
        .map_err(io)?;
    if bytes.len() as u64 > MAX_RIG_FILE_BYTES {
        return Err(whole_file(
            path,
            format!(
                "the rig file is larger than {} MiB ({} bytes on disk); it is not a rig file",
                MAX_RIG_FILE_BYTES / (1024 * 1024),
                meta.len()
            ),
            "rig files are small TOML text files; did you pass a recording instead?",
        ));
    }
    let text = match String::from_utf8(bytes) {
        Ok(t) => t,
        Err(e) => {
            let offset = e.utf8_error().valid_up_to();
            let valid = &e.as_bytes()[..offset];
            let line = valid.iter().filter(|b| **b == b'\n').count() + 1;
            return Err(whole_file(
                path,
                format!(
                    "the rig file is not UTF-8 text: invalid byte at offset {offset} (line {line})"
                ),
                "rig files are TOML, which must be UTF-8; did you pass a binary recording?",
            ));
        }
    };
    load_str(path, &text)
}
