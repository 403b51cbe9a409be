//! Point-to-plane factor: a lidar point on a target face.
//!
//! # Residual (metres, 1)
//! A lidar point `p` (lidar frame) lies on the face `nᵀx + d = 0` of the target (target frame,
//! `‖n‖ = 1`). With `q = T_target_lidar · p` from the pose chain [`LidarToTarget`]
//! (`T_ref_target⁻¹ · T_ref_lidar`, or through a camera),
//!
//! ```text
//! r = nᵀ q + d,      ∂r/∂ξₖ = nᵀ ∂q/∂ξₖ
//! ```
//!
//! for each pose variable `k` of the chain (right perturbation; see [`LidarToTarget`] for
//! `∂q/∂ξₖ`). The residual is signed (positive in front of the face). Whitening by the range
//! noise σ and any robust loss are the graph's business, not the factor's.

use nalgebra::{DMatrix, Matrix3x6, Vector3};

use super::lidar_target_chain::LidarToTarget;
use crate::graph::{Factor, FactorError, Key, Values};

/// A lidar point against a target face (see the module documentation).
#[derive(Clone, Debug, PartialEq)]
pub struct PointToPlaneFactor {
    /// The lidar point, metres, lidar frame.
    pub point: Vector3<f64>,
    /// Unit normal of the face, target frame.
    pub normal: Vector3<f64>,
    /// Offset of the face, metres: the plane is `nᵀx + d = 0`.
    pub d: f64,
    chain: LidarToTarget,
}

impl PointToPlaneFactor {
    /// A factor for lidar point `point` on the target-frame plane `normalᵀx + d = 0`
    /// (normalised here), through `chain`. `None` when the normal has zero or non-finite
    /// length or a coordinate is not finite.
    pub fn new(
        point: Vector3<f64>,
        normal: Vector3<f64>,
        d: f64,
        chain: LidarToTarget,
    ) -> Option<Self> {
        let norm = normal.norm();
        let finite = point.iter().all(|v| v.is_finite()) && d.is_finite();
        (finite && norm.is_finite() && norm > 0.0).then(|| PointToPlaneFactor {
            point,
            normal: normal / norm,
            d: d / norm,
            chain,
        })
    }
}

impl Factor for PointToPlaneFactor {
    fn keys(&self) -> &[Key] {
        self.chain.keys()
    }

    fn residual_dim(&self) -> usize {
        1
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
        residual[0] = self.normal.dot(&q) + self.d;
        if let Some(jac) = jacobians {
            for (j, block) in jac.iter_mut().zip(&dq) {
                let row = self.normal.transpose() * block;
                for c in 0..6 {
                    j[(0, c)] = row[c];
                }
            }
        }
        Ok(())
    }

    fn kind(&self) -> &'static str {
        "point-to-plane"
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    use crate::geometry::{Manifold, SE3};
    use crate::testing::rng::SplitMix64;
    use nalgebra::Vector6;

    pub(crate) fn random_pose(rng: &mut SplitMix64) -> SE3 {
        let xi = Vector6::from_fn(|i, _| {
            if i < 3 {
                rng.uniform(-2.0, 2.0)
            } else {
                rng.uniform(-1.5, 1.5)
            }
        });
        SE3::exp(&xi)
    }

    /// Central differences of `factor` over every key, compared with the analytic Jacobian.
    pub(crate) fn check_jacobians(factor: &dyn Factor, values: &Values) {
        let m = factor.residual_dim();
        let mut r0 = vec![0.0; m];
        let mut jac: Vec<DMatrix<f64>> =
            factor.keys().iter().map(|_| DMatrix::zeros(m, 6)).collect();
        factor.evaluate(values, &mut r0, Some(&mut jac)).unwrap();
        let h = 1e-6;
        for (b, key) in factor.keys().iter().enumerate() {
            for c in 0..6 {
                let mut delta = [0.0; 6];
                let mut rp = vec![0.0; m];
                let mut rm = vec![0.0; m];
                let base = *values.get::<SE3>(key).unwrap();
                let mut v = values.clone();
                delta[c] = h;
                v.insert(key.clone(), base.retract(&delta));
                factor.evaluate(&v, &mut rp, None).unwrap();
                delta[c] = -h;
                v.insert(key.clone(), base.retract(&delta));
                factor.evaluate(&v, &mut rm, None).unwrap();
                for r in 0..m {
                    let numeric = (rp[r] - rm[r]) / (2.0 * h);
                    let err = (numeric - jac[b][(r, c)]).abs();
                    assert!(
                        err < 1e-6 * (1.0 + numeric.abs()),
                        "{key} column {c} residual {r}: analytic {} numeric {numeric}",
                        jac[b][(r, c)]
                    );
                }
            }
        }
    }

    #[test]
    fn residual_is_the_signed_distance_in_the_target_frame() {
        let mut values = Values::new();
        let t_ref_lidar = SE3::from_xyz_rpy_deg([0.1, -0.2, 0.3], [10.0, -5.0, 30.0]);
        let t_ref_target = SE3::from_xyz_rpy_deg([2.0, 0.5, -0.1], [-20.0, 40.0, 5.0]);
        values.insert(Key::extrinsic("lidar"), t_ref_lidar);
        values.insert(Key::TargetPose(0), t_ref_target);
        // a point 0.05 m in front of the target's +x face (x = 0.3)
        let q_target = Vector3::new(0.35, 0.1, -0.05);
        let p = t_ref_lidar.inverse_act(&t_ref_target.act(&q_target));
        let f = PointToPlaneFactor::new(
            p,
            Vector3::new(2.0, 0.0, 0.0),
            -0.6,
            LidarToTarget::via_reference(Some("lidar"), 0),
        )
        .unwrap();
        let mut r = [0.0];
        f.evaluate(&values, &mut r, None).unwrap();
        assert!((r[0] - 0.05).abs() < 1e-12, "{}", r[0]);
        assert!(PointToPlaneFactor::new(p, Vector3::zeros(), 1.0, f.chain.clone()).is_none());
        // a missing variable is an error, not a panic
        let empty = Values::new();
        assert!(f.evaluate(&empty, &mut r, None).is_err());
    }

    #[test]
    fn jacobians_match_central_differences_over_random_configurations() {
        let mut rng = SplitMix64(11);
        for trial in 0..20 {
            let mut values = Values::new();
            values.insert(Key::extrinsic("lidar"), random_pose(&mut rng));
            values.insert(Key::extrinsic("cam"), random_pose(&mut rng));
            values.insert(Key::TargetPose(4), random_pose(&mut rng));
            let p = Vector3::new(
                rng.uniform(-5.0, 5.0),
                rng.uniform(-5.0, 5.0),
                rng.uniform(-5.0, 5.0),
            );
            let n = Vector3::new(rng.normal(), rng.normal(), rng.normal());
            let chain = match trial % 3 {
                0 => LidarToTarget::via_reference(Some("lidar"), 4),
                1 => LidarToTarget::via_camera(Some("lidar"), Some("cam"), 4),
                _ => LidarToTarget::via_camera(None, Some("cam"), 4),
            };
            let f = PointToPlaneFactor::new(p, n, rng.uniform(-1.0, 1.0), chain).unwrap();
            check_jacobians(&f, &values);
        }
    }
}
