//! Maximising mutual information over `T_cam_lidar` (L2E's refinement): a damped Newton
//! (Levenberg–Marquardt) ascent on SE3 with the PSD Hessian approximation of
//! [`MutualInformation`], coarse to fine over blurred maps to widen the basin of attraction,
//! and optional multi-start around a guess. Bounded: every level has an iteration limit.

use nalgebra::{Matrix6, Vector6};
use rayon::prelude::*;

use crate::geometry::SE3;
use crate::graph::factors::mutual_information::{MiError, MiScene, MutualInformation};
use crate::sources::image_file::GrayImage;

/// Options of [`refine_mi`].
#[derive(Clone, Debug)]
pub struct MiRefineOptions {
    /// Gaussian blur of the maps per level, pixels, coarse to fine. Default `[8, 4, 2, 1]`.
    pub blur_px: Vec<f64>,
    /// Iterations per level at most. Default 50.
    pub max_iterations: usize,
    /// Stop a level when the step is shorter than this (‖ξ‖, mixed m/rad). Default 1e-7.
    pub step_tolerance: f64,
    /// Keep the translation of the start and refine the rotation only (for a single scene,
    /// whose MI constrains the translation weakly). Default `false`.
    pub rotation_only: bool,
    /// Every level but the last scores every `coarse_stride`-th point of each scene (a fixed
    /// stride, so the result is deterministic): blurred maps vary slowly, and a quarter of
    /// the points places their peak as well as all of them. The last level uses every point.
    /// Default 4; 1 uses every point everywhere.
    pub coarse_stride: usize,
    /// Stop a level when an accepted step raises MI by less than this fraction of it.
    /// Default 1e-9.
    pub function_tolerance: f64,
    /// Rescale every blurred map so that its 99.5th percentile is 1 (clamped above). A blur
    /// spreads a sparse map (laser spots in an event-count map) over many pixels and leaves
    /// its values in the lowest one or two of the histogram's bins, where MI sees little but
    /// the spot density; rescaling gives the blurred levels the whole histogram range.
    /// Levels without blur are left as they are. Default `true`.
    pub renormalise_blurred: bool,
}

impl Default for MiRefineOptions {
    fn default() -> Self {
        MiRefineOptions {
            blur_px: vec![8.0, 4.0, 2.0, 1.0],
            max_iterations: 50,
            step_tolerance: 1e-6,
            rotation_only: false,
            coarse_stride: 4,
            function_tolerance: 1e-9,
            renormalise_blurred: true,
        }
    }
}

/// One level of the coarse-to-fine ascent.
#[derive(Clone, Debug)]
pub struct MiLevel {
    /// Blur of this level, pixels.
    pub blur_px: f64,
    /// MI at the start and end of the level, nats.
    pub mi_start: f64,
    /// MI at the end of the level.
    pub mi_end: f64,
    /// Accepted steps.
    pub iterations: usize,
    /// Evaluations of the objective (accepted and rejected steps, and the start).
    pub evaluations: usize,
}

/// The refined pose.
#[derive(Clone, Debug)]
pub struct MiRefineResult {
    /// `T_cam_lidar`.
    pub t_cam_lidar: SE3,
    /// MI at the result on the finest level, nats.
    pub mi: f64,
    /// Per-level record.
    pub levels: Vec<MiLevel>,
    /// The inverse of the Hessian approximation at the result: an (optimistic) covariance
    /// scale of `[ρ; φ]`, or `None` when singular.
    pub curvature_inverse: Option<Matrix6<f64>>,
}

fn blurred(objective: &MutualInformation, sigma: f64) -> MutualInformation {
    level_objective(objective, sigma, 1, false)
}

/// `map` scaled so that its 99.5th percentile is 1, clamped to `[0, 1]` (unchanged when
/// that percentile is 0).
fn renormalised(mut map: GrayImage) -> GrayImage {
    if map.data.is_empty() {
        return map;
    }
    let mut sorted = map.data.clone();
    let k = ((sorted.len() - 1) as f64 * 0.995).round() as usize;
    let top = *sorted.select_nth_unstable_by(k, f32::total_cmp).1;
    if top > 0.0 && top.is_finite() {
        for v in &mut map.data {
            *v = (*v / top).clamp(0.0, 1.0);
        }
    }
    map
}

/// `objective` with its maps blurred by `sigma` px (and, with `renormalise` and `sigma > 0`,
/// rescaled as [`MiRefineOptions::renormalise_blurred`] says) and every `stride`-th point
/// kept, built without copying the points it drops.
pub fn level_objective(
    objective: &MutualInformation,
    sigma: f64,
    stride: usize,
    renormalise: bool,
) -> MutualInformation {
    let stride = stride.max(1);
    let prepare = |map: &GrayImage| {
        let blurred = map.gaussian_blur(sigma);
        if renormalise && sigma > 0.0 {
            renormalised(blurred)
        } else {
            blurred
        }
    };
    MutualInformation {
        camera: objective.camera,
        // One scene per work item (blur and subsampling are per scene): deterministic.
        scenes: objective
            .scenes
            .par_iter()
            .map(|s| MiScene {
                points: s.points.iter().step_by(stride).copied().collect(),
                intensities: s.intensities.iter().step_by(stride).copied().collect(),
                map: prepare(&s.map),
            })
            .collect(),
        bins: objective.bins,
        outside_value: objective.outside_value,
    }
}

/// Ascends MI from `start`, coarse to fine.
pub fn refine_mi(
    objective: &MutualInformation,
    start: &SE3,
    options: &MiRefineOptions,
) -> Result<MiRefineResult, MiError> {
    let mut pose = *start;
    let mut levels = Vec::new();
    let mut last = None;
    let n_levels = options.blur_px.len();
    for (l, &sigma) in options.blur_px.iter().enumerate() {
        let stride = if l + 1 < n_levels {
            options.coarse_stride
        } else {
            1
        };
        let level = level_objective(objective, sigma, stride, options.renormalise_blurred);
        let (p, record, eval) = ascend(&level, pose, options)?;
        pose = p;
        levels.push(MiLevel {
            blur_px: sigma,
            ..record
        });
        last = Some(eval);
    }
    let eval = match last {
        Some(e) => e,
        None => objective.evaluate(&pose, true)?,
    };
    Ok(MiRefineResult {
        t_cam_lidar: pose,
        mi: eval.mi,
        levels,
        curvature_inverse: eval.hessian.try_inverse(),
    })
}

fn ascend(
    objective: &MutualInformation,
    mut pose: SE3,
    options: &MiRefineOptions,
) -> Result<
    (
        SE3,
        MiLevel,
        crate::graph::factors::mutual_information::MiEvaluation,
    ),
    MiError,
> {
    let mut eval = objective.evaluate(&pose, true)?;
    let mut evaluations = 1;
    let mi_start = eval.mi;
    let mut lambda = 1e-3;
    let mut iterations = 0;
    let mut rejections = 0;
    while iterations < options.max_iterations && rejections < 12 {
        let (mut h, mut g) = (eval.hessian, eval.gradient);
        if options.rotation_only {
            // Translation fixed: decouple it and give it no gradient.
            for i in 0..3 {
                g[i] = 0.0;
                for j in 0..6 {
                    h[(i, j)] = 0.0;
                    h[(j, i)] = 0.0;
                }
                h[(i, i)] = 1.0;
            }
        }
        let d = Matrix6::from_diagonal(&h.diagonal().map(|v| v.max(1e-12)));
        let system = h + d * lambda;
        let Some(step) = system.cholesky().map(|c| c.solve(&g)) else {
            lambda *= 4.0;
            rejections += 1;
            continue;
        };
        let candidate = pose.compose(&SE3::exp(&step));
        evaluations += 1;
        match objective.evaluate(&candidate, true) {
            Ok(e) if e.mi > eval.mi => {
                let gain = e.mi - eval.mi;
                pose = candidate;
                eval = e;
                iterations += 1;
                rejections = 0;
                lambda = (lambda / 3.0).max(1e-9);
                if step.norm() < options.step_tolerance
                    || gain <= options.function_tolerance * eval.mi.abs()
                {
                    break;
                }
            }
            _ => {
                // A rejected step shorter than the tolerance: the next ones are shorter still.
                if step.norm() < options.step_tolerance {
                    break;
                }
                lambda *= 4.0;
                rejections += 1;
            }
        }
    }
    let record = MiLevel {
        blur_px: 0.0,
        mi_start,
        mi_end: eval.mi,
        iterations,
        evaluations,
    };
    Ok((pose, record, eval))
}

/// The coarse search stage of [`search_and_refine_mi`].
#[derive(Clone, Debug)]
pub struct MiSearch {
    /// Starts besides the guess, spread evenly (R₆ sequence) within `±rotation_deg` per
    /// rotation axis and `±translation_m` per translation axis (left offsets, camera frame).
    /// Default 24.
    pub starts: usize,
    /// Half-width of the search box in rotation, degrees. Default 5.
    pub rotation_deg: f64,
    /// Half-width of the search box in translation, metres. Default 0.2.
    pub translation_m: f64,
    /// Blur of the search level, pixels. Default 12.
    pub blur_px: f64,
    /// Point stride of the search level. Default 8.
    pub stride: usize,
    /// Ascent iterations per start at most. Default 15.
    pub max_iterations: usize,
}

impl Default for MiSearch {
    fn default() -> Self {
        MiSearch {
            starts: 24,
            rotation_deg: 5.0,
            translation_m: 0.2,
            blur_px: 12.0,
            stride: 8,
            max_iterations: 15,
        }
    }
}

/// A coarse search, then [`refine_mi`]: ascends a heavily blurred, subsampled level from
/// `guess` and from `search.starts` offsets of it, keeps the start whose ascent ends with the
/// highest MI (ties keep the earlier one: deterministic), and refines that pose coarse to
/// fine with `options`. The search widens the basin to the size of its box; the cost is
/// about `starts · max_iterations` evaluations of a level with `1/stride` of the points.
pub fn search_and_refine_mi(
    objective: &MutualInformation,
    guess: &SE3,
    search: &MiSearch,
    options: &MiRefineOptions,
) -> Result<MiRefineResult, MiError> {
    let level = level_objective(
        objective,
        search.blur_px,
        search.stride,
        options.renormalise_blurred,
    );
    let level_options = MiRefineOptions {
        max_iterations: search.max_iterations,
        ..options.clone()
    };
    let mut best: Option<(SE3, f64)> = None;
    let mut last_error = None;
    for n in 0..=search.starts {
        let start = if n == 0 {
            *guess
        } else {
            let u = r6_point(n - 1);
            let mut xi = Vector6::zeros();
            for i in 0..3 {
                xi[i] = (2.0 * u[i] - 1.0) * search.translation_m;
                xi[3 + i] = ((2.0 * u[3 + i] - 1.0) * search.rotation_deg).to_radians();
            }
            SE3::exp(&xi).compose(guess)
        };
        match ascend(&level, start, &level_options) {
            Ok((pose, record, _)) if best.as_ref().is_none_or(|b| record.mi_end > b.1) => {
                best = Some((pose, record.mi_end))
            }
            Ok(_) => {}
            Err(e) => last_error = Some(e),
        }
    }
    let Some((pose, _)) = best else {
        return Err(last_error.unwrap_or(MiError::TooFewPoints { used: 0 }));
    };
    refine_mi(objective, &pose, options)
}

/// Exhaustive search over rotations about the lidar axes (OpenCalib's brute-force search):
/// evaluates MI on the maps blurred by `blur_px` at `guess ⊕ (0, R(roll, pitch, yaw))` for
/// every roll, pitch, yaw in `{−n·step, …, 0, …, n·step}` degrees, `n = ⌊half_range/step⌋`
/// (at most 41 values per axis), and returns the best pose and its MI. The translation is
/// kept. A grid finds the right basin where a gradient ascent from a start several blur
/// widths away cannot; refine the result with [`refine_mi`]. Ties keep the earlier grid
/// point, so the result is deterministic.
pub fn rotation_grid_search(
    objective: &MutualInformation,
    guess: &SE3,
    half_range_deg: f64,
    step_deg: f64,
    blur_px: f64,
) -> Result<(SE3, f64), MiError> {
    let level = blurred(objective, blur_px);
    let n = if step_deg > 0.0 && half_range_deg.is_finite() {
        ((half_range_deg / step_deg).floor().max(0.0) as i64).min(20)
    } else {
        0
    };
    let mut best: Option<(SE3, f64)> = None;
    let mut last_error = None;
    for i in -n..=n {
        for j in -n..=n {
            for k in -n..=n {
                let rpy = [
                    i as f64 * step_deg,
                    j as f64 * step_deg,
                    k as f64 * step_deg,
                ];
                let pose = guess.compose(&SE3::from_xyz_rpy_deg([0.0; 3], rpy));
                match level.evaluate(&pose, false) {
                    Ok(e) if best.as_ref().is_none_or(|b| e.mi > b.1) => best = Some((pose, e.mi)),
                    Ok(_) => {}
                    Err(e) => last_error = Some(e),
                }
            }
        }
    }
    best.ok_or(last_error.unwrap_or(MiError::TooFewPoints { used: 0 }))
}

/// The `n`-th point of the 6-D R₆ low-discrepancy sequence (Roberts, 2018) in `[0, 1)⁶`:
/// deterministic, evenly spread start offsets without a random generator.
pub fn r6_point(n: usize) -> [f64; 6] {
    // g is the real root of x⁷ = x + 1 (the "harmonious number" for d = 6).
    let mut g = 1.2_f64;
    for _ in 0..60 {
        g -= (g.powi(7) - g - 1.0) / (7.0 * g.powi(6) - 1.0);
    }
    let mut out = [0.0; 6];
    for (j, o) in out.iter_mut().enumerate() {
        let alpha = 1.0 / g.powi(j as i32 + 1);
        *o = (0.5 + alpha * (n as f64 + 1.0)).fract();
    }
    out
}

/// Multi-start: refines from `guess` and from `starts` poses spread evenly (R₆ sequence) within
/// `±translation_m` and `±rotation_deg` per axis of it, and returns the result with the
/// highest MI together with every result (for spread statistics).
pub fn multi_start_mi(
    objective: &MutualInformation,
    guess: &SE3,
    starts: usize,
    rotation_deg: f64,
    translation_m: f64,
    options: &MiRefineOptions,
) -> Result<(MiRefineResult, Vec<MiRefineResult>), MiError> {
    let mut poses = vec![*guess];
    for n in 0..starts {
        let u = r6_point(n);
        let mut xi = Vector6::zeros();
        for i in 0..3 {
            xi[i] = (2.0 * u[i] - 1.0) * translation_m;
            xi[3 + i] = ((2.0 * u[3 + i] - 1.0) * rotation_deg).to_radians();
        }
        poses.push(guess.compose(&SE3::exp(&xi)));
    }
    let mut results = Vec::new();
    let mut last_error = None;
    for p in &poses {
        match refine_mi(objective, p, options) {
            Ok(r) => results.push(r),
            Err(e) => last_error = Some(e),
        }
    }
    let Some(best) = results.iter().max_by(|a, b| a.mi.total_cmp(&b.mi)).cloned() else {
        // Every start failed: report why (there is at least the guess itself).
        return Err(last_error.unwrap_or(MiError::TooFewPoints { used: 0 }));
    };
    Ok((best, results))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn r6_points_fill_the_cube() {
        let pts: Vec<[f64; 6]> = (0..64).map(r6_point).collect();
        for j in 0..6 {
            let mean = pts.iter().map(|p| p[j]).sum::<f64>() / 64.0;
            assert!((mean - 0.5).abs() < 0.05, "axis {j} mean {mean}");
            assert!(pts.iter().all(|p| (0.0..1.0).contains(&p[j])));
        }
    }

    /// The grid lands on the grid point nearest the truth, 2° off on every axis.
    #[test]
    fn rotation_grid_finds_the_basin() {
        let truth = SE3::from_xyz_rpy_deg([0.1, -0.05, 0.02], [-90.0, 0.0, -90.0]);
        let mi = crate::graph::factors::mutual_information::tests::synthetic_objective(9, &truth);
        let start = truth.compose(&SE3::from_xyz_rpy_deg([0.0; 3], [2.0, -2.0, 2.0]));
        let (pose, best) = rotation_grid_search(&mi, &start, 3.0, 1.0, 1.0).unwrap();
        let err = truth
            .rotation()
            .inverse()
            .compose(pose.rotation())
            .angle()
            .to_degrees();
        assert!(err < 0.5, "grid result {err}° from the truth");
        assert_eq!(pose.translation(), start.translation());
        assert!(best > mi.evaluate(&start, false).unwrap().mi);
    }

    /// The search stage finds the basin from 5.2° off (twice the start of
    /// `ascent_recovers_a_synthetic_rotation`), and the same call gives the same pose.
    #[test]
    fn search_then_refine_recovers_a_far_rotation() {
        let truth = SE3::from_xyz_rpy_deg([0.1, -0.05, 0.02], [-90.0, 0.0, -90.0]);
        let mi = crate::graph::factors::mutual_information::tests::synthetic_objective(9, &truth);
        let start = truth.compose(&SE3::from_xyz_rpy_deg([0.0; 3], [3.0, -3.0, 3.0]));
        let search = MiSearch {
            starts: 24,
            rotation_deg: 4.0,
            translation_m: 0.0,
            blur_px: 4.0,
            stride: 1,
            max_iterations: 15,
        };
        let options = MiRefineOptions {
            blur_px: vec![4.0, 1.0],
            rotation_only: true,
            ..MiRefineOptions::default()
        };
        let result = search_and_refine_mi(&mi, &start, &search, &options).unwrap();
        let err = |t: &SE3| {
            truth
                .rotation()
                .inverse()
                .compose(t.rotation())
                .angle()
                .to_degrees()
        };
        assert!(
            err(&result.t_cam_lidar) < 0.2 * err(&start),
            "rotation error {}° from {}°",
            err(&result.t_cam_lidar),
            err(&start)
        );
        let again = search_and_refine_mi(&mi, &start, &search, &options).unwrap();
        assert_eq!(again.t_cam_lidar.log(), result.t_cam_lidar.log());
    }

    /// On a synthetic textured plane (where a rotation and a translation parallel to the
    /// plane look alike, so the translation is held), the ascent from 2.7° off returns to the
    /// truth.
    #[test]
    fn ascent_recovers_a_synthetic_rotation() {
        let truth = SE3::from_xyz_rpy_deg([0.1, -0.05, 0.02], [-90.0, 0.0, -90.0]);
        let mi = crate::graph::factors::mutual_information::tests::synthetic_objective(9, &truth);
        let start = truth.compose(&SE3::from_xyz_rpy_deg([0.0; 3], [2.0, -1.5, 1.0]));
        let options = MiRefineOptions {
            blur_px: vec![4.0, 1.0],
            rotation_only: true,
            ..MiRefineOptions::default()
        };
        let result = refine_mi(&mi, &start, &options).unwrap();
        let rot = truth
            .rotation()
            .inverse()
            .compose(result.t_cam_lidar.rotation())
            .angle()
            .to_degrees();
        let start_rot = truth
            .rotation()
            .inverse()
            .compose(start.rotation())
            .angle()
            .to_degrees();
        assert!(result.mi > mi.evaluate(&start, false).unwrap().mi);
        assert!(
            rot < 0.2 * start_rot,
            "rotation error {rot}° from {start_rot}°"
        );
    }
}
