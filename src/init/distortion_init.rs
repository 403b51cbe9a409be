//! Linear initialisation of the radial distortion `k1, k2` from line correspondences, given
//! `K` and the view poses ("distortion from a linear solve", issue 7 and LECalib's
//! "solve a linearized system after M is estimated").
//!
//! The constraint is the plumb line's: every model line is straight, so the undistorted
//! points of one observed line must be collinear — independent of the poses and, to first
//! order, of errors in `K` (which is where the linear initialisation's errors are: a DLT on
//! distorted pixels absorbs barrel distortion into a shorter focal length and biased poses,
//! and a fit of `k1` against the projected model lines inherits that bias; measured: `k1 =
//! +0.038` for a true `−0.08`).
//!
//! With the camera at its current parameters, each observed pixel `p` is taken to the
//! normalised plane, `x_d = K⁻¹ p̃`, and undistorted, `x_u = D⁻¹(x_d)`. Changing the radial
//! coefficients by `δ = (δk1, δk2)` moves it by `−J_x⁻¹ J_k δ` to first order (`J_x =
//! ∂D/∂x_u`, `J_k = ∂D/∂(k1, k2)`). For one line with total-least-squares normal `n`, the
//! signed distances of its points to their fitted line are
//!
//! $$ s_i(δ) ≈ s_i + g_i δ,\qquad g_i = −nᵀ J_x^{-1} J_k , $$
//!
//! and refitting the line absorbs any change of the form `a + b t_i` (`t_i` the position
//! along the line), so the line contributes `P (s + G δ)` with `P` the projector
//! orthogonal to `span{1, t}` over its points (`P s = s` already, by the fit). All lines
//! with at least three points give one 2-unknown least-squares problem, solved in closed
//! form; lines observed by their endpoints only carry no distortion information. The
//! radial terms are the first two distortion coefficients of both `pinhole-radtan` (`k1, k2`
//! of `[k1, k2, p1, p2, k3]`) and `pinhole-equi` (`k1, k2` of `[k1, k2, k3, k4]`); the
//! other coefficients stay as they are.
//!
//! The normalisation needs `K`, which the linear initialisation estimated from distorted
//! pixels; [`super::init_camera()`] therefore alternates this step with re-estimating `K`
//! and the poses from the undistorted pixels.

use nalgebra::{DMatrix, DVector, Matrix2, Matrix3, Vector2};

use super::{LineInitError, LineObservation};
use crate::geometry::camera::{Camera, CameraModel, CameraModelKind};

/// Index of `k1` in `[fx, fy, cx, cy, distortion…]` (the same for every model with
/// distortion).
pub const K1_INDEX: usize = 4;

/// Whether `kind` has the radial coefficients `k1, k2` this initialiser estimates.
pub fn has_radial_distortion(kind: CameraModelKind) -> bool {
    kind.num_params() >= K1_INDEX + 2
}

fn camera(params: &DVector<f64>, kind: CameraModelKind) -> Result<Camera, LineInitError> {
    kind.build(params.as_slice())
        .map_err(|e| LineInitError::NoIntrinsics(format!("camera {kind}: {e}")))
}

/// One linear step: the change `δ = (δk1, δk2)` of the radial coefficients that best
/// straightens every observed line after undistortion (see the module docs). `None` when
/// `kind` has no radial coefficients or the points do not determine `δ` (no line with three
/// or more points, or no curvature signal, e.g. every point near the centre).
pub fn radial_distortion_step(
    params: &DVector<f64>,
    kind: CameraModelKind,
    views: &[Vec<LineObservation>],
) -> Result<Option<Vector2<f64>>, LineInitError> {
    if !has_radial_distortion(kind) {
        return Ok(None);
    }
    let cam = camera(params, kind)?;
    let pin = *cam.pinhole();
    let mut ata = Matrix2::zeros();
    let mut atb = Vector2::zeros();
    let mut lines = 0usize;
    for o in views.iter().flatten() {
        if o.points.len() < 3 {
            continue;
        }
        // Undistorted points and the derivative of each with respect to δ.
        let mut xs = Vec::with_capacity(o.points.len());
        let mut ds = Vec::with_capacity(o.points.len());
        for p in &o.points {
            let Ok(xu) = cam.undistort(&pin.to_normalized(p)) else {
                continue;
            };
            let (_, j_x, j_k) = cam.distort_with_jacobians(&xu);
            let Some(j_x_inv) = j_x.try_inverse() else {
                continue;
            };
            xs.push(xu);
            ds.push(-(j_x_inv * j_k.fixed_view::<2, 2>(0, 0)));
        }
        let m = xs.len();
        if m < 3 {
            continue;
        }
        let mean = xs.iter().fold(Vector2::zeros(), |a, x| a + x) / m as f64;
        // The total-least-squares line of the undistorted points, `n·x + c = 0`, `|n| = 1`.
        let fitted = LineObservation {
            model: o.model,
            points: xs,
        };
        let l = fitted.image_line(&Matrix3::identity());
        let xs = fitted.points;
        let n = Vector2::new(l.x, l.y);
        let d = Vector2::new(-n.y, n.x);
        let s = DVector::from_iterator(m, xs.iter().map(|x| n.dot(x) + l.z));
        let t = DVector::from_iterator(m, xs.iter().map(|x| d.dot(&(x - mean))));
        let mut g = DMatrix::from_fn(m, 2, |i, c| n.dot(&ds[i].column(c)));
        // Project out span{1, t}: 1 and t are orthogonal (t has zero mean).
        let tt = t.norm_squared();
        for c in 0..2 {
            let mut col = g.column(c).into_owned();
            let mean_c = col.mean();
            col.add_scalar_mut(-mean_c);
            if tt > 0.0 {
                let proj = col.dot(&t) / tt;
                col.axpy(-proj, &t, 1.0);
            }
            g.set_column(c, &col);
        }
        let gt = g.transpose();
        ata += Matrix2::from_iterator((&gt * &g).iter().copied());
        atb += Vector2::from_iterator((&gt * &s).iter().copied());
        lines += 1;
    }
    if lines == 0 {
        return Ok(None);
    }
    // Both r² and r⁴ must be seen: not every point at one radius.
    let eig = ata.symmetric_eigen();
    let (lo, hi) = (eig.eigenvalues.min(), eig.eigenvalues.max());
    if !(hi > 0.0 && lo > 1e-12 * hi) {
        return Ok(None);
    }
    let delta = -(ata.try_inverse().expect("checked positive definite above") * atb);
    Ok(delta.iter().all(|x| x.is_finite()).then_some(delta))
}

/// The views with every observed pixel undistorted by the camera `params` (`K` kept:
/// `p ↦ K D⁻¹(K⁻¹ p̃)`). A pixel that cannot be undistorted (past the fold of the
/// distortion) is dropped; an observation left with fewer than two points is dropped.
pub fn undistort_views(
    params: &DVector<f64>,
    kind: CameraModelKind,
    views: &[Vec<LineObservation>],
) -> Result<Vec<Vec<LineObservation>>, LineInitError> {
    let cam = camera(params, kind)?;
    let pin = *cam.pinhole();
    Ok(views
        .iter()
        .map(|obs| {
            obs.iter()
                .filter_map(|o| {
                    let points: Vec<Vector2<f64>> = o
                        .points
                        .iter()
                        .filter_map(|p| cam.undistort(&pin.to_normalized(p)).ok())
                        .map(|x| pin.to_pixel(&x))
                        .collect();
                    (points.len() >= 2).then_some(LineObservation {
                        model: o.model,
                        points,
                    })
                })
                .collect()
        })
        .collect())
}
