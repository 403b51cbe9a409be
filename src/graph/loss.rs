//! Robust losses, in Ceres' convention, and the corrector that folds them into a
//! Gauss–Newton step.
//!
//! A loss `ρ` acts on the squared norm `s = ‖r̃‖²` of a whitened residual; a block contributes
//! `½ ρ(s)` to the cost. [`Loss::evaluate`] returns `[ρ(s), ρ′(s), ρ″(s)]`. The scale `a` is
//! in σ units (the residual is already whitened), so `Huber(1.0)` switches to linear growth at
//! one standard deviation, whatever the factor's physical unit.
//!
//! | loss | ρ(s) | ρ′(s) | ρ″(s) |
//! | --- | --- | --- | --- |
//! | trivial | s | 1 | 0 |
//! | Huber, b = a² | s (s ≤ b), 2√(bs) − b | 1, √(b/s) | 0, −ρ′/(2s) |
//! | Cauchy, b = a² | b ln(1 + s/b) | 1/(1 + s/b) | −ρ′²/b |
//!
//! The common mistake is to give `a` in the residual's physical unit: it is in σ.

use nalgebra::DMatrix;

/// Why a loss could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LossError {
    /// The scale is zero, negative or not finite.
    #[error("robust loss scale {0} must be finite and > 0 (it is in σ units)")]
    BadScale(f64),
}

/// A robust loss `ρ(s)` on the squared whitened residual norm `s`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Loss {
    /// `ρ(s) = s`: plain least squares.
    Trivial,
    /// Huber with threshold `a` (σ units): quadratic for `‖r̃‖ ≤ a`, linear beyond.
    Huber(f64),
    /// Cauchy with scale `a` (σ units): `ρ(s) = a² ln(1 + s/a²)`.
    Cauchy(f64),
}

impl Loss {
    /// Huber loss with threshold `a` σ.
    pub fn huber(a: f64) -> Result<Self, LossError> {
        check_scale(a).map(|_| Loss::Huber(a))
    }

    /// Cauchy loss with scale `a` σ.
    pub fn cauchy(a: f64) -> Result<Self, LossError> {
        check_scale(a).map(|_| Loss::Cauchy(a))
    }

    /// `[ρ(s), ρ′(s), ρ″(s)]` at `s ≥ 0`.
    pub fn evaluate(&self, s: f64) -> [f64; 3] {
        match *self {
            Loss::Trivial => [s, 1.0, 0.0],
            Loss::Huber(a) => {
                let b = a * a;
                if s > b {
                    let r = s.sqrt();
                    let rho1 = (b / s).sqrt().max(f64::MIN_POSITIVE);
                    [2.0 * a * r - b, rho1, -rho1 / (2.0 * s)]
                } else {
                    [s, 1.0, 0.0]
                }
            }
            Loss::Cauchy(a) => {
                let b = a * a;
                let sum = 1.0 + s / b;
                let inv = 1.0 / sum;
                [b * sum.ln(), inv.max(f64::MIN_POSITIVE), -inv * inv / b]
            }
        }
    }

    /// A short name for reports.
    pub fn name(&self) -> String {
        match self {
            Loss::Trivial => "trivial".into(),
            Loss::Huber(a) => format!("huber({a})"),
            Loss::Cauchy(a) => format!("cauchy({a})"),
        }
    }
}

fn check_scale(a: f64) -> Result<(), LossError> {
    if a.is_finite() && a > 0.0 {
        Ok(())
    } else {
        Err(LossError::BadScale(a))
    }
}

/// Ceres' corrector: rescales a whitened residual and Jacobian so that the Gauss–Newton model
/// of `½‖r̂‖²` matches, to second order, the model of `½ρ(‖r̃‖²)` (Triggs et al., "Bundle
/// Adjustment — A Modern Synthesis", §4.3).
///
/// With `α` the smaller root of `½α² − α − (ρ″/ρ′)s = 0`:
///
/// ```text
/// r̂ = √ρ′/(1 − α) · r̃,     Ĵ = √ρ′ (I − α r̃r̃ᵀ/s) J̃.
/// ```
///
/// As in Ceres, the curvature term is applied only where `ρ″ > 0`; in the outlier region
/// (`ρ″ ≤ 0`, all of Huber's and Cauchy's) the corrector reduces to the scaling `√ρ′`, which
/// keeps the model quadratic and converges faster than the full correction.
#[derive(Debug, Clone, Copy)]
pub struct Corrector {
    sqrt_rho1: f64,
    residual_scaling: f64,
    alpha_sq_norm: f64,
}

impl Corrector {
    /// The corrector for squared norm `s` and loss values `rho = [ρ, ρ′, ρ″]`.
    pub fn new(s: f64, rho: [f64; 3]) -> Self {
        let sqrt_rho1 = rho[1].max(0.0).sqrt();
        if s == 0.0 || rho[2] <= 0.0 || rho[1] <= 0.0 {
            return Corrector {
                sqrt_rho1,
                residual_scaling: sqrt_rho1,
                alpha_sq_norm: 0.0,
            };
        }
        let d = 1.0 + 2.0 * s * rho[2] / rho[1];
        let alpha = 1.0 - d.sqrt();
        Corrector {
            sqrt_rho1,
            residual_scaling: sqrt_rho1 / (1.0 - alpha),
            alpha_sq_norm: alpha / s,
        }
    }

    /// Whether the corrector changes nothing (the trivial loss).
    pub fn is_identity(&self) -> bool {
        self.sqrt_rho1 == 1.0 && self.residual_scaling == 1.0 && self.alpha_sq_norm == 0.0
    }

    /// `r̂ = residual_scaling · r̃`.
    pub fn correct_residual(&self, r: &mut [f64]) {
        r.iter_mut().for_each(|v| *v *= self.residual_scaling);
    }

    /// `Ĵ = √ρ′ (J̃ − (α/s) r̃ (r̃ᵀJ̃))`; `r` is the whitened residual **before** correction.
    pub fn correct_jacobian(&self, r: &[f64], j: &mut DMatrix<f64>) {
        if self.alpha_sq_norm != 0.0 {
            for c in 0..j.ncols() {
                let dot: f64 = (0..j.nrows()).map(|i| r[i] * j[(i, c)]).sum();
                for (i, ri) in r.iter().enumerate() {
                    j[(i, c)] -= self.alpha_sq_norm * ri * dot;
                }
            }
        }
        *j *= self.sqrt_rho1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Central-difference check of ρ′ and ρ″ (Ceres' loss_function_test does the same).
    fn check_derivatives(loss: Loss) {
        for &s in &[0.01f64, 0.3, 0.9, 1.7, 4.0, 25.0, 400.0] {
            let h = 1e-5 * s.max(1e-3);
            let [_, d1, d2] = loss.evaluate(s);
            let fd1 = (loss.evaluate(s + h)[0] - loss.evaluate(s - h)[0]) / (2.0 * h);
            let fd2 = (loss.evaluate(s + h)[1] - loss.evaluate(s - h)[1]) / (2.0 * h);
            assert!(
                (d1 - fd1).abs() < 1e-6 * (1.0 + d1.abs()),
                "{loss:?} ρ′({s})"
            );
            assert!(
                (d2 - fd2).abs() < 1e-5 * (1.0 + d2.abs()),
                "{loss:?} ρ″({s}) {d2} vs {fd2}"
            );
        }
    }

    #[test]
    fn loss_derivatives_match_finite_differences() {
        check_derivatives(Loss::Trivial);
        check_derivatives(Loss::huber(1.3).unwrap());
        check_derivatives(Loss::cauchy(0.7).unwrap());
    }

    #[test]
    fn losses_are_quadratic_near_zero_and_bounded_in_growth() {
        for loss in [Loss::huber(1.0).unwrap(), Loss::cauchy(1.0).unwrap()] {
            let [r, d1, _] = loss.evaluate(1e-8);
            assert!((r - 1e-8).abs() < 1e-15 && (d1 - 1.0).abs() < 1e-7);
            assert!(loss.evaluate(100.0)[0] < 100.0);
        }
        // Huber is continuous at the threshold and linear in ‖r‖ beyond it.
        let h = Loss::huber(2.0).unwrap();
        assert!((h.evaluate(4.0 + 1e-12)[0] - 4.0).abs() < 1e-9);
        assert!((h.evaluate(36.0)[0] - (2.0 * 2.0 * 6.0 - 4.0)).abs() < 1e-12);
        assert!(Loss::huber(0.0).is_err() && Loss::cauchy(-1.0).is_err());
    }

    #[test]
    fn corrected_gradient_equals_robust_gradient() {
        // ∇ ½ρ(‖r‖²) = ρ′ Jᵀ r must equal Ĵᵀ r̂ for every branch of the corrector.
        let r = [0.8, -1.9];
        let j = DMatrix::from_row_slice(2, 3, &[1.0, 2.0, -0.5, 0.3, -1.0, 2.0]);
        let s = r[0] * r[0] + r[1] * r[1];
        for rho in [
            Loss::cauchy(1.0).unwrap().evaluate(s),
            // A loss with ρ″ > 0 exercises the full Triggs correction.
            [s, 0.8, 0.05],
        ] {
            let c = Corrector::new(s, rho);
            let mut rh = r;
            let mut jh = j.clone();
            c.correct_jacobian(&r, &mut jh);
            c.correct_residual(&mut rh);
            for col in 0..3 {
                let robust = rho[1] * (j[(0, col)] * r[0] + j[(1, col)] * r[1]);
                let corrected = jh[(0, col)] * rh[0] + jh[(1, col)] * rh[1];
                assert!((robust - corrected).abs() < 1e-12, "{rho:?}");
            }
        }
    }
}
