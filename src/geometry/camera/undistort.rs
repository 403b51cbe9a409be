//! Iterative undistortion shared by the models: Newton's method on `distort(x) = x_d`.

use nalgebra::Vector2;

use super::{CameraError, CameraModel};

/// Iteration limit of [`undistort_newton`]. Newton converges quadratically from `x₀ = x_d`
/// for any realistic lens (5–7 iterations at the corner of a wide-angle image); the limit only
/// stops hopeless cases.
pub const UNDISTORT_MAX_ITERATIONS: usize = 50;

/// Convergence test of [`undistort_newton`]: `‖distort(x) − x_d‖ ≤ UNDISTORT_TOLERANCE`, in
/// normalized units (`1e-12` is `1e-9` px at `f = 1000` px).
pub const UNDISTORT_TOLERANCE: f64 = 1e-12;

/// Solves `distort(x_n) = x_d` for `x_n` by Newton's method with a backtracking line search,
/// starting from `x_n = x_d`.
///
/// Each step solves `J Δ = x_d − distort(x)` with `J = ∂x_d/∂x_n`; a step that does not reduce
/// the residual is halved (up to 30 times). Fails with
/// [`CameraError::UndistortionDidNotConverge`] when the tolerance is not reached within
/// [`UNDISTORT_MAX_ITERATIONS`], and with [`CameraError::NotInvertible`] when `det J ≤ 0`
/// (the point is past the fold of the distortion, where a second preimage exists and the
/// model is not a valid lens).
pub fn undistort_newton<M: CameraModel>(
    model: &M,
    xd: &Vector2<f64>,
) -> Result<Vector2<f64>, CameraError> {
    let not_invertible = || CameraError::NotInvertible {
        model: model.kalibr_name(),
        normalized: [xd.x, xd.y],
        pixel: None,
    };
    if !(xd.x.is_finite() && xd.y.is_finite()) {
        return Err(not_invertible());
    }
    let mut x = *xd;
    let (f0, mut jac, _) = model.distort_with_jacobians(&x);
    let mut res = xd - f0;
    let mut res_norm = res.norm();
    let mut iterations = 0;
    for iteration in 0..=UNDISTORT_MAX_ITERATIONS {
        iterations = iteration;
        if res_norm <= UNDISTORT_TOLERANCE {
            if jac.determinant() <= 0.0 {
                return Err(not_invertible());
            }
            return Ok(x);
        }
        if iteration == UNDISTORT_MAX_ITERATIONS {
            break;
        }
        let Some(inv) = jac.try_inverse() else {
            return Err(not_invertible());
        };
        let step = inv * res;
        let mut t = 1.0;
        let mut accepted = false;
        for _ in 0..30 {
            let cand = x + step * t;
            let (f_c, j_c, _) = model.distort_with_jacobians(&cand);
            let r_c = xd - f_c;
            let n_c = r_c.norm();
            if n_c.is_finite() && n_c < res_norm {
                x = cand;
                jac = j_c;
                res = r_c;
                res_norm = n_c;
                accepted = true;
                break;
            }
            t *= 0.5;
        }
        if !accepted {
            break;
        }
    }
    Err(CameraError::UndistortionDidNotConverge {
        model: model.kalibr_name(),
        normalized: [xd.x, xd.y],
        pixel: None,
        iterations,
        residual: res_norm,
    })
}
