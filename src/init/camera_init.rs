//! One camera's intrinsics and every view's target pose from matched lines, with no initial
//! guess: the entry point of the line-based initialisation.
//!
//! 1. **K.** Planar targets: a line homography per view ([`homography_from_lines`]), then
//!    the image of the absolute conic over all usable views ([`intrinsics_from_homographies`]:
//!    zero skew; with a single view, or several whose zero-skew conic comes out indefinite,
//!    the principal point is assumed at the image centre, then square pixels too). A single
//!    view whose conic still comes out indefinite or rank-deficient gets `f` from a sweep of
//!    its line fit ([`focal_from_line_sweep`]: square pixels, principal point at the centre),
//!    or an error when the fit does not bound `f`.
//!    Non-planar targets: the 3×4 DLT of every view with ≥ 6 lines ([`projection_from_lines`]),
//!    each `K` taken apart, and the per-coordinate median of `fx, fy, cx, cy` over the views
//!    (robust to one bad view). The skew of the DLT's `K` is dropped (the models have none).
//! 2. **Poses.** Every view's `T_cam_target` with `K` fixed ([`pose_from_lines`]); a view that
//!    cannot be posed gets `None` and its reason in the report.
//! 3. **Distortion** (models with radial coefficients): `k1, k2` by the linear plumb-line
//!    solve of [`radial_distortion_step`] (undistorted lines straight) given `K`, then `K` and the poses again from
//!    the pixels undistorted with it, [`DISTORTION_ROUNDS`] times. The result is kept only
//!    when it lowers the line RMS; otherwise the distortion starts at zero (LECalib's
//!    default). The bundle adjustment ([`super::refine_camera()`]) refines it.
//!
//! Pixels follow OpenCV (the centre of the top-left pixel is (0, 0)).

use std::fmt;

use nalgebra::{DVector, Matrix3};

use super::distortion_init::{
    K1_INDEX, has_radial_distortion, radial_distortion_step, undistort_views,
};
use super::focal_sweep::focal_from_line_sweep;
use super::iac::{IacModel, intrinsics_from_homographies};
use super::line_dlt::{MIN_LINES_NON_PLANAR, projection_from_lines};
use super::line_homography::{MIN_LINES_PLANAR, homography_from_lines};
use super::pose_from_lines::pose_from_lines;
use super::{LineInitError, LineObservation};
use crate::geometry::SE3;
use crate::geometry::camera::CameraModelKind;
use crate::geometry::plucker::{image_line_through, signed_distance};

/// How the intrinsics were obtained.
#[derive(Clone, Debug, PartialEq)]
pub enum IntrinsicsMethod {
    /// Image of the absolute conic from the homographies of `views` planar views.
    Iac {
        /// The constraints used (which parameters were assumed).
        model: IacModel,
        /// Views used.
        views: usize,
    },
    /// One planar view whose image of the absolute conic was indefinite or undetermined:
    /// square pixels and the principal point at the image centre assumed, `f` from a sweep of
    /// the line RMS ([`focal_from_line_sweep`]).
    FocalSweep {
        /// Line RMS (px) at the chosen focal length.
        rms_px: f64,
    },
    /// Median of the per-view 3×4 DLT intrinsics of `views` non-planar views.
    DltMedian {
        /// Views used.
        views: usize,
        /// Largest |skew| among the per-view DLT estimates (px), dropped.
        max_abs_skew: f64,
    },
}

/// What happened to one view.
#[derive(Clone, Debug, PartialEq)]
pub enum ViewInit {
    /// Posed; RMS of the observed points' distances to the projected model lines (px,
    /// pinhole, zero distortion).
    Posed {
        /// Lines used.
        lines: usize,
        /// RMS point-to-line distance (px).
        rms_px: f64,
    },
    /// Not posed, and why.
    Skipped(LineInitError),
}

/// Report of [`init_camera`].
#[derive(Clone, Debug, PartialEq)]
pub struct CameraInitReport {
    /// How `K` was obtained.
    pub method: IntrinsicsMethod,
    /// How the distortion was obtained.
    pub distortion: DistortionInit,
    /// One entry per view.
    pub views: Vec<ViewInit>,
}

impl fmt::Display for CameraInitReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.method {
            IntrinsicsMethod::Iac { model, views } => writeln!(
                f,
                "intrinsics: image of the absolute conic from {views} planar views ({model})"
            )?,
            IntrinsicsMethod::FocalSweep { rms_px } => writeln!(
                f,
                "intrinsics: one planar view with too little perspective for the image of the absolute conic: square pixels and the principal point at the image centre ASSUMED, f from a sweep of the line RMS ({rms_px:.3} px at the best f; see the bundle adjustment's sigma of f)"
            )?,
            IntrinsicsMethod::DltMedian {
                views,
                max_abs_skew,
            } => writeln!(
                f,
                "intrinsics: median of {views} per-view 3x4 DLTs (largest dropped skew {max_abs_skew:.2} px)"
            )?,
        }
        match &self.distortion {
            DistortionInit::Zero => {
                writeln!(f, "distortion: zero (estimated by the bundle adjustment)")?
            }
            DistortionInit::Linear {
                k1,
                k2,
                rounds,
                rms_zero_px,
                rms_px,
            } => writeln!(
                f,
                "distortion: linear k1 = {k1:.5}, k2 = {k2:.5} ({rounds} rounds; line RMS {rms_zero_px:.3} px with zero distortion, {rms_px:.3} px with it)"
            )?,
        }
        for (i, v) in self.views.iter().enumerate() {
            match v {
                ViewInit::Posed { lines, rms_px } => {
                    writeln!(f, "view {i}: {lines} lines, RMS {rms_px:.3} px")?
                }
                ViewInit::Skipped(e) => writeln!(f, "view {i}: skipped: {e}")?,
            }
        }
        Ok(())
    }
}

/// The result of [`init_camera`].
#[derive(Clone, Debug, PartialEq)]
pub struct CameraInit {
    /// `[fx, fy, cx, cy, distortion…]` in the Kalibr order of the requested model (`k1, k2`
    /// from the linear solve or zero, the other distortion coefficients zero).
    pub params: DVector<f64>,
    /// `T_cam_target` per view (`None`: the view could not be posed, see the report).
    pub poses: Vec<Option<SE3>>,
    /// How it was obtained, per view.
    pub report: CameraInitReport,
}

impl CameraInit {
    /// The pinhole part `K` of [`CameraInit::params`].
    pub fn k(&self) -> Matrix3<f64> {
        let p = &self.params;
        Matrix3::new(p[0], 0.0, p[2], 0.0, p[1], p[3], 0.0, 0.0, 1.0)
    }
}

/// RMS distance (px) of the observed points to the pinhole images of their model lines.
pub fn line_rms_px(k: &Matrix3<f64>, obs: &[LineObservation], t_cam_target: &SE3) -> f64 {
    let mut sum = 0.0;
    let mut n = 0usize;
    for o in obs {
        let [a, b] = o.model.map(|x| {
            let p = k * t_cam_target.act(&x);
            p.xy() / p.z
        });
        let l = image_line_through(&a, &b);
        for p in &o.points {
            sum += signed_distance(&l, p).powi(2);
            n += 1;
        }
    }
    if n == 0 { 0.0 } else { (sum / n as f64).sqrt() }
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// How the distortion was initialised.
#[derive(Clone, Debug, PartialEq)]
pub enum DistortionInit {
    /// Zero: the model has no radial coefficients, or the linear solve did not lower the
    /// line RMS (the bundle adjustment estimates the distortion).
    Zero,
    /// `k1, k2` from [`radial_distortion_step`] (lines with three or more points), alternated
    /// `rounds` times with re-estimating `K` and the poses from the undistorted pixels.
    Linear {
        /// The estimated `k1`.
        k1: f64,
        /// The estimated `k2`.
        k2: f64,
        /// Linear solves made.
        rounds: usize,
        /// Line RMS (px) over the posed views with zero distortion.
        rms_zero_px: f64,
        /// Line RMS (px) with the estimated distortion (undistorted pixels).
        rms_px: f64,
    },
}

/// Most rounds of the distortion–`K` alternation in [`init_camera`] (each: one linear
/// distortion step, then `K` and the poses again); the alternation stops earlier once a
/// step changes `k1` by less than [`DISTORTION_STEP_TOLERANCE`].
pub const DISTORTION_ROUNDS: usize = 3;

/// A distortion step changing `k1` by less than this ends the alternation of
/// [`init_camera`].
pub const DISTORTION_STEP_TOLERANCE: f64 = 1e-4;

/// `K` from the views (module docs, step 1).
fn linear_k(
    views: &[Vec<LineObservation>],
    planar: bool,
    resolution: [u32; 2],
) -> Result<(Matrix3<f64>, IntrinsicsMethod), LineInitError> {
    let mut first_error = None;
    let (k, method) = if planar {
        let mut hs = Vec::new();
        let mut homography_views = Vec::new();
        for v in views {
            match homography_from_lines(v) {
                Ok(h) => {
                    hs.push(h);
                    homography_views.push(v);
                }
                Err(e) => {
                    first_error.get_or_insert(e);
                }
            }
        }
        if hs.is_empty() {
            return Err(no_views(first_error, MIN_LINES_PLANAR));
        }
        match intrinsics_from_homographies(&hs, resolution) {
            Ok(est) => (
                est.k,
                IntrinsicsMethod::Iac {
                    model: est.model,
                    views: est.views,
                },
            ),
            // One view whose conic is indefinite or undetermined: the best focal length of
            // the line fit.
            Err(e @ (LineInitError::NoIntrinsics(_) | LineInitError::Degenerate { .. }))
                if hs.len() == 1 =>
            {
                let iac = match e {
                    LineInitError::NoIntrinsics(why) => why,
                    other => other.to_string(),
                };
                let sweep = focal_from_line_sweep(homography_views[0], resolution).map_err(
                    |e| match e {
                        LineInitError::NoIntrinsics(sweep) => {
                            LineInitError::NoIntrinsics(format!("{iac}; {sweep}"))
                        }
                        other => other,
                    },
                )?;
                (
                    sweep.k,
                    IntrinsicsMethod::FocalSweep {
                        rms_px: sweep.rms_px,
                    },
                )
            }
            Err(e) => return Err(e),
        }
    } else {
        let mut ks: Vec<Matrix3<f64>> = Vec::new();
        for v in views {
            match projection_from_lines(v) {
                Ok(p) => ks.push(p.k),
                Err(e) => {
                    first_error.get_or_insert(e);
                }
            }
        }
        if ks.is_empty() {
            return Err(no_views(first_error, MIN_LINES_NON_PLANAR));
        }
        let pick = |r: usize, c: usize| median(ks.iter().map(|k| k[(r, c)]).collect());
        let k = Matrix3::new(
            pick(0, 0),
            0.0,
            pick(0, 2),
            0.0,
            pick(1, 1),
            pick(1, 2),
            0.0,
            0.0,
            1.0,
        );
        let max_abs_skew = ks.iter().map(|k| k[(0, 1)].abs()).fold(0.0, f64::max);
        (
            k,
            IntrinsicsMethod::DltMedian {
                views: ks.len(),
                max_abs_skew,
            },
        )
    };
    if !(k[(0, 0)] > 0.0 && k[(1, 1)] > 0.0 && k.iter().all(|x| x.is_finite())) {
        return Err(LineInitError::NoIntrinsics(format!(
            "estimated focal lengths fx = {}, fy = {} are not positive and finite",
            k[(0, 0)],
            k[(1, 1)]
        )));
    }
    Ok((k, method))
}

/// Every view's pose with `K` fixed, and its report (module docs, step 3).
fn pose_views(
    k: &Matrix3<f64>,
    views: &[Vec<LineObservation>],
    planar: bool,
) -> (Vec<Option<SE3>>, Vec<ViewInit>) {
    views
        .iter()
        .map(|v| match pose_from_lines(k, v, planar) {
            Ok(t) => (
                Some(t),
                ViewInit::Posed {
                    lines: v.len(),
                    rms_px: line_rms_px(k, v, &t),
                },
            ),
            Err(e) => (None, ViewInit::Skipped(e)),
        })
        .unzip()
}

/// RMS over the posed views of [`line_rms_px`] (weighted by points); `None` without a posed
/// view with points.
fn posed_rms_px(
    k: &Matrix3<f64>,
    views: &[Vec<LineObservation>],
    poses: &[Option<SE3>],
) -> Option<f64> {
    let (mut sum, mut n) = (0.0, 0usize);
    for (v, t) in views.iter().zip(poses) {
        let Some(t) = t else { continue };
        let m: usize = v.iter().map(|o| o.points.len()).sum();
        sum += line_rms_px(k, v, t).powi(2) * m as f64;
        n += m;
    }
    (n > 0).then(|| (sum / n as f64).sqrt())
}

fn set_k(params: &mut DVector<f64>, k: &Matrix3<f64>) {
    params[0] = k[(0, 0)];
    params[1] = k[(1, 1)];
    params[2] = k[(0, 2)];
    params[3] = k[(1, 2)];
}

/// Intrinsics and every view's target pose from matched lines (see the module docs).
/// `views[i]` are the line correspondences of view `i`; `planar` says whether every model
/// line lies in the target's `z = 0` plane; `resolution = [width, height]`.
///
/// Errors when no view gives intrinsics: the error of the first view that failed (e.g.
/// [`LineInitError::TooFewLines`] with how many lines it had), the IAC's error, or, for a
/// single planar view, the IAC's and the focal sweep's reasons together.
pub fn init_camera(
    views: &[Vec<LineObservation>],
    planar: bool,
    resolution: [u32; 2],
    kind: CameraModelKind,
) -> Result<CameraInit, LineInitError> {
    let (k, method) = linear_k(views, planar, resolution)?;
    let (poses, reports) = pose_views(&k, views, planar);
    let mut params = DVector::zeros(kind.num_params());
    set_k(&mut params, &k);
    let zero = CameraInit {
        params: params.clone(),
        poses,
        report: CameraInitReport {
            method,
            distortion: DistortionInit::Zero,
            views: reports,
        },
    };
    if !has_radial_distortion(kind) {
        return Ok(zero);
    }
    let Some(rms_zero_px) = posed_rms_px(&k, views, &zero.poses) else {
        return Ok(zero);
    };
    // Alternate: k1, k2 from the current K and poses; K and poses from the undistorted pixels.
    let mut current = zero.clone();
    let mut rounds = 0;
    let mut rms_px = rms_zero_px;
    for _ in 0..DISTORTION_ROUNDS {
        let Ok(Some(delta)) = radial_distortion_step(&params, kind, views) else {
            break;
        };
        let mut next = params.clone();
        next[K1_INDEX] += delta[0];
        next[K1_INDEX + 1] += delta[1];
        let Ok(undistorted) = undistort_views(&next, kind, views) else {
            break;
        };
        let Ok((k, method)) = linear_k(&undistorted, planar, resolution) else {
            break;
        };
        let (poses, reports) = pose_views(&k, &undistorted, planar);
        set_k(&mut next, &k);
        // The RMS of this round's undistorted pixels under this round's K and poses.
        let Some(rms) = posed_rms_px(&k, &undistorted, &poses) else {
            break;
        };
        rounds += 1;
        params = next;
        rms_px = rms;
        current = CameraInit {
            params: params.clone(),
            poses,
            report: CameraInitReport {
                method,
                distortion: DistortionInit::Zero,
                views: reports,
            },
        };
        if delta[0].abs() < DISTORTION_STEP_TOLERANCE {
            break;
        }
    }
    if rounds == 0 || rms_px.partial_cmp(&rms_zero_px) != Some(std::cmp::Ordering::Less) {
        return Ok(zero);
    }
    current.report.distortion = DistortionInit::Linear {
        k1: params[K1_INDEX],
        k2: params[K1_INDEX + 1],
        rounds,
        rms_zero_px,
        rms_px,
    };
    Ok(current)
}

fn no_views(first_error: Option<LineInitError>, needed: usize) -> LineInitError {
    first_error.unwrap_or(LineInitError::TooFewLines { found: 0, needed })
}
