//! Mutual information as a general cost term of the Levenberg–Marquardt graph:
//! `c(T) = −w · MI(T)` over one `T_cam_lidar` variable, so that maximising MI sits in the same
//! solve as the least-squares factors (point-to-plane, point-to-line, priors).
//!
//! The gradient is `−w ∂MI/∂ξ` and the Hessian approximation `w H`, with `H` the PSD
//! (Fisher) form of [`MutualInformation::evaluate`]; `ξ` is the right perturbation
//! `T ⊕ ξ = T · exp(ξ)` used by the graph's SE3 variables. Where too few points project into
//! the maps the term is undefined and the solver rejects the step.

use nalgebra::{DMatrix, DVector};

use super::mutual_information::MutualInformation;
use crate::geometry::SE3;
use crate::graph::{CostEvaluation, CostTerm, FactorError, Key, Values};

/// `c(T) = −w · MI(T)` (see the module documentation).
#[derive(Clone, Debug)]
pub struct MutualInformationCost {
    keys: [Key; 1],
    objective: MutualInformation,
    weight: f64,
}

impl MutualInformationCost {
    /// The term `−weight · MI` of `objective` at the SE3 variable `t_cam_lidar`. The weight
    /// sets its strength against the least-squares blocks (MI is in nats, `½‖r‖²` in
    /// whitened units); non-finite or negative weights are taken as 0.
    pub fn new(t_cam_lidar: Key, objective: MutualInformation, weight: f64) -> Self {
        let weight = if weight.is_finite() {
            weight.max(0.0)
        } else {
            0.0
        };
        MutualInformationCost {
            keys: [t_cam_lidar],
            objective,
            weight,
        }
    }

    /// The objective.
    pub fn objective(&self) -> &MutualInformation {
        &self.objective
    }

    /// The weight `w`.
    pub fn weight(&self) -> f64 {
        self.weight
    }
}

impl CostTerm for MutualInformationCost {
    fn keys(&self) -> &[Key] {
        &self.keys
    }

    fn evaluate(&self, values: &Values, derivatives: bool) -> Result<CostEvaluation, FactorError> {
        let t: &SE3 = values.get(&self.keys[0])?;
        let e = self
            .objective
            .evaluate(t, derivatives)
            .map_err(|e| FactorError::Undefined(e.to_string()))?;
        if !derivatives {
            return Ok(CostEvaluation::value_only(-self.weight * e.mi));
        }
        Ok(CostEvaluation {
            value: -self.weight * e.mi,
            gradient: DVector::from_column_slice((-self.weight * e.gradient).as_slice()),
            hessian: DMatrix::from_column_slice(6, 6, (self.weight * e.hessian).as_slice()),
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
    use crate::graph::{Loss, NoiseModel, Prior, Problem};
    use crate::solve::{SolverOptions, solve};

    fn truth() -> SE3 {
        SE3::from_xyz_rpy_deg([0.1, -0.05, 0.02], [-90.0, 0.0, -90.0])
    }

    #[test]
    fn gradient_through_the_graph_matches_central_differences() {
        let key = Key::extrinsic("lidar");
        let term = MutualInformationCost::new(key.clone(), synthetic_objective(3, &truth()), 2.0);
        let at = truth().compose(&SE3::from_xyz_rpy_deg(
            [0.01, 0.02, -0.01],
            [0.5, -0.4, 0.3],
        ));
        let mut values = Values::new();
        values.insert(key.clone(), at);
        let e = term.evaluate(&values, true).unwrap();
        assert_eq!((e.gradient.len(), e.hessian.shape()), (6, (6, 6)));
        for j in 0..6 {
            let h = 1e-6;
            let mut d = [0.0; 6];
            let mut f = |s: f64| {
                d[j] = s;
                let mut v = Values::new();
                v.insert(key.clone(), at.retract(&d));
                term.evaluate(&v, false).unwrap().value
            };
            let fd = (f(h) - f(-h)) / (2.0 * h);
            assert!(
                (fd - e.gradient[j]).abs() < 1e-3 * e.gradient.norm().max(1e-3),
                "component {j}: analytic {} vs fd {fd}",
                e.gradient[j]
            );
        }
        assert!(nalgebra::SymmetricEigen::new(e.hessian).eigenvalues.min() >= 0.0);
        // The value without derivatives is the same (up to rounding in the projection).
        assert!((term.evaluate(&values, false).unwrap().value - e.value).abs() < 1e-12);
    }

    /// MI in the LM graph next to a least-squares prior that holds the translation (a single
    /// textured plane constrains it weakly): the rotation returns to the truth from 2.7° off.
    #[test]
    fn lm_with_an_mi_cost_term_recovers_the_rotation() {
        let key = Key::extrinsic("lidar");
        let objective = synthetic_objective(9, &truth());
        let start = truth().compose(&SE3::from_xyz_rpy_deg([0.0; 3], [2.0, -1.5, 1.0]));
        let mut problem = Problem::new();
        problem.insert(key.clone(), start);
        let blurred = {
            let mut o = objective.clone();
            for s in &mut o.scenes {
                s.map = s.map.gaussian_blur(2.0);
            }
            o
        };
        problem
            .add_cost_term(Box::new(MutualInformationCost::new(
                key.clone(),
                blurred,
                100.0,
            )))
            .unwrap();
        problem
            .add_factor(
                Box::new(Prior::new(key.clone(), start)),
                NoiseModel::diagonal(&[0.001, 0.001, 0.001, 1.0, 1.0, 1.0]).unwrap(),
                Loss::Trivial,
            )
            .unwrap();
        let summary = solve(&mut problem, &SolverOptions::default()).unwrap();
        assert!(
            summary.final_cost < summary.initial_cost,
            "{}",
            summary.full_report()
        );
        let end: &SE3 = problem.values().get(&key).unwrap();
        let err = |t: &SE3| {
            truth()
                .rotation()
                .inverse()
                .compose(t.rotation())
                .angle()
                .to_degrees()
        };
        assert!(
            err(end) < 0.2 * err(&start),
            "rotation error {}° from {}°\n{}",
            err(end),
            err(&start),
            summary.full_report()
        );
    }
}
