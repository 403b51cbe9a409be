//! The focal length of a single planar view when the image of the absolute conic has no
//! positive-definite solution: a one-dimensional search of the line reprojection error.
//!
//! One view's homography gives two linear equations on the image of the absolute conic
//! ([`super::iac`]). When noise outweighs the view's perspective (a weakly tilted target, a
//! few pixels of noise) both of its one-view models — principal point at the image centre,
//! then square pixels too — can come out indefinite, which says "the focal length is
//! larger than infinity" and gives no `K` at all. The data still hold a best focal length:
//! the one under which the posed model lines fit the observed points best. Under the same
//! assumptions (square pixels, principal point at the image centre) this module finds it by
//! sweeping `f` over [`SWEEP_CANDIDATES`] log-spaced values spanning a horizontal field of
//! view of [`SWEEP_FOV_DEG`], posing the view at each (the view's one line homography taken
//! apart with that `K`, then [`refine_pose`]) and keeping the smallest line RMS, then
//! narrowing the bracket around it by golden-section search.
//!
//! When the fit does not worsen by 3σ (χ² rising by 9, the noise estimated from the best
//! fit) towards both ends of the sweep, the view does not bound `f`: that is an error, not a
//! guess. The test is approximate: each pose is refined on the distances of the projected
//! model endpoints to the observed line, and scored on the distances of the observed points
//! to the projected model line (the bundle adjustment's residual); with two points per line
//! the two differ by the lines' fit, not in kind. Focal lengths at which the view cannot be
//! posed are left out, and the test uses the widest and narrowest that can. An interior minimum is a starting point for the bundle adjustment, whose
//! covariance and weak-intrinsics check say how well the view determines `f`.

use nalgebra::Matrix3;

use super::camera_init::line_rms_px;
use super::line_homography::{homography_from_lines, pose_from_homography};
use super::pose_from_lines::refine_pose;
use super::{LineInitError, LineObservation};

/// Log-spaced focal lengths tried by [`focal_from_line_sweep`].
pub const SWEEP_CANDIDATES: usize = 64;

/// The horizontal fields of view (deg) the sweep's focal lengths span, widest first.
pub const SWEEP_FOV_DEG: [f64; 2] = [170.0, 2.0];

/// The rise of χ² (the squared residuals over the noise variance) from the best focal
/// length to each end of the sweep that counts as bounding it: 3σ.
const BOUND_CHI2: f64 = 9.0;

/// Floor of the noise estimate (px), so that noise-free data is not "bounded" by rounding.
const MIN_NOISE_PX: f64 = 1e-6;

/// Golden-section steps narrowing the bracket around the best candidate (each shrinks it by
/// 0.618; 30 steps take the bracket's ratio of focal lengths from 1.23 to 1 + 1.1e-7).
const GOLDEN_STEPS: usize = 30;

/// The focal length found by [`focal_from_line_sweep`].
#[derive(Clone, Debug, PartialEq)]
pub struct FocalSweep {
    /// `K` with square pixels and the principal point at the image centre.
    pub k: Matrix3<f64>,
    /// The line RMS (px) of the view posed with `k`.
    pub rms_px: f64,
    /// Poses evaluated.
    pub evaluations: usize,
}

/// `K` (square pixels, principal point at the image centre `((w − 1)/2, (h − 1)/2)`) of one
/// planar view minimising the RMS distance of its observed points to its posed model lines
/// (see the module docs). `resolution = [width, height]` (px).
///
/// Errors when the view has no line homography, when no candidate can be posed, or when the
/// fit does not worsen by 3σ towards both ends of the posable sweep (the view does not bound
/// the focal length).
pub fn focal_from_line_sweep(
    obs: &[LineObservation],
    resolution: [u32; 2],
) -> Result<FocalSweep, LineInitError> {
    let [width, height] = resolution.map(f64::from);
    let (cx, cy) = ((width - 1.0) / 2.0, (height - 1.0) / 2.0);
    let k_of = |f: f64| Matrix3::new(f, 0.0, cx, 0.0, f, cy, 0.0, 0.0, 1.0);
    let h = homography_from_lines(obs)?;
    let mut evaluations = 0usize;
    let mut rms_at = |log_f: f64| -> f64 {
        evaluations += 1;
        let k = k_of(log_f.exp());
        pose_from_homography(&k, &h)
            .map(|start| line_rms_px(&k, obs, &refine_pose(&k, obs, &start)))
            .ok()
            .filter(|r| r.is_finite())
            .unwrap_or(f64::INFINITY)
    };
    let focal = |fov_deg: f64| (width / 2.0) / (fov_deg.to_radians() / 2.0).tan();
    let [lo, hi] = SWEEP_FOV_DEG.map(|fov| focal(fov).ln());
    let step = (hi - lo) / (SWEEP_CANDIDATES - 1) as f64;
    let grid: Vec<f64> = (0..SWEEP_CANDIDATES)
        .map(|i| rms_at(lo + step * i as f64))
        .collect();
    let sweep = format!("{:.0}-{:.0} px", lo.exp(), hi.exp());
    let posed: Vec<usize> = (0..grid.len()).filter(|&i| grid[i].is_finite()).collect();
    let (Some(&first), Some(&last)) = (posed.first(), posed.last()) else {
        return Err(LineInitError::NoIntrinsics(format!(
            "one planar view: no focal length of a sweep over {sweep} poses the view"
        )));
    };
    let (best, best_rms) = posed
        .iter()
        .map(|&i| (i, grid[i]))
        .min_by(|a, b| a.1.total_cmp(&b.1))
        .expect("posed is not empty");
    // Bounded: the fit at the widest and the narrowest posable focal length is worse than
    // the best by at least `BOUND_CHI2`, with the noise estimated from the best fit.
    let points: usize = obs.iter().map(|o| o.points.len()).sum();
    let dof = points.saturating_sub(7).max(1) as f64;
    let noise_var = (points as f64 * best_rms * best_rms / dof).max(MIN_NOISE_PX * MIN_NOISE_PX);
    let rise = |rms: f64| points as f64 * (rms * rms - best_rms * best_rms) / noise_var;
    if !(rise(grid[first]) >= BOUND_CHI2 && rise(grid[last]) >= BOUND_CHI2) {
        return Err(LineInitError::NoIntrinsics(format!(
            "one planar view: the line RMS over a focal sweep of {sweep} (best {best_rms:.3} px at f = {:.0} px) does not rise by 3σ towards both ends: too little perspective to bound the focal length",
            (lo + step * best as f64).exp(),
        )));
    }
    // Golden-section search on [best − 1, best + 1] (log f). The rise at `first` and `last`
    // is positive, so `first < best < last`: both neighbours exist.
    let ratio = (5f64.sqrt() - 1.0) / 2.0;
    let (mut a, mut b) = (lo + step * (best - 1) as f64, lo + step * (best + 1) as f64);
    let mut x1 = b - ratio * (b - a);
    let mut x2 = a + ratio * (b - a);
    let (mut r1, mut r2) = (rms_at(x1), rms_at(x2));
    for _ in 0..GOLDEN_STEPS {
        if r1 <= r2 {
            b = x2;
            x2 = x1;
            r2 = r1;
            x1 = b - ratio * (b - a);
            r1 = rms_at(x1);
        } else {
            a = x1;
            x1 = x2;
            r1 = r2;
            x2 = a + ratio * (b - a);
            r2 = rms_at(x2);
        }
    }
    let (log_f, rms_px) = [(x1, r1), (x2, r2), (lo + step * best as f64, best_rms)]
        .into_iter()
        .min_by(|p, q| p.1.total_cmp(&q.1))
        .expect("three candidates");
    Ok(FocalSweep {
        k: k_of(log_f.exp()),
        rms_px,
        evaluations,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::{SE3, SO3};
    use crate::rng::SplitMix64;
    use crate::testing::line_scene::{FOCAL_PX, RESOLUTION, k_true, random_view_at};
    use nalgebra::Vector3;

    /// The sweep of one view of 25 lines on a target 2 m away, tilted by `tilt_deg`, under
    /// `sigma_px` of noise.
    fn sweep(seed: u64, tilt_deg: f64, sigma_px: f64) -> Result<FocalSweep, LineInitError> {
        let tilted = SE3::from_parts(
            SO3::exp(&(Vector3::new(0.6, 0.8, 0.0) * tilt_deg.to_radians())),
            Vector3::new(0.0, 0.0, 2.0),
        );
        let mut rng = SplitMix64(seed);
        let scene = random_view_at(&mut rng, &k_true(), true, 25, &tilted);
        focal_from_line_sweep(&scene.observe(sigma_px, &mut rng), RESOLUTION)
    }

    #[test]
    fn the_sweep_finds_the_true_focal_length_of_a_noise_free_tilted_view() {
        let sweep = sweep(41, 30.0, 0.0).unwrap();
        let f = sweep.k[(0, 0)];
        assert!((f - FOCAL_PX).abs() < 1e-3 * FOCAL_PX, "f = {f}");
        assert_eq!(sweep.k[(1, 1)], f);
        assert_eq!((sweep.k[(0, 2)], sweep.k[(1, 2)]), (639.5, 359.5));
        assert!(sweep.rms_px < 1e-3, "rms {}", sweep.rms_px);
        assert_eq!(sweep.evaluations, SWEEP_CANDIDATES + 2 + GOLDEN_STEPS);
    }

    #[test]
    fn a_noisy_weakly_tilted_view_gets_a_focal_length_near_the_truth() {
        // 20° of tilt under 2 px of noise: the sweep brackets f within 20 %.
        let sweep = sweep(42, 20.0, 2.0).unwrap();
        let f = sweep.k[(0, 0)];
        assert!((f - FOCAL_PX).abs() < 0.2 * FOCAL_PX, "f = {f}");
        assert!(sweep.rms_px < 2.5, "rms {}", sweep.rms_px);
    }

    #[test]
    fn a_fronto_parallel_view_does_not_bound_the_focal_length() {
        let msg = sweep(43, 0.0, 0.0).unwrap_err().to_string();
        assert!(
            msg.contains("does not rise by 3σ") && msg.contains("too little perspective"),
            "{msg}"
        );
    }
}
