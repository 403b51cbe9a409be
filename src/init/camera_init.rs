//! One camera's intrinsics and every view's target pose from matched lines, with no initial
//! guess: the entry point of the line-based initialisation.
//!
//! 1. **K.** Planar targets: a line homography per view ([`homography_from_lines`]), then
//!    the image of the absolute conic over all usable views ([`intrinsics_from_homographies`]:
//!    zero skew; with a single view the principal point is assumed at the image centre).
//!    Non-planar targets: the 3×4 DLT of every view with ≥ 6 lines ([`projection_from_lines`]),
//!    each `K` taken apart, and the per-coordinate median of `fx, fy, cx, cy` over the views
//!    (robust to one bad view). The skew of the DLT's `K` is dropped (the models have none).
//! 2. **Distortion** starts at zero (LECalib's default); the bundle adjustment
//!    ([`super::refine_camera()`]) estimates it.
//! 3. **Poses.** Every view's `T_cam_target` with `K` fixed ([`pose_from_lines`]); a view that
//!    cannot be posed gets `None` and its reason in the report.
//!
//! Pixels follow OpenCV (the centre of the top-left pixel is (0, 0)).

use std::fmt;

use nalgebra::{DVector, Matrix3};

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
            IntrinsicsMethod::DltMedian {
                views,
                max_abs_skew,
            } => writeln!(
                f,
                "intrinsics: median of {views} per-view 3x4 DLTs (largest dropped skew {max_abs_skew:.2} px)"
            )?,
        }
        writeln!(f, "distortion: zero (estimated by the bundle adjustment)")?;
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
    /// `[fx, fy, cx, cy, distortion…]` in the Kalibr order of the requested model (distortion
    /// zero).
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

/// Intrinsics and every view's target pose from matched lines (see the module docs).
/// `views[i]` are the line correspondences of view `i`; `planar` says whether every model
/// line lies in the target's `z = 0` plane; `resolution = [width, height]`.
///
/// Errors when no view gives intrinsics: the error of the first view that failed (e.g.
/// [`LineInitError::TooFewLines`] with how many lines it had), or the IAC's error.
pub fn init_camera(
    views: &[Vec<LineObservation>],
    planar: bool,
    resolution: [u32; 2],
    kind: CameraModelKind,
) -> Result<CameraInit, LineInitError> {
    let mut first_error = None;
    let k = if planar {
        let mut hs = Vec::new();
        for v in views {
            match homography_from_lines(v) {
                Ok(h) => hs.push(h),
                Err(e) => {
                    first_error.get_or_insert(e);
                }
            }
        }
        if hs.is_empty() {
            return Err(no_views(first_error, MIN_LINES_PLANAR));
        }
        let est = intrinsics_from_homographies(&hs, resolution)?;
        (
            est.k,
            IntrinsicsMethod::Iac {
                model: est.model,
                views: est.views,
            },
        )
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
    let (k, method) = k;
    if !(k[(0, 0)] > 0.0 && k[(1, 1)] > 0.0 && k.iter().all(|x| x.is_finite())) {
        return Err(LineInitError::NoIntrinsics(format!(
            "estimated focal lengths fx = {}, fy = {} are not positive and finite",
            k[(0, 0)],
            k[(1, 1)]
        )));
    }
    let mut poses = Vec::with_capacity(views.len());
    let mut reports = Vec::with_capacity(views.len());
    for v in views {
        match pose_from_lines(&k, v, planar) {
            Ok(t) => {
                reports.push(ViewInit::Posed {
                    lines: v.len(),
                    rms_px: line_rms_px(&k, v, &t),
                });
                poses.push(Some(t));
            }
            Err(e) => {
                reports.push(ViewInit::Skipped(e));
                poses.push(None);
            }
        }
    }
    let mut params = DVector::zeros(kind.num_params());
    params[0] = k[(0, 0)];
    params[1] = k[(1, 1)];
    params[2] = k[(0, 2)];
    params[3] = k[(1, 2)];
    Ok(CameraInit {
        params,
        poses,
        report: CameraInitReport {
            method,
            views: reports,
        },
    })
}

fn no_views(first_error: Option<LineInitError>, needed: usize) -> LineInitError {
    first_error.unwrap_or(LineInitError::TooFewLines { found: 0, needed })
}
