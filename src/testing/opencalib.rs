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

use crate::geometry::camera::{Camera, CameraModel};
use crate::geometry::{SE3, SO3};
use crate::graph::factors::mutual_information::{
    MiError, MiScene, MutualInformation, normalise_intensities,
};
use crate::graph::factors::mutual_information_channels::{gradient_magnitude, ring_edge_strength};
use crate::init::mi_refine::{MiRefineOptions, MiRefineResult, refine_mi};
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
    /// Lidar intensity against the image intensity after [`local_contrast`] (scale
    /// `sigma_px` of [`Lidar2CamSample::scene`]): the image's large-scale brightness (sky on
    /// one side, shaded trees on the other) is removed, so MI cannot gain by sliding whole
    /// groups of points of one reflectance onto a bright or dark region.
    LocalContrast,
}

/// Local contrast normalisation: `½ + ½ tanh((I − μ) / (2 s + 0.01))`, with `μ` and `s` the
/// Gaussian-weighted mean and standard deviation of `I` at scale `sigma_px` (`s` from
/// `G * I² − μ²`). The result is in `(0, 1)`: 0.5 where the pixel equals its surroundings,
/// towards 1 (0) where it is brighter (darker) than them by more than about two local
/// standard deviations; the constant 0.01 keeps flat regions (sky) from amplifying noise.
pub fn local_contrast(image: &GrayImage, sigma_px: f64) -> GrayImage {
    let mean = image.gaussian_blur(sigma_px);
    let mut squares = image.clone();
    for v in &mut squares.data {
        *v *= *v;
    }
    let mean_sq = squares.gaussian_blur(sigma_px);
    let mut out = image.clone();
    for ((o, m), m2) in out.data.iter_mut().zip(&mean.data).zip(&mean_sq.data) {
        let sd = (m2 - m * m).max(0.0).sqrt();
        *o = 0.5 + 0.5 * ((*o - m) / (2.0 * sd + 0.01)).tanh();
    }
    out
}

/// `objective` restricted to the points that project inside the image shrunk by `margin_px`
/// on every side at `pose`. With a margin of `f · tan(θ)` the same points stay in the image
/// for every rotation within about `θ` of `pose`, so every pose of a search is scored on the
/// same points (no overlap bias: MI of a subset that shrinks as points leave the image can
/// grow). Unlike [`MutualInformation::restricted_to_view`] the margin is in pixels, the same
/// on all four sides.
pub fn fixed_view(objective: &MutualInformation, pose: &SE3, margin_px: f64) -> MutualInformation {
    let mut o = objective.clone();
    for scene in &mut o.scenes {
        let (w, h) = (scene.map.width as f64, scene.map.height as f64);
        let keep: Vec<usize> = (0..scene.points.len().min(scene.intensities.len()))
            .filter(|&i| {
                let pc = pose.act(&scene.points[i]);
                pc.z > 0.05
                    && objective.camera.project(&pc).is_some_and(|q| {
                        q.x >= margin_px
                            && q.y >= margin_px
                            && q.x <= w - 1.0 - margin_px
                            && q.y <= h - 1.0 - margin_px
                    })
            })
            .collect();
        scene.points = keep.iter().map(|&i| scene.points[i]).collect();
        scene.intensities = keep.iter().map(|&i| scene.intensities[i]).collect();
    }
    o
}

/// Multi-start MI ascent over a rotation grid: [`refine_mi`] with `options` from
/// `start ⊕ (0, R(roll, pitch, yaw))` for every roll, pitch, yaw in
/// `{−n·step, …, 0, …, n·step}` degrees (`n = ⌊half_range/step⌋`, at most 10), and the
/// result with the highest final MI (ties keep the earlier grid point: deterministic).
/// Every start is scored by the same fine objective after its own ascent, so the search
/// compares local maxima of MI rather than MI at grid points (which, on a single real frame,
/// is dominated by the grid point's distance to the nearest maximum). Cost: `(2n+1)³`
/// ascents.
pub fn grid_multi_start(
    objective: &MutualInformation,
    start: &SE3,
    half_range_deg: f64,
    step_deg: f64,
    options: &MiRefineOptions,
) -> Result<MiRefineResult, MiError> {
    let n = if step_deg > 0.0 && half_range_deg.is_finite() {
        ((half_range_deg / step_deg).floor().max(0.0) as i64).min(10)
    } else {
        0
    };
    let mut best: Option<MiRefineResult> = None;
    let mut last_error = None;
    for i in -n..=n {
        for j in -n..=n {
            for k in -n..=n {
                let rpy = [i, j, k].map(|v| v as f64 * step_deg);
                let p0 = start.compose(&SE3::from_xyz_rpy_deg([0.0; 3], rpy));
                match refine_mi(objective, &p0, options) {
                    Ok(r) if best.as_ref().is_none_or(|b| r.mi > b.mi) => best = Some(r),
                    Ok(_) => {}
                    Err(e) => last_error = Some(e),
                }
            }
        }
    }
    best.ok_or(last_error.unwrap_or(MiError::TooFewPoints { used: 0 }))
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
    /// within a few degrees). `Edges` uses a gradient blur of `sigma_px`, `LocalContrast`
    /// a [`local_contrast`] scale of `sigma_px`.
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
            MiChannels::LocalContrast => (
                self.intensities.clone(),
                local_contrast(&self.image, sigma_px),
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

    /// A bright square on a dark background, and a uniform image: just inside the square's
    /// edge maps above ½, just outside below ½, far from it and on a flat image to ½.
    #[test]
    fn local_contrast_removes_the_mean_and_keeps_the_step() {
        let mut img = GrayImage::new(60, 60);
        for y in 20..40 {
            for x in 20..40 {
                img.data[y * 60 + x] = 0.8;
            }
        }
        for v in &mut img.data {
            *v += 0.1;
        }
        let l = local_contrast(&img, 4.0);
        assert!(l.at(22, 30) > 0.6, "{}", l.at(22, 30));
        assert!(l.at(17, 30) < 0.4, "{}", l.at(17, 30));
        assert!((l.at(5, 5) - 0.5).abs() < 1e-3);
        let mut flat = GrayImage::new(10, 10);
        flat.data.iter_mut().for_each(|v| *v = 0.3);
        assert!(
            local_contrast(&flat, 3.0)
                .data
                .iter()
                .all(|v| (v - 0.5).abs() < 1e-4)
        );
    }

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
