//! The output of line extraction: per window, each line at the window's start and end time.
//!
//! A straight edge moving during a short window sweeps a plane `n·(x, y, c_z·t) + d = 0` in the
//! spatio-temporal cloud; its image line at time `t` is the plane's section at that time. Lines
//! here are in raw (distorted) pixels, OpenCV convention; [`DetectedLine::undistorted`] refits
//! the support events after an undistortion map when intrinsics are known.

use serde::Serialize;

/// One image line at one instant: `a·x + b·y + c = 0` with `a² + b² = 1`, plus its segment.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ImageLine {
    /// Homogeneous coefficients `[a, b, c]`, normalised so that `a² + b² = 1`; then
    /// `a·x + b·y + c` is the signed perpendicular distance in pixels.
    pub coeffs: [f64; 3],
    /// Segment endpoints on the line (pixels), ordered along the direction `(−b, a)`.
    pub endpoints: [[f64; 2]; 2],
    /// Covariance of `[θ, s]`: `θ` the angle of the normal `(a, b) = (cos θ, sin θ)` (rad), `s`
    /// the perpendicular offset at the segment midpoint (px). Taken at the midpoint the two are
    /// uncorrelated to first order, which makes the matrix easy to read.
    pub covariance: [[f64; 2]; 2],
}

impl ImageLine {
    /// Signed perpendicular distance of `p` to the line (pixels).
    pub fn distance(&self, p: [f64; 2]) -> f64 {
        self.coeffs[0] * p[0] + self.coeffs[1] * p[1] + self.coeffs[2]
    }

    /// Segment length in pixels.
    pub fn length(&self) -> f64 {
        let [p, q] = self.endpoints;
        (q[0] - p[0]).hypot(q[1] - p[1])
    }

    /// Segment midpoint.
    pub fn midpoint(&self) -> [f64; 2] {
        let [p, q] = self.endpoints;
        [(p[0] + q[0]) / 2.0, (p[1] + q[1]) / 2.0]
    }

    /// Unit direction `(−b, a)`.
    pub fn direction(&self) -> [f64; 2] {
        [-self.coeffs[1], self.coeffs[0]]
    }
}

/// One event that supports a line (raw pixel, time).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct SupportEvent {
    /// Column.
    pub x: u16,
    /// Row.
    pub y: u16,
    /// Time in nanoseconds.
    pub t_ns: i64,
}

/// The plane a moving line sweeps in the cloud `(x, y, c_z·(t − t_ref))`, `t` in seconds.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct SpacetimePlane {
    /// Unit normal `n`.
    pub normal: [f64; 3],
    /// Offset `d` in `n·q + d = 0`.
    pub offset: f64,
    /// Reference time `t_ref` (ns) of the third coordinate.
    pub t_ref_ns: i64,
    /// `c_z` in px/s.
    pub time_scale_px_per_s: f64,
    /// RMS distance of the support to the plane (cloud units ≈ px).
    pub rms: f64,
}

impl SpacetimePlane {
    /// The image line `a·x + b·y + c = 0` (normalised) at time `t_ns`, or `None` when the
    /// plane is (nearly) constant in time and has no image line.
    pub fn line_at(&self, t_ns: i64) -> Option<[f64; 3]> {
        let [nx, ny, nz] = self.normal;
        let s = nx.hypot(ny);
        if s < 1e-9 {
            return None;
        }
        let z = self.time_scale_px_per_s * (t_ns - self.t_ref_ns) as f64 * 1e-9;
        Some([nx / s, ny / s, (nz * z + self.offset) / s])
    }

    /// Normal speed of the line in px/s (positive along `(a, b)`).
    pub fn normal_speed_px_per_s(&self) -> f64 {
        let [nx, ny, nz] = self.normal;
        -nz * self.time_scale_px_per_s / nx.hypot(ny).max(1e-12)
    }
}

/// One line found in one window.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DetectedLine {
    /// Index of the line within its window (in output order).
    pub index: usize,
    /// Track identity across windows, set by [`crate::events::tracking`]; `None` before.
    pub track_id: Option<u64>,
    /// Window start time (ns): the time of `start`.
    pub t_start_ns: i64,
    /// Window end time (ns): the time of `end`.
    pub t_end_ns: i64,
    /// The line at the window's start time.
    pub start: ImageLine,
    /// The line at the window's end time.
    pub end: ImageLine,
    /// The fitted spatio-temporal plane.
    pub plane: SpacetimePlane,
    /// The supporting events (raw pixels).
    pub support: Vec<SupportEvent>,
}

impl DetectedLine {
    /// Number of supporting events.
    pub fn support_count(&self) -> usize {
        self.support.len()
    }
}

/// Why a window yielded what it yielded.
#[derive(Clone, Debug, PartialEq, Eq, Serialize)]
#[non_exhaustive]
pub enum WindowOutcome {
    /// Lines were found.
    Lines,
    /// Fewer events than `min_window_events` remained after hot-pixel filtering.
    TooFewEvents {
        /// Events left.
        found: usize,
        /// Events needed.
        needed: usize,
    },
    /// All events sit on very few distinct pixels (e.g. one hot pixel): no geometry to fit.
    DegenerateSupport {
        /// Distinct pixels that fired.
        distinct_pixels: usize,
    },
    /// Events were searched but no plane became a line passing the checks.
    NoLines,
    /// Lines were found, but tracking dropped all of them: each was seen in fewer windows than
    /// the tracker's `min_windows` (a line seen once is taken for a spurious one). A recording
    /// that fits in one window needs shorter windows.
    ShortLived {
        /// Lines found in this window and dropped.
        dropped: usize,
    },
}

impl WindowOutcome {
    /// The outcome's name as in the JSON (`"Lines"`, `"TooFewEvents"`, …).
    pub fn name(&self) -> &'static str {
        match self {
            WindowOutcome::Lines => "Lines",
            WindowOutcome::TooFewEvents { .. } => "TooFewEvents",
            WindowOutcome::DegenerateSupport { .. } => "DegenerateSupport",
            WindowOutcome::NoLines => "NoLines",
            WindowOutcome::ShortLived { .. } => "ShortLived",
        }
    }
}

/// The lines of one window.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct WindowLines {
    /// Window index in its sequence.
    pub window: usize,
    /// Window start time (ns), the time of [`DetectedLine::start`].
    pub t_start_ns: i64,
    /// Window end time (ns), the time of [`DetectedLine::end`].
    pub t_end_ns: i64,
    /// Events in the window before filtering.
    pub events_in: usize,
    /// Events dropped as hot pixels.
    pub hot_pixel_events: usize,
    /// Events flagged as noise by radius outlier removal (in a window segmented on a sample,
    /// see `events::thinning`: among the sampled events).
    pub noise_events: usize,
    /// The time scale `c_z` (px/s) used for this window's cloud.
    pub time_scale_px_per_s: f64,
    /// What happened.
    pub outcome: WindowOutcome,
    /// The lines, longest first (ties broken by position, so the order is deterministic).
    pub lines: Vec<DetectedLine>,
}

#[cfg(test)]
mod tests {
    use super::WindowOutcome;

    #[test]
    fn outcome_names_are_the_json_names() {
        for o in [
            WindowOutcome::Lines,
            WindowOutcome::TooFewEvents {
                found: 1,
                needed: 2,
            },
            WindowOutcome::DegenerateSupport { distinct_pixels: 1 },
            WindowOutcome::NoLines,
            WindowOutcome::ShortLived { dropped: 3 },
        ] {
            let json = match serde_json::to_value(&o).expect("serialises") {
                serde_json::Value::String(s) => s,
                serde_json::Value::Object(m) => m.keys().next().cloned().expect("one key"),
                v => panic!("unexpected JSON {v}"),
            };
            assert_eq!(o.name(), json);
        }
    }
}
