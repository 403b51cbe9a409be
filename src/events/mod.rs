//! Event-stream feature extraction: windows, spatio-temporal plane segmentation, line detection
//! and tracking (LECalib steps A–D). Knows events, not lidar.
//!
//! The path of one window, each step one file:
//!
//! ```text
//! EventChunk ─► window ─► hot_pixels ─► time_scale (c_z from the events) ─► cloud (x, y, c_z·t)
//!            ─► [thinning: a dense window is segmented on a sample, labels carried back]
//!            ─► normals (grid k-NN, PCA) + denoise (radius outliers)
//!            ─► segmentation (region growing, normal merging) ─► plane_frame (2-D layout,
//!               collinear pieces split at gaps) ─► backprojection (moving-line fit: line at
//!               window start and end, endpoints, covariance) ─► line_merging (fragments)
//!            ─► tracking (identities across windows, short-lived lines dropped)
//! ```
//!
//! [`extract::detect_lines`] runs one window, [`extract::detect_lines_in_windows`] runs many in
//! parallel with a deterministic output order. Lines are in raw (distorted) pixels;
//! [`DetectedLine::undistorted`] refits them through an undistortion map. [`line_detector`] is
//! the 2-D segment detector for grayscale images (frame cameras, accumulated-event images);
//! [`detect_output`] writes what `rigcal detect` shows (JSON + overlay PNG per window).

pub mod backprojection;
pub mod cloud;
pub mod denoise;
pub mod detect_output;
pub mod detect_run;
pub mod detected_line;
pub mod error;
pub mod extract;
pub mod grid_knn;
pub mod hot_pixels;
pub mod hysteresis;
pub mod line_detector;
pub mod line_merging;
pub mod line_support;
pub mod normals;
pub mod overlay;
pub mod params;
pub mod plane_frame;
pub mod raster;
pub mod segmentation;
pub mod support_growth;
pub mod thinning;
pub mod time_scale;
pub mod tracking;
pub mod window;

pub use detected_line::{DetectedLine, ImageLine, SupportEvent, WindowLines, WindowOutcome};
pub use error::LineError;
pub use extract::{detect_lines, detect_lines_in_windows};

pub use params::LineParams;
pub use window::Windowing;
