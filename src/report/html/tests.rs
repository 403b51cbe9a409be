//! Tests of the whole report: structure, content, self-containment and determinism.

use super::*;
use crate::testing::sample_calib::sample;
use crate::testing::well_formed_html::check_well_formed;

/// The sample calibration with residual data for the left camera and the lidar.
fn full_data() -> ReportData {
    let mut calib = sample();
    calib
        .warnings
        .push("yaw of os1 is weakly observable: rotate the rig <more>".into());
    let (w, h) = (128u32, 72u32);
    let mut counts = vec![0u32; (w * h) as usize];
    for x in 10..100 {
        counts[(20 * w + x) as usize] = 5;
    }
    let left = CameraReportData {
        name: "evk4_left".into(),
        resolution: [1280, 720],
        line_residuals_px: (0..200).map(|i| 0.05 + 0.002 * i as f64).collect(),
        observed_segments: vec![
            [[100.0, 100.0], [600.0, 120.0]],
            [[640.0, 50.0], [660.0, 700.0]],
        ],
        overlay: Some(Overlay {
            event_counts: counts,
            width: w,
            height: h,
            projected_lines: vec![[[10.0, 20.0], [100.0, 20.0]]],
            lidar_points_px: vec![[50.0, 40.0], [51.0, 40.0]],
        }),
    };
    ReportData {
        calib,
        cameras: vec![left],
        lidar_residuals_m: vec![("os1".into(), vec![-0.004, 0.001, 0.002, 0.003, f64::NAN])],
    }
}

#[test]
fn the_report_is_well_formed_and_self_contained() {
    for data in [full_data(), ReportData::from_calib(sample())] {
        let html = render_html(&data);
        assert_eq!(check_well_formed(&html), Ok(()));
        assert!(html.starts_with("<!DOCTYPE html>\n<html lang=\"en\">"));
        assert!(!html.contains("http://") && !html.contains("https://"));
        assert!(!html.contains("<script"), "no JavaScript");
        assert!(!html.contains(" src=\""), "nothing fetched");
        // Every href is an in-page anchor or an inline data URI.
        for (k, _) in html.match_indices("href=\"") {
            let target = &html[k + 6..];
            assert!(
                target.starts_with('#') || target.starts_with("data:image/png;base64,"),
                "{}",
                &target[..target.len().min(40)]
            );
        }
    }
}

#[test]
fn every_section_and_parameter_is_present() {
    let html = render_html(&full_data());
    for id in [
        "header",
        "provenance",
        "inputs",
        "captures",
        "warnings",
        "solver",
        "camera-evk4_left",
        "camera-evk4_left-parameters",
        "camera-evk4_left-uncertainty",
        "camera-evk4_left-residuals",
        "camera-evk4_left-coverage",
        "camera-evk4_left-overlay",
        "camera-evk4_right",
        "lidar-os1",
        "lidar-os1-extrinsic",
        "lidar-os1-residuals",
        "extrinsics",
        "extrinsics-table",
        "stereo",
        "residual-statistics",
    ] {
        assert!(html.contains(&format!("id=\"{id}\"")), "missing #{id}");
    }
    // Parameters with σ at its precision and their unit; the warning, escaped.
    assert!(html.contains("<td class=\"num\">1650.21</td><td class=\"num\">0.21</td><td>px</td>"));
    assert!(html.contains("<td class=\"num\">-0.1012</td><td class=\"num\">0.0011</td>"));
    assert!(html.contains("rotate the rig &lt;more&gt;"));
    assert!(html.contains("class=\"warnings\""));
    // Provenance hashes and the solver.
    assert!(html.contains(&"ab".repeat(32)) && html.contains(&"cd".repeat(32)));
    assert!(html.contains("function tolerance reached"));
    // Extrinsics: the right camera's x with its σ, the lidar without σ, the stereo baseline.
    assert!(html.contains("0.12000 ± 0.00010"), "right camera x");
    assert!(html.contains(">0.05<"), "lidar x");
    let baseline = (0.12f64.powi(2) + 0.001f64.powi(2) + 0.002f64.powi(2)).sqrt() * 1e3;
    assert!(
        html.contains(&format!("{} mm", markup::significant(baseline, 6))),
        "baseline {baseline}"
    );
    // Residual data: 200 lines, the coverage, the overlay, the lidar histogram with its NaN.
    assert!(html.contains("200 lines: RMS"));
    assert!(html.contains("2 observed line segments"));
    assert!(html.contains("data:image/png;base64,iVBORw0KGgo"));
    assert!(html.contains("4 residuals: RMS") && html.contains("1 non-finite values left out"));
    // The right camera has no residual data: it says where to get it.
    let right = &html[html.find("id=\"camera-evk4_right\"").unwrap()..];
    let right = &right[..right.find("</section>").unwrap()];
    assert_eq!(right.matches(sections::NEEDS_SOLVE_REPORT).count(), 3);
}

#[test]
fn a_calib_file_alone_says_what_needs_the_solve() {
    let html = render_html(&ReportData::from_calib(sample()));
    // Histogram, coverage and overlay for each of two cameras; the lidar's histogram.
    assert_eq!(html.matches(sections::NEEDS_SOLVE_REPORT).count(), 7);
    assert!(html.contains("No warnings."));
    assert!(!html.contains("<image "));
    // The stored statistics are still shown.
    assert!(html.contains("0.2512 px"));
}

#[test]
fn the_report_is_deterministic() {
    let a = render_html(&full_data());
    let b = render_html(&full_data());
    assert_eq!(a, b);
    let mut changed = full_data();
    changed.cameras[0].line_residuals_px[0] = 0.9;
    assert_ne!(render_html(&changed), a);
}

#[test]
fn bad_residual_data_is_reported_not_fatal() {
    let mut data = full_data();
    let overlay = data.cameras[0].overlay.as_mut().unwrap();
    overlay.event_counts.truncate(10);
    data.cameras.push(CameraReportData {
        name: "ghost".into(),
        ..Default::default()
    });
    let html = render_html(&data);
    assert_eq!(check_well_formed(&html), Ok(()));
    assert!(html.contains("Overlay not drawn: overlay has 10 event counts"));
    assert!(html.contains("not shown: ghost"));
}
