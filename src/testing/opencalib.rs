//! The real lidar scan and image of OpenCalib's lidar2camera sample (shared/data
//! `opencalib_lidar2cam`), with its reference calibration read from `calib.txt`, for the
//! mutual-information tests and examples.
//!
//! `calib.txt` is read the way upstream's `DataLoader::LoadCalibFile` reads it: a line
//! `K: k00 k01 … k22` (3×3 row-major), a line `D: k1 k2 p1 p2` (OpenCV order; a fifth value is
//! `k3`), a line `T: r00 r01 r02 t0 r10 … t2` (3×4 row-major, lidar → camera, i.e.
//! `p_cam = T p_lidar`, which is `T_cam_lidar`).

use std::path::Path;

use nalgebra::{Matrix3, Vector3};

use crate::geometry::camera::Camera;
use crate::geometry::{SE3, SO3};
use crate::graph::factors::mutual_information::{MiScene, normalise_intensities};
use crate::graph::factors::mutual_information_channels::{gradient_magnitude, ring_edge_strength};
use crate::lidar::ring_edges::{RingEdgeOptions, ring_indices};
use crate::sources::image_file::{GrayImage, read_gray_image};
use crate::sources::pcd::read_pcd;

/// The decoded sample.
#[derive(Clone, Debug)]
pub struct Lidar2CamSample {
    /// The reference `T_cam_lidar` of `calib.txt`.
    pub t_ref: SE3,
    /// `pinhole-radtan` with `calib.txt`'s K and D.
    pub camera: Camera,
    /// All lidar points, lidar frame, metres.
    pub points: Vec<Vector3<f64>>,
    /// Their intensities, normalised by [`normalise_intensities`].
    pub intensities: Vec<f64>,
    /// Their rings (the `ring` field).
    pub rings: Vec<u16>,
    /// The (distorted) image, grey levels.
    pub image: GrayImage,
}

/// Which lidar and camera quantities a [`Lidar2CamSample::scene`] pairs.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum MiChannels {
    /// Lidar intensity against image intensity.
    Intensity,
    /// Lidar ring edge strength (range jumps and reflectance steps) against image gradient
    /// magnitude (see [`crate::graph::factors::mutual_information_channels`]).
    Edges,
}

/// Parses `calib.txt` into `(camera, T_cam_lidar)`.
pub fn parse_calib_txt(text: &str) -> Result<(Camera, SE3), String> {
    let mut k = None;
    let mut d = None;
    let mut t = None;
    for (n, line) in text.lines().enumerate() {
        let Some((key, rest)) = line.split_once(':') else {
            continue;
        };
        let values: Result<Vec<f64>, _> = rest.split_whitespace().map(str::parse).collect();
        let values = values.map_err(|e| format!("calib.txt line {}: {e}", n + 1))?;
        match key.trim() {
            "K" => k = Some(values),
            "D" => d = Some(values),
            "T" => t = Some(values),
            _ => {}
        }
    }
    let (Some(k), Some(d), Some(t)) = (k, d, t) else {
        return Err("calib.txt: expected lines K:, D: and T:".into());
    };
    if k.len() != 9 || !(4..=5).contains(&d.len()) || t.len() != 12 {
        return Err(format!(
            "calib.txt: expected 9 K, 4 or 5 D and 12 T values, found {}, {}, {}",
            k.len(),
            d.len(),
            t.len()
        ));
    }
    let k3 = d.get(4).copied().unwrap_or(0.0);
    let camera = Camera::from_kalibr(
        "pinhole-radtan",
        &[k[0], k[4], k[2], k[5], d[0], d[1], d[2], d[3], k3],
    )
    .map_err(|e| format!("calib.txt: {e}"))?;
    let r = Matrix3::new(t[0], t[1], t[2], t[4], t[5], t[6], t[8], t[9], t[10]);
    let t_ref = SE3::from_parts(
        SO3::from_matrix(&r).ok_or("calib.txt: T's rotation block is not a rotation")?,
        Vector3::new(t[3], t[7], t[11]),
    );
    Ok((camera, t_ref))
}

impl Lidar2CamSample {
    /// Reads `calib.pcd`, `calib.jpg` and `calib.txt` from `dir`.
    pub fn load(dir: &Path) -> Result<Self, String> {
        let cloud = read_pcd(dir.join("calib.pcd")).map_err(|e| e.to_string())?;
        let image = read_gray_image(&dir.join("calib.jpg")).map_err(|e| e.to_string())?;
        let text = std::fs::read_to_string(dir.join("calib.txt"))
            .map_err(|e| format!("{}: {e}", dir.join("calib.txt").display()))?;
        let (camera, t_ref) = parse_calib_txt(&text)?;
        let raw: Vec<f64> = cloud
            .intensity
            .as_ref()
            .ok_or("calib.pcd has no intensity field")?
            .iter()
            .map(|&v| v as f64)
            .collect();
        let points: Vec<Vector3<f64>> = (0..cloud.len())
            .map(|i| Vector3::new(cloud.x[i], cloud.y[i], cloud.z[i]))
            .collect();
        let rings = ring_indices(&points, cloud.ring.as_deref(), &RingEdgeOptions::default())
            .map_err(|e| e.to_string())?;
        Ok(Lidar2CamSample {
            t_ref,
            camera,
            points,
            intensities: normalise_intensities(&raw),
            rings,
            image,
        })
    }

    /// The MI scene of `channels`, restricted to the points at least 1 m in front of the
    /// camera at the reference (the others cannot project into the image for any start
    /// within a few degrees). `Edges` uses a gradient blur of `sigma_px`.
    pub fn scene(&self, channels: MiChannels, sigma_px: f64) -> MiScene {
        let (values, map) = match channels {
            MiChannels::Intensity => (self.intensities.clone(), self.image.clone()),
            MiChannels::Edges => (
                ring_edge_strength(
                    &self.points,
                    &self.rings,
                    Some(&self.intensities),
                    &RingEdgeOptions::default(),
                ),
                gradient_magnitude(&self.image, sigma_px),
            ),
        };
        let keep: Vec<usize> = (0..self.points.len())
            .filter(|&i| self.t_ref.act(&self.points[i]).z > 1.0)
            .collect();
        MiScene {
            points: keep.iter().map(|&i| self.points[i]).collect(),
            intensities: keep.iter().map(|&i| values[i]).collect(),
            map,
        }
    }
}

/// `(T_cam_lidar reference, camera with the reference intrinsics, the intensity scene)`.
pub fn lidar2cam_scene(dir: &Path) -> Result<(SE3, Camera, MiScene), String> {
    let s = Lidar2CamSample::load(dir)?;
    let scene = s.scene(MiChannels::Intensity, 0.0);
    Ok((s.t_ref, s.camera, scene))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn calib_txt_parses_as_upstream_reads_it() {
        let text = "K: 2152.8 0 971.3 0 2155.5 605.9 0 0 1\nD: -0.1192 0.162 0.00073985 0.0014\n\
                    T: 0 -1 0 0.1 0 0 -1 0.2 1 0 0 0.3\n";
        let (camera, t) = parse_calib_txt(text).unwrap();
        let params = crate::geometry::camera::CameraModel::params(&camera);
        assert_eq!(
            params.as_slice()[..5],
            [2152.8, 2155.5, 971.3, 605.9, -0.1192]
        );
        assert_eq!(params[8], 0.0);
        // Lidar x (forward) is the camera's z.
        let p = t.act(&Vector3::new(1.0, 0.0, 0.0));
        assert!((p - Vector3::new(0.1, 0.2, 1.3)).norm() < 1e-12);
        assert!(parse_calib_txt("K: 1 2\nD: 0 0 0 0\nT: 1").is_err());
        assert!(parse_calib_txt("K: 1 x 3").is_err());
    }
}
