//! Intrinsics from the homographies of several views of a planar target, through the image
//! of the absolute conic (Zhang 2000), here with homographies estimated from lines.
//!
//! For `H = K [r₁ r₂ t]` (up to scale), `r₁ ⟂ r₂` and `‖r₁‖ = ‖r₂‖` give two equations per
//! view linear in the symmetric `B = K⁻ᵀ K⁻¹` (the image of the absolute conic, `ω`):
//!
//! $$ h_1^\top B\, h_2 = 0, \qquad h_1^\top B\, h_1 - h_2^\top B\, h_2 = 0 . $$
//!
//! rigcal's camera models have no skew, so `B₁₂ = 0` always (Zhang's zero-skew constraint)
//! and `b = (B₁₁, B₂₂, B₁₃, B₂₃, B₃₃)` has 4 degrees of freedom: **2 views** suffice.
//! With **1 view** the principal point is assumed at the image centre
//! `((w − 1)/2, (h − 1)/2)` (LECalib's "cx, cy fixed or known"), leaving `(B₁₁, B₂₂, B₃₃)`;
//! when noise makes that conic indefinite, square pixels are assumed too (`B₁₁ = B₂₂`).
//! Several views whose zero-skew conic comes out indefinite or undetermined (views of one
//! orientation) fall back the same way.
//! [`IacModel`] reports which assumption was used. Before solving, homographies are
//! normalised by `N` (image centre to the origin, scale `(w + h)/2`), which keeps zero skew
//! and maps the assumed principal point to 0.
//!
//! From `B = μ K⁻ᵀK⁻¹` with zero skew: `c_x = −B₁₃/B₁₁`, `c_y = −B₂₃/B₂₂`,
//! `μ = B₃₃ − B₁₃²/B₁₁ − B₂₃²/B₂₂`, `f_x = √(μ/B₁₁)`, `f_y = √(μ/B₂₂)`. When every model
//! gives a non-positive `μ/B₁₁` or `μ/B₂₂` (too little perspective, e.g. every view
//! fronto-parallel) or is rank-deficient, the first model's error is returned.

use nalgebra::{DMatrix, Matrix3};

use super::LineInitError;
use super::dlt_support::null_vector;

/// Which constraints the image of the absolute conic was solved with.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum IacModel {
    /// Zero skew (≥ 2 views): `fx, fy, cx, cy` estimated.
    ZeroSkew,
    /// Zero skew and the principal point at the image centre (1 view, or several views whose
    /// [`IacModel::ZeroSkew`] conic was indefinite or undetermined): `fx, fy` estimated,
    /// `cx, cy` assumed.
    CentredPrincipalPoint,
    /// When [`IacModel::CentredPrincipalPoint`] gives no positive-definite conic either (noise
    /// on weakly tilted views, or a view tilted about an image axis): also square pixels,
    /// `fx = fy` estimated.
    CentredSquarePixels,
}

impl std::fmt::Display for IacModel {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            IacModel::ZeroSkew => f.write_str("zero skew; fx, fy, cx, cy estimated"),
            IacModel::CentredPrincipalPoint => f.write_str(
                "zero skew and the principal point ASSUMED at the image centre (one view, or the zero-skew solution was indefinite or undetermined); fx, fy estimated",
            ),
            IacModel::CentredSquarePixels => f.write_str(
                "zero skew, principal point at the image centre and square pixels ASSUMED (the two-focal solution was indefinite or undetermined); f estimated",
            ),
        }
    }
}

/// The intrinsics from [`intrinsics_from_homographies`].
#[derive(Clone, Debug, PartialEq)]
pub struct IacEstimate {
    /// `K` with zero skew.
    pub k: Matrix3<f64>,
    /// The constraints used.
    pub model: IacModel,
    /// Views used.
    pub views: usize,
}

/// A null-space ratio below this means the views do not determine `B`.
const DEGENERACY_RATIO: f64 = 1e-9;

/// An equation whose coefficients have a norm below this is treated as vanished (the
/// homographies are normalised to unit norm, and rounding leaves about 1e-16).
const VANISHED_ROW: f64 = 1e-12;

/// `v_ij` with `h_iᵀ B h_j = v_ijᵀ (B₁₁, B₁₂, B₂₂, B₁₃, B₂₃, B₃₃)`.
fn v(h: &Matrix3<f64>, i: usize, j: usize) -> [f64; 6] {
    let (hi, hj) = (h.column(i), h.column(j));
    [
        hi[0] * hj[0],
        hi[0] * hj[1] + hi[1] * hj[0],
        hi[1] * hj[1],
        hi[2] * hj[0] + hi[0] * hj[2],
        hi[2] * hj[1] + hi[1] * hj[2],
        hi[2] * hj[2],
    ]
}

/// `K_n` (normalised image) from the normalised homographies `hn` under `model`.
fn solve_iac(hn: &[Matrix3<f64>], model: IacModel) -> Result<Matrix3<f64>, LineInitError> {
    // Each unknown is a sum of entries of b = (B11, B12, B22, B13, B23, B33).
    let unknowns: &[&[usize]] = match model {
        IacModel::ZeroSkew => &[&[0], &[2], &[3], &[4], &[5]],
        IacModel::CentredPrincipalPoint => &[&[0], &[2], &[5]],
        IacModel::CentredSquarePixels => &[&[0, 2], &[5]],
    };
    let mut a = DMatrix::zeros(2 * hn.len(), unknowns.len());
    for (view, h) in hn.iter().enumerate() {
        let v12 = v(h, 0, 1);
        let v11 = v(h, 0, 0);
        let v22 = v(h, 1, 1);
        let rows = [v12, std::array::from_fn(|k| v11[k] - v22[k])];
        for (e, row) in rows.iter().enumerate() {
            let coef: Vec<f64> = unknowns
                .iter()
                .map(|u| u.iter().map(|&c| row[c]).sum())
                .collect();
            // Rows are scaled to unit norm so that views weigh alike; a row that vanished
            // (a view tilted about an image axis leaves `h₁ᵀ B h₂ = 0` for every diagonal
            // `B`) stays zero instead of blowing its rounding up to an equation.
            let norm = coef.iter().map(|c| c * c).sum::<f64>().sqrt();
            if norm > VANISHED_ROW {
                for (k, c) in coef.iter().enumerate() {
                    a[(2 * view + e, k)] = c / norm;
                }
            }
        }
    }
    let (sol, ratio) = null_vector(&a);
    if ratio < DEGENERACY_RATIO {
        return Err(LineInitError::Degenerate {
            what: "image of the absolute conic (views of too similar orientation)",
            ratio,
        });
    }
    let mut b = [0.0; 6];
    for (k, u) in unknowns.iter().enumerate() {
        for &c in u.iter() {
            b[c] = sol[k];
        }
    }
    if b[0] < 0.0 {
        b.iter_mut().for_each(|x| *x = -*x);
    }
    let [b11, _, b22, b13, b23, b33] = b;
    if !(b11 > 0.0 && b22 > 0.0) {
        return Err(LineInitError::NoIntrinsics(format!(
            "the image of the absolute conic is not positive definite (B11 = {b11:.3e}, B22 = {b22:.3e}): too little perspective in the views"
        )));
    }
    let cx = -b13 / b11;
    let cy = -b23 / b22;
    let mu = b33 - b13 * b13 / b11 - b23 * b23 / b22;
    if mu.is_nan() || mu <= 0.0 {
        return Err(LineInitError::NoIntrinsics(format!(
            "the image of the absolute conic is not positive definite (μ = {mu:.3e}): too little perspective in the views"
        )));
    }
    Ok(Matrix3::new(
        (mu / b11).sqrt(),
        0.0,
        cx,
        0.0,
        (mu / b22).sqrt(),
        cy,
        0.0,
        0.0,
        1.0,
    ))
}

/// `K` (zero skew) from the homographies of ≥ 1 views of a planar target (see the module
/// docs), for an image of `resolution = [width, height]` pixels.
pub fn intrinsics_from_homographies(
    homographies: &[Matrix3<f64>],
    resolution: [u32; 2],
) -> Result<IacEstimate, LineInitError> {
    if homographies.is_empty() {
        return Err(LineInitError::TooFewViews {
            found: 0,
            needed: 1,
            why: "the image of the absolute conic needs one homography per view",
        });
    }
    let (w, h) = (resolution[0] as f64, resolution[1] as f64);
    let (c0x, c0y, s0) = ((w - 1.0) / 2.0, (h - 1.0) / 2.0, (w + h) / 2.0);
    let n = Matrix3::new(
        1.0 / s0,
        0.0,
        -c0x / s0,
        0.0,
        1.0 / s0,
        -c0y / s0,
        0.0,
        0.0,
        1.0,
    );
    let hn: Vec<Matrix3<f64>> = homographies
        .iter()
        .map(|h| {
            let hn = n * h;
            hn / hn.norm()
        })
        .collect();
    if !hn.iter().all(|h| h.iter().all(|x| x.is_finite())) {
        return Err(LineInitError::NoIntrinsics(
            "a homography is not finite".into(),
        ));
    }
    // The most general model the views support first; an indefinite conic (noise outweighing
    // the perspective) or an undetermined one falls back to the next, more assuming one.
    let models: &[IacModel] = if hn.len() >= 2 {
        &[
            IacModel::ZeroSkew,
            IacModel::CentredPrincipalPoint,
            IacModel::CentredSquarePixels,
        ]
    } else {
        &[
            IacModel::CentredPrincipalPoint,
            IacModel::CentredSquarePixels,
        ]
    };
    let mut first_error = None;
    let mut solved = None;
    for &model in models {
        match solve_iac(&hn, model) {
            Ok(kn) => {
                solved = Some((model, kn));
                break;
            }
            // Indefinite or rank-deficient (a view tilted about an image axis leaves the
            // centred two-focal model one equation short): the next model may still solve.
            Err(e) => {
                first_error.get_or_insert(e);
            }
        }
    }
    let Some((model, kn)) = solved else {
        return Err(first_error.expect("every model failed, so one error was kept"));
    };
    let k = n
        .try_inverse()
        .expect("N has a positive scale, so it is invertible")
        * kn;
    if !k.iter().all(|x| x.is_finite()) {
        return Err(LineInitError::NoIntrinsics(
            "the estimated intrinsics are not finite".into(),
        ));
    }
    Ok(IacEstimate {
        k,
        model,
        views: homographies.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::init::homography_from_lines;
    use crate::rng::SplitMix64;
    use crate::testing::line_scene::{RESOLUTION, k_true, random_view};

    #[test]
    fn square_pixel_fallback_recovers_a_square_pixel_camera_from_one_view() {
        let mut rng = SplitMix64(21);
        let scene = random_view(&mut rng, &k_true(), true, 10);
        let h = homography_from_lines(&scene.observe(0.0, &mut rng)).expect("planar");
        let [w, hh] = RESOLUTION.map(f64::from);
        let s0 = (w + hh) / 2.0;
        let n = Matrix3::new(
            1.0 / s0,
            0.0,
            -(w - 1.0) / 2.0 / s0,
            0.0,
            1.0 / s0,
            -(hh - 1.0) / 2.0 / s0,
            0.0,
            0.0,
            1.0,
        );
        let kn = solve_iac(&[n * h], IacModel::CentredSquarePixels).expect("tilted view");
        let k = n.try_inverse().unwrap() * kn;
        assert!((k - k_true()).norm() < 1e-6, "{k}");
        assert!(
            IacModel::CentredSquarePixels
                .to_string()
                .contains("square pixels ASSUMED")
        );
    }

    #[test]
    fn several_views_with_an_indefinite_zero_skew_conic_fall_back_to_a_centred_principal_point() {
        // Seed 1: two views under 4 px of noise; their zero-skew conic is indefinite.
        let mut rng = SplitMix64(1);
        let hs: Vec<Matrix3<f64>> = (0..2)
            .map(|_| {
                let scene = random_view(&mut rng, &k_true(), true, 25);
                homography_from_lines(&scene.observe(4.0, &mut rng)).expect("planar")
            })
            .collect();
        let est = intrinsics_from_homographies(&hs, RESOLUTION).expect("the fallback solves");
        assert_eq!(est.model, IacModel::CentredPrincipalPoint);
        assert_eq!(est.views, 2);
        let f = k_true()[(0, 0)];
        for i in 0..2 {
            assert!((est.k[(i, i)] - f).abs() < 0.1 * f, "{}", est.k);
        }
        assert_eq!((est.k[(0, 2)], est.k[(1, 2)]), (639.5, 359.5));
    }

    #[test]
    fn a_view_tilted_about_an_image_axis_falls_back_to_square_pixels() {
        // Tilted about x only: h₁ᵀ B h₂ vanishes for every diagonal B, so the centred
        // two-focal model is one equation short; square pixels solve it exactly.
        let mut rng = SplitMix64(22);
        let tilted = crate::geometry::SE3::from_parts(
            crate::geometry::SO3::exp(&(nalgebra::Vector3::x() * 30f64.to_radians())),
            nalgebra::Vector3::new(0.0, 0.0, 2.0),
        );
        let scene =
            crate::testing::line_scene::random_view_at(&mut rng, &k_true(), true, 25, &tilted);
        let h = homography_from_lines(&scene.observe(0.0, &mut rng)).expect("planar");
        let est = intrinsics_from_homographies(&[h], RESOLUTION).expect("square pixels solve it");
        assert_eq!(est.model, IacModel::CentredSquarePixels);
        assert!((est.k - k_true()).norm() < 1e-6, "{}", est.k);
    }
}
