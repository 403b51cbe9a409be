//! The line homography of a planar target from ≥ 4 line correspondences, and the target pose
//! it gives when `K` is known.
//!
//! **Homography.** A planar target's lines lie in its `z = 0` plane, so a model point
//! `X = (x, y, 0)` projects by the 3×3 homography `H = K [r₁ r₂ t]`: `x ~ H (x, y, 1)ᵀ`.
//! An image line `l` and a model line `L` are related by `l ~ H⁻ᵀ L`; equivalently, both model
//! endpoints map onto the observed line, `lᵀ H X̃ = 0`, two equations linear in the 9 entries
//! of `H` per line — the form solved here, with Hartley normalisation of the image points and
//! of the model points in the plane. Four lines in general position (no three concurrent,
//! parallel lines counting as concurrent at infinity) determine `H`.
//!
//! **Pose** (Zhang 2000). With `B = K⁻¹ H = λ [r₁ r₂ t]`, `λ = ±2 / (‖b₁‖ + ‖b₂‖)` (sign
//! such that the target origin is in front, `t_z > 0`), `r₃ = r₁ × r₂`, and the rotation is the
//! nearest orthonormal matrix to `[r₁ r₂ r₃]`.

use nalgebra::{DMatrix, Matrix3, Vector2, Vector3};

use super::dlt_support::{all_parallel, normalise_2d, null_vector};
use super::{LineInitError, LineObservation};
use crate::geometry::{SE3, SO3};

/// Lines the planar line homography needs.
pub const MIN_LINES_PLANAR: usize = 4;

/// A model point farther than this from the target's `z = 0` plane (m) is not planar.
const PLANARITY_TOLERANCE_M: f64 = 1e-6;

/// A null-space ratio below this means the lines do not determine `H` uniquely.
const DEGENERACY_RATIO: f64 = 1e-9;

/// The homography `H` (pixels from target-plane `(x, y, 1)`, metres; unit Frobenius norm)
/// from ≥ 4 line correspondences of a planar target (model lines in `z = 0`).
pub fn homography_from_lines(obs: &[LineObservation]) -> Result<Matrix3<f64>, LineInitError> {
    for (i, o) in obs.iter().enumerate() {
        o.validate(i)?;
        if let Some(p) = o.model.iter().find(|p| p.z.abs() > PLANARITY_TOLERANCE_M) {
            return Err(LineInitError::NotPlanar { line: i, z: p.z });
        }
    }
    if obs.len() < MIN_LINES_PLANAR {
        return Err(LineInitError::TooFewLines {
            found: obs.len(),
            needed: MIN_LINES_PLANAR,
        });
    }
    let directions: Vec<Vector3<f64>> = obs.iter().map(|o| o.model[1] - o.model[0]).collect();
    if all_parallel(&directions) {
        return Err(LineInitError::AllParallel { lines: obs.len() });
    }
    let model: Vec<Vector2<f64>> = obs.iter().flat_map(|o| o.model.map(|p| p.xy())).collect();
    let u = normalise_2d(&model);
    let image_points: Vec<_> = obs.iter().flat_map(|o| o.points.iter().copied()).collect();
    let t = normalise_2d(&image_points);
    let mut a = DMatrix::zeros(2 * obs.len(), 9);
    for (i, o) in obs.iter().enumerate() {
        let l = o.image_line(&t);
        for (e, x) in o.model.iter().enumerate() {
            let xn = u * Vector3::new(x.x, x.y, 1.0);
            for r in 0..3 {
                for c in 0..3 {
                    a[(2 * i + e, 3 * r + c)] = l[r] * xn[c];
                }
            }
        }
    }
    let (v, ratio) = null_vector(&a);
    if ratio < DEGENERACY_RATIO {
        return Err(LineInitError::Degenerate {
            what: "line homography",
            ratio,
        });
    }
    let hn = Matrix3::from_row_slice(v.as_slice());
    let t_inv = t
        .try_inverse()
        .expect("a Hartley similarity has a positive scale, so it is invertible");
    let h = t_inv * hn * u;
    Ok(h / h.norm())
}

/// The target pose `T_cam_target` from a planar target's homography `h` and intrinsics `k`
/// (see the module docs). Errors when `h` or `k` is singular or not finite.
pub fn pose_from_homography(k: &Matrix3<f64>, h: &Matrix3<f64>) -> Result<SE3, LineInitError> {
    let singular = || LineInitError::NoIntrinsics("K or the homography is singular".into());
    let b = k.try_inverse().ok_or_else(singular)? * h;
    let (b1, b2, b3) = (b.column(0), b.column(1), b.column(2));
    let norm = b1.norm() + b2.norm();
    if !(norm.is_finite() && norm > 0.0) {
        return Err(singular());
    }
    let mut lambda = 2.0 / norm;
    if b3.z < 0.0 {
        lambda = -lambda;
    }
    let r1 = b1 * lambda;
    let r2 = b2 * lambda;
    let r3 = r1.cross(&r2);
    let rot = SO3::from_matrix(&Matrix3::from_columns(&[r1, r2, r3])).ok_or_else(singular)?;
    Ok(SE3::from_parts(rot, b3 * lambda))
}
