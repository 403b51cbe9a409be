//! The real lidar scan and image of OpenCalib's lidar2camera sample (shared/data
//! `opencalib_lidar2cam`), with its reference calibration from `calib.txt`, for the
//! mutual-information tests and example.

use std::path::Path;

use nalgebra::{Matrix3, Vector3};

use crate::geometry::camera::Camera;
use crate::geometry::{SE3, SO3};
use crate::graph::factors::mutual_information::{MiScene, normalise_intensities};
use crate::sources::image_file::read_gray_image;
use crate::sources::pcd::read_pcd;

/// `(T_cam_lidar reference, camera with the reference intrinsics, the scene)`.
pub fn lidar2cam_scene(dir: &Path) -> Result<(SE3, Camera, MiScene), String> {
    let cloud = read_pcd(dir.join("calib.pcd")).map_err(|e| e.to_string())?;
    let map = read_gray_image(&dir.join("calib.jpg")).map_err(|e| e.to_string())?;
    // calib.txt: K 3x3, D k1 k2 p1 p2, T 3x4 row-major lidar→camera (see PROVENANCE.txt).
    let camera = Camera::from_kalibr(
        "pinhole-radtan",
        &[
            2152.8, 2155.5, 971.3, 605.9, -0.1192, 0.162, 0.00073985, 0.0014, 0.0,
        ],
    )
    .map_err(|e| e.to_string())?;
    let t = [
        0.0188623,
        -0.999822,
        -9.36529e-05,
        -0.0323222,
        0.0288601,
        0.000638227,
        -0.999583,
        -0.396685,
        0.999405,
        0.0188516,
        0.028867,
        -0.0869361,
    ];
    let r = Matrix3::new(t[0], t[1], t[2], t[4], t[5], t[6], t[8], t[9], t[10]);
    let t_ref = SE3::from_parts(
        SO3::from_matrix(&r).ok_or("reference rotation is not a rotation")?,
        Vector3::new(t[3], t[7], t[11]),
    );
    let raw: Vec<f64> = cloud
        .intensity
        .as_ref()
        .ok_or("calib.pcd has no intensity field")?
        .iter()
        .map(|&v| v as f64)
        .collect();
    let intensities = normalise_intensities(&raw);
    let points: Vec<Vector3<f64>> = (0..cloud.len())
        .map(|i| Vector3::new(cloud.x[i], cloud.y[i], cloud.z[i]))
        .collect();
    // Keep the points in front of the camera (at least 1 m) at the reference: the others
    // cannot project into the image for any start within a few degrees.
    let keep: Vec<usize> = (0..points.len())
        .filter(|&i| t_ref.act(&points[i]).z > 1.0)
        .collect();
    let scene = MiScene {
        points: keep.iter().map(|&i| points[i]).collect(),
        intensities: keep.iter().map(|&i| intensities[i]).collect(),
        map,
    };
    Ok((t_ref, camera, scene))
}
