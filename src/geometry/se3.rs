//! SE3: rigid transforms `T = (R, t)`, `T · p = R p + t`.
//!
//! `T_a_b` maps points from frame b to frame a (Kalibr's convention). Tangent vectors are
//! `ξ = [ρ; φ]`, **translation first**, and perturbations are on the right:
//! `T ⊕ ξ = T · exp(ξ)`, so `ρ` is a translation expressed in the *moving* frame b.
//!
//! With `θ = ‖φ‖`, `V = J_l(φ)` (the SO3 left Jacobian):
//!
//! $$ \exp\begin{bmatrix}\rho\\\phi\end{bmatrix} = \big(\exp_{SO3}(\phi),\; J_l(\phi)\,\rho\big),
//! \qquad \log(R, t) = \begin{bmatrix} J_l(\phi)^{-1} t \\ \phi = \log R \end{bmatrix} $$
//!
//! $$ \mathrm{Ad}(T) = \begin{bmatrix} R & t^\wedge R \\ 0 & R \end{bmatrix},\qquad
//! \mathcal{J}_l(\xi) = \begin{bmatrix} J_l(\phi) & Q(\rho,\phi) \\ 0 & J_l(\phi)\end{bmatrix},\qquad
//! \mathcal{J}_r(\xi) = \mathcal{J}_l(-\xi) $$
//!
//! with Barfoot's `Q(ρ, φ)` (see [`SE3::q_matrix`]).

use nalgebra::{
    DVector, Isometry3, Matrix3, Matrix3x6, Matrix4, Matrix6, Translation3, Vector3, Vector6,
};

use super::so3::hat;
use super::{LieGroup, Manifold, SO3};

/// Taylor-branch threshold on `θ²` for the `Q` coefficients. The closed forms lose `~ε/θ⁴`
/// to cancellation, so the series (to `θ⁴`) is used up to `θ² = 1e-2` (`θ = 0.1`), where its
/// first omitted term (`θ⁶/9! ≈ 3e-12` relative) is below the closed form's rounding error.
const Q_SERIES_ANGLE_SQ: f64 = 1e-2;

/// A rigid transform `T ∈ SE(3)`.
#[derive(Clone, Copy, Debug, PartialEq, Default)]
pub struct SE3 {
    rotation: SO3,
    translation: Vector3<f64>,
}

impl SE3 {
    /// The identity transform.
    pub const IDENTITY: SE3 = SE3 {
        rotation: SO3::IDENTITY,
        translation: Vector3::new(0.0, 0.0, 0.0),
    };

    /// Names of the tangent coordinates `ξ = [ρ; φ]`, for reports and observability
    /// (translation in metres along the body axes, rotation in radians about them).
    pub const TANGENT_NAMES: [&'static str; 6] = ["tx", "ty", "tz", "rx", "ry", "rz"];

    /// From a rotation and a translation: `p ↦ R p + t`.
    pub fn from_parts(rotation: SO3, translation: Vector3<f64>) -> Self {
        SE3 {
            rotation,
            translation,
        }
    }

    /// From `xyz_m` (metres) and `rpy_deg` (degrees, ROS/URDF fixed-axis
    /// `R = R_z(yaw)·R_y(pitch)·R_x(roll)`, see [`SO3::from_rpy`]) as written in rig files.
    pub fn from_xyz_rpy_deg(xyz_m: [f64; 3], rpy_deg: [f64; 3]) -> Self {
        SE3::from_parts(SO3::from_rpy_deg(rpy_deg), Vector3::from(xyz_m))
    }

    /// The inverse of [`SE3::from_xyz_rpy_deg`]: `(xyz_m, rpy_deg)`.
    pub fn to_xyz_rpy_deg(&self) -> ([f64; 3], [f64; 3]) {
        (self.translation.into(), self.rotation.to_rpy_deg())
    }

    /// From a 4×4 homogeneous matrix `[R t; 0 1]`; the rotation block is projected to the
    /// nearest rotation ([`SO3::from_matrix`]). `None` when not finite, when the last row is not
    /// `[0 0 0 1]` (to `1e-9`), or when the rotation block has rank < 2.
    pub fn from_matrix(m: &Matrix4<f64>) -> Option<Self> {
        let last = m.fixed_view::<1, 4>(3, 0);
        if (last - nalgebra::RowVector4::new(0.0, 0.0, 0.0, 1.0))
            .abs()
            .max()
            > 1e-9
        {
            return None;
        }
        let r = SO3::from_matrix(&m.fixed_view::<3, 3>(0, 0).into_owned())?;
        let t = m.fixed_view::<3, 1>(0, 3).into_owned();
        t.iter()
            .all(|v| v.is_finite())
            .then(|| SE3::from_parts(r, t))
    }

    /// The geodesic interpolation on SE3, `a · exp(t · log(a⁻¹ b))`: `a` at `t = 0`, `b` at
    /// `t = 1` (a screw motion at constant velocity in a's frame).
    pub fn interpolate(a: &Self, b: &Self, t: f64) -> Self {
        a.compose(&SE3::exp(&(a.inverse().compose(b).log() * t)))
    }

    /// From a nalgebra isometry.
    pub fn from_isometry(iso: &Isometry3<f64>) -> Self {
        SE3::from_parts(SO3::from_quaternion(iso.rotation), iso.translation.vector)
    }

    /// As a nalgebra isometry.
    pub fn to_isometry(&self) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::from(self.translation),
            *self.rotation.quaternion(),
        )
    }

    /// The 4×4 homogeneous matrix `[R t; 0 1]`.
    pub fn matrix(&self) -> Matrix4<f64> {
        let mut m = Matrix4::identity();
        m.fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&self.rotation.matrix());
        m.fixed_view_mut::<3, 1>(0, 3).copy_from(&self.translation);
        m
    }

    /// The rotation `R`.
    pub fn rotation(&self) -> &SO3 {
        &self.rotation
    }

    /// The translation `t`.
    pub fn translation(&self) -> &Vector3<f64> {
        &self.translation
    }

    /// `T · p = R p + t`.
    pub fn act(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.rotation.act(p) + self.translation
    }

    /// `T · p` with its Jacobians: with respect to a right perturbation `ξ = [ρ; φ]` of `T`,
    /// `∂(T exp(ξ) p)/∂ξ = [R, −R p^]` (3×6), and with respect to `p`, `R`.
    pub fn act_with_jacobians(
        &self,
        p: &Vector3<f64>,
    ) -> (Vector3<f64>, Matrix3x6<f64>, Matrix3<f64>) {
        let r = self.rotation.matrix();
        let mut j = Matrix3x6::zeros();
        j.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
        j.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-r * hat(p)));
        (r * p + self.translation, j, r)
    }

    /// `self · other`: `(R₁R₂, R₁t₂ + t₁)`.
    pub fn compose(&self, other: &Self) -> Self {
        SE3 {
            rotation: self.rotation.compose(&other.rotation),
            translation: self.rotation.act(&other.translation) + self.translation,
        }
    }

    /// `self⁻¹ = (Rᵀ, −Rᵀ t)`.
    pub fn inverse(&self) -> Self {
        let r_inv = self.rotation.inverse();
        SE3 {
            rotation: r_inv,
            translation: -r_inv.act(&self.translation),
        }
    }

    /// `self⁻¹ · p = Rᵀ(p − t)`, without forming the inverse.
    pub fn inverse_act(&self, p: &Vector3<f64>) -> Vector3<f64> {
        self.rotation.inverse().act(&(p - self.translation))
    }

    /// `exp([ρ; φ]) = (exp(φ), J_l(φ) ρ)`.
    pub fn exp(xi: &Vector6<f64>) -> Self {
        let rho = xi.fixed_rows::<3>(0).into_owned();
        let phi = xi.fixed_rows::<3>(3).into_owned();
        SE3 {
            rotation: SO3::exp(&phi),
            translation: SO3::left_jacobian(&phi) * rho,
        }
    }

    /// `log(T) = [J_l(φ)⁻¹ t; φ]` with `φ = log R`.
    pub fn log(&self) -> Vector6<f64> {
        let phi = self.rotation.log();
        let rho = SO3::left_jacobian_inverse(&phi) * self.translation;
        Vector6::new(rho.x, rho.y, rho.z, phi.x, phi.y, phi.z)
    }

    /// `Ad(T) = [R, t^R; 0, R]` for `ξ = [ρ; φ]`.
    pub fn adjoint(&self) -> Matrix6<f64> {
        let r = self.rotation.matrix();
        let mut ad = Matrix6::zeros();
        ad.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
        ad.fixed_view_mut::<3, 3>(0, 3)
            .copy_from(&(hat(&self.translation) * r));
        ad.fixed_view_mut::<3, 3>(3, 3).copy_from(&r);
        ad
    }

    /// Barfoot's `Q(ρ, φ)`, the upper-right block of the SE3 left Jacobian:
    ///
    /// $$ Q = \tfrac12\rho^\wedge + a(\phi^\wedge\rho^\wedge + \rho^\wedge\phi^\wedge + \phi^\wedge\rho^\wedge\phi^\wedge)
    ///   + b(\phi^\wedge\phi^\wedge\rho^\wedge + \rho^\wedge\phi^\wedge\phi^\wedge - 3\phi^\wedge\rho^\wedge\phi^\wedge)
    ///   + c(\phi^\wedge\rho^\wedge\phi^\wedge\phi^\wedge + \phi^\wedge\phi^\wedge\rho^\wedge\phi^\wedge) $$
    ///
    /// with `a = (θ − sin θ)/θ³`, `b = (θ² + 2cos θ − 2)/(2θ⁴)`, `c = (2θ − 3 sin θ + θ cos θ)/(2θ⁵)`.
    pub fn q_matrix(rho: &Vector3<f64>, phi: &Vector3<f64>) -> Matrix3<f64> {
        let t2 = phi.norm_squared();
        let (a, b, c) = if t2 < Q_SERIES_ANGLE_SQ {
            (
                1.0 / 6.0 - t2 / 120.0 + t2 * t2 / 5040.0,
                1.0 / 24.0 - t2 / 720.0 + t2 * t2 / 40320.0,
                1.0 / 120.0 - t2 / 2520.0 + t2 * t2 / 120960.0,
            )
        } else {
            let t = t2.sqrt();
            let (s, co) = t.sin_cos();
            (
                (t - s) / (t2 * t),
                (t2 + 2.0 * co - 2.0) / (2.0 * t2 * t2),
                (2.0 * t - 3.0 * s + t * co) / (2.0 * t2 * t2 * t),
            )
        };
        let rx = hat(rho);
        let px = hat(phi);
        let pr = px * rx;
        let rp = rx * px;
        let prp = pr * px;
        let ppr = px * pr;
        let rpp = rp * px;
        rx * 0.5 + (pr + rp + prp) * a + (ppr + rpp - prp * 3.0) * b + (prp * px + px * prp) * c
    }

    /// The SE3 left Jacobian `[J_l(φ), Q(ρ, φ); 0, J_l(φ)]`.
    pub fn left_jacobian(xi: &Vector6<f64>) -> Matrix6<f64> {
        let rho = xi.fixed_rows::<3>(0).into_owned();
        let phi = xi.fixed_rows::<3>(3).into_owned();
        let jl = SO3::left_jacobian(&phi);
        let mut j = Matrix6::zeros();
        j.fixed_view_mut::<3, 3>(0, 0).copy_from(&jl);
        j.fixed_view_mut::<3, 3>(0, 3)
            .copy_from(&Self::q_matrix(&rho, &phi));
        j.fixed_view_mut::<3, 3>(3, 3).copy_from(&jl);
        j
    }

    /// `[J_l⁻¹, −J_l⁻¹ Q J_l⁻¹; 0, J_l⁻¹]`.
    pub fn left_jacobian_inverse(xi: &Vector6<f64>) -> Matrix6<f64> {
        let rho = xi.fixed_rows::<3>(0).into_owned();
        let phi = xi.fixed_rows::<3>(3).into_owned();
        let jli = SO3::left_jacobian_inverse(&phi);
        let q = Self::q_matrix(&rho, &phi);
        let mut j = Matrix6::zeros();
        j.fixed_view_mut::<3, 3>(0, 0).copy_from(&jli);
        j.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-jli * q * jli));
        j.fixed_view_mut::<3, 3>(3, 3).copy_from(&jli);
        j
    }

    /// The SE3 right Jacobian `J_r(ξ) = J_l(−ξ)`.
    pub fn right_jacobian(xi: &Vector6<f64>) -> Matrix6<f64> {
        Self::left_jacobian(&(-xi))
    }

    /// `J_r(ξ)⁻¹ = J_l(−ξ)⁻¹`.
    pub fn right_jacobian_inverse(xi: &Vector6<f64>) -> Matrix6<f64> {
        Self::left_jacobian_inverse(&(-xi))
    }
}

impl std::ops::Mul for SE3 {
    type Output = SE3;
    fn mul(self, rhs: SE3) -> SE3 {
        self.compose(&rhs)
    }
}

impl std::ops::Mul<Vector3<f64>> for SE3 {
    type Output = Vector3<f64>;
    fn mul(self, rhs: Vector3<f64>) -> Vector3<f64> {
        self.act(&rhs)
    }
}

impl Manifold for SE3 {
    fn tangent_dim(&self) -> usize {
        6
    }

    /// `T ⊕ ξ = T · exp(ξ)`, `ξ = [ρ; φ]`.
    fn retract(&self, delta: &[f64]) -> Self {
        debug_assert_eq!(delta.len(), 6);
        self.compose(&SE3::exp(&Vector6::from_column_slice(delta)))
    }

    /// `U ⊖ T = log(T⁻¹ U)`.
    fn local(&self, other: &Self) -> DVector<f64> {
        let v = self.inverse().compose(other).log();
        DVector::from_column_slice(v.as_slice())
    }
}

impl LieGroup<6> for SE3 {
    fn identity() -> Self {
        SE3::IDENTITY
    }
    fn exp(xi: &Vector6<f64>) -> Self {
        SE3::exp(xi)
    }
    fn log(&self) -> Vector6<f64> {
        SE3::log(self)
    }
    fn compose(&self, other: &Self) -> Self {
        SE3::compose(self, other)
    }
    fn inverse(&self) -> Self {
        SE3::inverse(self)
    }
    fn adjoint(&self) -> Matrix6<f64> {
        SE3::adjoint(self)
    }
    fn right_jacobian(xi: &Vector6<f64>) -> Matrix6<f64> {
        SE3::right_jacobian(xi)
    }
    fn right_jacobian_inverse(xi: &Vector6<f64>) -> Matrix6<f64> {
        SE3::right_jacobian_inverse(xi)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::test_support::numeric_jacobian_point;
    use crate::geometry::test_support::strategies::se3 as se3_strategy;
    use proptest::prelude::*;

    crate::manifold_tests!(se3_axioms, SE3, 6, se3_strategy());

    /// The case proptest once shrank a failure to (a 138.6° yaw with a 4.5 m translation
    /// against the identity), kept as a plain test so it runs on every `cargo test` without a
    /// regression file.
    #[test]
    fn regression_large_yaw_with_translation_against_identity() {
        use crate::geometry::test_support as ts;
        let a = SE3::from_parts(
            SO3::from_wxyz(0.3530746370495951, 0.0, 0.0, 0.9355951585340194)
                .expect("a unit quaternion"),
            Vector3::new(0.0, 0.0, -4.468477134487989),
        );
        let b = SE3::IDENTITY;
        ts::check_group_axioms::<SE3, 6>(&a, &b, &a).unwrap();
        ts::check_exp_log::<SE3, 6>(&a).unwrap();
        ts::check_jacobians::<SE3, 6>(&a, &b, true).unwrap();
        ts::check_jacobians::<SE3, 6>(&b, &a, true).unwrap();
    }

    #[test]
    fn xyz_rpy_constructor_maps_points_as_t_a_b() {
        // Sensor b sits 1 m along x of frame a, yawed by 90°: b's x axis is a's y axis.
        let t_a_b = SE3::from_xyz_rpy_deg([1.0, 0.0, 0.0], [0.0, 0.0, 90.0]);
        crate::assert_close!(
            t_a_b * Vector3::new(1.0, 0.0, 0.0),
            Vector3::new(1.0, 1.0, 0.0),
            epsilon = 1e-15
        );
        let (xyz, rpy) =
            SE3::from_xyz_rpy_deg([0.1, -0.2, 0.3], [5.0, -10.0, 170.0]).to_xyz_rpy_deg();
        crate::assert_close!(
            Vector3::from(xyz),
            Vector3::new(0.1, -0.2, 0.3),
            epsilon = 1e-15
        );
        crate::assert_close!(
            Vector3::from(rpy),
            Vector3::new(5.0, -10.0, 170.0),
            epsilon = 1e-12
        );
        let m = t_a_b.matrix();
        let p = nalgebra::Vector4::new(0.3, 0.4, 0.5, 1.0);
        crate::assert_close!((m * p).xyz(), t_a_b * p.xyz(), epsilon = 1e-15);
        crate::assert_close!(
            SE3::from_isometry(&t_a_b.to_isometry()).matrix(),
            m,
            epsilon = 1e-15
        );
    }

    #[test]
    fn from_matrix_and_interpolation() {
        let t = SE3::from_xyz_rpy_deg([0.5, -1.0, 2.0], [30.0, -20.0, 120.0]);
        let back = SE3::from_matrix(&t.matrix()).expect("valid");
        assert!(t.minus(&back).norm() < 1e-14);
        let mut bad = t.matrix();
        bad[(3, 0)] = 0.5;
        assert!(SE3::from_matrix(&bad).is_none());
        let u = SE3::from_xyz_rpy_deg([-0.5, 0.0, 1.0], [0.0, 10.0, -30.0]);
        assert!(SE3::interpolate(&t, &u, 0.0).minus(&t).norm() < 1e-14);
        assert!(SE3::interpolate(&t, &u, 1.0).minus(&u).norm() < 1e-13);
        // Halfway along the geodesic: equal tangent steps on both sides.
        let mid = SE3::interpolate(&t, &u, 0.5);
        assert!((t.minus(&mid) - mid.minus(&u)).norm() < 1e-13);
    }

    #[test]
    fn exp_matches_the_matrix_exponential() {
        // Compare against the 4x4 matrix exponential of the twist, summed as a series.
        let xi = Vector6::new(0.4, -1.0, 2.0, 0.5, -0.3, 0.8);
        let mut twist = Matrix4::zeros();
        twist
            .fixed_view_mut::<3, 3>(0, 0)
            .copy_from(&hat(&Vector3::new(xi[3], xi[4], xi[5])));
        twist
            .fixed_view_mut::<3, 1>(0, 3)
            .copy_from(&Vector3::new(xi[0], xi[1], xi[2]));
        let mut term = Matrix4::identity();
        let mut sum = Matrix4::identity();
        for k in 1..40 {
            term = term * twist / k as f64;
            sum += term;
        }
        crate::assert_close!(SE3::exp(&xi).matrix(), sum, epsilon = 1e-13);
    }

    #[test]
    fn q_matrix_is_continuous_across_the_series_switch() {
        let rho = Vector3::new(0.3, -0.7, 1.1);
        let axis = Vector3::new(0.2, 0.5, -0.8).normalize();
        let below = SE3::q_matrix(&rho, &(axis * (Q_SERIES_ANGLE_SQ.sqrt() * (1.0 - 1e-14))));
        let above = SE3::q_matrix(&rho, &(axis * (Q_SERIES_ANGLE_SQ.sqrt() * (1.0 + 1e-14))));
        let d = (below - above).abs().max();
        assert!(d < 1e-12, "jump {d:e}: {below} vs {above}");
    }

    proptest! {
        #[test]
        fn act_jacobians_match_central_differences(t in se3_strategy(), p in prop::array::uniform3(-5.0f64..5.0)) {
            let p = Vector3::from(p);
            let (tp, j_pose, j_p) = t.act_with_jacobians(&p);
            prop_assert!((tp - t * p).norm() < 1e-12);
            let num_pose = numeric_jacobian_point::<6>(|d| t.plus(&Vector6::from_column_slice(d)).act(&p));
            let num_p = numeric_jacobian_point::<3>(|d| t.act(&(p + Vector3::from_column_slice(d))));
            prop_assert!((j_pose - num_pose).abs().max() < 1e-6, "{j_pose} vs {num_pose}");
            prop_assert!((j_p - num_p).abs().max() < 1e-7);
            prop_assert!((t.inverse_act(&tp) - p).norm() < 1e-9);
        }
    }
}
