//! `rigcal report`: one self-contained HTML file that shows a calibration — every parameter
//! with its σ, uncertainty bars, residual histograms, the image coverage of the observed lines
//! and reprojection overlays — so a user can judge a calibration before trusting it.
//!
//! Self-contained means one file a user can mail or attach to a bug report: CSS inline, plots
//! as inline SVG, raster overlays as base64 PNG `data:` URIs, no JavaScript and no external
//! fetch. The output is deterministic (same [`ReportData`] → same bytes), so reports can be
//! compared and committed like calib files.
//!
//! ```
//! use rigcal::report::html::{ReportData, render_html};
//! let calib = rigcal::testing::sample_calib::sample();
//! let html = render_html(&ReportData::from_calib(calib));
//! assert!(html.starts_with("<!DOCTYPE html>") && html.contains("id=\"camera-evk4_left\""));
//! ```

pub mod bar_chart_svg;
pub mod base64;
pub mod coverage_svg;
pub mod histogram_svg;
pub mod markup;
pub mod overlay_svg;
pub mod report_data;
pub mod sections;

pub use report_data::{CameraReportData, Overlay, ReportData};

use markup::escape;

/// The report's stylesheet, inlined into every report.
const STYLE: &str = include_str!("style.css");

/// The report of `data` as one self-contained HTML document (see the module documentation).
pub fn render_html(data: &ReportData) -> String {
    let mut html = format!(
        "<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\"/>\n<meta name=\"generator\" content=\"rigcal {}\"/>\n<title>rigcal report — {}</title>\n<style>\n{STYLE}</style>\n</head>\n<body>\n",
        env!("CARGO_PKG_VERSION"),
        escape(&data.calib.rig)
    );
    html.push_str(&sections::header(data));
    html.push_str("<main>\n");
    for cam in &data.calib.cameras {
        html.push_str(&sections::camera_section(cam, data));
    }
    for lidar in &data.calib.lidars {
        html.push_str(&sections::lidar_section(lidar, data));
    }
    html.push_str(&sections::extrinsics_section(data));
    html.push_str(&sections::residual_statistics_section(data));
    html.push_str("</main>\n</body>\n</html>\n");
    html
}

#[cfg(test)]
mod tests;
