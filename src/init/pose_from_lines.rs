//! The target pose of one view when the intrinsics are known: a linear estimate from the
//! lines, then a few damped Gauss–Newton steps on the pixel distances.
//!
//! **Linear.** Planar targets: the line homography and [`pose_from_homography`]. Non-planar
//! targets: the 3×4 DLT `P ∝ K [R | t]`, then `K⁻¹P = λ [R' | t']` with
//! `λ = ∛det(K⁻¹M)`, `R` the nearest rotation to `R'`, `t = t'`.
//!
//! **Refinement.** For every model endpoint `X` of a line with observed (fitted, pixel) image
//! line `l`, `a² + b² = 1`, the residual is the seed's signed distance
//!
//! $$ r = \frac{l^\top K P_c}{P_{c,z}}, \quad P_c = R X + t, \qquad
//!    \frac{\partial r}{\partial P_c} = \frac{K^\top l - r\, e_3}{P_{c,z}}, \quad
//!    \frac{\partial P_c}{\partial \xi} = R\,[\,I,\; -X^\wedge\,] $$
//!
//! (right perturbation `T ⊕ ξ = T·exp(ξ)`, `ξ = [ρ; φ]`). At most
//! [`POSE_REFINE_ITERATIONS`] steps, each accepted only when the cost decreases (otherwise the
//! damping grows): a bounded cost, as every initialiser here.

use nalgebra::{Matrix3, Matrix6, RowVector6, Vector3, Vector6};

use super::line_dlt::projection_from_lines;
use super::line_homography::{homography_from_lines, pose_from_homography};
use super::{LineInitError, LineObservation};
use crate::geometry::{SE3, SO3, hat};

/// Damped Gauss–Newton iterations of [`refine_pose`].
pub const POSE_REFINE_ITERATIONS: usize = 10;

/// `T_cam_target` of one view from its lines and known intrinsics `k` (zero skew or not),
/// linear then refined (see the module docs). Planar targets need ≥ 4 lines, non-planar ≥ 6.
pub fn pose_from_lines(
    k: &Matrix3<f64>,
    obs: &[LineObservation],
    planar: bool,
) -> Result<SE3, LineInitError> {
    let linear = if planar {
        pose_from_homography(k, &homography_from_lines(obs)?)?
    } else {
        let p = projection_from_lines(obs)?.projection;
        let k_inv = k
            .try_inverse()
            .ok_or_else(|| LineInitError::NoIntrinsics("K is singular".into()))?;
        let q = k_inv * p;
        let m: Matrix3<f64> = q.fixed_view::<3, 3>(0, 0).into_owned();
        let lambda = m.determinant().cbrt();
        if !(lambda.is_finite() && lambda != 0.0) {
            return Err(LineInitError::Degenerate {
                what: "pose from the 3x4 projection",
                ratio: 0.0,
            });
        }
        let rot = SO3::from_matrix(&(m / lambda)).ok_or(LineInitError::Degenerate {
            what: "pose from the 3x4 projection",
            ratio: 0.0,
        })?;
        SE3::from_parts(rot, q.column(3) / lambda)
    };
    Ok(refine_pose(k, obs, &linear))
}

/// Sum of squared endpoint-to-line distances (px²) of `t_cam_target`, `None` when a model
/// endpoint is at or behind the camera.
fn cost(k: &Matrix3<f64>, lines: &[(Vector3<f64>, [Vector3<f64>; 2])], t: &SE3) -> Option<f64> {
    let mut c = 0.0;
    for (l, model) in lines {
        let u = k.transpose() * l;
        for x in model {
            let p = t.act(x);
            if p.z <= 0.0 {
                return None;
            }
            c += (u.dot(&p) / p.z).powi(2);
        }
    }
    Some(c)
}

/// Refines `t_cam_target` by damped Gauss–Newton on the endpoint-to-line pixel distances
/// (see the module docs); returns the start when no step lowers the cost. Observations are
/// assumed valid ([`LineObservation::validate`]).
pub fn refine_pose(k: &Matrix3<f64>, obs: &[LineObservation], start: &SE3) -> SE3 {
    let lines: Vec<(Vector3<f64>, [Vector3<f64>; 2])> = obs
        .iter()
        .map(|o| (o.image_line(&Matrix3::identity()), o.model))
        .collect();
    let mut t = *start;
    let Some(mut current) = cost(k, &lines, &t) else {
        return t;
    };
    let mut damping = 1e-6;
    for _ in 0..POSE_REFINE_ITERATIONS {
        let mut h = Matrix6::zeros();
        let mut g = Vector6::zeros();
        let r_mat = t.rotation().matrix();
        for (l, model) in &lines {
            let u = k.transpose() * l;
            for x in model {
                let p = t.act(x);
                let r = u.dot(&p) / p.z;
                let dr_dp = (u - Vector3::z() * r) / p.z;
                let jr = dr_dp.transpose() * r_mat;
                let jphi = -(dr_dp.transpose() * r_mat * hat(x));
                let j = RowVector6::new(jr[0], jr[1], jr[2], jphi[0], jphi[1], jphi[2]);
                h += j.transpose() * j;
                g += j.transpose() * r;
            }
        }
        let mut accepted = false;
        while damping < 1e8 {
            let mut hd = h;
            for i in 0..6 {
                hd[(i, i)] += damping * h[(i, i)].max(1e-12);
            }
            let Some(step) = hd.cholesky().map(|c| c.solve(&(-g))) else {
                damping *= 10.0;
                continue;
            };
            let candidate = t.compose(&SE3::exp(&step));
            match cost(k, &lines, &candidate) {
                Some(c) if c < current => {
                    let converged = current - c <= 1e-12 * current;
                    t = candidate;
                    current = c;
                    damping = (damping / 10.0).max(1e-9);
                    accepted = !converged;
                    break;
                }
                _ => damping *= 10.0,
            }
        }
        if !accepted {
            break;
        }
    }
    t
}
