//! Parameters of line extraction, with defaults scaled to the sensor resolution.
//!
//! Every field is public and settable (the rig file maps onto this struct). Defaults come from
//! [`LineParams::for_sensor`]; each field documents its default, Ceres-style.
//!
//! # The time scale `c_z`
//! An event `(x, y, t)` becomes the 3-D point `(x, y, c_z·t)` with `t` in seconds and `c_z` in
//! pixels per second. An edge moving at `v` px/s along its normal sweeps a plane whose slope
//! `∂(c_z·t)/∂(normal)` is `c_z / v`. Steep planes (edges much slower than `c_z`) are the bad
//! case: neighbouring pixels across the edge are `c_z/v` apart in the cloud, so a pixel's k
//! nearest neighbours all lie on the one digital line it belongs to and its PCA normal is
//! undefined. Flat planes (edges faster than `c_z`) are harmless: neighbourhoods are 2-D pixel
//! discs. Too small a `c_z` squashes the whole window into one flat slab. So by default `c_z` is
//! measured per window: half the median normal edge speed (see [`crate::events::time_scale`]);
//! a fixed `c_z` can be set. On the synthetic scenes of `tests/lines_synthetic.rs`, a fixed
//! `c_z` 13× the slowest edge's speed lost that edge; on the 13 ms `boxes_rotation` slice a
//! fixed 60 px/s squashed everything into one slab. Two parallel edges `W` px apart moving at `v` stay `W·c_z/v` apart in the cloud, which
//! must exceed `thickness_px`; the seed's `c_z` of 3000–8000 is the same trade-off for faster
//! motion and sub-millisecond windows. Timing jitter `σ_t` thickens a plane by at most `σ_t·v`
//! pixels whatever `c_z` is, so the thickness tolerance stays in pixels.

use crate::events::LineError;

/// Radius outlier removal (see [`crate::events::denoise`]).
#[derive(Clone, Debug, PartialEq)]
pub struct DenoiseParams {
    /// Neighbourhood radius in cloud units (pixels). Default 3.0.
    pub radius_px: f64,
    /// An event with fewer than this many other events within `radius_px` is noise.
    /// Default 3. Must be smaller than `k_neighbours`.
    pub min_neighbours: usize,
}

impl Default for DenoiseParams {
    fn default() -> Self {
        DenoiseParams {
            radius_px: 3.0,
            min_neighbours: 3,
        }
    }
}

/// All parameters of line extraction from events.
#[derive(Clone, Debug, PartialEq)]
pub struct LineParams {
    /// Sensor width in pixels (1..=16384, at most 64 Mpx in all). Events with `x >= width`
    /// are an error.
    pub width: u32,
    /// Sensor height in pixels. Events with `y >= height` are an error.
    pub height: u32,
    /// `c_z`: pixels per second of event time in the 3-D cloud. `None` (the default) chooses it
    /// per window as `auto_time_scale_factor ×` the window's median normal edge speed (see
    /// [`crate::events::time_scale`]), falling back to `width / 4` px/s.
    pub time_scale_px_per_s: Option<f64>,
    /// See `time_scale_px_per_s`. Default 0.5: planes a little flatter than 45°, which keeps
    /// edges slower than the median well-conditioned.
    pub auto_time_scale_factor: f64,
    /// A pixel firing more than `hot_pixel_factor` times the mean count of the active pixels
    /// of a window (and at least `hot_pixel_min_events`) is hot and its events are dropped.
    /// Default 20.
    pub hot_pixel_factor: f64,
    /// See `hot_pixel_factor`. Default 16.
    pub hot_pixel_min_events: u32,
    /// Radius outlier removal; `None` disables it. Default `Some(DenoiseParams::default())`.
    pub denoise: Option<DenoiseParams>,
    /// Windows with more events than this (after hot-pixel removal) are segmented (k-NN,
    /// normals, region growing) on every `s`-th event, `s = ⌈n / segmentation_max_events⌉`;
    /// the line fits still use every event (see `events::thinning`). 0 disables thinning.
    /// Default 200 000.
    pub segmentation_max_events: usize,
    /// `k` of the k-nearest-neighbour search for normals and region growing. Default 16
    /// (the seed's 20–50 is more robust and slower; 16 keeps 1 M events/s).
    pub k_neighbours: usize,
    /// Neighbours farther than this (cloud units, px) are not searched. Default 5 px; must be
    /// at least `denoise.radius_px`.
    pub neighbour_radius_px: f64,
    /// Region growing joins a neighbour whose normal is within this angle of the region's
    /// plane normal. Default 20°.
    pub max_normal_angle_deg: f64,
    /// Region growing joins a neighbour within this distance of the region's plane
    /// (pixels, in the cloud). Default 1.5 px.
    pub thickness_px: f64,
    /// Only events with local surface variation `λ₀/(λ₀+λ₁+λ₂)` below this seed and extend a
    /// region (others may join it but not grow it). Default 0.1 (at 0.05 real DAVIS240 windows
    /// of `boxes_rotation` grew 4 planes instead of 17).
    pub max_seed_curvature: f64,
    /// Adjacent regions whose planes are within this angle are merged. Default 6°.
    pub merge_angle_deg: f64,
    /// A window needs at least this many events (after filtering) to be searched. Default 64.
    pub min_window_events: usize,
    /// A line needs at least this many supporting events. Default 40.
    pub min_support: usize,
    /// Lines shorter than this (pixels, at mid-window) are dropped. Default
    /// `max(10, 2 %` of the sensor diagonal`)`.
    pub min_length_px: f64,
    /// Collinear pieces of one plane separated by more than this gap (pixels along the line)
    /// become separate lines. Default 4 px.
    pub max_gap_px: f64,
    /// Fragments of one line (same plane) are merged back across gaps up to this length
    /// (pixels along the line): slowly moving edges fire sparsely. Default 3 % of the sensor
    /// diagonal (44 px for an EVK4, 9 px for a DAVIS240).
    pub max_merge_gap_px: f64,
    /// Support events farther than this many robust σ from the refitted plane are dropped
    /// before the final fit. Default 3.0.
    pub inlier_sigmas: f64,
    /// Lines whose plane fit residual RMS exceeds this (pixels) are not straight edges.
    /// Default 1.2 px.
    pub max_rms_px: f64,
}

impl LineParams {
    /// Defaults for a `width × height` sensor (see each field).
    pub fn for_sensor(width: u32, height: u32) -> Self {
        let diag = ((width as f64).powi(2) + (height as f64).powi(2)).sqrt();
        LineParams {
            width,
            height,
            time_scale_px_per_s: None,
            auto_time_scale_factor: 0.5,
            hot_pixel_factor: 20.0,
            hot_pixel_min_events: 16,
            denoise: Some(DenoiseParams::default()),
            segmentation_max_events: crate::config::DEFAULT_SEGMENTATION_MAX_EVENTS,
            k_neighbours: 16,
            neighbour_radius_px: 5.0,
            max_normal_angle_deg: 20.0,
            thickness_px: 1.5,
            max_seed_curvature: 0.1,
            merge_angle_deg: 6.0,
            min_window_events: 64,
            min_support: 40,
            min_length_px: (0.02 * diag).max(10.0),
            max_gap_px: 4.0,
            max_merge_gap_px: 0.03 * diag,
            inlier_sigmas: 3.0,
            max_rms_px: 1.2,
        }
    }

    /// The time scale used when it is not set and cannot be estimated: `width / 4` px/s.
    pub fn fallback_time_scale(&self) -> f64 {
        self.width as f64 / 4.0
    }

    /// Checks that every parameter is usable.
    pub fn validate(&self) -> Result<(), LineError> {
        let bad = |name, what: String| Err(LineError::InvalidParameter { name, what });
        // Per-pixel buffers are sized by the resolution: bound it (64 Mpx, 16384 per side).
        if self.width == 0
            || self.height == 0
            || self.width > 1 << 14
            || self.height > 1 << 14
            || self.width as u64 * self.height as u64 > 1 << 26
        {
            return bad(
                "width/height",
                format!(
                    "{}x{}: expected 1..=16384 pixels each and at most 64 Mpx",
                    self.width, self.height
                ),
            );
        }
        let pos = [
            (
                "time_scale_px_per_s",
                self.time_scale_px_per_s.unwrap_or(1.0),
            ),
            ("auto_time_scale_factor", self.auto_time_scale_factor),
            ("hot_pixel_factor", self.hot_pixel_factor),
            ("max_normal_angle_deg", self.max_normal_angle_deg),
            ("thickness_px", self.thickness_px),
            ("neighbour_radius_px", self.neighbour_radius_px),
            ("max_seed_curvature", self.max_seed_curvature),
            ("merge_angle_deg", self.merge_angle_deg),
            ("min_length_px", self.min_length_px),
            ("max_gap_px", self.max_gap_px),
            ("max_merge_gap_px", self.max_merge_gap_px),
            ("inlier_sigmas", self.inlier_sigmas),
            ("max_rms_px", self.max_rms_px),
        ];
        for (name, v) in pos {
            if !(v.is_finite() && v > 0.0) {
                return bad(name, format!("{v}: expected a finite value > 0"));
            }
        }
        if !(3..=128).contains(&self.k_neighbours) {
            return bad(
                "k_neighbours",
                format!("{}: expected 3..=128", self.k_neighbours),
            );
        }
        if self.min_support < 3 {
            return bad(
                "min_support",
                format!("{}: expected >= 3", self.min_support),
            );
        }
        if let Some(d) = &self.denoise {
            if !(d.radius_px.is_finite() && d.radius_px > 0.0) {
                return bad(
                    "denoise.radius_px",
                    format!("{}: expected a finite value > 0", d.radius_px),
                );
            }
            if d.radius_px > self.neighbour_radius_px {
                return bad(
                    "denoise.radius_px",
                    format!(
                        "{}: expected at most neighbour_radius_px ({})",
                        d.radius_px, self.neighbour_radius_px
                    ),
                );
            }
            if d.min_neighbours == 0 || d.min_neighbours >= self.k_neighbours {
                return bad(
                    "denoise.min_neighbours",
                    format!(
                        "{}: expected 1..k_neighbours ({})",
                        d.min_neighbours, self.k_neighbours
                    ),
                );
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_scale_with_resolution_and_validate() {
        let evk4 = LineParams::for_sensor(1280, 720);
        let davis = LineParams::for_sensor(240, 180);
        assert!(evk4.validate().is_ok() && davis.validate().is_ok());
        assert_eq!(evk4.time_scale_px_per_s, None);
        assert_eq!(evk4.fallback_time_scale(), 320.0);
        assert!((evk4.min_length_px - 0.02 * (1280f64.hypot(720.0))).abs() < 1e-9);
        assert_eq!(davis.min_length_px, 10.0);
    }

    #[test]
    fn invalid_parameters_are_named() {
        let mut p = LineParams::for_sensor(640, 480);
        p.k_neighbours = 1;
        let e = p.validate().unwrap_err().to_string();
        assert!(e.contains("k_neighbours"), "{e}");
        let mut p = LineParams::for_sensor(640, 480);
        p.time_scale_px_per_s = Some(f64::NAN);
        assert!(p.validate().unwrap_err().to_string().contains("time_scale"));
        assert!(LineParams::for_sensor(16384, 16384).validate().is_err());
        assert!(LineParams::for_sensor(0, 480).validate().is_err());
    }
}
