//! Point-to-line factor: a lidar edge point on a target edge.
//!
//! # Residual (metres, 2)
//! A lidar point `p` (lidar frame) lies on the target edge through `c` with unit direction `u`
//! (target frame). With `q = T_target_lidar · p` from the pose chain [`LidarToTarget`] and a
//! fixed orthonormal basis `(b₁, b₂)` of the plane orthogonal to `u` (chosen once, when the
//! factor is built: `b₁ = normalise(u × e)` for the coordinate axis `e` least aligned with
//! `u`, `b₂ = u × b₁`),
//!
//! ```text
//! r = [b₁ᵀ(q − c); b₂ᵀ(q − c)],      ∂r/∂ξₖ = [b₁ᵀ; b₂ᵀ] ∂q/∂ξₖ
//! ```
//!
//! so `‖r‖` is the distance from `q` to the line, and `r` has two residuals rather than the
//! rank-2 three of `(I − uuᵀ)(q − c)`.

use nalgebra::{DMatrix, Matrix2x3, Matrix3x6, Vector3};

use super::lidar_target_chain::LidarToTarget;
use crate::graph::{Factor, FactorError, Key, Values};

/// A lidar point against a target edge line (see the module documentation).
#[derive(Clone, Debug, PartialEq)]
pub struct PointToLineFactor {
    /// The lidar point, metres, lidar frame.
    pub point: Vector3<f64>,
    /// A point of the line, metres, target frame.
    pub line_point: Vector3<f64>,
    /// Unit direction of the line, target frame.
    pub direction: Vector3<f64>,
    /// Rows `b₁ᵀ`, `b₂ᵀ`: the orthonormal basis of the complement of `direction`.
    basis: Matrix2x3<f64>,
    chain: LidarToTarget,
}

impl PointToLineFactor {
    /// A factor for lidar point `point` on the target-frame line through `line_point` with
    /// direction `direction` (normalised here), through `chain`. `None` when the direction has
    /// zero or non-finite length or a coordinate is not finite.
    pub fn new(
        point: Vector3<f64>,
        line_point: Vector3<f64>,
        direction: Vector3<f64>,
        chain: LidarToTarget,
    ) -> Option<Self> {
        let norm = direction.norm();
        let finite = point.iter().chain(line_point.iter()).all(|v| v.is_finite());
        if !(finite && norm.is_finite() && norm > 0.0) {
            return None;
        }
        let u = direction / norm;
        let e = Vector3::ith(u.iamin(), 1.0);
        let b1 = u.cross(&e).normalize();
        let b2 = u.cross(&b1);
        Some(PointToLineFactor {
            point,
            line_point,
            direction: u,
            basis: Matrix2x3::from_rows(&[b1.transpose(), b2.transpose()]),
            chain,
        })
    }
}

impl Factor for PointToLineFactor {
    fn keys(&self) -> &[Key] {
        self.chain.keys()
    }

    fn residual_dim(&self) -> usize {
        2
    }

    fn evaluate(
        &self,
        values: &Values,
        residual: &mut [f64],
        jacobians: Option<&mut [DMatrix<f64>]>,
    ) -> Result<(), FactorError> {
        let mut dq: Vec<Matrix3x6<f64>> = vec![];
        let want = jacobians.is_some();
        let q = self
            .chain
            .transform(values, &self.point, want.then_some(&mut dq))?;
        let r = self.basis * (q - self.line_point);
        residual[0] = r[0];
        residual[1] = r[1];
        if let Some(jac) = jacobians {
            for (j, block) in jac.iter_mut().zip(&dq) {
                let b = self.basis * block;
                for row in 0..2 {
                    for c in 0..6 {
                        j[(row, c)] = b[(row, c)];
                    }
                }
            }
        }
        Ok(())
    }

    fn kind(&self) -> &'static str {
        "point-to-line"
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::SE3;
    use crate::graph::factors::point_to_plane::tests::{check_jacobians, random_pose};
    use crate::testing::rng::SplitMix64;

    #[test]
    fn residual_norm_is_the_distance_to_the_edge() {
        let mut values = Values::new();
        let t_ref_target = SE3::from_xyz_rpy_deg([1.0, 2.0, 0.5], [15.0, 25.0, -60.0]);
        values.insert(Key::TargetPose(1), t_ref_target);
        // the lidar is the reference; the edge is the target's x-parallel edge at y = z = 0.2
        let c = Vector3::new(0.0, 0.2, 0.2);
        let u = Vector3::new(3.0, 0.0, 0.0);
        let q_target = Vector3::new(0.7, 0.2 + 0.03, 0.2 - 0.04);
        let p = t_ref_target.act(&q_target);
        let f = PointToLineFactor::new(p, c, u, LidarToTarget::via_reference(None, 1)).unwrap();
        let mut r = [0.0; 2];
        f.evaluate(&values, &mut r, None).unwrap();
        assert!(((r[0] * r[0] + r[1] * r[1]).sqrt() - 0.05).abs() < 1e-12);
        assert!((f.basis * f.direction).norm() < 1e-15);
        assert!((f.basis * f.basis.transpose() - nalgebra::Matrix2::identity()).norm() < 1e-15);
        assert!(PointToLineFactor::new(p, c, Vector3::zeros(), f.chain.clone()).is_none());
    }

    #[test]
    fn jacobians_match_central_differences_over_random_configurations() {
        let mut rng = SplitMix64(12);
        for trial in 0..20 {
            let mut values = Values::new();
            values.insert(Key::extrinsic("lidar"), random_pose(&mut rng));
            values.insert(Key::extrinsic("cam"), random_pose(&mut rng));
            values.insert(Key::TargetPose(2), random_pose(&mut rng));
            let v = |rng: &mut SplitMix64| Vector3::new(rng.normal(), rng.normal(), rng.normal());
            let chain = match trial % 3 {
                0 => LidarToTarget::via_reference(Some("lidar"), 2),
                1 => LidarToTarget::via_camera(Some("lidar"), Some("cam"), 2),
                _ => LidarToTarget::via_camera(Some("lidar"), None, 2),
            };
            let f =
                PointToLineFactor::new(v(&mut rng) * 3.0, v(&mut rng), v(&mut rng), chain).unwrap();
            check_jacobians(&f, &values);
        }
    }
}
