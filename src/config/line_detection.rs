//! Line-detection options of the cameras, all optional with defaults from the LECalib method
//! document (`shared/seeds/`): events of a window become the cloud `(x, y, c_z·t)`, each
//! event's k nearest neighbours give a normal, region growing gives spatio-temporal planes and
//! each plane yields image lines.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::span::Spanned;

/// `line_detection = { … }` of an event camera. Every key is optional.
#[derive(Debug, Clone, Default, PartialEq, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct EventLineDetection {
    /// Length of one event window, milliseconds (> 0). Default 50.
    pub window_ms: Option<Spanned<f64>>,
    /// Time scale `c_z` of the cloud `(x, y, c_z·t)`, pixels per second (> 0); the method
    /// suggests 3000–8000. Default 5000.
    pub c_z_px_per_s: Option<Spanned<f64>>,
    /// Neighbours per event for the normal estimate (≥ 3); the method suggests 20–50.
    /// Default 30.
    pub k_neighbours: Option<Spanned<u32>>,
    /// Thickness tolerance of a spatio-temporal plane, pixels of the scaled cloud (> 0).
    /// Default 1.5.
    pub plane_thickness_px: Option<Spanned<f64>>,
    /// Shortest image line kept, pixels (> 0). Default 40.
    pub min_length_px: Option<Spanned<f64>>,
    /// Radius of the optional denoising (drop events with no neighbour within it), pixels
    /// (> 0). Default: no denoising.
    pub denoise_radius_px: Option<Spanned<f64>>,
}

impl EventLineDetection {
    /// `window_ms`, default 50.
    pub fn window_ms(&self) -> f64 {
        self.window_ms.as_ref().map_or(50.0, |v| **v)
    }
    /// `c_z_px_per_s`, default 5000.
    pub fn c_z_px_per_s(&self) -> f64 {
        self.c_z_px_per_s.as_ref().map_or(5000.0, |v| **v)
    }
    /// `k_neighbours`, default 30.
    pub fn k_neighbours(&self) -> u32 {
        self.k_neighbours.as_ref().map_or(30, |v| **v)
    }
    /// `plane_thickness_px`, default 1.5.
    pub fn plane_thickness_px(&self) -> f64 {
        self.plane_thickness_px.as_ref().map_or(1.5, |v| **v)
    }
    /// `min_length_px`, default 40.
    pub fn min_length_px(&self) -> f64 {
        self.min_length_px.as_ref().map_or(40.0, |v| **v)
    }
    /// `denoise_radius_px`, default `None` (off).
    pub fn denoise_radius_px(&self) -> Option<f64> {
        self.denoise_radius_px.as_ref().map(|v| **v)
    }
    /// The positive-number options present, for validation.
    pub(crate) fn positive_entries(&self) -> Vec<(&'static str, &Spanned<f64>)> {
        [
            ("window_ms", &self.window_ms),
            ("c_z_px_per_s", &self.c_z_px_per_s),
            ("plane_thickness_px", &self.plane_thickness_px),
            ("min_length_px", &self.min_length_px),
            ("denoise_radius_px", &self.denoise_radius_px),
        ]
        .into_iter()
        .filter_map(|(n, v)| v.as_ref().map(|v| (n, v)))
        .collect()
    }
}

/// `line_detection = { … }` of a frame camera. Every key is optional.
#[derive(Debug, Clone, Default, PartialEq, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ImageLineDetection {
    /// Shortest image line kept, pixels (> 0). Default 40.
    pub min_length_px: Option<Spanned<f64>>,
    /// Use every n-th image (≥ 1). Default 1.
    pub stride: Option<Spanned<u32>>,
}

impl ImageLineDetection {
    /// `min_length_px`, default 40.
    pub fn min_length_px(&self) -> f64 {
        self.min_length_px.as_ref().map_or(40.0, |v| **v)
    }
    /// `stride`, default 1.
    pub fn stride(&self) -> u32 {
        self.stride.as_ref().map_or(1, |v| **v)
    }
}
