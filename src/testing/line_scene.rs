//! Synthetic single-view line scenes of LECalib's simulation protocol (issue 7): a
//! 1280×720 pinhole camera with `f = 1650` px, a target 1–3 m away carrying `n` model lines,
//! planar (in the target's `z = 0` plane, tilted 10–45° from fronto-parallel) or non-planar
//! (endpoints at depths within ±25 % of the target distance), and their endpoints observed
//! with isotropic Gaussian pixel noise.
//!
//! Every endpoint is drawn as a pixel inside the image (20 px margin) and back-projected onto
//! the target plane or to a random depth, so every line is fully visible; lines shorter than
//! 100 px are redrawn. [`paper_view`] and [`LineScene::observe_uniform`] draw views and noise
//! as the seed paper's own simulation code does. Used by the `line_protocol` example and by
//! the line initialiser tests; not a calibration feature.

use nalgebra::{Matrix3, Quaternion, UnitQuaternion, Vector2, Vector3};

use super::rng::SplitMix64;
use crate::geometry::camera::{Camera, CameraModel};
use crate::geometry::{SE3, SO3};
use crate::init::LineObservation;

/// Image size `[width, height]` (px).
pub const RESOLUTION: [u32; 2] = [1280, 720];
/// Focal length of the protocol camera (px), `fx = fy`.
pub const FOCAL_PX: f64 = 1650.0;
/// Principal point of the protocol camera: the image centre in OpenCV pixels.
pub const PRINCIPAL_POINT: [f64; 2] = [639.5, 359.5];

/// The protocol camera's `K`.
pub fn k_true() -> Matrix3<f64> {
    Matrix3::new(
        FOCAL_PX,
        0.0,
        PRINCIPAL_POINT[0],
        0.0,
        FOCAL_PX,
        PRINCIPAL_POINT[1],
        0.0,
        0.0,
        1.0,
    )
}

/// One view: the target pose, the model lines and their noise-free endpoint pixels.
#[derive(Clone, Debug)]
pub struct LineScene {
    /// Camera intrinsics.
    pub k: Matrix3<f64>,
    /// True `T_cam_target`.
    pub t_cam_target: SE3,
    /// Model lines (target frame, m).
    pub model: Vec<[Vector3<f64>; 2]>,
    /// Their endpoints' true pixels.
    pub endpoints_px: Vec<[Vector2<f64>; 2]>,
}

impl LineScene {
    /// The observations with independent `N(0, sigma_px²)` noise on each endpoint
    /// coordinate.
    pub fn observe(&self, sigma_px: f64, rng: &mut SplitMix64) -> Vec<LineObservation> {
        self.observe_with(|| Vector2::new(rng.normal(), rng.normal()) * sigma_px)
    }

    /// The observations with the seed paper's noise (LECalib's `gendata_both.m`,
    /// `b·rand(2, n)`): each endpoint coordinate plus an independent draw uniform in
    /// `[0, b_px]` (mean `b/2`, standard deviation `b/√12 ≈ 0.29 b`).
    pub fn observe_uniform(&self, b_px: f64, rng: &mut SplitMix64) -> Vec<LineObservation> {
        self.observe_with(|| Vector2::new(rng.uniform(0.0, 1.0), rng.uniform(0.0, 1.0)) * b_px)
    }

    /// The endpoints, each plus one draw of `noise`, line by line.
    fn observe_with(&self, mut noise: impl FnMut() -> Vector2<f64>) -> Vec<LineObservation> {
        self.model
            .iter()
            .zip(&self.endpoints_px)
            .map(|(m, e)| LineObservation {
                model: *m,
                points: e.iter().map(|p| p + noise()).collect(),
            })
            .collect()
    }
}

/// A view drawn as the seed paper's non-planar generator (LECalib's `gendata_both.m`) does,
/// for a camera `k` with an image of `resolution = [width, height]` px: every endpoint a
/// pixel uniform over the whole image, back-projected to a depth uniform in
/// `depths = [d_min, d_max]` (m); a uniformly random rotation and the target origin uniform
/// in `[0, d_min/2]³` (m). Lines are not redrawn, so some are short.
pub fn paper_view(
    rng: &mut SplitMix64,
    k: &Matrix3<f64>,
    resolution: [u32; 2],
    depths: [f64; 2],
    num_lines: usize,
) -> LineScene {
    let [d_min, d_max] = depths;
    // Uniform on SO(3): a normalised 4-D Gaussian quaternion.
    let q = Quaternion::new(rng.normal(), rng.normal(), rng.normal(), rng.normal());
    let rot = SO3::from_quaternion(UnitQuaternion::from_quaternion(q));
    let t = Vector3::new(
        rng.uniform(0.0, d_min / 2.0),
        rng.uniform(0.0, d_min / 2.0),
        rng.uniform(0.0, d_min / 2.0),
    );
    let t_cam_target = SE3::from_parts(rot, t);
    let k_inv = k
        .try_inverse()
        .expect("the scene's K has positive focal lengths");
    let [w, h] = resolution.map(f64::from);
    let mut endpoint = || {
        let px = Vector2::new(rng.uniform(0.0, w), rng.uniform(0.0, h));
        let d = rng.uniform(d_min, d_max);
        (px, t_cam_target.inverse_act(&(k_inv * px.push(1.0) * d)))
    };
    let mut model = Vec::with_capacity(num_lines);
    let mut endpoints_px = Vec::with_capacity(num_lines);
    for _ in 0..num_lines {
        let (pa, a) = endpoint();
        let (pb, b) = endpoint();
        model.push([a, b]);
        endpoints_px.push([pa, pb]);
    }
    LineScene {
        k: *k,
        t_cam_target,
        model,
        endpoints_px,
    }
}

/// A random view of the protocol (see the module docs) with `num_lines` lines, seen by `k`.
pub fn random_view(
    rng: &mut SplitMix64,
    k: &Matrix3<f64>,
    planar: bool,
    num_lines: usize,
) -> LineScene {
    let distance = rng.uniform(1.0, 3.0);
    let tilt_axis = {
        let a = rng.uniform(0.0, std::f64::consts::TAU);
        Vector3::new(a.cos(), a.sin(), 0.0)
    };
    let tilt = rng.uniform(10f64.to_radians(), 45f64.to_radians());
    let spin = rng.uniform(0.0, std::f64::consts::TAU);
    let rot = SO3::exp(&(tilt_axis * tilt)).compose(&SO3::exp(&(Vector3::z() * spin)));
    let t_cam_target = SE3::from_parts(rot, Vector3::new(0.0, 0.0, distance));
    random_view_at(rng, k, planar, num_lines, &t_cam_target)
}

/// As [`random_view`], at a given target pose (its origin must be in front of the camera).
pub fn random_view_at(
    rng: &mut SplitMix64,
    k: &Matrix3<f64>,
    planar: bool,
    num_lines: usize,
    t_cam_target: &SE3,
) -> LineScene {
    let k_inv = k
        .try_inverse()
        .expect("the scene's K has positive focal lengths");
    let normal = t_cam_target.rotation().act(&Vector3::z());
    let origin = *t_cam_target.translation();
    let distance = origin.z;
    let [w, h] = RESOLUTION.map(f64::from);
    let endpoint = |rng: &mut SplitMix64| -> (Vector2<f64>, Vector3<f64>) {
        let px = Vector2::new(rng.uniform(20.0, w - 21.0), rng.uniform(20.0, h - 21.0));
        let ray = k_inv * px.push(1.0);
        let depth = if planar {
            normal.dot(&origin) / normal.dot(&ray)
        } else {
            distance * rng.uniform(0.75, 1.25)
        };
        let mut x = t_cam_target.inverse_act(&(ray * depth));
        if planar {
            x.z = 0.0;
        }
        // The pixel of the stored model point (planar: z snapped to exactly 0).
        let p = k * t_cam_target.act(&x);
        (p.xy() / p.z, x)
    };
    let mut model = Vec::with_capacity(num_lines);
    let mut endpoints_px = Vec::with_capacity(num_lines);
    while model.len() < num_lines {
        let (pa, a) = endpoint(rng);
        let (pb, b) = endpoint(rng);
        if (pa - pb).norm() < 100.0 {
            continue;
        }
        model.push([a, b]);
        endpoints_px.push([pa, pb]);
    }
    LineScene {
        k: *k,
        t_cam_target: *t_cam_target,
        model,
        endpoints_px,
    }
}

/// Observations of the model lines `model` (target frame, m) in every view `t_cam_target`
/// by `camera`, distortion included: `samples ≥ 2` evenly spaced points of each line
/// (endpoints included) with independent `N(0, sigma_px²)` noise on each coordinate. A line
/// with a point behind the camera is left out of its view.
pub fn observe_lines(
    camera: &Camera,
    model: &[[Vector3<f64>; 2]],
    t_cam_target: &[SE3],
    samples: usize,
    sigma_px: f64,
    rng: &mut SplitMix64,
) -> Vec<Vec<LineObservation>> {
    let samples = samples.max(2);
    t_cam_target
        .iter()
        .map(|t| {
            model
                .iter()
                .filter_map(|m| {
                    let points: Option<Vec<Vector2<f64>>> = (0..samples)
                        .map(|i| {
                            let s = i as f64 / (samples - 1) as f64;
                            let x = m[0] * (1.0 - s) + m[1] * s;
                            camera
                                .project(&t.act(&x))
                                .map(|p| p + Vector2::new(rng.normal(), rng.normal()) * sigma_px)
                        })
                        .collect();
                    points.map(|points| LineObservation { model: *m, points })
                })
                .collect()
        })
        .collect()
}
