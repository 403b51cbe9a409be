//! Spinning multi-beam lidar simulation.
//!
//! Each column of a revolution fires at its own time `t = t_sweep + c / (N · rate) + delay_beam`
//! from the lidar pose at that time, `T_world_lidar(t) = T_world_rig(t) · T_rig_lidar`, so
//! motion during the sweep distorts the cloud exactly as it does on a real sensor (points are
//! reported in the sensor frame at their own firing time, not de-skewed). The scene (a moving
//! target) is also frozen per column.
//!
//! Beam direction in the sensor frame (x forward, y left, z up): elevation `e`, azimuth
//! `θ_c = 2π c / N` counter-clockwise from +x: `(cos e cos θ, cos e sin θ, sin e)`.
//!
//! Measurement model:
//! - range: true hit distance `r` plus Gaussian noise `σ_r`; returns outside
//!   `[min_range, max_range]` are dropped, and each return is dropped with probability
//!   `dropout_probability`;
//! - intensity: `I = intensity_scale · ρ · cos θᵢ / max(r, 1 m)²`, clipped to `[0, 65535]`,
//!   with `ρ` the hit's lidar reflectivity (material reflectivity × albedo) and `θᵢ` the
//!   incidence angle (Lambertian return, inverse-square fall-off; the 1 m floor stands for the
//!   receiver's near-field limit).

use nalgebra::{Isometry3, Point3, Vector3};
use rand::Rng;
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;

use super::lidar_presets::LidarPreset;
use super::scene::Scene;
use super::seeding::{Purpose, stream};
use super::trajectory::Trajectory;

/// Settings of one simulated lidar.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LidarConfig {
    /// Beam layout and timing.
    pub preset: LidarPreset,
    /// 1-σ range noise, metres (default 0.01).
    pub range_noise_sigma_m: f64,
    /// Probability that a return is lost (default 0.01).
    pub dropout_probability: f64,
    /// Intensity at ρ = 1, normal incidence, 1 m (default 2000).
    pub intensity_scale: f64,
    /// Random seed.
    pub seed: u64,
}

impl LidarConfig {
    /// Defaults for `preset`.
    pub fn new(preset: LidarPreset) -> Self {
        LidarConfig {
            preset,
            range_noise_sigma_m: 0.01,
            dropout_probability: 0.01,
            intensity_scale: 2000.0,
            seed: 0,
        }
    }
}

/// One lidar return.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LidarPoint {
    /// Measured point in the lidar frame at its firing time (with range noise), metres.
    pub position: Point3<f32>,
    /// Firing time, seconds from the recording start.
    pub t_s: f64,
    /// Intensity (see the module doc).
    pub intensity: f32,
    /// Beam (ring) index into the preset's elevations.
    pub ring: u16,
    /// Column index within the revolution.
    pub column: u32,
    /// True hit point in the world (no noise): where the laser spot is.
    pub hit_world: Point3<f64>,
    /// Lidar reflectivity at the hit.
    pub reflectivity: f32,
    /// Cosine of the incidence angle at the hit.
    pub cos_incidence: f32,
    /// Surface index of the hit.
    pub surface: u32,
}

/// One revolution.
#[derive(Clone, Debug, PartialEq)]
pub struct LidarSweep {
    /// Sweep index (0 = first revolution of the recording).
    pub index: u64,
    /// Time of column 0, seconds.
    pub start_s: f64,
    /// Returns in firing order.
    pub points: Vec<LidarPoint>,
}

/// A lidar mounted on a rig.
#[derive(Clone, Debug)]
pub struct LidarSim {
    /// Settings.
    pub config: LidarConfig,
    /// `T_rig_lidar`.
    pub t_rig_lidar: Isometry3<f64>,
}

impl LidarSim {
    /// Revolution `index`, starting at `index / rate` seconds.
    pub fn sweep(&self, scene: &Scene, rig: &Trajectory, index: u64) -> LidarSweep {
        let p = &self.config.preset;
        let start_s = index as f64 / p.rate_hz;
        let n_cols = p.columns_per_rev;
        let col_dt = 1.0 / (n_cols as f64 * p.rate_hz);
        let mut rng = stream(self.config.seed, Purpose::LidarNoise, &[index]);
        let noise = Normal::new(0.0, self.config.range_noise_sigma_m.max(0.0))
            .expect("a non-negative, finite σ is a valid normal distribution");
        let mut points = Vec::with_capacity(n_cols as usize * p.beams());
        // A beam's unit direction in the lidar frame is (cos e·cos θ, cos e·sin θ, sin e) for
        // its ring's elevation e and its column's azimuth θ: the factors are computed once per
        // ring and once per column.
        let elevation: Vec<(f64, f64)> = p
            .elevations_rad
            .iter()
            .map(|e| (e.cos(), e.sin()))
            .collect();
        // Beams of a column that fire at the same instant (every ring of an Ouster) share
        // one rig pose, evaluated once.
        let mut pose: Option<(f64, Isometry3<f64>)> = None;
        for c in 0..n_cols {
            let t_col = start_s + c as f64 * col_dt;
            let posed = scene.at(t_col);
            let th = std::f64::consts::TAU * c as f64 / n_cols as f64;
            let (cos_th, sin_th) = (th.cos(), th.sin());
            for (ring, &(cos_e, sin_e)) in elevation.iter().enumerate() {
                let t = t_col + p.beam_delays_s[ring];
                let t_world_lidar = match pose {
                    Some((tp, iso)) if tp == t => iso,
                    _ => {
                        let iso = rig.pose(t) * self.t_rig_lidar;
                        pose = Some((t, iso));
                        iso
                    }
                };
                let d_l = Vector3::new(cos_e * cos_th, cos_e * sin_th, sin_e);
                let o = Point3::from(t_world_lidar.translation.vector);
                let d_w = t_world_lidar.rotation * d_l;
                // Draw noise and dropout for every beam so streams do not depend on hits.
                let n: f64 = noise.sample(&mut rng);
                let drop = rng.random::<f64>() < self.config.dropout_probability;
                let Some(hit) = posed.cast(&o, &d_w, 1e-6, f64::INFINITY) else {
                    continue;
                };
                if drop || hit.distance < p.min_range_m || hit.distance > p.max_range_m {
                    continue;
                }
                let r = hit.distance + n;
                let pos = d_l * r;
                let rr = hit.distance.max(1.0);
                let intensity =
                    (self.config.intensity_scale * hit.reflectivity * hit.cos_incidence
                        / (rr * rr))
                        .clamp(0.0, 65535.0);
                points.push(LidarPoint {
                    position: Point3::new(pos.x as f32, pos.y as f32, pos.z as f32),
                    t_s: t,
                    intensity: intensity as f32,
                    ring: ring as u16,
                    column: c,
                    hit_world: hit.point,
                    reflectivity: hit.reflectivity as f32,
                    cos_incidence: hit.cos_incidence as f32,
                    surface: hit.surface as u32,
                });
            }
        }
        LidarSweep {
            index,
            start_s,
            points,
        }
    }

    /// Every complete revolution starting in `[0, duration_s)`, in parallel (deterministic:
    /// each sweep has its own random stream).
    pub fn sweeps(&self, scene: &Scene, rig: &Trajectory, duration_s: f64) -> Vec<LidarSweep> {
        let n = (duration_s * self.config.preset.rate_hz).floor().max(0.0) as u64;
        (0..n)
            .into_par_iter()
            .map(|i| self.sweep(scene, rig, i))
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rig_pose() -> Isometry3<f64> {
        Isometry3::translation(0.0, 0.5, 1.2)
    }

    fn sim(preset: LidarPreset, sigma: f64) -> LidarSim {
        let mut c = LidarConfig::new(preset);
        c.range_noise_sigma_m = sigma;
        c.seed = 11;
        LidarSim {
            config: c,
            t_rig_lidar: Isometry3::identity(),
        }
    }

    /// Distance of a world point to the plane of surface `i` of the scene at time `t`.
    fn plane_distance(scene: &Scene, i: usize, t: f64, p: &Point3<f64>) -> f64 {
        let s = &scene.at(t).surfaces[i];
        s.normal.dot(&(p - s.origin)).abs()
    }

    #[test]
    fn points_lie_on_their_surfaces_within_range_noise() {
        let scene = Scene::demo_room();
        let rig = Trajectory::fixed(rig_pose());
        let sigma = 0.01;
        let l = sim(LidarPreset::ouster_os1(64, 512), sigma);
        let sw = l.sweep(&scene, &rig, 0);
        assert!(
            sw.points.len() > 512 * 64 * 9 / 10,
            "{} points",
            sw.points.len()
        );
        let mut sum2 = 0.0;
        for p in &sw.points {
            let w = rig_pose() * p.position.cast::<f64>();
            let d = plane_distance(&scene, p.surface as usize, p.t_s, &w);
            assert!(d < 5.0 * sigma, "point {d} m off its surface");
            let true_r = (p.hit_world - Point3::from(rig_pose().translation.vector)).norm();
            let e = p.position.cast::<f64>().coords.norm() - true_r;
            sum2 += e * e;
        }
        let rms = (sum2 / sw.points.len() as f64).sqrt();
        assert!(
            (rms / sigma - 1.0).abs() < 0.05,
            "range noise rms {rms}, expected {sigma}"
        );
    }

    #[test]
    fn beam_elevations_match_the_preset() {
        let scene = Scene::demo_room();
        let rig = Trajectory::fixed(rig_pose());
        for preset in [
            LidarPreset::ouster_os1(128, 512),
            LidarPreset::velodyne_vlp16(),
        ] {
            let l = sim(preset.clone(), 0.0);
            let sw = l.sweep(&scene, &rig, 0);
            let mut seen = vec![false; preset.beams()];
            for p in &sw.points {
                let q = p.position.cast::<f64>();
                let e = q.z.atan2((q.x * q.x + q.y * q.y).sqrt());
                assert!((e - preset.elevations_rad[p.ring as usize]).abs() < 1e-5);
                seen[p.ring as usize] = true;
            }
            assert!(
                seen.iter().all(|s| *s),
                "{}: a beam never returned",
                preset.name
            );
        }
    }

    #[test]
    fn motion_during_the_sweep_uses_each_points_own_pose() {
        let scene = Scene::demo_room();
        let base = rig_pose();
        // Rotating at 1 rad/s about z and translating 1 m/s along x.
        let rig = Trajectory::new(vec![super::super::trajectory::Segment {
            start_s: 0.0,
            end_s: 1.0,
            base,
            motion: super::super::trajectory::Motion::Oscillation {
                translation: [
                    vec![super::super::trajectory::Harmonic {
                        amplitude: 1.0,
                        frequency_hz: 0.5 / std::f64::consts::PI,
                        phase_rad: 0.0,
                    }],
                    vec![],
                    vec![],
                ],
                rotation: [
                    vec![],
                    vec![],
                    vec![super::super::trajectory::Harmonic {
                        amplitude: 1.0,
                        frequency_hz: 0.5 / std::f64::consts::PI,
                        phase_rad: 0.0,
                    }],
                ],
                ramp_s: 0.0,
            },
        }])
        .expect("one valid segment");
        let l = sim(LidarPreset::ouster_os1(64, 512), 0.0);
        let sw = l.sweep(&scene, &rig, 2);
        let mut off_with_start_pose = 0;
        for p in &sw.points {
            let own = rig.pose(p.t_s) * p.position.cast::<f64>();
            assert!((own - p.hit_world).norm() < 1e-4);
            let start = rig.pose(sw.start_s) * p.position.cast::<f64>();
            if (start - p.hit_world).norm() > 0.01 {
                off_with_start_pose += 1;
            }
        }
        assert!(off_with_start_pose > sw.points.len() / 2);
    }

    #[test]
    fn intensity_follows_reflectivity_incidence_and_range() {
        let scene = Scene::demo_room();
        let rig = Trajectory::fixed(rig_pose());
        let l = sim(LidarPreset::ouster_os1(64, 512), 0.0);
        for p in l.sweep(&scene, &rig, 0).points {
            let r = p.position.cast::<f64>().coords.norm().max(1.0);
            let expect = 2000.0 * p.reflectivity as f64 * p.cos_incidence as f64 / (r * r);
            assert!((p.intensity as f64 - expect).abs() < 1e-3 * expect.max(1.0));
        }
    }

    #[test]
    fn sweeps_are_deterministic() {
        let scene = Scene::demo_room();
        let rig = Trajectory::fixed(rig_pose());
        let mut l = sim(LidarPreset::velodyne_vlp16(), 0.02);
        l.config.dropout_probability = 0.2;
        let a = l.sweeps(&scene, &rig, 0.3);
        let b = l.sweeps(&scene, &rig, 0.3);
        assert_eq!(a.len(), 3);
        assert_eq!(a, b);
        let kept = a[0].points.len() as f64 / (1800.0 * 16.0);
        assert!((kept - 0.8).abs() < 0.02, "kept fraction {kept}");
    }
}
