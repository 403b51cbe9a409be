//! Synthetic lidar–camera registration problems: a box target seen at several poses, lidar
//! points on its faces and edges with Gaussian noise. Used by the SDP initialiser's tests,
//! its example (LCE-Calib's noise protocol) and its benchmark.

use nalgebra::{Isometry3, Point3, Translation3, Vector3};

use super::rng::SplitMix64;
use crate::init::PoseTerms;

/// How a synthetic problem is drawn.
#[derive(Clone, Debug)]
pub struct BoxScene {
    /// Box size, metres.
    pub size_m: Vector3<f64>,
    /// Number of target poses.
    pub views: usize,
    /// Points per visible face and view.
    pub points_per_face: usize,
    /// Points per visible edge (between two visible faces) and view; 0 for planes only.
    pub points_per_edge: usize,
    /// Isotropic Gaussian noise on every lidar point, metres.
    pub sigma_m: f64,
}

impl Default for BoxScene {
    fn default() -> Self {
        BoxScene {
            size_m: Vector3::new(0.6, 0.4, 0.3),
            views: 10,
            points_per_face: 40,
            points_per_edge: 0,
            sigma_m: 0.02,
        }
    }
}

/// A random `T_cam_lidar`: any orientation, up to 1 m away in each axis.
pub fn random_extrinsic(rng: &mut SplitMix64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(
            rng.uniform(-1.0, 1.0),
            rng.uniform(-1.0, 1.0),
            rng.uniform(-1.0, 1.0),
        ),
        rng.rotation(std::f64::consts::PI),
    )
}

impl BoxScene {
    /// Draws the target poses (1.5–3 m in front of the camera, any orientation) and the lidar
    /// points, and stacks them as point-to-plane (faces) and point-to-line (edges) terms with
    /// weight `1/σ²` for the registration `q_cam = T_cam_lidar · p_lidar`.
    pub fn terms(&self, rng: &mut SplitMix64, t_cam_lidar: &Isometry3<f64>) -> PoseTerms {
        let t_lidar_cam = t_cam_lidar.inverse();
        let size = self.size_m;
        let weight = 1.0 / (self.sigma_m * self.sigma_m).max(1e-6);
        let mut terms = PoseTerms::new();
        for _ in 0..self.views {
            let t_cam_target = Isometry3::from_parts(
                Translation3::new(
                    rng.uniform(-0.5, 0.5),
                    rng.uniform(-0.3, 0.3),
                    rng.uniform(1.5, 3.0),
                ),
                rng.rotation(std::f64::consts::PI),
            );
            // Faces with outward normal ±e_axis (target frame) that face the camera.
            let mut visible: Vec<Vector3<f64>> = Vec::new();
            for axis in 0..3 {
                for sign in [-1.0, 1.0] {
                    let n_t = Vector3::ith(axis, sign);
                    let centre_c = t_cam_target * Point3::from(n_t.component_mul(&size) * 0.5);
                    if (t_cam_target.rotation * n_t).dot(&centre_c.coords) < 0.0 {
                        visible.push(n_t);
                    }
                }
            }
            let observe = |p_t: Vector3<f64>, rng: &mut SplitMix64| {
                let p_c = t_cam_target * Point3::from(p_t);
                let noise = Vector3::new(rng.normal(), rng.normal(), rng.normal()) * self.sigma_m;
                (t_lidar_cam * p_c).coords + noise
            };
            for n_t in &visible {
                let axis = n_t.iamax();
                let n_c = t_cam_target.rotation * n_t;
                let centre_c = t_cam_target * Point3::from(n_t.component_mul(&size) * 0.5);
                let d_c = -n_c.dot(&centre_c.coords);
                for _ in 0..self.points_per_face {
                    let mut p_t = n_t.component_mul(&size) * 0.5;
                    for other in (0..3).filter(|&o| o != axis) {
                        p_t[other] = rng.uniform(-0.5, 0.5) * size[other];
                    }
                    let p_l = observe(p_t, rng);
                    terms.add_point_to_plane(&p_l, &n_c, d_c, weight);
                }
            }
            // Edges shared by two visible faces.
            for (i, a) in visible.iter().enumerate() {
                for b in &visible[i + 1..] {
                    if a.dot(b).abs() > 0.5 {
                        continue; // opposite faces share no edge
                    }
                    let along = a.cross(b).iamax();
                    let base = (a + b).component_mul(&size) * 0.5;
                    let u_c = t_cam_target.rotation * Vector3::ith(along, 1.0);
                    let c_c = (t_cam_target * Point3::from(base)).coords;
                    for _ in 0..self.points_per_edge {
                        let mut p_t = base;
                        p_t[along] = rng.uniform(-0.5, 0.5) * size[along];
                        let p_l = observe(p_t, rng);
                        terms.add_point_to_line(&p_l, &c_c, &u_c, weight);
                    }
                }
            }
        }
        terms
    }
}
