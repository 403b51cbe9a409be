//! Lidars of the rig: `[[lidar]]` with its source and point filtering options.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::guess::ExtrinsicGuess;
use super::source::DataSource;
use super::span::Spanned;

/// A lidar (`[[lidar]]`), e.g. an Ouster OS1 or a Velodyne VLP-16.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Lidar {
    /// Unique sensor name.
    pub name: Spanned<String>,
    /// Where the point clouds come from: `mcap`/`rosbag2` (+ `topic`), `pcd_dir`, `kitti_dir`
    /// or `simulate`.
    pub source: Spanned<DataSource>,
    /// Optional extrinsic guess `T_reference_lidar`.
    pub guess: Option<Spanned<ExtrinsicGuess>>,
    /// Points closer than this are dropped (the rig itself), metres (≥ 0). Default 0.5.
    pub min_range_m: Option<Spanned<f64>>,
    /// Points farther than this are dropped, metres (> `min_range_m`). Default 100.
    pub max_range_m: Option<Spanned<f64>>,
    /// The point field that holds intensity (mutual information uses it), e.g. `intensity`,
    /// `reflectivity` or `signal` on Ouster clouds. Default `intensity`.
    pub intensity_field: Option<Spanned<String>>,
}

impl Lidar {
    /// `min_range_m`, default 0.5.
    pub fn min_range_m(&self) -> f64 {
        self.min_range_m.as_ref().map_or(0.5, |v| **v)
    }
    /// `max_range_m`, default 100.
    pub fn max_range_m(&self) -> f64 {
        self.max_range_m.as_ref().map_or(100.0, |v| **v)
    }
    /// `intensity_field`, default `intensity`.
    pub fn intensity_field(&self) -> &str {
        self.intensity_field
            .as_ref()
            .map_or("intensity", |v| v.as_str())
    }
}
