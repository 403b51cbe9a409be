//! Helpers for tests that read the real reference recordings in `shared/data`.
//!
//! Tests find the folder through `RIGCAL_DATA`, defaulting to `../shared/data` from the
//! project root. When it is missing a test is skipped with a message — except under CI
//! (`CI=true`), where a missing data folder is a failure.

use std::path::PathBuf;

/// The reference-data folder, or `None` (after printing why) when it is absent outside CI.
///
/// # Panics
/// Under `CI=true` when the folder is missing: CI must never silently skip real-data tests.
pub fn data_dir() -> Option<PathBuf> {
    let dir = std::env::var_os("RIGCAL_DATA")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data"));
    if dir.join("README.md").is_file() {
        return Some(dir);
    }
    let ci = std::env::var("CI").map(|v| v == "true").unwrap_or(false);
    assert!(
        !ci,
        "reference data not found at {} (set RIGCAL_DATA); CI must not skip real-data tests",
        dir.display()
    );
    eprintln!(
        "skipped: reference data not found at {} (set RIGCAL_DATA)",
        dir.display()
    );
    None
}

/// `data_dir()/rel`, or `None` as for [`data_dir`].
pub fn data_file(rel: &str) -> Option<PathBuf> {
    data_dir().map(|d| d.join(rel))
}

pub mod box_registration;
pub mod line_ba;
pub mod line_matching;
pub mod line_scene;
pub mod mi_static_scenes;
pub mod opencalib;
/// The generator of synthetic scenes (re-exported from [`crate::rng`]).
pub use crate::rng;
pub mod sample_calib;
pub mod well_formed_html;
