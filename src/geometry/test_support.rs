//! Invariant checks for [`LieGroup`] implementations and finite-difference helpers, in the
//! spirit of Ceres' manifold test: a user adding a group (or a factor) can run the same checks.
//!
//! The `check_*` functions return `Err(description)` on the first violated law so they can be
//! used from proptest (`map_err(TestCaseError::fail)`) or plain tests. [`manifold_tests!`]
//! instantiates all of them as proptest cases for one type. Tolerances are absolute on
//! quantities of order one (rotation vectors in radians, translations of a few metres):
//! `1e-9` for identities that hold to rounding, `1e-6` for central differences with
//! `h = 1e-6` (truncation `O(h²)`, cancellation `O(ε/h) ≈ 1e-10`).
//!
//! [`manifold_tests!`]: crate::manifold_tests

use nalgebra::{DVector, SMatrix, SVector};

use super::LieGroup;

/// Step of the central differences.
pub const FD_STEP: f64 = 1e-6;
/// Tolerance of identities that hold to rounding.
pub const EXACT_TOL: f64 = 1e-9;
/// Tolerance of Jacobians against central differences.
pub const FD_TOL: f64 = 1e-6;

fn unit<const D: usize>(i: usize, h: f64) -> SVector<f64, D> {
    let mut e = SVector::<f64, D>::zeros();
    e[i] = h;
    e
}

/// Central-difference Jacobian of a vector function `f: ℝᶜ → ℝᴿ` at `x`.
pub fn numeric_jacobian<const R: usize, const C: usize>(
    x: &SVector<f64, C>,
    f: impl Fn(&SVector<f64, C>) -> SVector<f64, R>,
) -> SMatrix<f64, R, C> {
    let mut j = SMatrix::<f64, R, C>::zeros();
    for i in 0..C {
        let e = unit::<C>(i, FD_STEP);
        let col = (f(&(x + e)) - f(&(x - e))) / (2.0 * FD_STEP);
        j.set_column(i, &col);
    }
    j
}

/// Central-difference Jacobian at `δ = 0` of a 3-vector function of a `C`-dimensional
/// perturbation given as a slice (convenient with `retract`).
pub fn numeric_jacobian_point<const C: usize>(
    f: impl Fn(&[f64]) -> SVector<f64, 3>,
) -> SMatrix<f64, 3, C> {
    numeric_jacobian::<3, C>(&SVector::zeros(), |d| f(d.as_slice()))
}

/// Central-difference Jacobian of a group-valued `f` with respect to a right perturbation of
/// `x`: column `i` is `(f(x ⊕ h eᵢ) ⊖ f(x) − f(x ⊕ −h eᵢ) ⊖ f(x)) / 2h`.
pub fn numeric_group_jacobian<G: LieGroup<D>, const D: usize>(
    x: &G,
    f: impl Fn(&G) -> G,
) -> SMatrix<f64, D, D> {
    let fx = f(x);
    let mut j = SMatrix::<f64, D, D>::zeros();
    for i in 0..D {
        let e = unit::<D>(i, FD_STEP);
        let plus = fx.minus(&f(&x.plus(&e)));
        let minus = fx.minus(&f(&x.plus(&(-e))));
        j.set_column(i, &((plus - minus) / (2.0 * FD_STEP)));
    }
    j
}

fn dist<G: LieGroup<D>, const D: usize>(a: &G, b: &G) -> f64 {
    a.minus(b).norm()
}

fn ensure(ok: bool, what: impl FnOnce() -> String) -> Result<(), String> {
    if ok { Ok(()) } else { Err(what()) }
}

/// Group axioms: identity, inverse, associativity.
pub fn check_group_axioms<G: LieGroup<D>, const D: usize>(
    a: &G,
    b: &G,
    c: &G,
) -> Result<(), String> {
    let e = G::identity();
    let d = dist(&a.compose(&e), a);
    ensure(d < EXACT_TOL, || format!("a·e ≠ a (distance {d:e})"))?;
    let d = dist(&e.compose(a), a);
    ensure(d < EXACT_TOL, || format!("e·a ≠ a (distance {d:e})"))?;
    let d = dist(&a.compose(&a.inverse()), &e);
    ensure(d < EXACT_TOL, || format!("a·a⁻¹ ≠ e (distance {d:e})"))?;
    let d = dist(&a.inverse().compose(a), &e);
    ensure(d < EXACT_TOL, || format!("a⁻¹·a ≠ e (distance {d:e})"))?;
    let d = dist(&a.compose(b).compose(c), &a.compose(&b.compose(c)));
    ensure(d < EXACT_TOL, || {
        format!("(a·b)·c ≠ a·(b·c) (distance {d:e})")
    })?;
    Ok(())
}

/// `exp(log(x)) = x` and `log(exp(log x)) = log x`.
pub fn check_exp_log<G: LieGroup<D>, const D: usize>(x: &G) -> Result<(), String> {
    let xi = x.log();
    let back = G::exp(&xi);
    let d = dist(&back, x);
    ensure(d < EXACT_TOL, || format!("exp(log x) ≠ x (distance {d:e})"))?;
    let d = (back.log() - xi).norm();
    // At an angle of exactly π the axis sign is arbitrary; elements there are measure zero.
    ensure(d < 1e-7, || {
        format!("log(exp(ξ)) ≠ ξ (|Δ| = {d:e}) for ξ = {xi:?}")
    })?;
    Ok(())
}

/// The [`Manifold`](super::Manifold) laws: `x ⊕ 0 = x`, `(x ⊕ δ) ⊖ x = δ`, `x ⊕ (y ⊖ x) = y`, and agreement of
/// the slice-based [`Manifold`](super::Manifold) methods with the fixed-size [`LieGroup`] ones.
pub fn check_manifold_laws<G: LieGroup<D>, const D: usize>(
    x: &G,
    y: &G,
    delta: &SVector<f64, D>,
) -> Result<(), String> {
    ensure(x.tangent_dim() == D, || {
        format!("tangent_dim {} ≠ {D}", x.tangent_dim())
    })?;
    let d = dist(&x.retract(&[0.0; D]), x);
    ensure(d < EXACT_TOL, || format!("x ⊕ 0 ≠ x (distance {d:e})"))?;
    let moved = x.retract(delta.as_slice());
    let back = x.local(&moved);
    let want = DVector::from_column_slice(delta.as_slice());
    let d = (&back - &want).norm();
    ensure(d < EXACT_TOL, || format!("(x ⊕ δ) ⊖ x ≠ δ (|Δ| = {d:e})"))?;
    let d = dist(&moved, &x.plus(delta));
    ensure(d < EXACT_TOL, || format!("retract ≠ plus (distance {d:e})"))?;
    let to_y = x.local(y);
    let d = dist(&x.retract(to_y.as_slice()), y);
    ensure(d < 1e-8, || format!("x ⊕ (y ⊖ x) ≠ y (distance {d:e})"))?;
    Ok(())
}

fn close<const D: usize>(
    what: &str,
    analytic: &SMatrix<f64, D, D>,
    numeric: &SMatrix<f64, D, D>,
) -> Result<(), String> {
    let err = (analytic - numeric).abs().max();
    ensure(err < FD_TOL, || {
        format!("{what}: max |analytic − numeric| = {err:e}\nanalytic {analytic}numeric {numeric}")
    })
}

/// Every Jacobian against central differences at `x` (and at `ξ = log x` for `J_r`, `J_l`):
/// right and left Jacobians and their inverses, the adjoint, compose, inverse and — when
/// `check_log` — `log`. Pass `check_log = false` within `1e-3` rad of the cut locus `θ = π`,
/// where `log` is discontinuous and a finite difference through it is meaningless; the other
/// checks only take logs of near-identity elements and hold there too.
pub fn check_jacobians<G: LieGroup<D>, const D: usize>(
    x: &G,
    y: &G,
    check_log: bool,
) -> Result<(), String> {
    let xi = x.log();
    // J_r: exp(ξ + δ) = exp(ξ)·exp(J_r δ). Numeric: ∂/∂δ [exp(ξ)⁻¹ exp(ξ + δ)] via log.
    let e0 = G::exp(&xi);
    let num_jr = numeric_jacobian::<D, D>(&xi, |v| e0.minus(&G::exp(v)));
    close("right Jacobian", &G::right_jacobian(&xi), &num_jr)?;
    let num_jl = numeric_jacobian::<D, D>(&xi, |v| G::exp(v).compose(&e0.inverse()).log());
    close("left Jacobian", &G::left_jacobian(&xi), &num_jl)?;
    let id = SMatrix::<f64, D, D>::identity();
    close(
        "J_r·J_r⁻¹",
        &(G::right_jacobian(&xi) * G::right_jacobian_inverse(&xi)),
        &id,
    )?;
    close(
        "J_l·J_l⁻¹",
        &(G::left_jacobian(&xi) * G::left_jacobian_inverse(&xi)),
        &id,
    )?;
    // log under right perturbation.
    if check_log {
        let num_log = numeric_jacobian::<D, D>(&SVector::zeros(), |d| x.plus(d).log());
        close("log Jacobian", &x.log_jacobian(), &num_log)?;
    }
    // Adjoint: x·exp(ξ)·x⁻¹ = exp(Ad ξ).
    let num_ad = numeric_jacobian::<D, D>(&SVector::zeros(), |d| {
        x.compose(&G::exp(d)).compose(&x.inverse()).log()
    });
    close("adjoint", &x.adjoint(), &num_ad)?;
    // Compose and inverse.
    let (ja, jb) = x.compose_jacobians(y);
    close(
        "∂(x·y)/∂x",
        &ja,
        &numeric_group_jacobian(x, |v: &G| v.compose(y)),
    )?;
    close(
        "∂(x·y)/∂y",
        &jb,
        &numeric_group_jacobian(y, |v: &G| x.compose(v)),
    )?;
    close(
        "∂x⁻¹/∂x",
        &x.inverse_jacobian(),
        &numeric_group_jacobian(x, |v: &G| v.inverse()),
    )?;
    Ok(())
}

/// Instantiates the [`LieGroup`] invariant checks of this module as proptest cases:
/// `manifold_tests!(module_name, Type, tangent_dim, strategy_expr)`.
///
/// The Jacobian case skips only the `log` Jacobian within `1e-3` rad of the cut locus
/// `θ = π`, where `log` is discontinuous; every other check runs on the near-π elements too.
/// (Crate-internal: the strategies live behind `cfg(test)`.)
#[macro_export]
macro_rules! manifold_tests {
    ($name:ident, $ty:ty, $dim:expr, $strategy:expr) => {
        mod $name {
            #[allow(unused_imports)]
            use super::*;
            #[allow(unused_imports)]
            use proptest::prelude::*;
            use $crate::geometry::test_support as ts;

            proptest::proptest! {
                #![proptest_config(ProptestConfig::with_cases(128))]
                #[test]
                fn group_axioms(a in $strategy, b in $strategy, c in $strategy) {
                    ts::check_group_axioms::<$ty, { $dim }>(&a, &b, &c).map_err(TestCaseError::fail)?;
                }

                #[test]
                fn exp_log_round_trip(a in $strategy) {
                    ts::check_exp_log::<$ty, { $dim }>(&a).map_err(TestCaseError::fail)?;
                }

                #[test]
                fn manifold_laws(a in $strategy, b in $strategy, d in ts::strategies::small_delta::<{ $dim }>()) {
                    ts::check_manifold_laws::<$ty, { $dim }>(&a, &b, &d).map_err(TestCaseError::fail)?;
                }

                #[test]
                fn jacobians_match_central_differences(a in $strategy, b in $strategy) {
                    let away_from_cut = ts::rotation_angle(&a) < std::f64::consts::PI - 1e-3;
                    ts::check_jacobians::<$ty, { $dim }>(&a, &b, away_from_cut).map_err(TestCaseError::fail)?;
                }
            }
        }
    };
}

/// The rotation angle of a group element (its rotational part), for choosing test cases.
pub fn rotation_angle<G: RotationAngle>(g: &G) -> f64 {
    g.rotation_angle()
}

/// Groups with a rotational part, so tests can stay away from the cut locus `θ = π`.
pub trait RotationAngle {
    /// The angle of the rotational part, in `[0, π]`.
    fn rotation_angle(&self) -> f64;
}

impl RotationAngle for super::SO3 {
    fn rotation_angle(&self) -> f64 {
        self.angle()
    }
}

impl RotationAngle for super::SE3 {
    fn rotation_angle(&self) -> f64 {
        self.rotation().angle()
    }
}

/// Largest absolute entry-wise difference, for scalars and fixed-size matrices (the `approx`
/// dev-dependency is a different major version from nalgebra's, so its traits do not apply).
pub trait MaxAbsDiff {
    /// `max |a − b|` over entries.
    fn max_abs_diff(&self, other: &Self) -> f64;
}

impl MaxAbsDiff for f64 {
    fn max_abs_diff(&self, other: &Self) -> f64 {
        (self - other).abs()
    }
}

impl<const R: usize, const C: usize> MaxAbsDiff for SMatrix<f64, R, C> {
    fn max_abs_diff(&self, other: &Self) -> f64 {
        (self - other).abs().max()
    }
}

/// `assert_close!(a, b, epsilon = tol)`: asserts `max |a − b| < tol` (see [`MaxAbsDiff`]).
#[macro_export]
macro_rules! assert_close {
    ($a:expr, $b:expr, epsilon = $eps:expr) => {{
        let (a, b) = (&$a, &$b);
        let d = $crate::geometry::test_support::MaxAbsDiff::max_abs_diff(a, b);
        assert!(
            d < $eps,
            "assert_close failed: max |a − b| = {d:e} ≥ {:e}\n a = {a:?}\n b = {b:?}",
            $eps
        );
    }};
}

/// Proptest strategies for random group elements, shared by the geometry tests.
#[cfg(test)]
pub(crate) mod strategies {
    use nalgebra::Vector3;
    use proptest::prelude::*;

    use crate::geometry::{SE3, SO3};

    /// Rotation angles: generic, tiny (down to 1e-9 and 0) and near π.
    pub fn angle() -> impl Strategy<Value = f64> {
        prop_oneof![
            4 => 0.0..3.1f64,
            1 => Just(0.0),
            1 => 1e-10..1e-8f64,
            1 => std::f64::consts::PI - 1e-6..std::f64::consts::PI - 1e-9,
        ]
    }

    /// A unit axis (uniform enough: normalised Gaussian-ish box samples).
    pub fn axis() -> impl Strategy<Value = Vector3<f64>> {
        prop::array::uniform3(-1.0..1.0f64)
            .prop_filter("non-degenerate axis", |a| Vector3::from(*a).norm() > 1e-3)
            .prop_map(|a| Vector3::from(a).normalize())
    }

    /// Random rotations, including tiny angles and angles near π.
    pub fn so3() -> impl Strategy<Value = SO3> {
        (axis(), angle()).prop_map(|(a, t)| SO3::exp(&(a * t)))
    }

    /// Random rigid transforms with translations up to 10 m (and some tiny ones).
    pub fn se3() -> impl Strategy<Value = SE3> {
        let t = prop_oneof![
            3 => prop::array::uniform3(-10.0..10.0f64),
            1 => prop::array::uniform3(-1e-9..1e-9f64),
        ];
        (so3(), t).prop_map(|(r, t)| SE3::from_parts(r, Vector3::from(t)))
    }

    /// Small tangent vectors.
    pub fn small_delta<const D: usize>() -> impl Strategy<Value = nalgebra::SVector<f64, D>> {
        prop::array::uniform::<_, D>(-0.3..0.3f64).prop_map(nalgebra::SVector::from)
    }
}
