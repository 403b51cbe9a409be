//! The image of a 3-D line through a distorting camera, and the distance of a pixel to it.
//!
//! Under lens distortion a straight 3-D line images to a curve
//! `q(s) = π(A + s D)` (`A` a point of the line and `D` its direction, in the camera frame,
//! `π` the camera's projection with distortion). The distance of an observed pixel `o` to that
//! curve is found by minimising `½‖o − q(s)‖²` over the line parameter `s` with a 1-D
//! Gauss–Newton iteration:
//!
//! $$ s \leftarrow s + \frac{q'(s)^\top (o - q(s))}{\|q'(s)\|^2}, \qquad
//!    q'(s) = \frac{\partial \pi}{\partial p}\Big|_{A + sD} D $$
//!
//! started from the closed-form minimiser of the algebraic (pinhole) error of the observation
//! after one fixed-point undistortion step; 2–4 iterations then reach 1e-7 px. At the foot `s*` the
//! signed distance is `r = nᵀ(o − q(s*))` with `n` the unit normal `(−q'_y, q'_x)/‖q'‖`, and by
//! the envelope theorem (`n ⊥ q'`, `o − q(s*) ∥ n`) its derivative with respect to any
//! parameter `θ` of the camera or the line is simply
//!
//! $$ \frac{\partial r}{\partial \theta} = -n^\top \frac{\partial q}{\partial \theta}\Big|_{s = s^*} $$
//!
//! so the foot itself needs no differentiation.

use nalgebra::{Vector2, Vector3};

use super::camera::{CameraModel, Projection};

/// Iteration limit of [`closest_point_on_line_image`]; it typically converges in 2–4.
pub const FOOT_MAX_ITERATIONS: usize = 30;
/// Convergence test of [`closest_point_on_line_image`]: the next step would move the foot by
/// less than this many pixels (`|Δs| · ‖q'‖`). The distance is stationary in `s` at the foot,
/// so stopping one step early changes it by only `O(κ Δ²)` (`κ` the curvature): `~1e-14` px.
pub const FOOT_TOLERANCE_PX: f64 = 1e-7;
/// When [`FOOT_MAX_ITERATIONS`] are used up, a foot whose last step was below this many
/// pixels is still accepted: rounding can keep a far-out foot's steps just above
/// [`FOOT_TOLERANCE_PX`] (seen at 1.03e-7 px), and the distance then differs from the
/// converged one by `O(κ Δ²)`, far below any measurement's noise.
pub const FOOT_ACCEPT_PX: f64 = 1e-4;

/// Why the distance of a pixel to a line image is undefined.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum LineImageError {
    /// The point of the line nearest the observation is behind (or in the plane of) the camera.
    #[error("the line point nearest the observation is behind the camera (z = {z:.3e} m)")]
    BehindCamera {
        /// Its depth.
        z: f64,
    },
    /// The line passes through the optical centre: its image is a single point.
    #[error("the line passes through the optical centre; its image is a point")]
    Degenerate,
    /// The 1-D Gauss–Newton did not converge.
    #[error("closest point on the line image did not converge (last step {step_px:.3e} px)")]
    DidNotConverge {
        /// The last step, in pixels.
        step_px: f64,
    },
}

/// The foot of an observed pixel on the image of a 3-D line, with what a factor needs for its
/// Jacobians.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LineImageFoot {
    /// The line parameter `s*` (`A + s* D` is the 3-D point).
    pub s: f64,
    /// The 3-D point `A + s* D`, camera frame.
    pub point: Vector3<f64>,
    /// Its projection `q(s*)` with Jacobians with respect to the point and the intrinsics.
    pub projection: Projection,
    /// The unit normal `n = (−q'_y, q'_x)/‖q'‖` of the line image at the foot.
    pub normal: Vector2<f64>,
    /// The signed distance `nᵀ(o − q(s*))`, pixels. Positive when `o` lies to the left of the
    /// image of `D` (in the image's x-right, y-down axes: counter-clockwise of `q'` by 90°).
    pub distance: f64,
    /// Gauss–Newton iterations used (the last one only verifies convergence).
    pub iterations: usize,
}

/// The closest point to `observed` (pixels) on the image of the line `A + s D` (camera
/// frame), and the signed distance to it. See the module docs for the method.
pub fn closest_point_on_line_image<C: CameraModel>(
    camera: &C,
    a: &Vector3<f64>,
    d: &Vector3<f64>,
    observed: &Vector2<f64>,
) -> Result<LineImageFoot, LineImageError> {
    // Start: the s minimising the algebraic error ‖(A_xy + s D_xy) − y (A_z + s D_z)‖² with y
    // the (still distorted) normalized observation; exact for an undistorted pinhole.
    // One fixed-point step of undistortion, y = 2x_d − distort(x_d), removes the first-order
    // distortion from the start (one `distort`, no iteration).
    let xd = camera.pinhole().to_normalized(observed);
    let y = xd * 2.0 - camera.distort(&xd);
    let w = Vector2::new(d.x - y.x * d.z, d.y - y.y * d.z);
    let v = Vector2::new(y.x * a.z - a.x, y.y * a.z - a.y);
    let ww = w.norm_squared();
    if ww.is_nan() || ww <= 1e-300 {
        return Err(LineImageError::Degenerate);
    }
    let mut s = w.dot(&v) / ww;
    let mut step_px = f64::INFINITY;
    for iteration in 1..=FOOT_MAX_ITERATIONS {
        let point = a + d * s;
        if point.z.is_nan() || point.z <= 0.0 {
            return Err(LineImageError::BehindCamera { z: point.z });
        }
        let projection = camera
            .project_with_jacobians(&point)
            .ok_or(LineImageError::BehindCamera { z: point.z })?;
        let tangent = projection.d_point * d;
        let tn2 = tangent.norm_squared();
        if tn2.is_nan() || tn2 <= 1e-300 {
            return Err(LineImageError::Degenerate);
        }
        let residual = observed - projection.pixel;
        let ds = tangent.dot(&residual) / tn2;
        let tn = tn2.sqrt();
        step_px = ds.abs() * tn;
        let last = iteration == FOOT_MAX_ITERATIONS && step_px <= FOOT_ACCEPT_PX;
        if step_px <= FOOT_TOLERANCE_PX || last {
            let normal = Vector2::new(-tangent.y, tangent.x) / tn;
            return Ok(LineImageFoot {
                s,
                point,
                projection,
                normal,
                distance: normal.dot(&residual),
                iterations: iteration,
            });
        }
        s += ds;
    }
    Err(LineImageError::DidNotConverge { step_px })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::camera::{Camera, camera_tests::SplitMix};

    fn radtan() -> Camera {
        Camera::from_kalibr(
            "pinhole-radtan",
            &[800.0, 800.0, 640.0, 360.0, -0.28, 0.07, 1e-3, -5e-4, 0.0],
        )
        .expect("valid")
    }

    #[test]
    fn distance_equals_brute_force_distance_to_the_distorted_curve() {
        let cam = radtan();
        let mut rng = SplitMix(3);
        for _ in 0..30 {
            let a = Vector3::new(
                rng.uniform(-1.0, 1.0),
                rng.uniform(-0.6, 0.6),
                rng.uniform(2.0, 4.0),
            );
            let d = Vector3::new(
                rng.uniform(-1.0, 1.0),
                rng.uniform(-1.0, 1.0),
                rng.uniform(-0.3, 0.3),
            );
            let s_true = rng.uniform(-0.5, 0.5);
            let on_curve = cam.project(&(a + d * s_true)).expect("front");
            let offset = Vector2::new(rng.uniform(-3.0, 3.0), rng.uniform(-3.0, 3.0));
            let o = on_curve + offset;
            let foot = closest_point_on_line_image(&cam, &a, &d, &o).expect("defined");
            // Brute force: dense sampling of the curve around the foot, then golden refinement.
            let dist = |s: f64| (cam.project(&(a + d * s)).expect("front") - o).norm();
            let (mut lo, mut hi) = (foot.s - 0.05, foot.s + 0.05);
            for _ in 0..200 {
                let m1 = lo + (hi - lo) * 0.382;
                let m2 = lo + (hi - lo) * 0.618;
                if dist(m1) < dist(m2) {
                    hi = m2
                } else {
                    lo = m1
                }
            }
            let brute = dist(0.5 * (lo + hi));
            assert!(
                (foot.distance.abs() - brute).abs() < 1e-7,
                "{} vs {brute}",
                foot.distance
            );
            assert!(foot.distance.abs() <= offset.norm() + 1e-9);
            // An observation on the curve has zero distance.
            let zero = closest_point_on_line_image(&cam, &a, &d, &on_curve).expect("defined");
            assert!(
                foot.iterations <= 6 && zero.iterations <= 6,
                "{} {}",
                foot.iterations,
                zero.iterations
            );
            assert!(zero.distance.abs() < 1e-8);
        }
    }

    #[test]
    fn degenerate_and_behind_lines_are_errors() {
        let cam = radtan();
        // A line along the optical axis images to a point.
        let err = closest_point_on_line_image(
            &cam,
            &Vector3::new(0.0, 0.0, 2.0),
            &Vector3::z(),
            &Vector2::new(640.0, 360.0),
        );
        assert_eq!(err, Err(LineImageError::Degenerate));
        // A line behind the camera.
        let err = closest_point_on_line_image(
            &cam,
            &Vector3::new(0.0, 0.0, -2.0),
            &Vector3::x(),
            &Vector2::new(700.0, 360.0),
        );
        assert!(matches!(err, Err(LineImageError::BehindCamera { .. })));
    }
}
