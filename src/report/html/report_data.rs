//! What a report shows: the calibration plus, when the solve hands them over, the per-residual
//! data behind its plots. Plain data, filled by the solve pipeline (`rigcal solve --report`);
//! `rigcal report CALIB` has only the calibration and renders the rest as "not available".

use crate::report::CalibFile;

/// Everything one HTML report shows.
#[derive(Clone, Debug, PartialEq)]
pub struct ReportData {
    /// The calibration (estimates, σ, residual statistics, warnings, provenance).
    pub calib: CalibFile,
    /// Per-camera residual data, matched to `calib.cameras` by name. Empty when rendering from a
    /// calib file alone.
    pub cameras: Vec<CameraReportData>,
    /// Per-lidar residuals: `(lidar name, residuals in metres)` (point-to-plane or
    /// point-to-line distances, signed or not). Empty when rendering from a calib file alone.
    pub lidar_residuals_m: Vec<(String, Vec<f64>)>,
}

/// The residual data of one camera.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct CameraReportData {
    /// Camera name, as in the calib file.
    pub name: String,
    /// `[width, height]`, pixels.
    pub resolution: [u32; 2],
    /// One value per observed line: the RMS of its reprojection residuals, pixels.
    pub line_residuals_px: Vec<f64>,
    /// Every observed line segment `[[x0, y0], [x1, y1]]`, pixels (OpenCV convention), for the
    /// image-coverage plot.
    pub observed_segments: Vec<[[f64; 2]; 2]>,
    /// An event map with the target and lidar projected into it, when available.
    pub overlay: Option<Overlay>,
}

/// A reprojection overlay: accumulated events with the calibrated target lines and the lidar
/// points projected into the image.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Overlay {
    /// Events per pixel, `width × height`, row-major.
    pub event_counts: Vec<u32>,
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// Target lines projected with the calibrated intrinsics and extrinsics, pixels.
    pub projected_lines: Vec<[[f64; 2]; 2]>,
    /// Lidar points projected with the calibrated lidar–camera extrinsic, pixels.
    pub lidar_points_px: Vec<[f64; 2]>,
}

impl ReportData {
    /// A report of `calib` alone, without per-residual data.
    pub fn from_calib(calib: CalibFile) -> Self {
        ReportData {
            calib,
            cameras: Vec::new(),
            lidar_residuals_m: Vec::new(),
        }
    }
}
