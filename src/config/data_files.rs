//! Whether the data a rig file names is there: every file, folder and glob of the sensors'
//! sources, resolved relative to the rig file. Only file-system metadata and folder listings
//! are read, never the recordings themselves (decoding is the `sources` room's job); every
//! problem is reported, each pointing at the place in the rig file that names the data.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use super::diagnostic::Diagnostic;
use super::load::LoadedRig;
use super::source::{SourceKind, SourceKindName};

/// What was found at a resolved path.
#[derive(Debug, Clone, PartialEq, Eq)]
enum Found {
    /// A readable file.
    File,
    /// A folder with this many entries of the wanted extensions.
    Folder(usize),
    /// Nothing there.
    Missing,
    /// Some other I/O problem.
    Unreadable(String),
}

fn has_ext(p: &Path, exts: &[&str]) -> bool {
    p.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| exts.iter().any(|x| e.eq_ignore_ascii_case(x)))
}

fn probe(path: &Path, exts: &[&str]) -> Found {
    match std::fs::metadata(path) {
        Err(e) if e.kind() == std::io::ErrorKind::NotFound => Found::Missing,
        Err(e) => Found::Unreadable(e.to_string()),
        Ok(m) if m.is_dir() => match std::fs::read_dir(path) {
            Err(e) => Found::Unreadable(e.to_string()),
            Ok(entries) => Found::Folder(
                entries
                    .filter_map(Result::ok)
                    .filter(|e| has_ext(&e.path(), exts) && e.path().is_file())
                    .count(),
            ),
        },
        Ok(_) => match std::fs::File::open(path) {
            Ok(_) => Found::File,
            Err(e) => Found::Unreadable(e.to_string()),
        },
    }
}

/// One resolved data source of a sensor.
#[derive(Debug, Clone, PartialEq, Eq, serde::Serialize)]
pub struct ResolvedData {
    /// The sensor.
    pub sensor: String,
    /// The source kind key (`mcap`, `images`, …).
    pub kind: &'static str,
    /// The path as resolved (rig folder joined with the path as written).
    pub path: String,
    /// Files found: 1 for a file, the number of matching files for folders and globs.
    pub files: usize,
}

/// Checks every data source of `loaded`; returns what was found and every problem.
pub fn check_data_files(loaded: &LoadedRig) -> (Vec<ResolvedData>, Vec<Diagnostic>) {
    let mut found = Vec::new();
    let mut problems = Vec::new();
    let mut cache: HashMap<(PathBuf, &'static [&'static str]), Found> = HashMap::new();
    for s in loaded.rig.sensors() {
        let Some(SourceKind::Path { kind, path, .. }) = s.source.kind() else {
            continue;
        };
        let resolved = loaded.resolve(path.as_str());
        let shown = resolved.display().to_string();
        let key = kind.key();
        let at = |msg: String| loaded.diagnostic(Some(path.span()), msg);
        let is_glob = kind == SourceKindName::Images && path.contains(['*', '?', '[']);
        if is_glob {
            match glob::glob(&shown) {
                Err(e) => problems.push(
                    at(format!("invalid glob `{}`: {}", path.as_str(), e.msg))
                        .with_help("globs use `*`, `?` and `[…]`, e.g. `rgb/*.png`"),
                ),
                Ok(paths) => {
                    let n = paths.filter_map(Result::ok).filter(|p| p.is_file()).count();
                    if n == 0 {
                        problems.push(at(format!(
                            "sensor `{}`: no file matches `{shown}`",
                            s.name.as_str()
                        )));
                    } else {
                        found.push(ResolvedData {
                            sensor: s.name.to_string(),
                            kind: key,
                            path: shown,
                            files: n,
                        });
                    }
                }
            }
            continue;
        }
        let (wants_folder, exts): (bool, &'static [&'static str]) = match kind {
            SourceKindName::Images => (true, &["png", "jpg", "jpeg"]),
            SourceKindName::PcdDir => (true, &["pcd"]),
            SourceKindName::KittiDir => (true, &["bin"]),
            _ => (false, &[]),
        };
        let result = cache
            .entry((resolved.clone(), exts))
            .or_insert_with(|| probe(&resolved, exts))
            .clone();
        let name = s.name.as_str();
        let problem = match (&result, wants_folder) {
            (Found::Missing, false) => {
                Some(format!("sensor `{name}`: data file `{shown}` not found"))
            }
            (Found::Missing, true) => Some(format!("sensor `{name}`: folder `{shown}` not found")),
            (Found::Unreadable(e), _) => {
                Some(format!("sensor `{name}`: cannot read `{shown}`: {e}"))
            }
            (Found::Folder(_), false) => Some(format!(
                "sensor `{name}`: `{shown}` is a folder, but a `{key}` source is one file"
            )),
            (Found::File, true) => Some(format!(
                "sensor `{name}`: `{shown}` is a file, but a `{key}` source is a folder{}",
                if kind == SourceKindName::Images {
                    " or a glob"
                } else {
                    ""
                }
            )),
            (Found::Folder(0), true) => Some(format!(
                "sensor `{name}`: folder `{shown}` has no {} files",
                exts.iter()
                    .map(|e| format!(".{e}"))
                    .collect::<Vec<_>>()
                    .join(" or ")
            )),
            _ => None,
        };
        match problem {
            Some(msg) => problems.push(at(msg)),
            None => found.push(ResolvedData {
                sensor: name.to_string(),
                kind: key,
                path: shown,
                files: match result {
                    Found::Folder(n) => n,
                    _ => 1,
                },
            }),
        }
    }
    (found, problems)
}
