//! OpenCV FileStorage YAML (`cv::FileStorage` reads it): per camera a map with `image_width`,
//! `image_height`, `camera_matrix`, `distortion_coefficients` and `T_reference_camera`; per
//! stereo pair `R` and `T` in `cv::stereoCalibrate`'s convention (`p_right = R p_left + T`).
//!
//! OpenCV's distortion vector is `[k1, k2, p1, p2, k3]`, rigcal's radtan order. Kannala–Brandt
//! (`pinhole-equi`) is written with `distortion_model: equidistant` for `cv::fisheye`.

use std::fmt::Write;

use super::{ExportError, k_row_major, matrix_rows, pose_of, yaml_list};
use crate::report::CalibFile;

/// An OpenCV `!!opencv-matrix` of doubles.
fn matrix(out: &mut String, indent: &str, key: &str, rows: usize, cols: usize, data: &[f64]) {
    let _ = writeln!(out, "{indent}{key}: !!opencv-matrix");
    let _ = writeln!(out, "{indent}   rows: {rows}");
    let _ = writeln!(out, "{indent}   cols: {cols}");
    let _ = writeln!(out, "{indent}   dt: d");
    let _ = writeln!(out, "{indent}   data: {}", yaml_list(data));
}

/// A FileStorage key: letters, digits and `_` only, starting with a letter.
pub fn storage_key(name: &str) -> String {
    let mut key: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect();
    if !key.starts_with(|c: char| c.is_ascii_alphabetic()) {
        key.insert_str(0, "cam_");
    }
    key
}

/// The FileStorage YAML of every camera and stereo pair.
pub fn file_storage(calib: &CalibFile) -> Result<String, ExportError> {
    let mut out = String::from("%YAML:1.0\n---\n");
    let _ = writeln!(out, "reference: \"{}\"", calib.reference);
    for cam in &calib.cameras {
        let model = match cam.model.as_str() {
            "pinhole-radtan" | "pinhole-none" => "plumb_bob",
            "pinhole-equi" => "equidistant",
            other => {
                return Err(ExportError::Unrepresentable {
                    format: "opencv",
                    what: format!("camera `{}`: model `{other}`", cam.name),
                });
            }
        };
        let mut dist = cam.distortion.values();
        if cam.model == "pinhole-none" {
            dist = vec![0.0; 5];
        }
        let _ = writeln!(out, "{}:", storage_key(&cam.name));
        let _ = writeln!(out, "   image_width: {}", cam.resolution[0]);
        let _ = writeln!(out, "   image_height: {}", cam.resolution[1]);
        let _ = writeln!(out, "   distortion_model: \"{model}\"");
        matrix(&mut out, "   ", "camera_matrix", 3, 3, &k_row_major(cam)?);
        matrix(
            &mut out,
            "   ",
            "distortion_coefficients",
            1,
            dist.len(),
            &dist,
        );
        let rows = matrix_rows(&pose_of(calib, &cam.name)?);
        matrix(
            &mut out,
            "   ",
            "T_reference_camera",
            4,
            4,
            rows.as_flattened(),
        );
    }
    for pair in &calib.stereo {
        let t_right_left = pose_of(calib, &pair.right)?
            .inverse()
            .compose(&pose_of(calib, &pair.left)?);
        let rows = matrix_rows(&t_right_left);
        let r: Vec<f64> = rows[..3].iter().flat_map(|row| row[..3].to_vec()).collect();
        let t: Vec<f64> = rows[..3].iter().map(|row| row[3]).collect();
        let _ = writeln!(
            out,
            "stereo_{}_{}:",
            storage_key(&pair.left),
            storage_key(&pair.right)
        );
        matrix(&mut out, "   ", "R", 3, 3, &r);
        matrix(&mut out, "   ", "T", 3, 1, &t);
    }
    Ok(out)
}
