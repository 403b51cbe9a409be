//! A synthetic line bundle adjustment (issue 3's validation problem): two `pinhole-radtan`
//! cameras on a rig, a planar grid target of 12 model lines (6 along x, 6 along y), seen at `num_views`
//! target poses; each detected line is a few distorted pixels along the edge's image with
//! isotropic noise. Intrinsics and distortion of both cameras and the extrinsic of the
//! second camera are estimated (calibration variables); the target poses are eliminated by
//! the Schur complement. The first camera is the rig frame, which fixes the gauge.
//!
//! Used by tests, the `line_ba` example and the `line_ba` bench; not a calibration feature.

use nalgebra::{DVector, Vector2, Vector3};

use super::rng::SplitMix64;
use crate::geometry::camera::{CameraModel, CameraModelKind};
use crate::geometry::{SE3, SO3};
use crate::graph::factors::line_reprojection::LineReprojectionFactor;
use crate::graph::{Key, Loss, NoiseModel, Problem};

/// Image size of both cameras `[width, height]` (px).
pub const RESOLUTION: [f64; 2] = [1280.0, 720.0];
/// Points sampled along each visible edge.
pub const POINTS_PER_LINE: usize = 6;
/// Planar grid target size `[width, height]` (m).
pub const TARGET_SIZE_M: [f64; 2] = [0.8, 0.6];

/// The camera names; `cam0` is the rig frame.
pub const CAMERAS: [&str; 2] = ["cam0", "cam1"];

/// True values of a scenario.
#[derive(Clone, Debug)]
pub struct Truth {
    /// `[fx, fy, cx, cy, k1, k2, p1, p2, k3]` per camera.
    pub intrinsics: [DVector<f64>; 2],
    /// `T_rig_cam1`.
    pub t_rig_cam1: SE3,
    /// `T_rig_target` per view.
    pub target_poses: Vec<SE3>,
}

/// The 12 model lines of the planar grid target (6 along x, 6 along y, in its z = 0 plane;
/// target frame, metres, centred on the origin) — the lines of a checkerboard's grid.
pub fn target_lines() -> Vec<[Vector3<f64>; 2]> {
    let [w, h] = TARGET_SIZE_M.map(|s| s / 2.0);
    let mut lines = Vec::new();
    for i in 0..6 {
        let y = -h + 2.0 * h * i as f64 / 5.0;
        lines.push([Vector3::new(-w, y, 0.0), Vector3::new(w, y, 0.0)]);
    }
    for i in 0..6 {
        let x = -w + 2.0 * w * i as f64 / 5.0;
        lines.push([Vector3::new(x, -h, 0.0), Vector3::new(x, h, 0.0)]);
    }
    lines
}

/// The true scene of `num_views` views.
pub fn truth(num_views: usize) -> Truth {
    let mut rng = SplitMix64(0x11_5EED);
    let target_poses = (0..num_views)
        .map(|_| {
            let rot = SO3::from_quaternion(rng.rotation(35f64.to_radians()));
            let t = Vector3::new(
                rng.uniform(-0.25, 0.35),
                rng.uniform(-0.15, 0.15),
                rng.uniform(1.4, 2.2),
            );
            SE3::from_parts(rot, t)
        })
        .collect();
    Truth {
        intrinsics: [
            DVector::from_vec(vec![
                900.0, 905.0, 642.0, 358.0, -0.25, 0.08, 0.0008, -0.0006, -0.01,
            ]),
            DVector::from_vec(vec![
                910.0, 908.0, 630.0, 365.0, -0.22, 0.06, -0.0005, 0.0007, -0.005,
            ]),
        ],
        t_rig_cam1: SE3::from_xyz_rpy_deg([0.2, 0.01, -0.005], [1.0, -2.0, 0.5]),
        target_poses,
    }
}

fn intrinsics_key(cam: usize) -> Key {
    Key::intrinsics(CAMERAS[cam])
}

/// `T_rig_cam1`'s key.
pub fn extrinsic_key() -> Key {
    Key::extrinsic(CAMERAS[1])
}

/// The keys of the calibration variables: both intrinsics and `T_rig_cam1`.
pub fn calibration_keys() -> Vec<Key> {
    vec![intrinsics_key(0), intrinsics_key(1), extrinsic_key()]
}

/// `cam`'s intrinsics key.
pub fn intrinsics(cam: usize) -> Key {
    intrinsics_key(cam)
}

fn perturb(rng: &mut SplitMix64, t: &SE3, angle: f64, dist: f64) -> SE3 {
    let axis = Vector3::new(rng.normal(), rng.normal(), rng.normal()).normalize();
    let dir = Vector3::new(rng.normal(), rng.normal(), rng.normal()).normalize();
    let d = SE3::from_parts(SO3::exp(&(axis * angle)), dir * dist);
    t.compose(&d)
}

/// Builds the problem: measurements with noise from `noise_seed` (σ = `sigma_px`), start
/// perturbed by 5 % in focal length, distortion zero, principal point at the image centre,
/// and every pose (extrinsic and target) by 10° and 10 cm about random axes.
pub fn build(truth: &Truth, sigma_px: f64, noise_seed: u64) -> Problem {
    let mut rng = SplitMix64(noise_seed);
    let kind = CameraModelKind::PinholeRadtan;
    let cams: Vec<_> = truth
        .intrinsics
        .iter()
        .map(|k| kind.build(k.as_slice()).expect("true intrinsics are valid"))
        .collect();
    let mut p = Problem::new();
    for (c, k) in truth.intrinsics.iter().enumerate() {
        let mut start = DVector::zeros(9);
        start[0] = k[0] * 1.05;
        start[1] = k[1] * 1.05;
        start[2] = (RESOLUTION[0] - 1.0) / 2.0;
        start[3] = (RESOLUTION[1] - 1.0) / 2.0;
        p.insert(intrinsics_key(c), start);
        p.set_coordinate_names(&intrinsics_key(c), kind.param_names())
            .expect("9 names for 9 parameters");
    }
    let angle = 10f64.to_radians();
    p.insert(
        extrinsic_key(),
        perturb(&mut rng, &truth.t_rig_cam1, angle, 0.1),
    );
    p.set_coordinate_names(&extrinsic_key(), &["x", "y", "z", "rx", "ry", "rz"])
        .expect("6 names");
    let edges = target_lines();
    let noise = NoiseModel::isotropic(sigma_px).expect("σ > 0");
    for (v, t_rig_target) in truth.target_poses.iter().enumerate() {
        let key = Key::TargetPose(v as u32);
        p.insert(key.clone(), perturb(&mut rng, t_rig_target, angle, 0.1));
        p.set_eliminated(&key).expect("just inserted");
        for (c, cam) in cams.iter().enumerate() {
            let t_rig_cam = if c == 0 {
                SE3::IDENTITY
            } else {
                truth.t_rig_cam1
            };
            let t_cam_target = t_rig_cam.inverse().compose(t_rig_target);
            for edge in &edges {
                let mut observed = Vec::new();
                for i in 0..POINTS_PER_LINE {
                    let s = 0.05 + 0.9 * i as f64 / (POINTS_PER_LINE - 1) as f64;
                    let pt = t_cam_target.act(&(edge[0] + s * (edge[1] - edge[0])));
                    let Some(px) = cam.project(&pt) else { continue };
                    let noisy = px + Vector2::new(rng.normal(), rng.normal()) * sigma_px;
                    if (0.0..RESOLUTION[0]).contains(&noisy.x)
                        && (0.0..RESOLUTION[1]).contains(&noisy.y)
                    {
                        observed.push(noisy);
                    }
                }
                if observed.len() < 2 {
                    continue;
                }
                let factor = LineReprojectionFactor::new(
                    kind,
                    intrinsics_key(c),
                    (c == 1).then(extrinsic_key),
                    key.clone(),
                    *edge,
                    observed,
                )
                .expect("synthetic lines and observations are valid");
                p.add_factor(Box::new(factor), noise.clone(), Loss::Trivial)
                    .expect("variables inserted above");
            }
        }
    }
    p
}
