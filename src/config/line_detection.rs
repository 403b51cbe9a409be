//! Line-detection options of the cameras, all optional: events of a window become the cloud
//! `(x, y, c_z·t)`, each event's k nearest neighbours give a normal, region growing gives
//! spatio-temporal planes and each plane yields image lines (the LECalib method document in
//! `shared/seeds/`, steps A–D).
//!
//! The defaults documented here are the ones the event pipeline really uses: a key left out
//! keeps the resolution-scaled default of `rigcal::events::LineParams::for_sensor` (see
//! `LineParams::from_rig`). They differ from the method document's suggestions where
//! measurements said so: `c_z` is measured per window instead of fixed at 3000–8000 px/s, and
//! `k` is 16 instead of 20–50 (same accuracy on the simulator tests, twice the speed).

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::span::Spanned;

/// Default of `segmentation_max_events` (and of `LineParams::segmentation_max_events`).
pub const DEFAULT_SEGMENTATION_MAX_EVENTS: usize = 200_000;

/// `line_detection = { … }` of an event camera. Every key is optional.
#[derive(Debug, Clone, Default, PartialEq, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct EventLineDetection {
    /// Length of one event window, milliseconds (> 0). Default 50.
    pub window_ms: Option<Spanned<f64>>,
    /// Time scale `c_z` of the cloud `(x, y, c_z·t)`, pixels per second (> 0). Default: measured
    /// per window, half the window's median normal edge speed (the method document's fixed
    /// 3000–8000 suits sub-millisecond windows of fast motion only).
    pub c_z_px_per_s: Option<Spanned<f64>>,
    /// Neighbours per event for the normal estimate and region growing (3..=128); the method
    /// suggests 20–50 (more robust, slower). Default 16.
    pub k_neighbours: Option<Spanned<u32>>,
    /// Windows with more events than this are segmented (neighbours, normals, region growing)
    /// on every `s`-th event, `s = ⌈events / segmentation_max_events⌉`; the line fits still
    /// use every event. About 2× faster on a 500 k-event window at the same accuracy.
    /// 0 segments every event. Default 200000.
    pub segmentation_max_events: Option<Spanned<u32>>,
    /// Thickness tolerance of a spatio-temporal plane, pixels of the scaled cloud (> 0).
    /// Default 1.5.
    pub plane_thickness_px: Option<Spanned<f64>>,
    /// Shortest image line kept, pixels (> 0). Default `max(10, 2 %` of the
    /// sensor diagonal`)`: 29.4 px on a 1280×720 EVK4, 10 px on a 346×260 DAVIS346.
    pub min_length_px: Option<Spanned<f64>>,
    /// Radius of the radius-outlier denoising (drop events with fewer than 3 other events
    /// within it), pixels of the scaled cloud (> 0). Default 3 (denoising is always on; the
    /// neighbour search radius, 5 px, grows to this radius when it is larger).
    pub denoise_radius_px: Option<Spanned<f64>>,
    /// Drop the last event of every run that follows an event of the other polarity at its
    /// pixel before detecting lines (the pixel's hysteresis fires such a run up to one
    /// threshold late, behind the moving edge; without its last event it is centred again
    /// when the reference sat a whole threshold away, as on a single edge swept back and
    /// forth). Reads the whole recording up to the last window instead of seeking; loses
    /// one-event crossings of low-contrast edges. Not together with `run_middles`. Default
    /// false.
    pub drop_late_runs: Option<Spanned<bool>>,
    /// Keep only the middle of each pixel's run of same-polarity events before detecting
    /// lines: the middle event of an odd run, the two middle ones of an even run; a lone event
    /// after the other polarity is dropped. A run that follows the other polarity fires up to
    /// one threshold late, so all its events trail the moving edge by a few tenths of a pixel
    /// (different per edge and direction: it biases the principal point). On the demo box the
    /// middles sit 0.05 px behind high- and low-contrast edges alike, where `drop_late_runs`
    /// leaves the dim silhouettes 0.3–0.6 px ahead; on a single edge swept back and forth they
    /// trail by 0.07–0.25 px, where `drop_late_runs` leaves 0.01–0.12 px. Keeps 1–2 events
    /// per crossing, so line detection is faster too. Reads the whole recording up to the
    /// last window instead of seeking. Not together with `drop_late_runs`. Default false.
    pub run_middles: Option<Spanned<bool>>,
}

impl EventLineDetection {
    /// Which events of each pixel's runs line detection keeps (`run_middles`, else
    /// `drop_late_runs`), `None` (the default) for every event.
    pub fn run_selection(&self) -> Option<crate::events::hysteresis::RunSelection> {
        use crate::events::hysteresis::RunSelection;
        let on = |b: &Option<Spanned<bool>>| b.as_ref().is_some_and(|b| **b);
        if on(&self.run_middles) {
            Some(RunSelection::Middles)
        } else if on(&self.drop_late_runs) {
            Some(RunSelection::WithoutLateEnds)
        } else {
            None
        }
    }

    /// `window_ms`, default 50.
    pub fn window_ms(&self) -> f64 {
        self.window_ms.as_ref().map_or(50.0, |v| **v)
    }
    /// `c_z_px_per_s`; `None` (the default) when it is to be measured per window.
    pub fn c_z_px_per_s(&self) -> Option<f64> {
        self.c_z_px_per_s.as_ref().map(|v| **v)
    }
    /// `k_neighbours`, default 16.
    pub fn k_neighbours(&self) -> u32 {
        self.k_neighbours.as_ref().map_or(16, |v| **v)
    }
    /// `segmentation_max_events`, default 200 000 (0 = no thinning).
    pub fn segmentation_max_events(&self) -> usize {
        self.segmentation_max_events
            .as_ref()
            .map_or(DEFAULT_SEGMENTATION_MAX_EVENTS, |v| **v as usize)
    }
    /// `plane_thickness_px`, default 1.5.
    pub fn plane_thickness_px(&self) -> f64 {
        self.plane_thickness_px.as_ref().map_or(1.5, |v| **v)
    }
    /// `min_length_px` for a `width × height` sensor, default `max(10, 2 %` of the diagonal`)`.
    pub fn min_length_px(&self, width: u32, height: u32) -> f64 {
        self.min_length_px.as_ref().map_or(
            (0.02 * (width as f64).hypot(height as f64)).max(10.0),
            |v| **v,
        )
    }
    /// `denoise_radius_px`, default 3.
    pub fn denoise_radius_px(&self) -> f64 {
        self.denoise_radius_px.as_ref().map_or(3.0, |v| **v)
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
