//! The 3×4 projection of a camera from ≥ 6 line correspondences with a non-planar target
//! (LECalib's non-planar DLT), and its RQ decomposition into `K`, `R`, `t`.
//!
//! **Constraint.** A model point `X` (homogeneous, target frame) on a model line projects to
//! `x ~ P X`; that image lies on the observed image line `l`, so `lᵀ P X = 0` — linear in the
//! 12 entries of `P`:
//!
//! $$ \big(l^\top \otimes X^\top\big)\,\mathrm{vec}_{row}(P) = 0 . $$
//!
//! The two model endpoints of each line give two equations, so ≥ 6 lines determine `P` up
//! to scale (11 degrees of freedom). The lines must not all lie in one plane (then `P`'s
//! restriction to the plane is all that is determined: use the line homography) nor all be
//! parallel.
//!
//! **Normalisation.** Image points and model points are Hartley-normalised
//! (see `dlt_support`); the image line is fitted in the normalised image, and
//! `P = T⁻¹ P' U` maps the null vector back.
//!
//! **Decomposition.** With `P = [M | p₄]` and `det M > 0` (the overall sign of `P` is fixed
//! by requiring `det R = +1`), the RQ decomposition `M = K_raw R` with `K_raw` upper
//! triangular of positive diagonal gives `K = K_raw / K_raw[2,2]` and
//! `t = K⁻¹ p₄ / K_raw[2,2]`, so that `P ∝ K [R | t]` and `T_cam_target = (R, t)`.
//! Noise makes `K`'s skew `K[0,1]` non-zero; it is returned as estimated (the camera models
//! have no skew, [`super::init_camera`] drops it).

use nalgebra::{DMatrix, Matrix3, Matrix3x4, Vector3};

use super::dlt_support::{all_parallel, normalise_2d, normalise_3d, null_vector};
use super::{LineInitError, LineObservation};
use crate::geometry::{SE3, SO3};

/// Lines the non-planar DLT needs.
pub const MIN_LINES_NON_PLANAR: usize = 6;

/// A null-space ratio below this means the lines do not determine `P` uniquely.
const DEGENERACY_RATIO: f64 = 1e-9;

/// Model points whose centred spread has a smallest-to-largest singular value ratio below
/// this are treated as coplanar.
const COPLANARITY_RATIO: f64 = 1e-6;

/// The projection estimated by [`projection_from_lines`].
#[derive(Clone, Debug, PartialEq)]
pub struct ProjectionInit {
    /// Upper-triangular intrinsics, `K[2,2] = 1`, positive diagonal; `K[0,1]` is the
    /// estimated skew.
    pub k: Matrix3<f64>,
    /// The target pose in the camera frame.
    pub t_cam_target: SE3,
    /// The projection `P = K [R | t]` (pixels from target-frame metres).
    pub projection: Matrix3x4<f64>,
}

/// `M = K R` for a 3×3 `M` with `det M ≠ 0`: `K` upper triangular with a positive diagonal,
/// `R` orthonormal with `det R = sign(det M)`. Computed from the QR decomposition of
/// `(E M)ᵀ`, `E` the exchange matrix: `(E M)ᵀ = Q̃ R̃` gives `K = E R̃ᵀ E`, `R = E Q̃ᵀ`, then the
/// signs of `K`'s diagonal are moved into `R`.
pub fn rq_decomposition(m: &Matrix3<f64>) -> (Matrix3<f64>, Matrix3<f64>) {
    let e = Matrix3::new(0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0);
    let qr = (e * m).transpose().qr();
    let mut k = e * qr.r().transpose() * e;
    let mut r = e * qr.q().transpose();
    for i in 0..3 {
        if k[(i, i)] < 0.0 {
            // K D and D R with D = diag(±1), D² = I: the product is unchanged.
            k.column_mut(i).neg_mut();
            r.row_mut(i).neg_mut();
        }
    }
    (k, r)
}

/// Splits a projection `P ∝ K [R | t]` into `K` (`K[2,2] = 1`), `R` (`det R = +1`) and `t`.
/// `None` when `P`'s left 3×3 block is singular or not finite.
pub fn decompose_projection(p: &Matrix3x4<f64>) -> Option<(Matrix3<f64>, SO3, Vector3<f64>)> {
    let mut p = *p;
    let m: Matrix3<f64> = p.fixed_view::<3, 3>(0, 0).into_owned();
    let det = m.determinant();
    let scale = m.norm();
    if !(det.is_finite() && scale > 0.0 && det.abs() > 1e-12 * scale.powi(3)) {
        return None;
    }
    if det < 0.0 {
        p = -p;
    }
    let m: Matrix3<f64> = p.fixed_view::<3, 3>(0, 0).into_owned();
    let (k_raw, r) = rq_decomposition(&m);
    let s = k_raw[(2, 2)];
    let k = k_raw / s;
    let t = k.try_inverse()? * p.column(3) / s;
    Some((k, SO3::from_matrix(&r)?, t))
}

/// The 3×4 projection, `K` and `T_cam_target` from ≥ 6 non-coplanar line correspondences
/// (see the module docs).
///
/// Errors: fewer than 6 lines ([`LineInitError::TooFewLines`]), an unusable observation,
/// coplanar or parallel model lines, a degenerate configuration, or a solution that puts
/// the target behind the camera.
pub fn projection_from_lines(obs: &[LineObservation]) -> Result<ProjectionInit, LineInitError> {
    for (i, o) in obs.iter().enumerate() {
        o.validate(i)?;
    }
    if obs.len() < MIN_LINES_NON_PLANAR {
        return Err(LineInitError::TooFewLines {
            found: obs.len(),
            needed: MIN_LINES_NON_PLANAR,
        });
    }
    let directions: Vec<Vector3<f64>> = obs.iter().map(|o| o.model[1] - o.model[0]).collect();
    if all_parallel(&directions) {
        return Err(LineInitError::AllParallel { lines: obs.len() });
    }
    let model_points: Vec<Vector3<f64>> = obs.iter().flat_map(|o| o.model).collect();
    let u = normalise_3d(&model_points);
    let centred = DMatrix::from_fn(3, model_points.len(), |r, c| {
        (u * model_points[c].push(1.0))[r]
    });
    let sv = centred.singular_values();
    let flatness = sv.min() / sv.max();
    if flatness.is_nan() || flatness < COPLANARITY_RATIO {
        return Err(LineInitError::Coplanar {
            lines: obs.len(),
            flatness,
        });
    }
    let image_points: Vec<_> = obs.iter().flat_map(|o| o.points.iter().copied()).collect();
    let t = normalise_2d(&image_points);
    let mut a = DMatrix::zeros(2 * obs.len(), 12);
    for (i, o) in obs.iter().enumerate() {
        let l = o.image_line(&t);
        for (e, x) in o.model.iter().enumerate() {
            let xn = u * x.push(1.0);
            for r in 0..3 {
                for c in 0..4 {
                    a[(2 * i + e, 4 * r + c)] = l[r] * xn[c];
                }
            }
        }
    }
    let (v, ratio) = null_vector(&a);
    if ratio < DEGENERACY_RATIO {
        return Err(LineInitError::Degenerate {
            what: "3x4 projection",
            ratio,
        });
    }
    let pn = Matrix3x4::from_row_slice(v.as_slice());
    let t_inv = t
        .try_inverse()
        .expect("a Hartley similarity has a positive scale, so it is invertible");
    let p = t_inv * pn * u;
    let (k, r, tr) = decompose_projection(&p).ok_or(LineInitError::Degenerate {
        what: "3x4 projection (singular left block)",
        ratio,
    })?;
    let t_cam_target = SE3::from_parts(r, tr);
    let in_front = model_points
        .iter()
        .filter(|x| t_cam_target.act(x).z > 0.0)
        .count();
    if 2 * in_front < model_points.len() {
        return Err(LineInitError::NoIntrinsics(format!(
            "the DLT solution puts {} of {} model points behind the camera",
            model_points.len() - in_front,
            model_points.len()
        )));
    }
    let mut rt = Matrix3x4::zeros();
    rt.fixed_view_mut::<3, 3>(0, 0)
        .copy_from(&t_cam_target.rotation().matrix());
    rt.set_column(3, t_cam_target.translation());
    let projection = k * rt;
    Ok(ProjectionInit {
        k,
        t_cam_target,
        projection,
    })
}
