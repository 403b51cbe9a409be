//! The coarse objective of the mutual-information refinement of `T_cam_lidar` on laser-spot
//! event maps: MI between the lidar points *rendered* into the camera at a pose and the
//! camera's map, both blurred by the same Gaussian, over the cells of a grid.
//!
//! # Why
//! An event camera that sees a lidar's laser spots records an image of the lidar's own points
//! (see [`rendered_ncc`](super::rendered_ncc) for the rendering `K` and why both sides must be
//! blurred alike). Correlation assumes a linear relation between the two sides; the simulated
//! event counts are far from it — a spot fires a pixel only above a contrast threshold and
//! saturates a little above it (`examples/mi_level_probe`, `MI_STATS=1`: intensity deciles
//! 0.02–0.12 map to 0.00–0.06, 0.27–0.84 to 0.56–0.81), and where two spots share a pixel
//! the count map clamps — and correlation's maximum then sat 2–5° and 0.2–0.4 m from the
//! truth on the protocol's captures. MI of the blurred pair only asks that one side predicts
//! the other, whatever the function:
//!
//! ```text
//! L(T) = K Σᵢ wᵢ δ(x − π(T pᵢ)),   E = K M,
//! MI(T) = MI over the cells x of ( ⌊E(x)/E₉₉ · B⌋ , Parzen β₃ of L(x)/s )
//! ```
//!
//! with `E₉₉` the 99th percentile of the blurred maps and `s` the 99th percentile of `L` at
//! the pose the level starts from (fixed for the level, so the objective is one function of
//! the pose). The event side is binned exactly and the rendered side Parzen-smoothed, as in
//! [`MutualInformation`] (roles swapped: there the lidar side is fixed), so value, gradient
//! and PSD Hessian come from the same histogram code; `∂L(x)/∂ξ = K Dₖ` from
//! [`rendered_ncc`](super::rendered_ncc)'s renderer.
//!
//! Cost: one pass over the points and seven blurs of a grid per scene for an evaluation with
//! derivatives (one blur without); the cells of a level of blur `σ` are `σ/2` px wide, so
//! coarse levels are cheap. Scenes are evaluated in parallel and summed in scene order
//! (deterministic for any number of threads).

use nalgebra::Vector6;
use rayon::prelude::*;

use super::mutual_information::{
    MIN_POINTS, MiError, MiEvaluation, MutualInformation, bspline3, mi_of_histogram,
    to_right_perturbation_psd,
};
use super::rendered_ncc::{cell_and_sigma, gaussian_kernel, grid_size, prepared_map, render};
use crate::geometry::SE3;
use crate::geometry::camera::{Camera, CameraModel};

/// Histogram bins per dimension of [`RenderedMi`] (fewer cells than points: fewer bins).
pub const DEFAULT_RENDERED_BINS: usize = 16;

#[derive(Clone, Debug)]
struct GridScene {
    points: Vec<nalgebra::Vector3<f64>>,
    weights: Vec<f64>,
    gw: usize,
    gh: usize,
    /// The exact bin of `E` per cell.
    event_bin: Vec<u16>,
}

/// MI of the rendered lidar points and the map at one blur (see the module documentation).
#[derive(Clone, Debug)]
pub struct RenderedMi {
    camera: Camera,
    scenes: Vec<GridScene>,
    cell: usize,
    kernel: Vec<f64>,
    bins: usize,
    /// `s`: the rendered value that maps to the top bin.
    scale: f64,
}

/// One scene's histogram.
struct Partial {
    hist: Vec<f64>,
    dhist: Vec<Vector6<f64>>,
    inside: usize,
    cells: usize,
}

/// The 99th percentile of the positive values, or `None` without any.
fn p99_positive(values: impl Iterator<Item = f64>) -> Option<f64> {
    let mut v: Vec<f64> = values.filter(|x| *x > 0.0 && x.is_finite()).collect();
    if v.is_empty() {
        return None;
    }
    let k = ((v.len() - 1) as f64 * 0.99).round() as usize;
    Some(*v.select_nth_unstable_by(k, f64::total_cmp).1)
}

impl RenderedMi {
    /// The objective over the scenes of `objective` at a blur of `blur_px` pixels (cells of
    /// `max(1, ⌊blur_px / 2⌋)` px), keeping every `stride`-th point, with the rendered side's
    /// scale taken at the pose `at` (where the level starts). Fails when every map is blank,
    /// or when too few points land in the image at `at`.
    pub fn new(
        objective: &MutualInformation,
        blur_px: f64,
        stride: usize,
        at: &SE3,
    ) -> Result<RenderedMi, MiError> {
        let (cell, sigma) = cell_and_sigma(blur_px);
        let kernel = gaussian_kernel(sigma);
        let stride = stride.max(1);
        let bins = DEFAULT_RENDERED_BINS;
        let prepared: Vec<(GridScene, Vec<f64>)> = objective
            .scenes
            .par_iter()
            .map(|s| {
                let (gw, gh) = grid_size(s.map.width, s.map.height, cell);
                let e = prepared_map(&s.map, cell, gw, gh, &kernel);
                (
                    GridScene {
                        points: s.points.iter().step_by(stride).copied().collect(),
                        weights: s.intensities.iter().step_by(stride).copied().collect(),
                        gw,
                        gh,
                        event_bin: Vec::new(),
                    },
                    e,
                )
            })
            .collect();
        let top = p99_positive(prepared.iter().flat_map(|(_, e)| e.iter().copied()))
            .ok_or(MiError::BlankMaps)?;
        let scenes: Vec<GridScene> = prepared
            .into_iter()
            .map(|(mut g, e)| {
                g.event_bin = e
                    .iter()
                    .map(|v| {
                        ((v / top).clamp(0.0, 1.0) * bins as f64).min(bins as f64 - 1.0) as u16
                    })
                    .collect();
                g
            })
            .collect();
        let mut level = RenderedMi {
            camera: objective.camera,
            scenes,
            cell,
            kernel,
            bins,
            scale: 1.0,
        };
        let (r, t) = (at.rotation().matrix(), *at.translation());
        let rendered: Vec<Vec<f64>> = level
            .scenes
            .par_iter()
            .map(|s| level.render_values(s, &r, &t))
            .collect();
        let inside: usize = level
            .scenes
            .iter()
            .zip(&rendered)
            .map(|(_, v)| v.len())
            .sum();
        level.scale = p99_positive(rendered.iter().flat_map(|v| v.iter().copied()))
            .filter(|_| inside > 0)
            .ok_or(MiError::TooFewPoints { used: 0 })?;
        Ok(level)
    }

    /// Cell size of the grid, pixels.
    pub fn cell_px(&self) -> usize {
        self.cell
    }

    /// The rendered image of one scene at `(r, t)` (empty for an empty grid).
    fn render_values(
        &self,
        s: &GridScene,
        r: &nalgebra::Matrix3<f64>,
        t: &nalgebra::Vector3<f64>,
    ) -> Vec<f64> {
        let grid = (s.gw, s.gh);
        let out = match &self.camera {
            Camera::PinholeRadtan(c) => render::<_, false>(
                c,
                &s.points,
                &s.weights,
                grid,
                self.cell,
                &self.kernel,
                r,
                t,
            ),
            Camera::PinholeEqui(c) => render::<_, false>(
                c,
                &s.points,
                &s.weights,
                grid,
                self.cell,
                &self.kernel,
                r,
                t,
            ),
            Camera::PinholeNone(c) => render::<_, false>(
                c,
                &s.points,
                &s.weights,
                grid,
                self.cell,
                &self.kernel,
                r,
                t,
            ),
        };
        out.map(|o| o.image).unwrap_or_default()
    }

    /// MI at `t_cam_lidar` (nats), with its gradient and Hessian approximation when
    /// `derivatives`; `points_used` counts the cells.
    pub fn evaluate(&self, t_cam_lidar: &SE3, derivatives: bool) -> Result<MiEvaluation, MiError> {
        let r = t_cam_lidar.rotation().matrix();
        let t = *t_cam_lidar.translation();
        let partial: Vec<Partial> = self
            .scenes
            .par_iter()
            .map(|s| match (&self.camera, derivatives) {
                (Camera::PinholeRadtan(c), true) => self.scene::<_, true>(c, s, &r, &t),
                (Camera::PinholeRadtan(c), false) => self.scene::<_, false>(c, s, &r, &t),
                (Camera::PinholeEqui(c), true) => self.scene::<_, true>(c, s, &r, &t),
                (Camera::PinholeEqui(c), false) => self.scene::<_, false>(c, s, &r, &t),
                (Camera::PinholeNone(c), true) => self.scene::<_, true>(c, s, &r, &t),
                (Camera::PinholeNone(c), false) => self.scene::<_, false>(c, s, &r, &t),
            })
            .collect();
        let b = self.bins;
        let kb = b + 4;
        let mut hist = vec![0.0f64; b * kb];
        let mut dhist = if derivatives {
            vec![Vector6::<f64>::zeros(); b * kb]
        } else {
            Vec::new()
        };
        let (mut inside, mut cells) = (0usize, 0usize);
        for p in &partial {
            inside += p.inside;
            cells += p.cells;
            for (h, x) in hist.iter_mut().zip(&p.hist) {
                *h += x;
            }
            for (h, x) in dhist.iter_mut().zip(&p.dhist) {
                *h += x;
            }
        }
        if inside < MIN_POINTS || cells == 0 {
            return Err(MiError::TooFewPoints { used: inside });
        }
        let (mi, mut gradient, mut hessian) =
            mi_of_histogram(&hist, &dhist, cells as f64, b, derivatives);
        if derivatives {
            // the renderer's left perturbation to the graph's right one
            (gradient, hessian) = to_right_perturbation_psd(t_cam_lidar, &gradient, &hessian);
        }
        Ok(MiEvaluation {
            mi,
            gradient,
            hessian,
            points_used: cells,
        })
    }

    /// One scene's joint histogram (and derivative) over its cells.
    fn scene<C: CameraModel, const D: bool>(
        &self,
        camera: &C,
        s: &GridScene,
        r: &nalgebra::Matrix3<f64>,
        t: &nalgebra::Vector3<f64>,
    ) -> Partial {
        let b = self.bins;
        let kb = b + 4;
        let mut hist = vec![0.0f64; b * kb];
        let mut dhist = if D {
            vec![Vector6::<f64>::zeros(); b * kb]
        } else {
            Vec::new()
        };
        let Some(rendered) = render::<C, D>(
            camera,
            &s.points,
            &s.weights,
            (s.gw, s.gh),
            self.cell,
            &self.kernel,
            r,
            t,
        ) else {
            return Partial {
                hist,
                dhist,
                inside: 0,
                cells: 0,
            };
        };
        let scale = (b - 1) as f64;
        for (x, (&l, &a)) in rendered.image.iter().zip(&s.event_bin).enumerate() {
            let v = l / self.scale;
            let (bi, slope) = if v >= 1.0 {
                (2.0 + scale, 0.0)
            } else if v > 0.0 {
                (2.0 + v * scale, scale / self.scale)
            } else {
                (2.0, 0.0)
            };
            let d_l = if D && slope != 0.0 {
                Vector6::from_fn(|k, _| rendered.derivatives[k][x]) * slope
            } else {
                Vector6::zeros()
            };
            // `bi ≥ 2`: truncation is `floor`.
            let k0 = bi as isize - 1;
            let a = a as usize;
            for kk in k0..k0 + 4 {
                if kk < 0 || kk as usize >= kb {
                    continue;
                }
                let (w, dw) = bspline3(kk as f64 - bi);
                let idx = a * kb + kk as usize;
                hist[idx] += w;
                if D {
                    dhist[idx] -= d_l * dw;
                }
            }
        }
        Partial {
            hist,
            dhist,
            inside: rendered.inside,
            cells: rendered.image.len(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graph::factors::rendered_ncc::tests::spot_objective;

    fn truth() -> SE3 {
        SE3::from_xyz_rpy_deg([0.06, -0.1, 0.0], [-90.0, 0.0, -90.0])
    }

    /// A map whose counts are a step function of the intensity (as a contrast threshold
    /// makes them): correlation's linear assumption fails, MI's does not.
    fn thresholded(mut objective: MutualInformation) -> MutualInformation {
        for s in &mut objective.scenes {
            let top = s.map.data.iter().copied().fold(0.0f32, f32::max);
            for v in &mut s.map.data {
                *v = if *v > 0.4 * top { 1.0 } else { 0.0 };
            }
        }
        objective
    }

    #[test]
    fn gradient_matches_central_differences() {
        let objective = thresholded(spot_objective(&truth()));
        let at = truth().compose(&SE3::from_xyz_rpy_deg(
            [0.02, -0.03, 0.01],
            [0.8, -0.6, 0.5],
        ));
        for blur_px in [2.0, 8.0] {
            let level = RenderedMi::new(&objective, blur_px, 1, &at).unwrap();
            let e = level.evaluate(&at, true).unwrap();
            for j in 0..6 {
                let h = 1e-6;
                let mut d = Vector6::zeros();
                d[j] = h;
                let plus = level
                    .evaluate(&at.compose(&SE3::exp(&d)), false)
                    .unwrap()
                    .mi;
                let minus = level
                    .evaluate(&at.compose(&SE3::exp(&-d)), false)
                    .unwrap()
                    .mi;
                let fd = (plus - minus) / (2.0 * h);
                assert!(
                    (fd - e.gradient[j]).abs() < 2e-3 * e.gradient.norm().max(1e-3),
                    "blur {blur_px}, component {j}: analytic {} vs fd {fd}",
                    e.gradient[j]
                );
            }
            let eig = nalgebra::SymmetricEigen::new(e.hessian);
            assert!(eig.eigenvalues.min() >= 0.0 && eig.eigenvalues.max() > 0.0);
        }
    }

    // Not tested, because it does not hold: that each level peaks at the truth. On the
    // thresholded two-wall scene of these tests, with intensity weights, 2 cm along x scored
    // 0.583 against 0.563 at the truth at 8 px (5 cm: 0.586), 0.521 against 0.509 at 4 px
    // (0.4° about y: 0.522), and at 2 px 2 cm along z 0.466 against 0.459 (measured
    // 2026-12-18). Unexplained so far; on the simulated L2E captures with fitted weights the
    // levels also stall 15–25 mm off (see `init::mi_firing`).

    #[test]
    fn deterministic_across_threads() {
        let objective = thresholded(spot_objective(&truth()));
        let at = truth().compose(&SE3::from_xyz_rpy_deg([0.01, 0.0, 0.0], [0.3, 0.0, 0.0]));
        let level = RenderedMi::new(&objective, 4.0, 1, &at).unwrap();
        let a = level.evaluate(&at, true).unwrap();
        let b = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap()
            .install(|| level.evaluate(&at, true).unwrap());
        assert_eq!(a.mi.to_bits(), b.mi.to_bits());
        assert_eq!(a.gradient, b.gradient);
        assert_eq!(a.hessian, b.hessian);
    }
}
