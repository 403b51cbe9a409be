//! SO3: 3-D rotations, stored as a unit quaternion.
//!
//! Tangent vectors are rotation vectors `φ ∈ ℝ³` (axis × angle, radians). The perturbation is
//! on the right, `R ⊕ φ = R · exp(φ)`. The closed forms below all have a Taylor branch for tiny
//! angles (so `exp`, `log` and the Jacobians are exact to rounding at `θ = 1e-9` and at 0), and
//! `log` is computed from the quaternion with `atan2`, which stays accurate up to `θ = π`.
//!
//! Formulas, with `θ = ‖φ‖` and `φ^` the skew matrix of `φ` ([`hat`]):
//!
//! $$ \exp(\phi) = I + \frac{\sin\theta}{\theta}\phi^\wedge + \frac{1-\cos\theta}{\theta^2}(\phi^\wedge)^2 $$
//! $$ J_r(\phi) = I - \frac{1-\cos\theta}{\theta^2}\phi^\wedge + \frac{\theta-\sin\theta}{\theta^3}(\phi^\wedge)^2 $$
//! $$ J_r^{-1}(\phi) = I + \tfrac12\phi^\wedge + \Big(\frac{1}{\theta^2} - \frac{\cot(\theta/2)}{2\theta}\Big)(\phi^\wedge)^2 $$

use nalgebra::{DVector, Matrix3, Quaternion, Rotation3, UnitQuaternion, Vector3};

use super::{LieGroup, Manifold};

/// Below this `θ²` the closed forms switch to their Taylor series. At `θ² = 1e-8` the first
/// omitted term is `O(θ⁴) = 1e-16` relative: exact to rounding.
const SMALL_ANGLE_SQ: f64 = 1e-8;

/// The skew-symmetric matrix `v^` with `v^ w = v × w`.
pub fn hat(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// The inverse of [`hat`]: the vector of a skew-symmetric matrix (the antisymmetric part is
/// used, so a slightly non-skew input is projected).
pub fn vee(m: &Matrix3<f64>) -> Vector3<f64> {
    Vector3::new(
        0.5 * (m[(2, 1)] - m[(1, 2)]),
        0.5 * (m[(0, 2)] - m[(2, 0)]),
        0.5 * (m[(1, 0)] - m[(0, 1)]),
    )
}

/// A rotation `R ∈ SO(3)`. `R_a_b` maps directions from frame b to frame a.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SO3 {
    q: UnitQuaternion<f64>,
}

impl Default for SO3 {
    fn default() -> Self {
        Self::IDENTITY
    }
}

impl SO3 {
    /// The identity rotation.
    pub const IDENTITY: SO3 = SO3 {
        q: UnitQuaternion::new_unchecked(Quaternion::new(1.0, 0.0, 0.0, 0.0)),
    };

    /// Names of the tangent coordinates `φ` (radians about the body axes), for reports.
    pub const TANGENT_NAMES: [&'static str; 3] = ["rx", "ry", "rz"];

    /// From a unit quaternion (any sign; `q` and `−q` are the same rotation).
    pub fn from_quaternion(q: UnitQuaternion<f64>) -> Self {
        SO3 { q }
    }

    /// From quaternion components `w, x, y, z`; normalised here. Returns `None` when the norm
    /// is zero or not finite.
    pub fn from_wxyz(w: f64, x: f64, y: f64, z: f64) -> Option<Self> {
        let q = Quaternion::new(w, x, y, z);
        let n = q.norm();
        if !(n.is_finite() && n > 0.0) {
            return None;
        }
        Some(SO3 {
            q: UnitQuaternion::new_unchecked(q / n),
        })
    }

    /// From a rotation matrix (assumed orthonormal, `det = +1`).
    pub fn from_rotation(r: &Rotation3<f64>) -> Self {
        SO3 {
            q: UnitQuaternion::from_rotation_matrix(r),
        }
    }

    /// From a 3×3 matrix, projected to the nearest rotation in the Frobenius norm
    /// (`U diag(1, 1, det(UVᵀ)) Vᵀ` from the SVD `M = U S Vᵀ`), so a slightly non-orthonormal
    /// matrix from a linear solver (DLT, RQ) is accepted. `None` when not finite or rank < 2.
    pub fn from_matrix(m: &Matrix3<f64>) -> Option<Self> {
        if !m.iter().all(|v| v.is_finite()) {
            return None;
        }
        let svd = m.svd(true, true);
        let (u, v_t) = (svd.u?, svd.v_t?);
        let mut s = svd.singular_values;
        s.as_mut_slice().sort_by(|a, b| b.total_cmp(a));
        if s[1] <= 1e-12 * s[0].max(f64::MIN_POSITIVE) {
            return None;
        }
        let d = (u * v_t).determinant().signum();
        let r = u * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * v_t;
        Some(Self::from_rotation(&Rotation3::from_matrix_unchecked(r)))
    }

    /// The geodesic interpolation `a · exp(t · log(a⁻¹ b))`: `a` at `t = 0`, `b` at `t = 1`.
    pub fn interpolate(a: &Self, b: &Self, t: f64) -> Self {
        a.compose(&SO3::exp(&(a.inverse().compose(b).log() * t)))
    }

    /// Roll-pitch-yaw in radians, ROS/URDF fixed-axis convention: roll about x, then pitch
    /// about the fixed y, then yaw about the fixed z, i.e.
    /// `R = R_z(yaw) · R_y(pitch) · R_x(roll)`.
    pub fn from_rpy(roll: f64, pitch: f64, yaw: f64) -> Self {
        let rx = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), roll);
        let ry = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), pitch);
        let rz = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), yaw);
        SO3 { q: rz * ry * rx }
    }

    /// [`SO3::from_rpy`] with angles in degrees (`rpy_deg` in rig files).
    pub fn from_rpy_deg(rpy_deg: [f64; 3]) -> Self {
        Self::from_rpy(
            rpy_deg[0].to_radians(),
            rpy_deg[1].to_radians(),
            rpy_deg[2].to_radians(),
        )
    }

    /// The inverse of [`SO3::from_rpy`]: `(roll, pitch, yaw)` in radians with
    /// `pitch ∈ [−π/2, π/2]`. At `|pitch| = π/2` (gimbal lock) roll is set to 0.
    pub fn to_rpy(&self) -> (f64, f64, f64) {
        let m = self.matrix();
        // R = Rz Ry Rx ⇒ R[2,0] = −sin(pitch), R[2,1] = cos(pitch) sin(roll), R[2,2] = cos(pitch) cos(roll).
        let sp = (-m[(2, 0)]).clamp(-1.0, 1.0);
        let pitch = sp.asin();
        let cp = (m[(2, 1)].powi(2) + m[(2, 2)].powi(2)).sqrt();
        if cp > 1e-12 {
            let roll = m[(2, 1)].atan2(m[(2, 2)]);
            let yaw = m[(1, 0)].atan2(m[(0, 0)]);
            (roll, pitch, yaw)
        } else {
            // Gimbal lock: only yaw − roll·sign(pitch) is defined; choose roll = 0.
            let yaw = (-m[(0, 1)]).atan2(m[(1, 1)]);
            (0.0, pitch, yaw)
        }
    }

    /// [`SO3::to_rpy`] in degrees.
    pub fn to_rpy_deg(&self) -> [f64; 3] {
        let (r, p, y) = self.to_rpy();
        [r.to_degrees(), p.to_degrees(), y.to_degrees()]
    }

    /// The unit quaternion.
    pub fn quaternion(&self) -> &UnitQuaternion<f64> {
        &self.q
    }

    /// The rotation matrix.
    pub fn matrix(&self) -> Matrix3<f64> {
        *self.q.to_rotation_matrix().matrix()
    }

    /// The rotation angle `θ ∈ [0, π]` in radians (the geodesic distance to the identity).
    pub fn angle(&self) -> f64 {
        self.log().norm()
    }

    /// `R · p`.
    pub fn act(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.q * p
    }

    /// `R · p` with its Jacobians: with respect to a right perturbation of `R`,
    /// `∂(R exp(φ) p)/∂φ = −R p^`, and with respect to `p`, `R`.
    pub fn act_with_jacobians(
        &self,
        p: &Vector3<f64>,
    ) -> (Vector3<f64>, Matrix3<f64>, Matrix3<f64>) {
        let r = self.matrix();
        (r * p, -r * hat(p), r)
    }

    /// `exp(φ)` (Rodrigues) via the quaternion `[cos(θ/2), sin(θ/2) φ/θ]`.
    pub fn exp(phi: &Vector3<f64>) -> Self {
        let theta_sq = phi.norm_squared();
        let (w, s) = if theta_sq < SMALL_ANGLE_SQ {
            // cos(θ/2) ≈ 1 − θ²/8, sin(θ/2)/θ ≈ 1/2 − θ²/48.
            (1.0 - theta_sq / 8.0, 0.5 - theta_sq / 48.0)
        } else {
            let theta = theta_sq.sqrt();
            let half = 0.5 * theta;
            (half.cos(), half.sin() / theta)
        };
        let q = Quaternion::new(w, s * phi.x, s * phi.y, s * phi.z);
        // Renormalise: the Taylor branch is accurate to 1e-16 but not exactly unit.
        SO3 {
            q: UnitQuaternion::new_normalize(q),
        }
    }

    /// `log(R)`: the rotation vector with angle in `[0, π]`.
    ///
    /// Uses `θ = 2·atan2(‖v‖, |w|)` on the quaternion `(w, v)` with `w ≥ 0`, which is well
    /// conditioned everywhere including near `θ = π` (where the matrix-trace formula loses
    /// half its digits).
    pub fn log(&self) -> Vector3<f64> {
        let q = self.q.quaternion();
        let (w, v) = if q.w < 0.0 {
            (-q.w, -q.vector().into_owned())
        } else {
            (q.w, q.vector().into_owned())
        };
        let n_sq = v.norm_squared();
        if n_sq < SMALL_ANGLE_SQ {
            // θ/‖v‖ = 2 atan(n/w)/n ≈ (2/w)(1 − n²/(3w²)).
            v * (2.0 / w) * (1.0 - n_sq / (3.0 * w * w))
        } else {
            let n = n_sq.sqrt();
            v * (2.0 * n.atan2(w) / n)
        }
    }

    /// `self · other`.
    pub fn compose(&self, other: &Self) -> Self {
        // Renormalise so long products do not drift off the group.
        SO3 {
            q: UnitQuaternion::new_normalize(*self.q.quaternion() * other.q.quaternion()),
        }
    }

    /// `self⁻¹ = Rᵀ`.
    pub fn inverse(&self) -> Self {
        SO3 {
            q: self.q.inverse(),
        }
    }

    /// The right Jacobian `J_r(φ)` (see the module docs).
    pub fn right_jacobian(phi: &Vector3<f64>) -> Matrix3<f64> {
        let theta_sq = phi.norm_squared();
        let (a, b) = if theta_sq < SMALL_ANGLE_SQ {
            (0.5 - theta_sq / 24.0, 1.0 / 6.0 - theta_sq / 120.0)
        } else {
            let theta = theta_sq.sqrt();
            // 1 − cos θ = 2 sin²(θ/2) avoids the cancellation of 1 − cos θ at small θ.
            let half_sin = (0.5 * theta).sin();
            (
                2.0 * half_sin * half_sin / theta_sq,
                (theta - theta.sin()) / (theta_sq * theta),
            )
        };
        let h = hat(phi);
        Matrix3::identity() - h * a + h * h * b
    }

    /// `J_r(φ)⁻¹` (see the module docs). Finite for `θ < 2π`; the `cot(θ/2)` form stays exact
    /// at `θ = π`.
    pub fn right_jacobian_inverse(phi: &Vector3<f64>) -> Matrix3<f64> {
        let theta_sq = phi.norm_squared();
        let c = if theta_sq < SMALL_ANGLE_SQ {
            1.0 / 12.0 + theta_sq / 720.0
        } else {
            let theta = theta_sq.sqrt();
            let half = 0.5 * theta;
            1.0 / theta_sq - half.cos() / (2.0 * theta * half.sin())
        };
        let h = hat(phi);
        Matrix3::identity() + h * 0.5 + h * h * c
    }

    /// The left Jacobian `J_l(φ) = J_r(−φ) = R J_r(φ)`.
    pub fn left_jacobian(phi: &Vector3<f64>) -> Matrix3<f64> {
        Self::right_jacobian(&(-phi))
    }

    /// `J_l(φ)⁻¹ = J_r(−φ)⁻¹`.
    pub fn left_jacobian_inverse(phi: &Vector3<f64>) -> Matrix3<f64> {
        Self::right_jacobian_inverse(&(-phi))
    }
}

impl std::ops::Mul for SO3 {
    type Output = SO3;
    fn mul(self, rhs: SO3) -> SO3 {
        self.compose(&rhs)
    }
}

impl std::ops::Mul<Vector3<f64>> for SO3 {
    type Output = Vector3<f64>;
    fn mul(self, rhs: Vector3<f64>) -> Vector3<f64> {
        self.act(&rhs)
    }
}

impl Manifold for SO3 {
    fn tangent_dim(&self) -> usize {
        3
    }

    /// `R ⊕ φ = R · exp(φ)`.
    fn retract(&self, delta: &[f64]) -> Self {
        debug_assert_eq!(delta.len(), 3);
        self.compose(&SO3::exp(&Vector3::from_column_slice(delta)))
    }

    /// `S ⊖ R = log(R⁻¹ S)`.
    fn local(&self, other: &Self) -> DVector<f64> {
        let v = self.inverse().compose(other).log();
        DVector::from_column_slice(v.as_slice())
    }
}

impl LieGroup<3> for SO3 {
    fn identity() -> Self {
        SO3::IDENTITY
    }
    fn exp(xi: &Vector3<f64>) -> Self {
        SO3::exp(xi)
    }
    fn log(&self) -> Vector3<f64> {
        SO3::log(self)
    }
    fn compose(&self, other: &Self) -> Self {
        SO3::compose(self, other)
    }
    fn inverse(&self) -> Self {
        SO3::inverse(self)
    }
    /// `Ad(R) = R`.
    fn adjoint(&self) -> Matrix3<f64> {
        self.matrix()
    }
    fn right_jacobian(xi: &Vector3<f64>) -> Matrix3<f64> {
        SO3::right_jacobian(xi)
    }
    fn right_jacobian_inverse(xi: &Vector3<f64>) -> Matrix3<f64> {
        SO3::right_jacobian_inverse(xi)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::test_support::numeric_jacobian_point;
    use crate::geometry::test_support::strategies::so3 as so3_strategy;
    use proptest::prelude::*;

    crate::manifold_tests!(so3_axioms, SO3, 3, so3_strategy());

    #[test]
    fn rpy_follows_ros_fixed_axis_convention() {
        // Yaw 90° maps x to y; pitch 90° maps x to −z; roll 90° maps y to z.
        let e = 1e-15;
        let yaw = SO3::from_rpy_deg([0.0, 0.0, 90.0]);
        crate::assert_close!(yaw * Vector3::x(), Vector3::y(), epsilon = e);
        let pitch = SO3::from_rpy_deg([0.0, 90.0, 0.0]);
        crate::assert_close!(pitch * Vector3::x(), -Vector3::z(), epsilon = e);
        let roll = SO3::from_rpy_deg([90.0, 0.0, 0.0]);
        crate::assert_close!(roll * Vector3::y(), Vector3::z(), epsilon = e);
        // R = Rz Ry Rx: roll is applied first.
        let r = SO3::from_rpy_deg([10.0, 20.0, 30.0]);
        let expect = SO3::from_rpy_deg([0.0, 0.0, 30.0])
            * SO3::from_rpy_deg([0.0, 20.0, 0.0])
            * SO3::from_rpy_deg([10.0, 0.0, 0.0]);
        crate::assert_close!(r.matrix(), expect.matrix(), epsilon = e);
        let [rr, pp, yy] = r.to_rpy_deg();
        crate::assert_close!(rr, 10.0, epsilon = 1e-12);
        crate::assert_close!(pp, 20.0, epsilon = 1e-12);
        crate::assert_close!(yy, 30.0, epsilon = 1e-12);
        // nalgebra's Euler angles agree with ours.
        let nq = UnitQuaternion::from_euler_angles(0.1, 0.2, 0.3);
        crate::assert_close!(
            SO3::from_rpy(0.1, 0.2, 0.3).matrix(),
            nq.to_rotation_matrix().into_inner(),
            epsilon = e
        );
    }

    #[test]
    fn log_is_accurate_near_pi_and_at_zero() {
        let axis = Vector3::new(1.0, -2.0, 0.5).normalize();
        for theta in [
            0.0,
            1e-12,
            1e-9,
            1e-4,
            1.0,
            3.0,
            std::f64::consts::PI - 1e-9,
            std::f64::consts::PI,
        ] {
            let phi = axis * theta;
            let back = SO3::exp(&phi).log();
            // At exactly π the sign of the axis is arbitrary.
            let err = (back - phi).norm().min((back + phi).norm());
            assert!(err < 1e-14, "θ = {theta}: |log(exp(φ)) − φ| = {err:e}");
        }
        // Exp agrees with the Rodrigues matrix formula.
        let phi = Vector3::new(0.3, -0.2, 0.9);
        let theta = phi.norm();
        let h = hat(&phi);
        let rodrigues = Matrix3::identity()
            + h * (theta.sin() / theta)
            + h * h * ((1.0 - theta.cos()) / (theta * theta));
        crate::assert_close!(SO3::exp(&phi).matrix(), rodrigues, epsilon = 1e-15);
    }

    #[test]
    fn from_matrix_projects_to_the_nearest_rotation() {
        let r = SO3::from_rpy(0.3, -1.2, 2.9);
        let mut noisy = r.matrix();
        noisy[(0, 1)] += 1e-6;
        noisy[(2, 2)] -= 2e-6;
        let back = SO3::from_matrix(&noisy).expect("full rank");
        assert!(r.inverse().compose(&back).angle() < 1e-5);
        let exact = SO3::from_matrix(&r.matrix()).expect("full rank");
        assert!(r.inverse().compose(&exact).angle() < 1e-14);
        // A 180° rotation (far from the identity guess of iterative methods).
        let half_turn = SO3::exp(&(Vector3::new(1.0, 1.0, 0.0).normalize() * std::f64::consts::PI));
        let back = SO3::from_matrix(&half_turn.matrix()).expect("full rank");
        assert!(half_turn.inverse().compose(&back).angle() < 1e-14);
        assert!(SO3::from_matrix(&Matrix3::zeros()).is_none());
        assert!(SO3::from_matrix(&Matrix3::from_element(f64::NAN)).is_none());
    }

    #[test]
    fn interpolation_follows_the_geodesic() {
        let a = SO3::from_rpy(0.1, 0.2, 0.3);
        let b = SO3::from_rpy(-0.5, 0.4, 1.3);
        assert!(SO3::interpolate(&a, &b, 0.0).inverse().compose(&a).angle() < 1e-15);
        assert!(SO3::interpolate(&a, &b, 1.0).inverse().compose(&b).angle() < 1e-14);
        let mid = SO3::interpolate(&a, &b, 0.5);
        let (da, db) = (
            a.inverse().compose(&mid).angle(),
            mid.inverse().compose(&b).angle(),
        );
        assert!(
            (da - db).abs() < 1e-14 && (da + db - a.inverse().compose(&b).angle()).abs() < 1e-14
        );
    }

    #[test]
    fn hat_vee_round_trip_and_cross_product() {
        let v = Vector3::new(1.0, 2.0, 3.0);
        let w = Vector3::new(-0.5, 0.25, 4.0);
        assert_eq!(vee(&hat(&v)), v);
        crate::assert_close!(hat(&v) * w, v.cross(&w), epsilon = 1e-15);
    }

    proptest! {
        #[test]
        fn act_jacobians_match_central_differences(r in so3_strategy(), p in prop::array::uniform3(-5.0f64..5.0)) {
            let p = Vector3::from(p);
            let (_, j_rot, j_p) = r.act_with_jacobians(&p);
            let num_rot = numeric_jacobian_point::<3>(|d| r.plus(&Vector3::from_column_slice(d)).act(&p));
            let num_p = numeric_jacobian_point::<3>(|d| r.act(&(p + Vector3::from_column_slice(d))));
            prop_assert!((j_rot - num_rot).abs().max() < 1e-7, "{j_rot} vs {num_rot}");
            prop_assert!((j_p - num_p).abs().max() < 1e-7);
        }
    }
}
