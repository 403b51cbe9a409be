//! Exports of a calibration to the formats other stacks read: Kalibr camchain YAML, OpenCV
//! FileStorage YAML, ROS `camera_info` YAML (one per camera), a ROS 2 static-transform launch
//! file, and JSON.
//!
//! Every export is lossless or refuses: a parameter the target format cannot hold (Kalibr's
//! radtan has no k3) is an error naming it, never silently dropped.

pub mod kalibr;
pub mod opencv;
pub mod ros_camera_info;
pub mod tf_launch;

use super::CalibFile;
use super::number_format::{VALUE_DIGITS, round_significant};
use crate::geometry::SE3;

/// An export format.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Format {
    /// Kalibr `camchain.yaml`.
    Kalibr,
    /// OpenCV FileStorage YAML.
    OpenCv,
    /// ROS `camera_info` YAML, one file per camera.
    Ros,
    /// ROS 2 launch XML with one `static_transform_publisher` per sensor.
    Tf,
    /// The calibration as JSON.
    Json,
}

impl Format {
    /// Every format with its command-line name.
    pub const ALL: [(&'static str, Format); 5] = [
        ("kalibr", Format::Kalibr),
        ("opencv", Format::OpenCv),
        ("ros", Format::Ros),
        ("tf", Format::Tf),
        ("json", Format::Json),
    ];
}

/// One exported file: a suggested file name and its text.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ExportFile {
    /// Suggested file name (`camchain.yaml`, `evk4_left.yaml`, …).
    pub name: String,
    /// Contents.
    pub contents: String,
}

/// Why a calibration cannot be exported.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ExportError {
    /// The target format cannot represent something in the calibration.
    #[error("cannot export to {format}: {what}")]
    Unrepresentable {
        /// Format name.
        format: &'static str,
        /// What cannot be represented, and how to proceed.
        what: String,
    },
    /// The calibration is internally inconsistent (should not happen for a checked file).
    #[error("invalid calibration: {0}")]
    Invalid(String),
}

/// Exports `calib` in `format`.
pub fn export(calib: &CalibFile, format: Format) -> Result<Vec<ExportFile>, ExportError> {
    match format {
        Format::Kalibr => Ok(vec![ExportFile {
            name: "camchain.yaml".into(),
            contents: kalibr::camchain(calib)?,
        }]),
        Format::OpenCv => Ok(vec![ExportFile {
            name: format!("{}.opencv.yaml", calib.rig),
            contents: opencv::file_storage(calib)?,
        }]),
        Format::Ros => ros_camera_info::camera_infos(calib),
        Format::Tf => Ok(vec![ExportFile {
            name: format!("{}.tf.launch.xml", calib.rig),
            contents: tf_launch::launch_xml(calib)?,
        }]),
        Format::Json => Ok(vec![ExportFile {
            name: format!("{}.calib.json", calib.rig),
            contents: json(calib)?,
        }]),
    }
}

/// The calibration as pretty JSON (same rounding as the TOML file).
pub fn json(calib: &CalibFile) -> Result<String, ExportError> {
    let text = calib
        .to_toml_string()
        .map_err(|e| ExportError::Invalid(e.to_string()))?;
    let rounded = CalibFile::from_toml_str(&text, "calibration")
        .map_err(|e| ExportError::Invalid(e.to_string()))?;
    serde_json::to_string_pretty(&rounded)
        .map(|mut s| {
            s.push('\n');
            s
        })
        .map_err(|e| ExportError::Invalid(e.to_string()))
}

/// A float that every YAML 1.1 and 1.2 reader (PyYAML included) reads as a float: rounded,
/// printed in positional notation and always with a decimal point.
pub fn yaml_float(x: f64) -> String {
    let s = format!("{}", round_significant(x, VALUE_DIGITS));
    if s.contains('.') { s } else { format!("{s}.0") }
}

/// `[a, b, c]` of YAML floats.
pub fn yaml_list(values: &[f64]) -> String {
    let items: Vec<String> = values.iter().map(|&v| yaml_float(v)).collect();
    format!("[{}]", items.join(", "))
}

/// The pose of a sensor, or an error naming it.
pub(crate) fn pose_of(calib: &CalibFile, sensor: &str) -> Result<SE3, ExportError> {
    calib
        .extrinsic(sensor)
        .and_then(|e| e.pose())
        .ok_or_else(|| ExportError::Invalid(format!("no valid extrinsic for `{sensor}`")))
}

/// Row-major 4x4 of a pose.
pub(crate) fn matrix_rows(t: &SE3) -> [[f64; 4]; 4] {
    let m = t.matrix();
    let mut rows = [[0.0; 4]; 4];
    for (i, row) in rows.iter_mut().enumerate() {
        for (j, v) in row.iter_mut().enumerate() {
            *v = m[(i, j)];
        }
    }
    rows
}

/// The camera matrix `K` row-major.
pub(crate) fn k_row_major(cam: &super::CameraCalib) -> Result<[f64; 9], ExportError> {
    let get = |n: &str| {
        cam.intrinsics
            .get(n)
            .ok_or_else(|| ExportError::Invalid(format!("camera `{}` has no {n}", cam.name)))
    };
    let (fx, fy, cx, cy) = (get("fx")?, get("fy")?, get("cx")?, get("cy")?);
    Ok([fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn yaml_floats_always_have_a_decimal_point() {
        assert_eq!(yaml_float(1650.0), "1650.0");
        assert_eq!(yaml_float(-0.00001), "-0.00001");
        assert_eq!(yaml_float(0.1 + 0.2), "0.3");
        assert_eq!(yaml_list(&[1.0, -2.5]), "[1.0, -2.5]");
    }
}

#[cfg(test)]
mod round_trip_tests {
    use super::*;
    use crate::report::calib_file::tests::sample;
    use yaml_rust2::{Yaml, YamlLoader};

    fn floats(y: &Yaml) -> Vec<f64> {
        y.as_vec()
            .unwrap_or_else(|| panic!("not a list: {y:?}"))
            .iter()
            .map(|v| v.as_f64().or(v.as_i64().map(|i| i as f64)).unwrap())
            .collect()
    }

    fn close(a: &[f64], b: &[f64], tol: f64) -> bool {
        a.len() == b.len()
            && a.iter()
                .zip(b)
                .all(|(x, y)| (x - y).abs() <= tol * (1.0 + y.abs()))
    }

    fn calib_without_k3() -> CalibFile {
        let mut calib = sample();
        for cam in &mut calib.cameras {
            cam.distortion.0.retain(|(n, _)| n != "k3");
            cam.distortion.0.push(("k3".into(), 0.0));
        }
        calib
    }

    #[test]
    fn kalibr_camchain_reads_back() {
        let calib = calib_without_k3();
        let text = kalibr::camchain(&calib).unwrap();
        let doc = &YamlLoader::load_from_str(&text).unwrap()[0];
        let cam0 = &doc["cam0"];
        let left = calib.camera("evk4_left").unwrap();
        assert_eq!(cam0["camera_model"].as_str(), Some("pinhole"));
        assert_eq!(cam0["distortion_model"].as_str(), Some("radtan"));
        assert!(close(
            &floats(&cam0["intrinsics"]),
            &left.intrinsics.values(),
            1e-9
        ));
        assert!(close(
            &floats(&cam0["distortion_coeffs"]),
            &left.distortion.values()[..4],
            1e-9
        ));
        assert_eq!(cam0["rostopic"].as_str(), Some("/evk4_left/events"));
        assert!(cam0["T_cn_cnm1"].is_badvalue());
        let rows: Vec<Vec<f64>> = doc["cam1"]["T_cn_cnm1"]
            .as_vec()
            .unwrap()
            .iter()
            .map(floats)
            .collect();
        let expected = pose_of(&calib, "evk4_right")
            .unwrap()
            .inverse()
            .compose(&pose_of(&calib, "evk4_left").unwrap());
        let m = matrix_rows(&expected);
        for i in 0..4 {
            assert!(
                close(&rows[i], &m[i], 1e-9),
                "row {i}: {:?} vs {:?}",
                rows[i],
                m[i]
            );
        }
    }

    #[test]
    fn kalibr_refuses_to_drop_k3() {
        let mut calib = sample();
        calib.cameras[0].distortion.0[4].1 = 0.001;
        let err = kalibr::camchain(&calib).unwrap_err();
        assert!(err.to_string().contains("k3 = 0.001"), "{err}");
    }

    #[test]
    fn opencv_file_storage_reads_back() {
        let calib = sample();
        let text = opencv::file_storage(&calib).unwrap();
        assert!(text.starts_with("%YAML:1.0\n---\n"));
        // yaml-rust2 reads standard YAML: drop OpenCV's non-standard directive line.
        let doc = &YamlLoader::load_from_str(text.split_once('\n').unwrap().1).unwrap()[0];
        let left = calib.camera("evk4_left").unwrap();
        let k = floats(&doc["evk4_left"]["camera_matrix"]["data"]);
        assert!(close(&k, &k_row_major(left).unwrap(), 1e-9));
        assert_eq!(doc["evk4_left"]["image_width"].as_i64(), Some(1280));
        let d = floats(&doc["evk4_right"]["distortion_coefficients"]["data"]);
        assert!(close(
            &d,
            &calib.camera("evk4_right").unwrap().distortion.values(),
            1e-9
        ));
        // Stereo: p_right = R p_left + T.
        let r = floats(&doc["stereo_evk4_left_evk4_right"]["R"]["data"]);
        let t = floats(&doc["stereo_evk4_left_evk4_right"]["T"]["data"]);
        let expected = pose_of(&calib, "evk4_right")
            .unwrap()
            .inverse()
            .compose(&pose_of(&calib, "evk4_left").unwrap());
        let p = nalgebra::Vector3::new(0.3, -0.2, 2.0);
        let q = expected.act(&p);
        let r = nalgebra::Matrix3::from_row_slice(&r);
        let q2 = r * p + nalgebra::Vector3::from_row_slice(&t);
        assert!((q - q2).norm() < 1e-8);
    }

    #[test]
    fn ros_camera_info_reads_back() {
        let calib = sample();
        let files = ros_camera_info::camera_infos(&calib).unwrap();
        assert_eq!(files.len(), 2);
        assert_eq!(files[1].name, "evk4_right.yaml");
        let doc = &YamlLoader::load_from_str(&files[0].contents).unwrap()[0];
        let left = calib.camera("evk4_left").unwrap();
        assert_eq!(doc["camera_name"].as_str(), Some("evk4_left"));
        assert_eq!(doc["distortion_model"].as_str(), Some("plumb_bob"));
        assert!(close(
            &floats(&doc["distortion_coefficients"]["data"]),
            &left.distortion.values(),
            1e-9
        ));
        let p = floats(&doc["projection_matrix"]["data"]);
        let k = k_row_major(left).unwrap();
        assert!(close(
            &[p[0], p[2], p[5], p[6]],
            &[k[0], k[2], k[4], k[5]],
            1e-9
        ));
        assert_eq!(doc["image_height"].as_i64(), Some(720));
    }

    #[test]
    fn tf_launch_reads_back() {
        let calib = sample();
        let xml = tf_launch::launch_xml(&calib).unwrap();
        let nodes: Vec<&str> = xml.lines().filter(|l| l.contains("<node ")).collect();
        assert_eq!(nodes.len(), 2, "{xml}");
        for node in nodes {
            let args = node
                .split("args=\"")
                .nth(1)
                .unwrap()
                .split('"')
                .next()
                .unwrap();
            let words: Vec<&str> = args.split_whitespace().collect();
            let get = |flag: &str| {
                let i = words.iter().position(|w| *w == flag).unwrap();
                words[i + 1]
            };
            assert_eq!(get("--frame-id"), "evk4_left");
            let child = get("--child-frame-id");
            let num = |flag: &str| get(flag).parse::<f64>().unwrap();
            let q =
                crate::geometry::SO3::from_wxyz(num("--qw"), num("--qx"), num("--qy"), num("--qz"))
                    .unwrap();
            let t = crate::geometry::SE3::from_parts(
                q,
                nalgebra::Vector3::new(num("--x"), num("--y"), num("--z")),
            );
            let expected = pose_of(&calib, child).unwrap();
            assert!(
                t.inverse().compose(&expected).log().norm() < 1e-8,
                "{child}"
            );
        }
    }

    #[test]
    fn json_reads_back_as_the_rounded_calibration() {
        let calib = sample();
        let text = json(&calib).unwrap();
        let back: CalibFile = serde_json::from_str(&text).unwrap();
        assert_eq!(
            back.to_toml_string().unwrap(),
            calib.to_toml_string().unwrap()
        );
    }
}
