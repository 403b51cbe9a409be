//! The on-the-fly simulation cache: `source = { simulate = … }` sensors are simulated once per
//! distinct set of simulation inputs and read from disk afterwards, like any recording.
//!
//! - **Where**: `$RIGCAL_CACHE` if set, else `$XDG_CACHE_HOME/rigcal/sim`, else
//!   `$HOME/.cache/rigcal/sim` ([`cache_dir`]). Each entry is a directory named by its key,
//!   laid out as [`Recording::write`] writes (`<camera>.raw`, `<frame camera>/<t_ns>.png`,
//!   `<lidar>/sweep_NNNNNN.pcd`, `truth.toml`, `truth.calib.toml`) plus `key.json`, the
//!   canonical inputs the key hashes.
//! - **Key**: SHA-256 of [`cache_key_input`]: the cache format version
//!   ([`SIM_FORMAT_VERSION`]), the rigcal version, the complete truth the simulation is made
//!   with (every sensor with its resolved preset, intrinsics, extrinsic, noise settings and
//!   seed, a frame camera's image settings and frame rate; the rig trajectory; duration;
//!   reference) and the scene inputs (room size, target
//!   pose and `[target]`), as JSON with shortest round-trip floats. Defaults written out or
//!   left implicit give the same key; anything that changes the simulation changes it.
//!   Keys, options and sensors that do not reach the simulator (guesses, `fixed`, solver
//!   options, line detection) do not.
//! - **Atomic**: an entry is simulated into a temporary directory next to the entries and
//!   renamed into place when complete, so a killed run leaves at most a `.tmp*` directory that
//!   is never read (and may be deleted). A present entry is a hit and skips the simulation.
//!   Two processes missing at once both simulate; the first rename wins and the other's
//!   identical result is discarded.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Serialize;
use sha2::{Digest, Sha256};

use super::from_rig::{FromRigError, recording_from_rig};
use super::recording::{Recording, RecordingError};
use super::truth::Truth;
use crate::config::{RigFile, Target};

/// Version of the cache layout and of the simulator's output; part of every key. Bump it when
/// the simulator's output for the same inputs changes.
pub const SIM_FORMAT_VERSION: u32 = 4;

/// A simulated recording in the cache.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SimulatedFiles {
    /// The entry's directory.
    pub dir: PathBuf,
    /// Per sensor name: its data (`<camera>.raw` for an event camera, the `<camera>/` PNG
    /// folder for a frame camera (read it with `sources::image_sequence`), the `<lidar>/` PCD
    /// folder for a lidar).
    pub sensors: BTreeMap<String, PathBuf>,
    /// `truth.toml`.
    pub truth: PathBuf,
    /// `truth.calib.toml`.
    pub truth_calib: PathBuf,
    /// The SHA-256 key (hex).
    pub key: String,
    /// Whether the entry was already there (no simulation ran).
    pub hit: bool,
}

/// Why the cache could not deliver a recording.
#[derive(Debug, thiserror::Error)]
pub enum CacheError {
    /// None of `RIGCAL_CACHE`, `XDG_CACHE_HOME`, `HOME` is set.
    #[error(
        "no cache directory for simulated recordings: set RIGCAL_CACHE (or XDG_CACHE_HOME or HOME)"
    )]
    NoCacheDir,
    /// The rig cannot be simulated.
    #[error("{rig}: {source}")]
    Rig {
        /// The rig file.
        rig: PathBuf,
        /// Why.
        source: FromRigError,
    },
    /// Simulating or writing failed.
    #[error("{rig}: simulating into the cache failed: {source}")]
    Recording {
        /// The rig file.
        rig: PathBuf,
        /// Why.
        source: RecordingError,
    },
    /// A file-system operation on the cache failed.
    #[error("{path}: {source}")]
    Io {
        /// The path.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The key inputs could not be serialised.
    #[error("cannot serialise the simulation inputs: {0}")]
    Serialize(String),
}

/// The cache root: `$RIGCAL_CACHE`, else `$XDG_CACHE_HOME/rigcal/sim`, else
/// `$HOME/.cache/rigcal/sim` (empty variables count as unset).
pub fn cache_dir() -> Result<PathBuf, CacheError> {
    let var = |k: &str| {
        std::env::var_os(k)
            .filter(|v| !v.is_empty())
            .map(PathBuf::from)
    };
    if let Some(d) = var("RIGCAL_CACHE") {
        return Ok(d);
    }
    if let Some(d) = var("XDG_CACHE_HOME") {
        return Ok(d.join("rigcal").join("sim"));
    }
    var("HOME")
        .map(|h| h.join(".cache").join("rigcal").join("sim"))
        .ok_or(CacheError::NoCacheDir)
}

#[derive(Serialize)]
struct KeyInput<'a> {
    format: u32,
    rigcal: &'static str,
    room_size_m: [f64; 3],
    target_xyz_m: [f64; 3],
    target_rpy_deg: [f64; 3],
    target: Option<&'a Target>,
    truth: &'a Truth,
}

/// The canonical text the cache key hashes (see the module doc), for `rec` made from `rig`.
pub fn cache_key_input(rig: &RigFile, rec: &Recording) -> Result<String, CacheError> {
    let scene = rig
        .simulation
        .as_ref()
        .map(|s| s.scene.clone())
        .unwrap_or_default();
    let truth = rec.truth();
    let input = KeyInput {
        format: SIM_FORMAT_VERSION,
        rigcal: env!("CARGO_PKG_VERSION"),
        room_size_m: scene.room_size_m(),
        target_xyz_m: scene.target_xyz_m(),
        target_rpy_deg: scene.target_rpy_deg(),
        target: rig.target.as_ref(),
        truth: &truth,
    };
    serde_json::to_string_pretty(&input).map_err(|e| CacheError::Serialize(e.to_string()))
}

/// The SHA-256 (lower-case hex) of the simulation inputs of `rig`.
pub fn cache_key(rig: &RigFile) -> Result<String, CacheError> {
    let rec = recording_from_rig(rig).map_err(|source| CacheError::Rig {
        rig: PathBuf::from(rig.name.as_str()),
        source,
    })?;
    Ok(hex_sha256(&cache_key_input(rig, &rec)?))
}

fn hex_sha256(text: &str) -> String {
    Sha256::digest(text.as_bytes())
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// The recording the rig's `simulate` sources describe, from the cache ([`cache_dir`]) or
/// simulated into it now. `progress` receives one line when the simulation starts and one
/// when the cached entry is used. `rig_path` names the rig in errors and in the truth's
/// provenance (of the run that created the entry).
pub fn simulated_recording(
    rig: &RigFile,
    rig_path: &Path,
    progress: &dyn Fn(&str),
) -> Result<SimulatedFiles, CacheError> {
    simulated_recording_in(&cache_dir()?, rig, rig_path, progress)
}

/// [`simulated_recording`] with the cache root given.
pub fn simulated_recording_in(
    root: &Path,
    rig: &RigFile,
    rig_path: &Path,
    progress: &dyn Fn(&str),
) -> Result<SimulatedFiles, CacheError> {
    let mut rec = recording_from_rig(rig).map_err(|source| CacheError::Rig {
        rig: rig_path.to_path_buf(),
        source,
    })?;
    rec.rig_file = rig_path.display().to_string();
    let input = cache_key_input(rig, &rec)?;
    let key = hex_sha256(&input);
    let dir = root.join(&key);
    let io = |path: &Path| {
        let path = path.to_path_buf();
        move |source| CacheError::Io { path, source }
    };
    let mut files = files_of(&rec, &dir, &key);
    if files.truth.is_file() {
        progress(&format!("using the cached simulation {}", dir.display()));
        files.hit = true;
        return Ok(files);
    }
    std::fs::create_dir_all(root).map_err(io(root))?;
    let tmp = tempfile::Builder::new()
        .prefix(".tmp")
        .tempdir_in(root)
        .map_err(io(root))?;
    progress(&format!(
        "simulating {} ({} s) into the cache {}",
        rig_path.display(),
        rec.duration_s,
        dir.display()
    ));
    rec.write(tmp.path())
        .map_err(|source| CacheError::Recording {
            rig: rig_path.to_path_buf(),
            source,
        })?;
    let key_path = tmp.path().join("key.json");
    std::fs::write(&key_path, &input).map_err(io(&key_path))?;
    let staged = tmp.keep();
    match std::fs::rename(&staged, &dir) {
        Ok(()) => Ok(files),
        Err(_) if files.truth.is_file() => {
            // Another run completed the same entry first: keep it, drop ours.
            let _ = std::fs::remove_dir_all(&staged);
            files.hit = true;
            Ok(files)
        }
        Err(source) => {
            let _ = std::fs::remove_dir_all(&staged);
            Err(CacheError::Io { path: dir, source })
        }
    }
}

fn files_of(rec: &Recording, dir: &Path, key: &str) -> SimulatedFiles {
    let mut sensors = BTreeMap::new();
    for c in &rec.event_cameras {
        sensors.insert(c.name.clone(), dir.join(format!("{}.raw", c.name)));
    }
    for c in &rec.frame_cameras {
        sensors.insert(c.name.clone(), dir.join(&c.name));
    }
    for l in &rec.lidars {
        sensors.insert(l.name.clone(), dir.join(&l.name));
    }
    SimulatedFiles {
        dir: dir.to_path_buf(),
        sensors,
        truth: dir.join("truth.toml"),
        truth_calib: dir.join("truth.calib.toml"),
        key: key.to_string(),
        hit: false,
    }
}
