//! A prior on any variable: the residual `x ⊖ x₀` on the variable's manifold.
//!
//! With the noise model of the prior (σ per tangent coordinate, or a full information
//! matrix) the whitened residual is `L (x ⊖ x₀)`. For Euclidean vectors the Jacobian is the
//! identity; for other manifolds it is `∂(x ⊕ δ ⊖ x₀)/∂δ` at `δ = 0`, which the [`Manifold`]
//! trait does not expose, so it is computed by central differences in the tangent space
//! (step `1e-6`, error `O(1e-12)`, far below any prior's σ). On a Lie group near `x₀` it is
//! close to the identity (the inverse right Jacobian of `x ⊖ x₀`).

use nalgebra::{DMatrix, DVector};

use super::{Factor, FactorError, Key, Values};
use crate::geometry::Manifold;

/// `r = x ⊖ x₀` on the manifold of `M`.
#[derive(Debug, Clone)]
pub struct Prior<M: Manifold> {
    keys: [Key; 1],
    mean: M,
    dim: usize,
}

impl<M: Manifold> Prior<M> {
    /// A prior pulling the variable `key` towards `mean`.
    pub fn new(key: Key, mean: M) -> Self {
        let dim = mean.tangent_dim();
        Prior {
            keys: [key],
            mean,
            dim,
        }
    }

    /// The prior mean `x₀`.
    pub fn mean(&self) -> &M {
        &self.mean
    }
}

const PRIOR_FD_STEP: f64 = 1e-6;

impl<M: Manifold> Factor for Prior<M> {
    fn keys(&self) -> &[Key] {
        &self.keys
    }

    fn residual_dim(&self) -> usize {
        self.dim
    }

    fn evaluate(
        &self,
        values: &Values,
        residual: &mut [f64],
        jacobians: Option<&mut [DMatrix<f64>]>,
    ) -> Result<(), FactorError> {
        let x: &M = values.get(&self.keys[0])?;
        let r = self.mean.local(x);
        if r.len() != self.dim {
            return Err(FactorError::Undefined(format!(
                "prior on `{}` has dimension {} but the value has {}",
                self.keys[0],
                self.dim,
                r.len()
            )));
        }
        residual.copy_from_slice(r.as_slice());
        if let Some(jac) = jacobians {
            let j = &mut jac[0];
            if let Some(xv) = (x as &dyn std::any::Any).downcast_ref::<DVector<f64>>() {
                debug_assert_eq!(xv.len(), self.dim);
                j.fill_with_identity();
                return Ok(());
            }
            let mut delta = vec![0.0; self.dim];
            for c in 0..self.dim {
                delta[c] = PRIOR_FD_STEP;
                let plus = self.mean.local(&x.retract(&delta));
                delta[c] = -PRIOR_FD_STEP;
                let minus = self.mean.local(&x.retract(&delta));
                delta[c] = 0.0;
                for i in 0..self.dim {
                    j[(i, c)] = (plus[i] - minus[i]) / (2.0 * PRIOR_FD_STEP);
                }
            }
        }
        Ok(())
    }

    fn kind(&self) -> &'static str {
        "prior"
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn vector_prior_residual_is_the_difference_with_identity_jacobian() {
        let key = Key::param("x");
        let prior = Prior::new(key.clone(), DVector::from_vec(vec![1.0, 2.0]));
        let mut values = Values::new();
        values.insert(key, DVector::from_vec(vec![1.5, 1.0]));
        let mut r = [0.0; 2];
        let mut j = [DMatrix::zeros(2, 2)];
        prior.evaluate(&values, &mut r, Some(&mut j)).unwrap();
        assert_eq!(r, [0.5, -1.0]);
        assert_eq!(j[0], DMatrix::identity(2, 2));
    }

    /// A circle angle (wrapped), to exercise the finite-difference Jacobian path.
    #[derive(Clone, Debug)]
    struct Angle(f64);
    impl Manifold for Angle {
        fn tangent_dim(&self) -> usize {
            1
        }
        fn retract(&self, d: &[f64]) -> Self {
            Angle(self.0 + 2.0 * d[0])
        }
        fn local(&self, o: &Self) -> DVector<f64> {
            DVector::from_element(1, (o.0 - self.0) / 2.0)
        }
    }

    #[test]
    fn manifold_prior_uses_local_and_its_derivative() {
        let key = Key::param("a");
        let prior = Prior::new(key.clone(), Angle(0.25));
        let mut values = Values::new();
        values.insert(key, Angle(1.25));
        let mut r = [0.0];
        let mut j = [DMatrix::zeros(1, 1)];
        prior.evaluate(&values, &mut r, Some(&mut j)).unwrap();
        assert!((r[0] - 0.5).abs() < 1e-15);
        // ∂((x + 2δ − x₀)/2)/∂δ = 1.
        assert!((j[0][(0, 0)] - 1.0).abs() < 1e-9);
    }

    #[test]
    fn se3_prior_jacobian_is_the_inverse_right_jacobian_and_solves() {
        use crate::geometry::SE3;
        use crate::solve::{SolverOptions, solve};
        use nalgebra::Vector6;
        let key = Key::TargetPose(0);
        let mean = SE3::from_xyz_rpy_deg([0.1, -0.2, 0.3], [10.0, -20.0, 30.0]);
        let x = SE3::from_xyz_rpy_deg([0.4, 0.1, -0.3], [-15.0, 5.0, 40.0]);
        let prior = Prior::new(key.clone(), mean);
        let mut values = Values::new();
        values.insert(key.clone(), x);
        let mut r = [0.0; 6];
        let mut j = [DMatrix::zeros(6, 6)];
        prior.evaluate(&values, &mut r, Some(&mut j)).unwrap();
        let xi = Vector6::from_column_slice(&r);
        let expected = SE3::right_jacobian_inverse(&xi);
        for a in 0..6 {
            for b in 0..6 {
                assert!((j[0][(a, b)] - expected[(a, b)]).abs() < 1e-8, "J[{a},{b}]");
            }
        }
        // Two priors of equal weight on the same pose: the optimum is the midpoint on the
        // geodesic, where the two residuals cancel.
        let other = SE3::from_xyz_rpy_deg([0.5, 0.0, 0.1], [0.0, 10.0, 20.0]);
        let mut problem = crate::graph::Problem::new();
        problem.insert(key.clone(), SE3::IDENTITY);
        for m in [mean, other] {
            problem
                .add_factor(
                    Box::new(Prior::new(key.clone(), m)),
                    crate::graph::NoiseModel::isotropic(0.1).unwrap(),
                    crate::graph::Loss::Trivial,
                )
                .unwrap();
        }
        let tight = SolverOptions {
            function_tolerance: 1e-15,
            parameter_tolerance: 1e-14,
            gradient_tolerance: 1e-12,
            ..SolverOptions::default()
        };
        let summary = solve(&mut problem, &tight).unwrap();
        assert!(
            summary.termination.is_converged(),
            "{}",
            summary.termination
        );
        let t: &SE3 = problem.values().get(&key).unwrap();
        let (ra, rb) = (mean.local(t), other.local(t));
        // At the optimum the gradient Jr⁻¹(a)ᵀa + Jr⁻¹(b)ᵀb of ½(‖a‖² + ‖b‖²) vanishes.
        let ga = SE3::right_jacobian_inverse(&Vector6::from_column_slice(ra.as_slice()))
            .transpose()
            * Vector6::from_column_slice(ra.as_slice());
        let gb = SE3::right_jacobian_inverse(&Vector6::from_column_slice(rb.as_slice()))
            .transpose()
            * Vector6::from_column_slice(rb.as_slice());
        assert!(
            (ga + gb).amax() < 1e-8,
            "gradient at the optimum {}",
            ga + gb
        );
    }
}
