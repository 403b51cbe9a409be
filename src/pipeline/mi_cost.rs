//! Mutual information in the joint solve, on the rig's own variables: the rig graph holds
//! `T_ref_cam` and `T_ref_lidar` (either may be the reference and absent), not `T_cam_lidar`,
//! so this cost term composes `T_cam_lidar = T_ref_cam⁻¹ · T_ref_lidar` and carries MI's
//! gradient and PSD Hessian to both through the chain rule.
//!
//! With right perturbations `T_ref_cam · exp(a)` and `T_ref_lidar · exp(b)`,
//!
//! ```text
//! T_cam_lidar(a, b) = exp(−a) · T_cam_lidar · exp(b) ≈ T_cam_lidar · exp(b − Ad(T_cam_lidar⁻¹) a)
//! ```
//!
//! so `∂ξ/∂a = −Ad(T_cam_lidar⁻¹)` and `∂ξ/∂b = I`; with `J = [∂ξ/∂a  ∂ξ/∂b]` the term
//! `c = −w · MI` has gradient `Jᵀ(−w ∇MI)` and Hessian approximation `Jᵀ(w H)J`, still PSD.
//! The camera's intrinsics are held at the values the objective was built with (MI is far
//! weaker on them than the lines are).

use nalgebra::{DMatrix, DVector, Matrix6};

use crate::geometry::SE3;
use crate::graph::factors::mutual_information::MutualInformation;
use crate::graph::{CostEvaluation, CostTerm, FactorError, Key, Values};

/// `c = −w · MI(T_ref_cam⁻¹ · T_ref_lidar)` (see the module documentation).
#[derive(Clone, Debug)]
pub struct RigMutualInformationCost {
    keys: Vec<Key>,
    camera: Option<Key>,
    lidar: Option<Key>,
    objective: MutualInformation,
    weight: f64,
}

impl RigMutualInformationCost {
    /// The term over `T_ref_cam` (`camera`, `None` when the camera is the reference) and
    /// `T_ref_lidar` (`lidar`, `None` when the lidar is the reference), weighted by `weight`
    /// (non-finite or negative weights are taken as 0).
    pub fn new(
        camera: Option<Key>,
        lidar: Option<Key>,
        objective: MutualInformation,
        weight: f64,
    ) -> Self {
        let keys = camera.iter().chain(lidar.iter()).cloned().collect();
        RigMutualInformationCost {
            keys,
            camera,
            lidar,
            objective,
            weight: if weight.is_finite() {
                weight.max(0.0)
            } else {
                0.0
            },
        }
    }

    /// `T_cam_lidar` at `values`.
    pub fn t_cam_lidar(&self, values: &Values) -> Result<SE3, FactorError> {
        let pose = |k: &Option<Key>| -> Result<SE3, FactorError> {
            match k {
                Some(k) => Ok(*values.get::<SE3>(k)?),
                None => Ok(SE3::IDENTITY),
            }
        };
        Ok(pose(&self.camera)?.inverse().compose(&pose(&self.lidar)?))
    }

    /// The weight `w`.
    pub fn weight(&self) -> f64 {
        self.weight
    }
}

impl CostTerm for RigMutualInformationCost {
    fn keys(&self) -> &[Key] {
        &self.keys
    }

    fn evaluate(&self, values: &Values, derivatives: bool) -> Result<CostEvaluation, FactorError> {
        let t = self.t_cam_lidar(values)?;
        let e = self
            .objective
            .evaluate(&t, derivatives)
            .map_err(|e| FactorError::Undefined(e.to_string()))?;
        let value = -self.weight * e.mi;
        if !derivatives {
            return Ok(CostEvaluation::value_only(value));
        }
        // J: 6 × (6 · keys), camera block first (key order)
        let mut blocks: Vec<Matrix6<f64>> = Vec::with_capacity(2);
        if self.camera.is_some() {
            blocks.push(-t.inverse().adjoint());
        }
        if self.lidar.is_some() {
            blocks.push(Matrix6::identity());
        }
        let n = 6 * blocks.len();
        let mut j = DMatrix::zeros(6, n);
        for (i, b) in blocks.iter().enumerate() {
            j.view_mut((0, 6 * i), (6, 6)).copy_from(b);
        }
        let g = DVector::from_column_slice((-self.weight * e.gradient).as_slice());
        let h = DMatrix::from_column_slice(6, 6, (self.weight * e.hessian).as_slice());
        let hessian = j.transpose() * h * &j;
        Ok(CostEvaluation {
            value,
            gradient: j.transpose() * g,
            // exactly symmetric
            hessian: (&hessian + hessian.transpose()) * 0.5,
        })
    }

    fn kind(&self) -> &'static str {
        "mutual information"
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::Manifold;
    use crate::graph::factors::mutual_information::tests::synthetic_objective;

    /// The chain-rule gradient through `T_ref_cam` and `T_ref_lidar` matches central
    /// differences of the value (a wrong sign or adjoint in the chain breaks this).
    #[test]
    fn gradient_through_both_extrinsics_matches_central_differences() {
        let t_cam_lidar = SE3::from_xyz_rpy_deg([0.1, -0.05, 0.02], [-90.0, 0.0, -90.0]);
        let objective = synthetic_objective(3, &t_cam_lidar);
        let t_ref_cam = SE3::from_xyz_rpy_deg([0.3, 0.1, -0.2], [5.0, -3.0, 20.0]);
        let t_ref_lidar = t_ref_cam
            .compose(&t_cam_lidar)
            .compose(&SE3::from_xyz_rpy_deg(
                [0.01, 0.02, -0.01],
                [0.5, -0.4, 0.3],
            ));
        let (kc, kl) = (Key::extrinsic("cam"), Key::extrinsic("lidar"));
        let term =
            RigMutualInformationCost::new(Some(kc.clone()), Some(kl.clone()), objective, 3.0);
        let mut values = Values::new();
        values.insert(kc.clone(), t_ref_cam);
        values.insert(kl.clone(), t_ref_lidar);
        let e = term.evaluate(&values, true).unwrap();
        assert_eq!((e.gradient.len(), e.hessian.shape()), (12, (12, 12)));
        for j in 0..12 {
            let h = 1e-6;
            let f = |s: f64| {
                let mut d = [0.0; 6];
                d[j % 6] = s;
                let mut v = Values::new();
                if j < 6 {
                    v.insert(kc.clone(), t_ref_cam.retract(&d));
                    v.insert(kl.clone(), t_ref_lidar);
                } else {
                    v.insert(kc.clone(), t_ref_cam);
                    v.insert(kl.clone(), t_ref_lidar.retract(&d));
                }
                term.evaluate(&v, false).unwrap().value
            };
            let fd = (f(h) - f(-h)) / (2.0 * h);
            assert!(
                (fd - e.gradient[j]).abs() < 1e-3 * e.gradient.norm().max(1e-3),
                "component {j}: analytic {} vs fd {fd}",
                e.gradient[j]
            );
        }
        assert!(nalgebra::SymmetricEigen::new(e.hessian).eigenvalues.min() >= -1e-9);
        // with the lidar as the reference only the camera block remains, and the value is
        // MI at T_ref_cam⁻¹
        let only_cam = RigMutualInformationCost::new(
            Some(kc.clone()),
            None,
            synthetic_objective(3, &t_cam_lidar),
            3.0,
        );
        let mut v = Values::new();
        v.insert(kc, t_cam_lidar.inverse());
        let e1 = only_cam.evaluate(&v, true).unwrap();
        assert_eq!(e1.gradient.len(), 6);
        let direct = synthetic_objective(3, &t_cam_lidar)
            .evaluate(&t_cam_lidar, false)
            .unwrap();
        assert!((e1.value + 3.0 * direct.mi).abs() < 1e-9);
    }
}
