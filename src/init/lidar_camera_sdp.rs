//! Certifiably optimal lidar–camera registration: Shor's SDP relaxation of the rotation problem
//! left after eliminating the translation (QPEP-style, as LCE-Calib), solved with clarabel's PSD
//! cone. No initial guess is needed.
//!
//! # Method
//! [`PoseTerms`] holds `f(R, t) = zᵀ M z`, `z = [vec(R); t; 1]`. For fixed `R` the optimal
//! translation is linear in `y = [vec(R); 1]`: `t*(y) = −M_tt⁻¹ M_tyᵀ y`, which leaves the
//! reduced quadratic form
//!
//! ```text
//! f(R) = yᵀ Q y,   Q = M_yy − M_yt M_tt⁻¹ M_ytᵀ   (10×10, PSD).
//! ```
//!
//! Minimising `f` over SO(3) is non-convex. Shor's relaxation replaces `y yᵀ` by a PSD matrix
//! `X ⪰ 0` and keeps every quadratic constraint of SO(3) as a linear constraint on `X`
//! (Briales & Gonzalez-Jimenez, "Convex Global 3D Registration with Lagrangian Duality"):
//!
//! - `X_hh = 1` (the homogenising coordinate),
//! - columns orthonormal `cᵢᵀcⱼ = δᵢⱼ` (6), rows orthonormal `rᵢᵀrⱼ = δᵢⱼ` (6),
//! - handedness `cᵢ × cⱼ = c_k` for cyclic `(i, j, k)` (9), which rules out reflections.
//!
//! `min tr(Q X)` is then a convex SDP whose value `p*` is a **lower bound** on the global
//! minimum of `f`. When its solution has rank one, `X = y yᵀ` gives the global optimum. We
//! extract `y` from the leading eigenvector, project onto SO(3), refine locally, and compare the
//! refined cost `f(R̂)` with the bound: `f(R̂) − p* ≈ 0` **certifies** that `R̂` is globally
//! optimal (no other rotation can do better than `p*`). Otherwise the relaxation was not tight
//! and the result is only the best local solution found from the relaxation, which the
//! certificate says.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::{Matrix3, Rotation3, SMatrix, SVector, SymmetricEigen, Vector3};

use super::PoseTerms;

/// Dimension of `y = [vec(R); 1]`.
const N: usize = 10;
/// Index of the homogenising coordinate in `y`.
const H: usize = 9;

/// Whether the relaxation certified the result.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CertificateStatus {
    /// `f(R̂)` meets the SDP lower bound: the rotation is the global minimum.
    CertifiedGlobalOptimum,
    /// The relaxation was not tight; the result is a local refinement of the relaxation's
    /// rank-one approximation.
    NotTight,
}

/// The evidence behind an SDP result.
#[derive(Clone, Debug)]
pub struct Certificate {
    /// Certified or not.
    pub status: CertificateStatus,
    /// A rigorous lower bound on the cost of every rotation, from the SDP's dual (same units as
    /// [`SdpPose::cost`]); it is the SDP value `p*` up to the interior-point accuracy.
    pub lower_bound: f64,
    /// `(f(R̂) − p*) / max(f(R̂), ε)`, the relative optimality gap.
    pub relative_gap: f64,
    /// Gaps below this are zero to the interior-point method's accuracy (same units as
    /// [`SdpPose::cost`]): `1e-6 f(R̂) + 1e-8 ‖Q‖_max`.
    pub tolerance: f64,
    /// `λ₂ / λ₁` of the SDP solution: 0 for an exactly rank-one solution.
    pub eigenvalue_ratio: f64,
    /// Numerical rank of the SDP solution (eigenvalues above `1e-6 λ₁`).
    pub rank: usize,
    /// clarabel's final status.
    pub solver_status: String,
    /// clarabel's interior-point iterations.
    pub solver_iterations: u32,
    /// clarabel's solve time, seconds.
    pub solve_time_s: f64,
}

impl std::fmt::Display for Certificate {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.status {
            CertificateStatus::CertifiedGlobalOptimum => write!(f, "certified global optimum")?,
            CertificateStatus::NotTight => write!(
                f,
                "relaxation not tight: fell back to the projected rank-one solution, refined locally"
            )?,
        }
        write!(
            f,
            " (rank {}, λ₂/λ₁ = {:.1e}, relative gap = {:.1e}, {} in {} iterations)",
            self.rank,
            self.eigenvalue_ratio,
            self.relative_gap,
            self.solver_status,
            self.solver_iterations
        )
    }
}

/// The registration result: `T = (rotation, translation)` maps lidar points into the frame of
/// the planes and lines (`q = R p + t`).
#[derive(Clone, Debug)]
pub struct SdpPose {
    /// `R`.
    pub rotation: Rotation3<f64>,
    /// `t`, metres.
    pub translation: Vector3<f64>,
    /// `f(R, t)`, the weighted sum of squared residuals (dimensionless when weights are 1/σ²).
    pub cost: f64,
    /// Why the result can (or cannot) be trusted to be the global optimum.
    pub certificate: Certificate,
}

/// Why the SDP initialiser could not produce a pose.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SdpInitError {
    /// Too few terms to constrain six degrees of freedom.
    #[error(
        "too few correspondences: {planes} point-to-plane and {lines} point-to-line terms; \
         at least 6 are needed, from planes with at least 3 different normals"
    )]
    TooFewTerms {
        /// Point-to-plane terms given.
        planes: usize,
        /// Point-to-line terms given.
        lines: usize,
    },
    /// The terms do not constrain the translation in every direction.
    #[error(
        "translation unobservable: the planes and lines do not constrain the translation in \
         every direction (smallest/largest eigenvalue {ratio:.1e}); observe target faces with \
         at least three different normals"
    )]
    TranslationUnobservable {
        /// Smallest over largest eigenvalue of `M_tt`.
        ratio: f64,
    },
    /// The conic solver failed.
    #[error("the SDP solver failed: {0}")]
    Solver(String),
}

/// Registers lidar points to planes and lines without an initial guess, with a certificate of
/// global optimality (see the module documentation for the method).
pub fn solve_pose_sdp(terms: &PoseTerms) -> Result<SdpPose, SdpInitError> {
    if terms.plane_terms() + 2 * terms.line_terms() < 6 {
        return Err(SdpInitError::TooFewTerms {
            planes: terms.plane_terms(),
            lines: terms.line_terms(),
        });
    }
    let reduced = ReducedProblem::new(terms)?;
    // Normalise for the interior-point method; the bound is scaled back below.
    let scale = reduced.q.abs().max().max(f64::MIN_POSITIVE);
    let qn = reduced.q / scale;

    let sdp = solve_relaxation(&qn)?;
    let eig = SymmetricEigen::new(sdp.x);
    let mut order: Vec<usize> = (0..N).collect();
    order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let l1 = eig.eigenvalues[order[0]].max(f64::MIN_POSITIVE);
    let l2 = eig.eigenvalues[order[1]].max(0.0);
    let rank = order
        .iter()
        .filter(|&&i| eig.eigenvalues[i] > 1e-6 * l1)
        .count();

    let v = eig.eigenvectors.column(order[0]).into_owned();
    let rotation = if v[H].abs() > 1e-9 {
        let y = v / v[H];
        project_to_so3(&Matrix3::from_column_slice(&y.as_slice()[..9]))
    } else {
        // The homogenising coordinate vanished: no usable rotation in the leading direction.
        // Start the local search from the identity instead; the certificate will say NotTight.
        Rotation3::identity()
    };
    let rotation = refine_rotation(&reduced.q, rotation);
    let translation = reduced.translation(&rotation);
    let cost = terms.cost(&rotation, &translation).max(0.0);

    let lower_bound = sdp.objective * scale;
    let gap = (cost - lower_bound).max(0.0);
    // Interior-point accuracy is ~1e-9 of the normalised problem; a gap below that is zero.
    let tolerance = 1e-6 * cost + 1e-8 * scale;
    let status = if gap <= tolerance {
        CertificateStatus::CertifiedGlobalOptimum
    } else {
        CertificateStatus::NotTight
    };
    Ok(SdpPose {
        rotation,
        translation,
        cost,
        certificate: Certificate {
            status,
            lower_bound,
            relative_gap: gap / cost.max(1e-12 * scale).max(f64::MIN_POSITIVE),
            tolerance,
            eigenvalue_ratio: l2 / l1,
            rank,
            solver_status: sdp.status,
            solver_iterations: sdp.iterations,
            solve_time_s: sdp.solve_time_s,
        },
    })
}

/// Local minimisation of the same cost from a given rotation (Levenberg–Marquardt on SO(3),
/// translation eliminated): what a guess-based method finds. Used to check the certificate
/// against many restarts, and as the refinement step of [`solve_pose_sdp`].
///
/// Returns `(R, t, cost)`.
pub fn local_pose_search(
    terms: &PoseTerms,
    start: Rotation3<f64>,
) -> Result<(Rotation3<f64>, Vector3<f64>, f64), SdpInitError> {
    let reduced = ReducedProblem::new(terms)?;
    let r = refine_rotation(&reduced.q, start);
    let t = reduced.translation(&r);
    Ok((r, t, terms.cost(&r, &t)))
}

/// The translation-eliminated problem `f(R) = yᵀ Q y`.
struct ReducedProblem {
    q: SMatrix<f64, N, N>,
    /// `−M_tt⁻¹ M_tyᵀ`: `t*(y) = k y`.
    k: SMatrix<f64, 3, N>,
}

impl ReducedProblem {
    fn new(terms: &PoseTerms) -> Result<Self, SdpInitError> {
        let m = terms.matrix();
        // y indices in z: vec(R) = 0..9, homogeneous = 12.
        let yi = |a: usize| if a < 9 { a } else { 12 };
        let mut myy = SMatrix::<f64, N, N>::zeros();
        let mut myt = SMatrix::<f64, N, 3>::zeros();
        for a in 0..N {
            for b in 0..N {
                myy[(a, b)] = m[(yi(a), yi(b))];
            }
            for b in 0..3 {
                myt[(a, b)] = m[(yi(a), 9 + b)];
            }
        }
        let mtt: Matrix3<f64> = m.fixed_view::<3, 3>(9, 9).into_owned();
        let eig = SymmetricEigen::new(mtt);
        let max = eig.eigenvalues.max();
        let min = eig.eigenvalues.min();
        let ratio = if max > 0.0 { min / max } else { 0.0 };
        if ratio.is_nan() || ratio <= 1e-10 {
            return Err(SdpInitError::TranslationUnobservable { ratio });
        }
        let mtt_inv = eig.eigenvectors
            * Matrix3::from_diagonal(&eig.eigenvalues.map(|l| 1.0 / l))
            * eig.eigenvectors.transpose();
        let k = -(mtt_inv * myt.transpose());
        let q = myy + myt * k;
        let q = 0.5 * (q + q.transpose());
        Ok(ReducedProblem { q, k })
    }

    fn translation(&self, r: &Rotation3<f64>) -> Vector3<f64> {
        self.k * y_of(r)
    }
}

/// `y = [vec(R); 1]`.
fn y_of(r: &Rotation3<f64>) -> SVector<f64, N> {
    let mut y = SVector::<f64, N>::zeros();
    y.fixed_rows_mut::<9>(0)
        .copy_from_slice(r.matrix().as_slice());
    y[H] = 1.0;
    y
}

/// The nearest rotation (Frobenius norm) to `m`.
fn project_to_so3(m: &Matrix3<f64>) -> Rotation3<f64> {
    let svd = m.svd(true, true);
    match (svd.u, svd.v_t) {
        (Some(u), Some(v_t)) => {
            let d = (u * v_t).determinant().signum();
            let r = u * Matrix3::from_diagonal(&Vector3::new(1.0, 1.0, d)) * v_t;
            Rotation3::from_matrix_unchecked(r)
        }
        _ => Rotation3::identity(),
    }
}

/// Levenberg–Marquardt on SO(3) for `f(R) = yᵀ Q y` with `R ← R·exp(φ)`. Bounded: 100
/// iterations at most.
fn refine_rotation(q: &SMatrix<f64, N, N>, start: Rotation3<f64>) -> Rotation3<f64> {
    let mut r = start;
    let mut f = quad(q, &r);
    let mut lambda = 1e-6;
    for _ in 0..100 {
        // ∂y/∂φ: column k is vec(R [e_k]×).
        let mut j = SMatrix::<f64, N, 3>::zeros();
        for k in 0..3 {
            let e = Vector3::ith(k, 1.0);
            let d = r.matrix() * e.cross_matrix();
            j.fixed_view_mut::<9, 1>(0, k).copy_from_slice(d.as_slice());
        }
        let y = y_of(&r);
        let g = j.transpose() * q * y;
        let h = j.transpose() * q * j;
        let mut accepted = false;
        for _ in 0..20 {
            let damped = h + Matrix3::from_diagonal(&h.diagonal().map(|d| lambda * d.max(1e-12)));
            let Some(step) = damped.cholesky().map(|c| -c.solve(&g)) else {
                lambda *= 10.0;
                continue;
            };
            let candidate = r * Rotation3::from_scaled_axis(step);
            let fc = quad(q, &candidate);
            if fc < f {
                let done = (f - fc) <= 1e-15 * f.max(f64::MIN_POSITIVE) || step.norm() < 1e-14;
                r = candidate;
                f = fc;
                lambda = (lambda / 10.0).max(1e-12);
                accepted = true;
                if done {
                    return r;
                }
                break;
            }
            lambda *= 10.0;
        }
        if !accepted {
            break;
        }
    }
    r
}

fn quad(q: &SMatrix<f64, N, N>, r: &Rotation3<f64>) -> f64 {
    let y = y_of(r);
    (y.transpose() * q * y)[0]
}

struct RelaxationSolution {
    x: SMatrix<f64, N, N>,
    objective: f64,
    status: String,
    iterations: u32,
    solve_time_s: f64,
}

/// Column-major upper-triangle index of `(i, j)`, `i ≤ j`, in clarabel's PSD triangle.
fn tri(i: usize, j: usize) -> usize {
    let (i, j) = if i <= j { (i, j) } else { (j, i) };
    j * (j + 1) / 2 + i
}

/// One linear constraint `Σ coef · X_ij = rhs`: its `(i, j, coef)` terms and `rhs`.
type ConstraintRow = (Vec<(usize, usize, f64)>, f64);

/// The linear constraints of the relaxation.
struct Constraints {
    rows: Vec<ConstraintRow>,
}

impl Constraints {
    fn so3() -> Self {
        let mut rows = Vec::new();
        // Entry of vec(R): column c, row a.
        let e = |a: usize, c: usize| 3 * c + a;
        rows.push((vec![(H, H, 1.0)], 1.0));
        for i in 0..3 {
            for j in i..3 {
                let delta = if i == j { 1.0 } else { 0.0 };
                // Columns: Σ_a R_ai R_aj = δ_ij.
                rows.push(((0..3).map(|a| (e(a, i), e(a, j), 1.0)).collect(), delta));
                // Rows: Σ_c R_ic R_jc = δ_ij. The last diagonal one is implied (the column and
                // row norms sum to the same trace) and is left out: a linearly dependent
                // constraint stalls the interior-point method short of full accuracy.
                if !(i == 2 && j == 2) {
                    rows.push(((0..3).map(|c| (e(i, c), e(j, c), 1.0)).collect(), delta));
                }
            }
        }
        // Handedness: c_i × c_j − c_k = 0 for cyclic (i, j, k), component m.
        for (i, j, k) in [(0, 1, 2), (1, 2, 0), (2, 0, 1)] {
            for m in 0..3 {
                let (m1, m2) = ((m + 1) % 3, (m + 2) % 3);
                rows.push((
                    vec![
                        (e(m1, i), e(m2, j), 1.0),
                        (e(m2, i), e(m1, j), -1.0),
                        (e(m, k), H, -1.0),
                    ],
                    0.0,
                ));
            }
        }
        Constraints { rows }
    }
}

fn solve_relaxation(q: &SMatrix<f64, N, N>) -> Result<RelaxationSolution, SdpInitError> {
    let nvec = N * (N + 1) / 2;
    // Objective tr(Q X) on the unscaled upper-triangle entries of X.
    let mut c = vec![0.0; nvec];
    for j in 0..N {
        for i in 0..=j {
            c[tri(i, j)] = if i == j { q[(i, i)] } else { 2.0 * q[(i, j)] };
        }
    }
    let constraints = Constraints::so3();
    let (mut ri, mut ci, mut vi) = (Vec::new(), Vec::new(), Vec::new());
    let mut b = Vec::new();
    for (row, (terms, rhs)) in constraints.rows.iter().enumerate() {
        for &(i, j, coef) in terms {
            // X_ij and X_ji are one variable: a symmetric term appears once per product.
            ri.push(row);
            ci.push(tri(i, j));
            vi.push(coef);
        }
        b.push(*rhs);
    }
    let n_eq = constraints.rows.len();
    // PSD cone: s = D x with D = 1 on the diagonal, √2 off it (clarabel's svec scaling).
    for j in 0..N {
        for i in 0..=j {
            ri.push(n_eq + tri(i, j));
            ci.push(tri(i, j));
            vi.push(if i == j {
                -1.0
            } else {
                -std::f64::consts::SQRT_2
            });
            b.push(0.0);
        }
    }
    let a = CscMatrix::new_from_triplets(n_eq + nvec, nvec, ri, ci, vi);
    let p = CscMatrix::zeros((nvec, nvec));
    let cones = [
        SupportedConeT::ZeroConeT(n_eq),
        SupportedConeT::PSDTriangleConeT(N),
    ];
    let settings = DefaultSettingsBuilder::default()
        .verbose(false)
        .max_iter(200)
        .tol_gap_abs(1e-9)
        .tol_gap_rel(1e-9)
        .tol_feas(1e-9)
        .build()
        .map_err(|e| SdpInitError::Solver(e.to_string()))?;
    let mut solver = DefaultSolver::new(&p, &c, &a, &b, &cones, settings)
        .map_err(|e| SdpInitError::Solver(e.to_string()))?;
    solver.solve();
    let sol = &solver.solution;
    match sol.status {
        SolverStatus::Solved | SolverStatus::AlmostSolved => {}
        other => return Err(SdpInitError::Solver(format!("{other:?}"))),
    }
    let mut x = SMatrix::<f64, N, N>::zeros();
    for j in 0..N {
        for i in 0..=j {
            x[(i, j)] = sol.x[tri(i, j)];
            x[(j, i)] = sol.x[tri(i, j)];
        }
    }
    // A rigorous lower bound from the (inexact) dual: with multipliers y and
    // Z = Q − Σ_k y_k A_k, every feasible X has tr(Q X) = ⟨Z, X⟩ + yᵀb ≥ yᵀb + λ_min(Z)·tr(X),
    // and tr(X) = ‖vec R‖² + 1 = 4 on the feasible set. clarabel's multipliers of the
    // equality rows are z = −y.
    let mut z = *q;
    let mut bound = 0.0;
    for (k, (terms, rhs)) in constraints.rows.iter().enumerate() {
        let y = -sol.z[k];
        bound += y * rhs;
        for &(i, j, coef) in terms {
            if i == j {
                z[(i, i)] -= y * coef;
            } else {
                z[(i, j)] -= 0.5 * y * coef;
                z[(j, i)] -= 0.5 * y * coef;
            }
        }
    }
    let lambda_min = SymmetricEigen::new(z).eigenvalues.min();
    let bound = bound + 4.0 * lambda_min.min(0.0);
    Ok(RelaxationSolution {
        x,
        objective: bound,
        status: format!("{:?}", sol.status),
        iterations: sol.iterations,
        solve_time_s: sol.solve_time,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::box_registration::{BoxScene, random_extrinsic};
    use crate::testing::rng::SplitMix64 as Rng;
    use nalgebra::{Isometry3, UnitQuaternion};

    fn box_scene(
        rng: &mut Rng,
        t_lidar_cam: &Isometry3<f64>,
        views: usize,
        sigma: f64,
    ) -> PoseTerms {
        let scene = BoxScene {
            views,
            sigma_m: sigma,
            ..BoxScene::default()
        };
        scene.terms(rng, &t_lidar_cam.inverse())
    }

    fn truth(rng: &mut Rng) -> Isometry3<f64> {
        random_extrinsic(rng)
    }

    #[test]
    fn noise_free_registration_is_exact_and_certified() {
        let mut rng = Rng(7);
        let t_cam_lidar = truth(&mut rng);
        let terms = box_scene(&mut rng, &t_cam_lidar.inverse(), 5, 0.0);
        let pose = solve_pose_sdp(&terms).expect("well-posed scene");
        let r_err = (UnitQuaternion::from_rotation_matrix(&pose.rotation).inverse()
            * t_cam_lidar.rotation)
            .angle();
        let t_err = (pose.translation - t_cam_lidar.translation.vector).norm();
        assert!(r_err < 1e-6, "rotation error {r_err} rad");
        assert!(t_err < 1e-6, "translation error {t_err} m");
        assert_eq!(
            pose.certificate.status,
            CertificateStatus::CertifiedGlobalOptimum,
            "{}",
            pose.certificate
        );
    }

    #[test]
    fn noisy_registration_is_certified_and_no_worse_than_truth_or_local_search() {
        let mut rng = Rng(11);
        let mut certified = 0;
        let trials = 12;
        for _ in 0..trials {
            let t_cam_lidar = truth(&mut rng);
            let terms = box_scene(&mut rng, &t_cam_lidar.inverse(), 10, 0.02);
            let pose = solve_pose_sdp(&terms).expect("well-posed scene");
            let true_r = t_cam_lidar.rotation.to_rotation_matrix();
            let true_cost = terms.cost(&true_r, &t_cam_lidar.translation.vector);
            // The global optimum can never cost more than the truth.
            assert!(
                pose.cost <= true_cost * (1.0 + 1e-9),
                "{} > truth {}",
                pose.cost,
                true_cost
            );
            // The SDP value is a lower bound on every rotation's cost (to the interior-point
            // method's accuracy).
            assert!(
                pose.certificate.lower_bound <= pose.cost + pose.certificate.tolerance,
                "bound {} above cost {}",
                pose.certificate.lower_bound,
                pose.cost
            );
            // The error is consistent with the Cramér–Rao bound: its Mahalanobis distance under
            // the information at the truth is below the 0.999 quantile of χ²(6) = 22.46.
            let info = terms.information(&true_r);
            let mut err = nalgebra::Vector6::zeros();
            err.fixed_rows_mut::<3>(0)
                .copy_from(&(pose.translation - t_cam_lidar.translation.vector));
            err.fixed_rows_mut::<3>(3)
                .copy_from(&(true_r.inverse() * pose.rotation).scaled_axis());
            let mahalanobis2 = (err.transpose() * info * err)[0];
            assert!(
                mahalanobis2 < 22.46,
                "error {err:?} has Mahalanobis² {mahalanobis2}"
            );
            // The best of 20 local searches from random rotations is no better.
            let best_local = (0..20)
                .map(|_| {
                    let start = Rotation3::from(rng.rotation(std::f64::consts::PI));
                    local_pose_search(&terms, start).unwrap().2
                })
                .fold(f64::INFINITY, f64::min);
            assert!(
                pose.cost <= best_local * (1.0 + 1e-9) + 1e-9,
                "{} vs local {}",
                pose.cost,
                best_local
            );
            if pose.certificate.status == CertificateStatus::CertifiedGlobalOptimum {
                certified += 1;
            }
        }
        assert!(certified >= trials - 1, "certified {certified}/{trials}");
    }

    #[test]
    fn faces_and_edges_together_are_certified_and_accurate() {
        let mut rng = Rng(23);
        let t_cam_lidar = truth(&mut rng);
        let scene = BoxScene {
            views: 10,
            points_per_face: 30,
            points_per_edge: 20,
            sigma_m: 0.01,
            ..BoxScene::default()
        };
        let terms = scene.terms(&mut rng, &t_cam_lidar);
        assert!(terms.line_terms() > 0 && terms.plane_terms() > 0);
        let pose = solve_pose_sdp(&terms).unwrap();
        assert_eq!(
            pose.certificate.status,
            CertificateStatus::CertifiedGlobalOptimum,
            "{}",
            pose.certificate
        );
        let true_r = t_cam_lidar.rotation.to_rotation_matrix();
        let true_cost = terms.cost(&true_r, &t_cam_lidar.translation.vector);
        assert!(pose.cost <= true_cost * (1.0 + 1e-9));
        let r_err = (UnitQuaternion::from_rotation_matrix(&pose.rotation).inverse()
            * t_cam_lidar.rotation)
            .angle()
            .to_degrees();
        // 1 cm noise, ~1000 points: the Cramér–Rao σ is below 0.1° (see the noisy test).
        assert!(r_err < 0.3, "rotation error {r_err}°");
    }

    #[test]
    fn one_plane_leaves_the_translation_unobservable() {
        let mut terms = PoseTerms::new();
        let n = Vector3::new(0.0, 0.0, 1.0);
        for i in 0..50 {
            let p = Vector3::new(i as f64 * 0.01, (i % 7) as f64 * 0.03, 2.0);
            terms.add_point_to_plane(&p, &n, -2.0, 1.0);
        }
        assert!(matches!(
            solve_pose_sdp(&terms),
            Err(SdpInitError::TranslationUnobservable { .. })
        ));
    }

    #[test]
    fn too_few_terms_is_an_error_that_counts_them() {
        let mut terms = PoseTerms::new();
        terms.add_point_to_plane(&Vector3::zeros(), &Vector3::z(), 1.0, 1.0);
        let err = solve_pose_sdp(&terms).unwrap_err();
        assert_eq!(
            err,
            SdpInitError::TooFewTerms {
                planes: 1,
                lines: 0
            }
        );
        assert!(
            err.to_string()
                .contains("1 point-to-plane and 0 point-to-line")
        );
    }
}
