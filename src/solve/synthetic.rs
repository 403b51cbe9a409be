//! A synthetic problem with the structure of bundle adjustment, for tests, benchmarks and
//! examples of the solver: a 1-D pinhole sensor with intrinsics `[f, c, k1]` (the
//! calibration variable) observes 2-D points (each a variable the Schur complement can
//! eliminate) from known poses. Every variable is a vector, so it exercises the solver
//! independently of the geometry room. Not a calibration feature.

use nalgebra::{DMatrix, DVector, Matrix2};

use crate::graph::{Factor, FactorError, Key, Loss, NoiseModel, Problem, Values};
use crate::testing::rng::SplitMix64;

/// `u = f (m + k1 m³) + c`, `m = x_c / y_c`, `[x_c, y_c] = R(θ) p + t`; residual `u − ū` (px).
#[derive(Clone)]
pub struct PinholeObservation {
    keys: [Key; 2],
    rotation: Matrix2<f64>,
    translation: [f64; 2],
    measured: f64,
}

/// The predicted measurement, or `None` behind the sensor.
pub fn project(
    k: &DVector<f64>,
    rot: &Matrix2<f64>,
    t: &[f64; 2],
    p: &DVector<f64>,
) -> Option<f64> {
    let xc = rot[(0, 0)] * p[0] + rot[(0, 1)] * p[1] + t[0];
    let yc = rot[(1, 0)] * p[0] + rot[(1, 1)] * p[1] + t[1];
    (yc > 1e-6).then(|| {
        let m = xc / yc;
        k[0] * (m + k[2] * m * m * m) + k[1]
    })
}

impl Factor for PinholeObservation {
    fn keys(&self) -> &[Key] {
        &self.keys
    }
    fn residual_dim(&self) -> usize {
        1
    }
    fn evaluate(
        &self,
        values: &Values,
        residual: &mut [f64],
        jacobians: Option<&mut [DMatrix<f64>]>,
    ) -> Result<(), FactorError> {
        let k: &DVector<f64> = values.get(&self.keys[0])?;
        let p: &DVector<f64> = values.get(&self.keys[1])?;
        let r = &self.rotation;
        let xc = r[(0, 0)] * p[0] + r[(0, 1)] * p[1] + self.translation[0];
        let yc = r[(1, 0)] * p[0] + r[(1, 1)] * p[1] + self.translation[1];
        if yc <= 1e-6 {
            return Err(FactorError::Undefined("point behind the sensor".into()));
        }
        let m = xc / yc;
        let (f, k1) = (k[0], k[2]);
        residual[0] = f * (m + k1 * m * m * m) + k[1] - self.measured;
        if let Some(j) = jacobians {
            j[0][(0, 0)] = m + k1 * m * m * m;
            j[0][(0, 1)] = 1.0;
            j[0][(0, 2)] = f * m * m * m;
            let du_dm = f * (1.0 + 3.0 * k1 * m * m);
            let (dm_dx, dm_dy) = (1.0 / yc, -xc / (yc * yc));
            for c in 0..2 {
                j[1][(0, c)] = du_dm * (dm_dx * r[(0, c)] + dm_dy * r[(1, c)]);
            }
        }
        Ok(())
    }
    fn kind(&self) -> &'static str {
        "pinhole observation"
    }
}

/// Measurement noise σ (px).
pub const SIGMA_PX: f64 = 0.5;

/// The true intrinsics `[f, c, k1]`.
pub fn truth_k() -> DVector<f64> {
    DVector::from_vec(vec![500.0, 320.0, 0.1])
}

/// The calibration variable's key.
pub fn calib() -> Key {
    Key::intrinsics("cam")
}

/// True points and known view poses.
pub struct Scene {
    /// True 2-D points; variable `Key::Line(i)`.
    pub points: Vec<DVector<f64>>,
    /// Known view poses `(R, t)`: `p_view = R p + t`.
    pub views: Vec<(Matrix2<f64>, [f64; 2])>,
}

/// A fixed pseudo-random scene of `num_points` points seen from `num_views` views.
pub fn scene(num_points: usize, num_views: usize) -> Scene {
    let mut rng = SplitMix64(7);
    let points = (0..num_points)
        .map(|_| {
            DVector::from_vec(vec![
                -3.5 + 7.0 * rng.uniform(0.0, 1.0),
                3.5 + 3.5 * rng.uniform(0.0, 1.0),
            ])
        })
        .collect();
    let views = (0..num_views)
        .map(|j| {
            let th = -0.3 + 0.6 * j as f64 / (num_views - 1) as f64;
            let (s, c) = th.sin_cos();
            (
                Matrix2::new(c, -s, s, c),
                [j as f64 * 0.3 - 1.0, 0.2 * j as f64],
            )
        })
        .collect();
    Scene { points, views }
}

/// Builds the problem with measurements from `noise_seed` (`None`: noise-free), starting
/// from perturbed values; `eliminate` marks the points for the Schur complement.
pub fn build(scene: &Scene, noise_seed: Option<u64>, eliminate: bool) -> Problem {
    let mut rng = SplitMix64(noise_seed.unwrap_or(0));
    let mut p = Problem::new();
    p.insert(calib(), DVector::from_vec(vec![520.0, 310.0, 0.0]));
    p.set_coordinate_names(&calib(), &["f", "c", "k1"]).unwrap();
    let k = truth_k();
    for (i, pt) in scene.points.iter().enumerate() {
        let key = Key::Line(i as u32);
        p.insert(key.clone(), pt + DVector::from_vec(vec![0.05, -0.1]));
        p.set_coordinate_names(&key, &["x", "y"]).unwrap();
        if eliminate {
            p.set_eliminated(&key).unwrap();
        }
        for (rot, t) in &scene.views {
            let u = project(&k, rot, t, pt).expect("scene points are in front of every view");
            let noise = if noise_seed.is_some() {
                SIGMA_PX * rng.normal()
            } else {
                0.0
            };
            let obs = PinholeObservation {
                keys: [calib(), key.clone()],
                rotation: *rot,
                translation: *t,
                measured: u + noise,
            };
            p.add_factor(
                Box::new(obs),
                NoiseModel::isotropic(SIGMA_PX).unwrap(),
                Loss::Trivial,
            )
            .unwrap();
        }
    }
    p
}
