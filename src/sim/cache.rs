//! TEMPORARY compile stub (not committed).
use std::path::{Path, PathBuf};
pub struct SimulatedFiles { pub truth_calib: PathBuf }
impl SimulatedFiles { pub fn sensor_path(&self, _n: &str) -> Option<&Path> { None } }
#[derive(Debug, thiserror::Error)]
#[error("stub")]
pub struct CacheError;
pub fn simulated_recording(_r: &crate::config::RigFile, _p: &Path, _f: &dyn Fn(&str)) -> Result<SimulatedFiles, CacheError> { Err(CacheError) }
