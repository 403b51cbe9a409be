//! ROS `camera_info` YAML (the `camera_calibration_parsers` format that `camera_info_manager`
//! loads), one file per camera. Unrectified cameras: the rectification matrix is the identity
//! and the projection matrix is `[K | 0]`.

use std::fmt::Write;

use super::{ExportError, ExportFile, k_row_major, yaml_list};
use crate::report::CalibFile;

/// One `camera_info` YAML per camera, named `<camera>.yaml`.
pub fn camera_infos(calib: &CalibFile) -> Result<Vec<ExportFile>, ExportError> {
    if calib.cameras.is_empty() {
        return Err(ExportError::Unrepresentable {
            format: "ros",
            what: "the calibration has no camera".into(),
        });
    }
    let mut files = Vec::new();
    for cam in &calib.cameras {
        let (model, dist) = match cam.model.as_str() {
            "pinhole-radtan" => ("plumb_bob", cam.distortion.values()),
            "pinhole-none" => ("plumb_bob", vec![0.0; 5]),
            "pinhole-equi" => ("equidistant", cam.distortion.values()),
            other => {
                return Err(ExportError::Unrepresentable {
                    format: "ros",
                    what: format!("camera `{}`: model `{other}`", cam.name),
                });
            }
        };
        let k = k_row_major(cam)?;
        let p = [
            k[0], 0.0, k[2], 0.0, 0.0, k[4], k[5], 0.0, 0.0, 0.0, 1.0, 0.0,
        ];
        let identity = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
        let mut out = String::new();
        let _ = writeln!(out, "image_width: {}", cam.resolution[0]);
        let _ = writeln!(out, "image_height: {}", cam.resolution[1]);
        let _ = writeln!(out, "camera_name: {}", cam.name);
        for (key, rows, cols, data) in [
            ("camera_matrix", 3, 3, &k[..]),
            ("distortion_coefficients", 1, dist.len(), &dist[..]),
            ("rectification_matrix", 3, 3, &identity[..]),
            ("projection_matrix", 3, 4, &p[..]),
        ] {
            if key == "distortion_coefficients" {
                let _ = writeln!(out, "distortion_model: {model}");
            }
            let _ = writeln!(out, "{key}:");
            let _ = writeln!(out, "  rows: {rows}");
            let _ = writeln!(out, "  cols: {cols}");
            let _ = writeln!(out, "  data: {}", yaml_list(data));
        }
        files.push(ExportFile {
            name: format!("{}.yaml", cam.name),
            contents: out,
        });
    }
    Ok(files)
}
