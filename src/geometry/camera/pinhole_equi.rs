//! `pinhole-equi`: pinhole with Kannala–Brandt equidistant distortion, 4 coefficients
//! `[k1, k2, k3, k4]`, as OpenCV's `fisheye` module and Kalibr's `EquidistantDistortion`.
//!
//! With `r = ‖x_n‖` and `θ = atan r` (the angle of the ray to the optical axis):
//!
//! $$ \theta_d = \theta\,(1 + k_1\theta^2 + k_2\theta^4 + k_3\theta^6 + k_4\theta^8),\qquad
//!    x_d = \frac{\theta_d}{r}\, x_n $$
//!
//! Undistortion inverts the scalar map `θ ↦ θ_d` by Newton's method (then
//! `x_n = tan(θ)/θ_d · x_d`), which is both cheaper and more robust than a 2-D iteration.

use nalgebra::{Matrix2, Vector2};

use super::undistort::{UNDISTORT_MAX_ITERATIONS, UNDISTORT_TOLERANCE};
use super::{CameraError, CameraModel, DistortionJacobian, Pinhole, check_params};

/// Kalibr name of this model.
pub const KALIBR_NAME: &str = "pinhole-equi";
/// Parameter names in vector order.
pub const PARAM_NAMES: &[&str] = &["fx", "fy", "cx", "cy", "k1", "k2", "k3", "k4"];

/// Below this `r²` the `θ_d / r` ratio and its derivative use their Taylor series.
const SMALL_R_SQ: f64 = 1e-14;

/// Pinhole + Kannala–Brandt distortion (8 parameters).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PinholeEqui {
    pinhole: Pinhole,
    /// `[k1, k2, k3, k4]`.
    dist: [f64; 4],
}

impl PinholeEqui {
    /// From `[fx, fy, cx, cy, k1, k2, k3, k4]`; checks the count, finiteness and `fx, fy > 0`.
    pub fn from_params(params: &[f64]) -> Result<Self, CameraError> {
        let pinhole = check_params(KALIBR_NAME, PARAM_NAMES, params)?;
        let mut dist = [0.0; 4];
        dist.copy_from_slice(&params[4..8]);
        Ok(PinholeEqui { pinhole, dist })
    }

    /// From a pinhole and `[k1, k2, k3, k4]`, with the checks of [`PinholeEqui::from_params`].
    pub fn new(pinhole: Pinhole, dist: [f64; 4]) -> Result<Self, CameraError> {
        let p = pinhole;
        Self::from_params(&[p.fx, p.fy, p.cx, p.cy, dist[0], dist[1], dist[2], dist[3]])
    }

    /// `[k1, k2, k3, k4]`.
    pub fn coefficients(&self) -> &[f64; 4] {
        &self.dist
    }

    /// Whether `θ ↦ θ_d(θ)` is increasing on `[0, theta_max]`: `dθ_d/dθ > 0` at the end and
    /// on a 64-interval grid (a dip between grid points would need coefficients of order 10³,
    /// far outside any lens). A solution past the first fold is not a physical ray.
    pub fn monotonic_up_to(&self, theta_max: f64) -> bool {
        (0..=64).all(|i| {
            let (_, d) = self.theta_d(theta_max * f64::from(i) / 64.0);
            d > 0.0
        })
    }

    /// `θ_d(θ)` and `dθ_d/dθ = 1 + 3k₁θ² + 5k₂θ⁴ + 7k₃θ⁶ + 9k₄θ⁸`.
    fn theta_d(&self, theta: f64) -> (f64, f64) {
        let [k1, k2, k3, k4] = self.dist;
        let t2 = theta * theta;
        let poly = 1.0 + t2 * (k1 + t2 * (k2 + t2 * (k3 + t2 * k4)));
        let dpoly = 1.0 + t2 * (3.0 * k1 + t2 * (5.0 * k2 + t2 * (7.0 * k3 + t2 * 9.0 * k4)));
        (theta * poly, dpoly)
    }
}

impl CameraModel for PinholeEqui {
    fn kalibr_name(&self) -> &'static str {
        KALIBR_NAME
    }

    fn param_names(&self) -> &'static [&'static str] {
        PARAM_NAMES
    }

    fn pinhole(&self) -> &Pinhole {
        &self.pinhole
    }

    fn distortion(&self) -> &[f64] {
        &self.dist
    }

    fn distort(&self, xn: &Vector2<f64>) -> Vector2<f64> {
        let r2 = xn.norm_squared();
        if r2 < SMALL_R_SQ {
            // θ_d/r = 1 + (k₁ − 1/3) r² + O(r⁴).
            return xn * (1.0 + (self.dist[0] - 1.0 / 3.0) * r2);
        }
        let r = r2.sqrt();
        let (td, _) = self.theta_d(r.atan());
        xn * (td / r)
    }

    /// With `s = θ_d/r`: `∂x_d/∂x_n = s I + (ds/dr / r) x_n x_nᵀ`,
    /// `ds/dr = (θ_d'(θ)/(1 + r²) − s)/r`, and `∂x_d/∂kᵢ = x_n θ^{2i+1}/r`.
    fn distort_with_jacobians(
        &self,
        xn: &Vector2<f64>,
    ) -> (Vector2<f64>, Matrix2<f64>, DistortionJacobian) {
        let r2 = xn.norm_squared();
        let mut j_k = DistortionJacobian::zeros();
        if r2 < SMALL_R_SQ {
            let k1 = self.dist[0];
            let s = 1.0 + (k1 - 1.0 / 3.0) * r2;
            let ds_over_r = 2.0 * (k1 - 1.0 / 3.0);
            let j = Matrix2::identity() * s + xn * xn.transpose() * ds_over_r;
            // ∂x_d/∂k₁ = x_n θ³/r ≈ x_n r²; higher coefficients are O(r⁴).
            j_k[(0, 0)] = xn.x * r2;
            j_k[(1, 0)] = xn.y * r2;
            return (xn * s, j, j_k);
        }
        let r = r2.sqrt();
        let theta = r.atan();
        let (td, dtd) = self.theta_d(theta);
        let s = td / r;
        let ds_dr = (dtd / (1.0 + r2) - s) / r;
        let j = Matrix2::identity() * s + xn * xn.transpose() * (ds_dr / r);
        let t2 = theta * theta;
        let mut tp = theta * t2; // θ³
        for i in 0..4 {
            let c = tp / r;
            j_k[(0, i)] = xn.x * c;
            j_k[(1, i)] = xn.y * c;
            tp *= t2;
        }
        (xn * s, j, j_k)
    }

    /// Newton on the scalar `θ(1 + k₁θ² + …) = ‖x_d‖` over `θ ∈ [0, π/2)`, then
    /// `x_n = x_d · tan θ / ‖x_d‖`. Errors when `θ_d` is not increasing at the solution (past
    /// the fold) or when `θ` leaves `[0, π/2)` (a ray at or behind 90°, which a pinhole-equi
    /// camera with `Z > 0` cannot have produced).
    fn undistort(&self, xd: &Vector2<f64>) -> Result<Vector2<f64>, CameraError> {
        let not_invertible = || CameraError::NotInvertible {
            model: KALIBR_NAME,
            normalized: [xd.x, xd.y],
            pixel: None,
        };
        let target = xd.norm();
        if !target.is_finite() {
            return Err(not_invertible());
        }
        if target * target < SMALL_R_SQ {
            // Invert x_d = x_n (1 + (k₁ − 1/3) r²) to first order.
            return Ok(xd / (1.0 + (self.dist[0] - 1.0 / 3.0) * target * target));
        }
        let half_pi = std::f64::consts::FRAC_PI_2;
        let mut theta = target.min(1.5);
        let mut residual = f64::INFINITY;
        for _ in 0..UNDISTORT_MAX_ITERATIONS {
            let (td, dtd) = self.theta_d(theta);
            residual = td - target;
            if residual.abs() <= UNDISTORT_TOLERANCE {
                if dtd.is_nan()
                    || dtd <= 0.0
                    || !(0.0..half_pi).contains(&theta)
                    || !self.monotonic_up_to(theta)
                {
                    return Err(not_invertible());
                }
                let scale = theta.tan() / target;
                return Ok(xd * scale);
            }
            if dtd.is_nan() || dtd <= 0.0 {
                return Err(not_invertible());
            }
            // Keep the iterate inside [0, π/2): halve towards the bound instead of stepping out.
            let next = theta - residual / dtd;
            theta = if next < 0.0 {
                0.5 * theta
            } else if next >= half_pi {
                if self.theta_d(half_pi).0 < target {
                    // The whole front hemisphere maps inside ‖x_d‖: no ray produced this point.
                    return Err(not_invertible());
                }
                0.5 * (theta + half_pi)
            } else {
                next
            };
        }
        Err(CameraError::UndistortionDidNotConverge {
            model: KALIBR_NAME,
            normalized: [xd.x, xd.y],
            pixel: None,
            iterations: UNDISTORT_MAX_ITERATIONS,
            residual: residual.abs(),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::camera::camera_tests;
    use nalgebra::Vector3;

    fn fisheye() -> PinholeEqui {
        // A 1280x720 fisheye-ish lens (OpenCV fisheye calibration magnitudes).
        PinholeEqui::from_params(&[600.0, 601.0, 640.5, 360.2, -0.02, 0.005, -0.004, 0.001])
            .expect("valid parameters")
    }

    #[test]
    fn matches_the_kannala_brandt_formula() {
        let cam = fisheye();
        let p = Vector3::new(0.8, -0.5, 1.2);
        let (a, b): (f64, f64) = (p.x / p.z, p.y / p.z);
        let r = (a * a + b * b).sqrt();
        let t = r.atan();
        let td = t
            * (1.0 - 0.02 * t.powi(2) + 0.005 * t.powi(4) - 0.004 * t.powi(6) + 0.001 * t.powi(8));
        let want = Vector2::new(600.0 * td / r * a + 640.5, 601.0 * td / r * b + 360.2);
        let got = cam.project(&p).expect("in front");
        assert!((got - want).norm() < 1e-12, "{got} vs {want}");
    }

    #[test]
    fn round_trip_over_the_whole_image() {
        camera_tests::check_round_trip_grid(&fisheye(), 1280, 720, 1e-6);
    }

    #[test]
    fn jacobians_match_central_differences() {
        camera_tests::check_jacobians_random(&fisheye());
        // Near the optical axis (the Taylor branch) too.
        let cam = fisheye();
        for xn in [
            Vector2::new(1e-8, -3e-8),
            Vector2::new(0.0, 0.0),
            Vector2::new(2e-4, 1e-4),
        ] {
            let (_, j, _) = cam.distort_with_jacobians(&xn);
            let h = 1e-7;
            for c in 0..2 {
                let mut e = Vector2::zeros();
                e[c] = h;
                let num = (cam.distort(&(xn + e)) - cam.distort(&(xn - e))) / (2.0 * h);
                assert!(
                    (num - j.column(c)).norm() < 1e-7,
                    "{num} vs {}",
                    j.column(c)
                );
            }
        }
    }

    #[test]
    fn solutions_past_the_first_fold_are_rejected() {
        // θ_d = θ(1 − 1.2θ² + 0.5θ⁴): increasing up to θ = 0.613 (θ_d = 0.38), decreasing to
        // θ = 1.032, increasing again up to 90°. θ_d = 1.2 has a preimage only on that third
        // branch (θ ≈ 1.49), where Newton from θ₀ = θ_d converges — not a physical ray.
        let cam = PinholeEqui::from_params(&[600.0, 600.0, 640.0, 360.0, -1.2, 0.5, 0.0, 0.0])
            .expect("valid");
        assert!(cam.monotonic_up_to(0.6));
        assert!(!cam.monotonic_up_to(0.7));
        let res = cam.undistort(&Vector2::new(1.2, 0.0));
        assert!(
            matches!(res, Err(CameraError::NotInvertible { .. })),
            "{res:?}"
        );
        let ok = cam
            .undistort(&Vector2::new(0.3, 0.0))
            .expect("first branch");
        assert!((cam.distort(&ok) - Vector2::new(0.3, 0.0)).norm() < 1e-12);
    }

    #[test]
    fn rays_past_ninety_degrees_are_not_invertible() {
        // θ_d at most π/2·(1 − …): a normalized radius of 3 corresponds to no ray in front.
        let cam = PinholeEqui::from_params(&[600.0, 600.0, 640.0, 360.0, 0.0, 0.0, 0.0, 0.0])
            .expect("valid");
        let err = cam
            .unproject(&Vector2::new(640.0 + 600.0 * 3.0, 360.0))
            .expect_err("beyond 90°");
        assert!(
            matches!(err, CameraError::NotInvertible { pixel: Some(_), .. }),
            "{err}"
        );
    }
}
