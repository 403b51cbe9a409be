//! Point-to-plane and point-to-line terms of a rigid registration, stacked as one quadratic
//! form in `z = [vec(R); t; 1]`.
//!
//! Every term is a residual linear in `(vec(R), t)` for a transform `T = (R, t)` that maps
//! lidar points `p` into the camera (or target) frame, `q = R p + t`:
//!
//! - point-to-plane: `r = nᵀ(R p + t) + d` (1 residual, metres), for the plane `nᵀx + d = 0`;
//! - point-to-line: `r = P⊥ (R p + t − c)` with `P⊥ = I − u uᵀ` (3 residuals of rank 2,
//!   metres), for the line through `c` with unit direction `u`.
//!
//! With `vec(R)` stacked column-major (`R p = (pᵀ ⊗ I₃) vec(R)`), each residual is
//! `r = A vec(R) + B t + c`, so the weighted sum of squares is `zᵀ M z` with the 13×13
//! positive semi-definite `M = Σ w [A B c]ᵀ[A B c]`. Only `M` is kept: the memory and the cost of
//! everything downstream are independent of the number of points.

use nalgebra::{Matrix3, Rotation3, SMatrix, SVector, Vector3};

/// `z = [vec(R) (9); t (3); 1]`.
pub type PoseVector = SVector<f64, 13>;

/// The stacked quadratic form `Σ w ‖A vec(R) + B t + c‖² = zᵀ M z`.
#[derive(Clone, Debug)]
pub struct PoseTerms {
    m: SMatrix<f64, 13, 13>,
    planes: usize,
    lines: usize,
    rejected: usize,
}

/// A term is usable when its normal or direction has a finite, positive length and its weight
/// is finite and positive.
fn valid(norm: f64, weight: f64) -> bool {
    norm.is_finite() && norm > 0.0 && weight.is_finite() && weight > 0.0
}

impl Default for PoseTerms {
    fn default() -> Self {
        PoseTerms {
            m: SMatrix::zeros(),
            planes: 0,
            lines: 0,
            rejected: 0,
        }
    }
}

impl PoseTerms {
    /// No terms yet.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds `w (nᵀ(R p + t) + d)²` for a lidar point `p` on the plane `nᵀx + d = 0` of the
    /// camera frame. `n` is normalised here; `weight` is `1/σ²` with σ in metres. An unusable
    /// term is left out and counted by [`PoseTerms::rejected_terms`].
    pub fn add_point_to_plane(&mut self, p: &Vector3<f64>, n: &Vector3<f64>, d: f64, weight: f64) {
        let norm = n.norm();
        if !valid(norm, weight) || !p.iter().all(|v| v.is_finite()) || !d.is_finite() {
            self.rejected += 1;
            return;
        }
        let n = n / norm;
        let d = d / norm;
        let mut row = PoseVector::zeros();
        for j in 0..3 {
            for i in 0..3 {
                row[3 * j + i] = p[j] * n[i];
            }
        }
        row.fixed_rows_mut::<3>(9).copy_from(&n);
        row[12] = d;
        self.m += weight * row * row.transpose();
        self.planes += 1;
    }

    /// Adds `w ‖P⊥(R p + t − c)‖²` for a lidar point `p` on the line through `c` with direction
    /// `u` (normalised here) in the camera frame. `weight` is `1/σ²` with σ in metres.
    pub fn add_point_to_line(
        &mut self,
        p: &Vector3<f64>,
        c: &Vector3<f64>,
        u: &Vector3<f64>,
        weight: f64,
    ) {
        let norm = u.norm();
        if !valid(norm, weight) || !p.iter().chain(c.iter()).all(|v| v.is_finite()) {
            self.rejected += 1;
            return;
        }
        let u = u / norm;
        let perp = Matrix3::identity() - u * u.transpose();
        let mut a = SMatrix::<f64, 3, 13>::zeros();
        for j in 0..3 {
            a.fixed_view_mut::<3, 3>(0, 3 * j).copy_from(&(perp * p[j]));
        }
        a.fixed_view_mut::<3, 3>(0, 9).copy_from(&perp);
        a.fixed_view_mut::<3, 1>(0, 12).copy_from(&(-perp * c));
        self.m += weight * a.transpose() * a;
        self.lines += 1;
    }

    /// Adds every term of `other`.
    pub fn extend(&mut self, other: &PoseTerms) {
        self.m += other.m;
        self.planes += other.planes;
        self.lines += other.lines;
        self.rejected += other.rejected;
    }

    /// Terms left out because a coordinate was not finite, the normal or direction had zero
    /// length, or the weight was not positive. Callers report this count; it should be 0.
    pub fn rejected_terms(&self) -> usize {
        self.rejected
    }

    /// Number of point-to-plane terms.
    pub fn plane_terms(&self) -> usize {
        self.planes
    }

    /// Number of point-to-line terms.
    pub fn line_terms(&self) -> usize {
        self.lines
    }

    /// The 13×13 matrix `M`.
    pub fn matrix(&self) -> &SMatrix<f64, 13, 13> {
        &self.m
    }

    /// The weighted sum of squared residuals at `(R, t)`.
    pub fn cost(&self, r: &Rotation3<f64>, t: &Vector3<f64>) -> f64 {
        let z = pose_vector(r, t);
        (z.transpose() * self.m * z)[0]
    }
}

impl PoseTerms {
    /// The Gauss–Newton information matrix (6×6) of the pose at rotation `R` (it does not depend on `t`), for the
    /// perturbation `(δt, δφ)` (translation first): `t ← t + δt`, `R ← R·exp(δφ)`.
    /// With weights `1/σ²` its inverse is the covariance of the estimate (Cramér–Rao bound).
    pub fn information(&self, r: &Rotation3<f64>) -> SMatrix<f64, 6, 6> {
        // ∂z/∂(δt, δφ): vec(R [e_k]×) for the rotation, the identity for the translation.
        let mut j = SMatrix::<f64, 13, 6>::zeros();
        for k in 0..3 {
            j[(9 + k, k)] = 1.0;
            let d = r.matrix() * Vector3::ith(k, 1.0).cross_matrix();
            j.fixed_view_mut::<9, 1>(0, 3 + k)
                .copy_from_slice(d.as_slice());
        }
        j.transpose() * self.m * j
    }
}

/// `[vec(R); t; 1]` with `vec` column-major.
pub fn pose_vector(r: &Rotation3<f64>, t: &Vector3<f64>) -> PoseVector {
    let mut z = PoseVector::zeros();
    let m = r.matrix();
    for j in 0..3 {
        for i in 0..3 {
            z[3 * j + i] = m[(i, j)];
        }
    }
    z.fixed_rows_mut::<3>(9).copy_from(t);
    z[12] = 1.0;
    z
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn quadratic_form_reproduces_the_residuals() {
        let r = Rotation3::from_euler_angles(0.3, -0.2, 1.1);
        let t = Vector3::new(0.1, -0.4, 2.0);
        let p = Vector3::new(1.0, 2.0, -0.5);
        let n = Vector3::new(0.0, 0.6, 0.8);
        let d = -1.5;
        let mut terms = PoseTerms::new();
        terms.add_point_to_plane(&p, &(2.0 * n), 2.0 * d, 4.0);
        let expected = 4.0 * (n.dot(&(r * p + t)) + d).powi(2);
        assert!((terms.cost(&r, &t) - expected).abs() < 1e-12 * expected.max(1.0));

        let c = Vector3::new(0.2, 0.3, 1.0);
        let u = Vector3::new(1.0, 1.0, 0.0);
        let mut lines = PoseTerms::new();
        lines.add_point_to_line(&p, &c, &u, 1.0);
        let q = r * p + t - c;
        let un = u.normalize();
        let expected = (q - un * un.dot(&q)).norm_squared();
        assert!((lines.cost(&r, &t) - expected).abs() < 1e-12 * expected.max(1.0));
        assert_eq!((lines.plane_terms(), lines.line_terms()), (0, 1));
    }

    #[test]
    fn unusable_terms_are_counted_not_added() {
        let mut terms = PoseTerms::new();
        let p = Vector3::new(1.0, 2.0, 3.0);
        terms.add_point_to_plane(&p, &Vector3::zeros(), 1.0, 1.0);
        terms.add_point_to_plane(&Vector3::new(f64::NAN, 0.0, 0.0), &Vector3::z(), 1.0, 1.0);
        terms.add_point_to_line(&p, &p, &Vector3::x(), -1.0);
        assert_eq!(terms.rejected_terms(), 3);
        assert_eq!(terms.plane_terms() + terms.line_terms(), 0);
        assert_eq!(terms.matrix(), &SMatrix::<f64, 13, 13>::zeros());
    }
}
