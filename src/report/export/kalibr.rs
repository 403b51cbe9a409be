//! Kalibr `camchain.yaml`: per camera `camera_model`, `intrinsics` `[fu, fv, pu, pv]`,
//! `distortion_model`, `distortion_coeffs`, `resolution`, `rostopic`, and for every camera
//! after the first `T_cn_cnm1`, the transform from the previous camera to this one
//! (`p_cn = T_cn_cnm1 · p_cnm1`), as Kalibr writes it.

use std::fmt::Write;

use super::{ExportError, k_row_major, matrix_rows, pose_of, yaml_list};
use crate::report::CalibFile;

/// Kalibr's names for a rigcal camera model: `(camera_model, distortion_model)`.
fn kalibr_model(model: &str) -> Option<(&'static str, &'static str)> {
    match model {
        "pinhole-radtan" => Some(("pinhole", "radtan")),
        "pinhole-equi" => Some(("pinhole", "equidistant")),
        "pinhole-none" => Some(("pinhole", "none")),
        _ => None,
    }
}

/// The camchain YAML of every camera, in file order.
pub fn camchain(calib: &CalibFile) -> Result<String, ExportError> {
    if calib.cameras.is_empty() {
        return Err(ExportError::Unrepresentable {
            format: "kalibr",
            what: "the calibration has no camera".into(),
        });
    }
    let mut out = String::from("# Kalibr camchain written by rigcal\n");
    let mut previous = None;
    for (n, cam) in calib.cameras.iter().enumerate() {
        let (camera_model, distortion_model) =
            kalibr_model(&cam.model).ok_or_else(|| ExportError::Unrepresentable {
                format: "kalibr",
                what: format!(
                    "camera `{}`: model `{}` has no Kalibr equivalent",
                    cam.name, cam.model
                ),
            })?;
        let mut coeffs = cam.distortion.values();
        if cam.model == "pinhole-radtan" {
            // Kalibr's radtan is [k1, k2, r1, r2]: k3 must be zero.
            let k3 = cam.distortion.get("k3").unwrap_or(0.0);
            if k3 != 0.0 {
                return Err(ExportError::Unrepresentable {
                    format: "kalibr",
                    what: format!(
                        "camera `{}`: Kalibr's radtan model has no k3, and k3 = {k3} would be \
                         lost; fix k3 = 0 in the rig file (`fixed = [\"k3\"]`) and re-solve",
                        cam.name
                    ),
                });
            }
            coeffs.truncate(4);
        }
        let k = k_row_major(cam)?;
        let pose = pose_of(calib, &cam.name)?;
        let _ = writeln!(out, "cam{n}:");
        if let Some(prev) = &previous {
            let t_cn_cnm1 = pose.inverse().compose(prev);
            let _ = writeln!(out, "  T_cn_cnm1:");
            for row in matrix_rows(&t_cn_cnm1) {
                let _ = writeln!(out, "  - {}", yaml_list(&row));
            }
        }
        let _ = writeln!(out, "  camera_model: {camera_model}");
        let _ = writeln!(out, "  distortion_coeffs: {}", yaml_list(&coeffs));
        let _ = writeln!(out, "  distortion_model: {distortion_model}");
        let _ = writeln!(
            out,
            "  intrinsics: {}",
            yaml_list(&[k[0], k[4], k[2], k[5]])
        );
        let _ = writeln!(
            out,
            "  resolution: [{}, {}]",
            cam.resolution[0], cam.resolution[1]
        );
        let topic = cam
            .topic
            .clone()
            .unwrap_or_else(|| format!("/{}", cam.name));
        let _ = writeln!(out, "  rostopic: {topic}");
        previous = Some(pose);
    }
    Ok(out)
}
