//! Bundle adjustment of one camera from its line correspondences: intrinsics, distortion and
//! every view's target pose — the one-camera reference refinement (the multi-camera graph is
//! built by the solve pipeline with the same factor).
//!
//! Variables: `Key::Intrinsics("camera")` (`[fx, fy, cx, cy, distortion…]`) and one
//! `Key::TargetPose(view)` per posed view, holding `T_cam_target` (the camera is the rig
//! frame, so no extrinsic and no gauge freedom). Every line is a
//! [`LineReprojectionFactor`] over its observed points, whitened by `σ =
//! RefineOptions::sigma_px`, under a Huber loss. The target poses are eliminated by the Schur
//! complement (`Problem::set_eliminated`), leaving a reduced system over the intrinsics only.
//!
//! **Outlier rejection** (one pass): after the first solve, the robust residual scale
//! `σ̂ = 1.4826 · median |rᵢ|` over all points, and every line whose RMS residual exceeds
//! `outlier_sigmas · max(σ̂, min_outlier_scale_px)` is dropped; if any was, the problem is
//! rebuilt from the solution and solved again. The covariance of the intrinsics
//! ([`crate::solve::covariance()`]) is taken at the final solution with the a-priori `σ`;
//! the observability check's warnings name weakly constrained intrinsics, and
//! [`weak_intrinsics()`] names the pinhole intrinsics the lines leave weakly observed in
//! pixels (e.g. "all observed lines are near-parallel (…): fy and cy are weakly observed").

use nalgebra::{DMatrix, DVector};

use super::weak_intrinsics::{
    WEAK_SHIFT_PX, WeakIntrinsics, WeakIntrinsicsOptions, weak_intrinsics,
};
use super::{CameraInit, LineInitError, LineObservation};
use crate::geometry::SE3;
use crate::geometry::camera::CameraModelKind;
use crate::graph::factors::line_reprojection::LineReprojectionFactor;
use crate::graph::{Key, Loss, NoiseModel, Problem};
use crate::solve::{
    CovarianceError, CovarianceOptions, ObservabilityOptions, SolverOptions, Summary, covariance,
    observability, solve,
};

/// Options of [`refine_camera`], with their defaults.
#[derive(Clone, Debug)]
pub struct RefineOptions {
    /// Noise of an observed point perpendicular to its line (px). Default `1.0`.
    pub sigma_px: f64,
    /// Robust loss on the whitened residuals (σ units). Default `Huber(1.345)` (95 %
    /// efficiency under Gaussian noise).
    pub loss: Loss,
    /// A line is an outlier when its RMS residual exceeds this many robust σ. Default `3.0`.
    pub outlier_sigmas: f64,
    /// Floor of the robust scale in the outlier test (px), so that noise-free data rejects
    /// nothing. Default `0.05`.
    pub min_outlier_scale_px: f64,
    /// Intrinsic coordinates held at their initial value (indices into `[fx, fy, cx, cy,
    /// distortion…]`, e.g. `[2, 3]` when one planar view cannot observe the principal point).
    /// Default none.
    pub fixed_intrinsics: Vec<usize>,
    /// Solver options. Default [`SolverOptions::default`].
    pub solver: SolverOptions,
    /// When a pinhole intrinsic counts as weakly observed. Default
    /// [`WeakIntrinsicsOptions::default`].
    pub weak: WeakIntrinsicsOptions,
}

impl Default for RefineOptions {
    fn default() -> Self {
        RefineOptions {
            sigma_px: 1.0,
            loss: Loss::Huber(1.345),
            outlier_sigmas: 3.0,
            min_outlier_scale_px: 0.05,
            fixed_intrinsics: Vec::new(),
            solver: SolverOptions::default(),
            weak: WeakIntrinsicsOptions::default(),
        }
    }
}

/// The result of [`refine_camera`].
#[derive(Clone, Debug)]
pub struct CameraRefinement {
    /// Refined `[fx, fy, cx, cy, distortion…]`.
    pub params: DVector<f64>,
    /// Refined `T_cam_target` per view (`None` where the initialisation had none).
    pub poses: Vec<Option<SE3>>,
    /// The final solve's summary.
    pub summary: Summary,
    /// Lines dropped as outliers, `(view, line)`.
    pub rejected: Vec<(usize, usize)>,
    /// RMS residual of the kept lines' points at the solution (px).
    pub rms_px: f64,
    /// Covariance of `params` (with the a-priori `sigma_px`), or why it is not available.
    pub covariance: Result<DMatrix<f64>, CovarianceError>,
    /// Observability warnings about weakly constrained intrinsics (empty when none): the
    /// solver's correlation analysis and, first, [`CameraRefinement::weak_intrinsics`]'s.
    pub warnings: Vec<String>,
    /// The pinhole intrinsics the kept lines leave weakly observed (`None` when the
    /// covariance is not available or fewer than two pinhole coordinates are free).
    pub weak_intrinsics: Option<WeakIntrinsics>,
}

/// The intrinsics key of the one camera.
fn intrinsics_key() -> Key {
    Key::intrinsics("camera")
}

struct Built {
    problem: Problem,
    /// `(view, line)` of each residual block.
    lines: Vec<(usize, usize)>,
}

fn build(
    views: &[Vec<LineObservation>],
    kind: CameraModelKind,
    params: &DVector<f64>,
    poses: &[Option<SE3>],
    skip: &[(usize, usize)],
    options: &RefineOptions,
) -> Result<Built, LineInitError> {
    let refine = |e: String| LineInitError::Refine(e);
    let mut p = Problem::new();
    let ik = intrinsics_key();
    p.insert(ik.clone(), params.clone());
    p.set_coordinate_names(&ik, kind.param_names())
        .map_err(|e| refine(e.to_string()))?;
    if !options.fixed_intrinsics.is_empty() {
        p.set_constant_coordinates(&ik, &options.fixed_intrinsics)
            .map_err(|e| refine(e.to_string()))?;
    }
    let noise = NoiseModel::isotropic(options.sigma_px).map_err(|e| refine(e.to_string()))?;
    let mut lines = Vec::new();
    for (v, (obs, pose)) in views.iter().zip(poses).enumerate() {
        let Some(pose) = pose else { continue };
        let key = Key::TargetPose(v as u32);
        let mut any = false;
        for (i, o) in obs.iter().enumerate() {
            if skip.contains(&(v, i)) {
                continue;
            }
            if !any {
                p.insert(key.clone(), *pose);
                p.set_eliminated(&key).map_err(|e| refine(e.to_string()))?;
                any = true;
            }
            let f = LineReprojectionFactor::new(
                kind,
                ik.clone(),
                None,
                key.clone(),
                o.model,
                o.points.clone(),
            )
            .map_err(|e| LineInitError::BadObservation {
                line: i,
                reason: format!("view {v}: {e}"),
            })?;
            p.add_factor(Box::new(f), noise.clone(), options.loss)
                .map_err(|e| refine(e.to_string()))?;
            lines.push((v, i));
        }
    }
    if lines.is_empty() {
        return Err(LineInitError::TooFewViews {
            found: 0,
            needed: 1,
            why: "the refinement needs at least one posed view with lines",
        });
    }
    Ok(Built { problem: p, lines })
}

/// Per-block residuals (px) at the problem's values; `None` for a block that cannot be
/// evaluated.
fn residuals(problem: &Problem) -> Vec<Option<Vec<f64>>> {
    problem
        .blocks()
        .iter()
        .map(|b| {
            let mut r = vec![0.0; b.factor.residual_dim()];
            b.factor
                .evaluate(problem.values(), &mut r, None)
                .ok()
                .map(|_| r)
        })
        .collect()
}

fn current(
    problem: &Problem,
    n_views: usize,
) -> Result<(DVector<f64>, Vec<Option<SE3>>), LineInitError> {
    let params = problem
        .values()
        .get::<DVector<f64>>(&intrinsics_key())
        .map_err(|e| LineInitError::Refine(e.to_string()))?
        .clone();
    let poses = (0..n_views)
        .map(|v| {
            problem
                .values()
                .get::<SE3>(&Key::TargetPose(v as u32))
                .ok()
                .copied()
        })
        .collect();
    Ok((params, poses))
}

/// Bundle adjustment of one camera's intrinsics, distortion and target poses from `views`,
/// starting at `init` (see the module docs).
pub fn refine_camera(
    views: &[Vec<LineObservation>],
    kind: CameraModelKind,
    init: &CameraInit,
    options: &RefineOptions,
) -> Result<CameraRefinement, LineInitError> {
    if init.params.len() != kind.num_params() || init.poses.len() != views.len() {
        return Err(LineInitError::Refine(format!(
            "the initialisation has {} parameters and {} poses, but {kind} needs {} and there are {} views",
            init.params.len(),
            init.poses.len(),
            kind.num_params(),
            views.len()
        )));
    }
    let solve_err = |e: crate::solve::SolveError| LineInitError::Refine(e.to_string());
    let mut built = build(views, kind, &init.params, &init.poses, &[], options)?;
    let mut summary = solve(&mut built.problem, &options.solver).map_err(solve_err)?;

    // One outlier-rejection pass.
    let res = residuals(&built.problem);
    let mut abs: Vec<f64> = res.iter().flatten().flatten().map(|r| r.abs()).collect();
    abs.sort_by(f64::total_cmp);
    let scale = if abs.is_empty() {
        0.0
    } else {
        1.4826 * abs[abs.len() / 2]
    };
    let threshold = options.outlier_sigmas * scale.max(options.min_outlier_scale_px);
    let rejected: Vec<(usize, usize)> = res
        .iter()
        .zip(&built.lines)
        .filter(|(r, _)| match r {
            Some(r) => (r.iter().map(|x| x * x).sum::<f64>() / r.len() as f64).sqrt() > threshold,
            None => true,
        })
        .map(|(_, l)| *l)
        .collect();
    if !rejected.is_empty() {
        let (params, poses) = current(&built.problem, views.len())?;
        built = build(views, kind, &params, &poses, &rejected, options)?;
        summary = solve(&mut built.problem, &options.solver).map_err(solve_err)?;
    }

    let res = residuals(&built.problem);
    let (sum, n) = res
        .iter()
        .flatten()
        .flatten()
        .fold((0.0, 0usize), |(s, n), r| (s + r * r, n + 1));
    let rms_px = if n == 0 { 0.0 } else { (sum / n as f64).sqrt() };
    let ik = intrinsics_key();
    // With every intrinsic held there is nothing to take a covariance of: say so rather
    // than return a block of zeros.
    let all_fixed = (0..kind.num_params()).all(|i| options.fixed_intrinsics.contains(&i));
    let (covariance, mut warnings) = if all_fixed {
        (Err(CovarianceError::NotEstimated(ik)), Vec::new())
    } else {
        let c = covariance(
            &built.problem,
            std::slice::from_ref(&ik),
            &CovarianceOptions::default(),
        )
        .map(|c| c.block(&ik).cloned().unwrap_or_default());
        let w = observability(&built.problem, &ObservabilityOptions::default())
            .map(|o| o.warnings())
            .unwrap_or_default();
        (c, w)
    };
    let (params, mut poses) = current(&built.problem, views.len())?;
    let weak = covariance.as_ref().ok().and_then(|c| {
        let kept = || built.lines.iter().map(|&(v, i)| &views[v][i]);
        weak_intrinsics(
            &params,
            c,
            kept().flat_map(|o| &o.points),
            kept().map(|o| &o.model),
            &options.weak,
        )
    });
    // The relative test first; when it sees nothing, every coordinate may be weak alike.
    if let Some(w) = weak
        .as_ref()
        .and_then(|w| w.warning().or_else(|| w.absolute_warning(WEAK_SHIFT_PX)))
    {
        warnings.insert(0, w);
    }
    for (p, i) in poses.iter_mut().zip(&init.poses) {
        if i.is_none() {
            *p = None;
        }
    }
    Ok(CameraRefinement {
        params,
        poses,
        summary,
        rejected,
        rms_px,
        covariance,
        warnings,
        weak_intrinsics: weak,
    })
}
