//! Event-camera simulation by edge sweeping.
//!
//! # Why not per-pixel rendering
//! An event pixel fires whenever its log intensity `L = ln(I + I_dark)` has moved by its
//! contrast threshold `C` since its last event. Rendering `L` for every pixel at time steps
//! fine enough not to miss a crossing (≤ 0.25 px of image motion) costs `W·H` ray casts per
//! step: 10⁹–10¹⁰ casts for a 10 s stereo EVK4 recording. Far too slow.
//!
//! # What we do instead
//! The scene's textures are piecewise constant and its shading is constant per face, so `L`
//! of a pixel only changes when a visual edge ([`SceneEdge`]: a surface outline, a box edge,
//! a texture boundary; occlusion contours are surface outlines too) sweeps across the pixel.
//! For every camera:
//! 1. **Adaptive macro steps.** Time advances in macro steps whose image motion is at most
//!    `macro_step_px` (2 px); each is split into `M` uniform micro steps of at most
//!    `max_step_px` (0.25 px) image motion. Static spans take long steps and cost nothing.
//! 2. **Edge pieces.** At the macro step's middle, each scene edge is clipped to the (slightly
//!    widened) view frustum and cut into pieces of at most `max_piece_px` image length, so
//!    that lens distortion — which bends straight edges — is followed closely. Piece end
//!    points are projected through the camera model at every micro time.
//! 3. **Contrast across the piece.** Two rays through the image points `±ε` (0.75 px) either
//!    side of the piece's midpoint give the log intensities `L₊`, `L₋` of its two sides. This
//!    handles occlusion for free: an occluded edge has the occluder on both sides (no
//!    contrast, no events) and a silhouette has the object on one side and whatever is behind
//!    on the other.
//! 4. **Pixel crossings.** Scanning along the piece's major axis, each pixel centre the piece
//!    passes during a micro step gives a crossing time (linear interpolation within the micro
//!    step), a log-intensity change `ΔL = L₋ − L₊` (or its negative, by the side the pixel was
//!    on) and the edge's normal image speed `v`.
//! 5. **Pixel model.** Crossings are applied, in time order per pixel, to per-pixel state: the residual
//!    `r = L − L_ref` and the time of the last event. A crossing moves `r` by `ΔL`; each time
//!    `r` reaches `+C_on` (or `−C_off`) the pixel fires and `L_ref` moves by that threshold.
//!    Optical blur makes the edge a smooth step: the profile is a logistic of scale
//!    `s = σ_blur·√3/π` px (the Gaussian's variance), so the `m`-th event of a crossing fires
//!    where the profile has covered the fraction `f_m = (m·C − r₀)/ΔL` of `ΔL`:
//!    `t_m = t* + (s/v)·ln(f_m/(1 − f_m))`. The count per crossing is `⌊(r₀ + ΔL)/C⌋`; the
//!    remainder stays in the pixel's memory.
//! 6. **Non-idealities.** Per-pixel thresholds `C_on, C_off ~ N(C, σ_C)` (clamped to
//!    ≥ `min_contrast`), a refractory period (an event closer than it to the pixel's previous
//!    event is suppressed, its level change still consumed), Gaussian timestamp jitter,
//!    background activity and hot pixels ([`event_noise`](super::event_noise)), and laser
//!    spots (below).
//!
//! Laser spots: a lidar return lights a small spot on the surface for a moment. Where the
//! camera sees the spot (visibility by ray casting), its pixel's log intensity rises by
//! `ΔL = ln(1 + g · ρ · cos θᵢ / (d² · B))` (`g` the gain, `ρ` the lidar reflectivity, `θᵢ` the
//! incidence angle, `d` the camera–spot distance, `B` the pixel's background radiance) and
//! falls back `laser_spot_duration_s` later (the photoreceptor's response time), producing
//! ON then OFF events — more on more reflective, closer, darker surfaces.
//!
//! Approximations, stated: the piece's contrast is sampled once per macro step at its middle,
//! so a background edge partly hidden by an occluder may fire up to half a piece
//! (`max_piece_px / 2`) past the occluding contour; free edge end points lose crossings within
//! one micro step of them; crossings of one pixel by two edges at once add their `ΔL`s.
//!
//! # Parallelism and determinism
//! The recording is cut into fixed time blocks. Crossings of a block are a pure function of
//! the block (rayon across blocks); pixel state is then applied block after block on one
//! thread, with per-block random streams ([`seeding`](super::seeding)). Output is
//! bit-identical for any thread count. Events are emitted in non-decreasing time order;
//! blur offsets (at most `4.6·s/v`, see `F_MIN`), jitter and laser-spot durations are bounded by a 20 ms hold-back window (`s/v` is capped at 2 ms), and an event that
//! would fall before what was already emitted is clamped to it. Events before time 0 (blur
//! and jitter offsets of the first crossings) are dropped.

use nalgebra::{Isometry3, Point3, Vector2, Vector3};
use rand::Rng;
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;

use super::camera_model::{CameraProjection, fov_tangents};
use super::event_noise::{
    HotPixel, SimEvent, background_activity, ceil_to_i64, choose_hot_pixels, floor_to_i64,
    hot_pixel_events, to_ns,
};
use super::lidar::LidarPoint;
use super::scene::{PosedScene, Scene, SceneEdge};
use super::seeding::{Purpose, stream};
use super::trajectory::Trajectory;
use crate::sources::EventChunk;

/// Sensor settings of a simulated event camera. Defaults follow [`EventCameraConfig::default`].
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EventCameraConfig {
    /// Mean ON threshold in log intensity (default 0.25).
    pub contrast_on: f64,
    /// Mean OFF threshold in log intensity (default 0.25).
    pub contrast_off: f64,
    /// Pixel-to-pixel threshold mismatch σ_C (default 0.03).
    pub contrast_sigma: f64,
    /// Thresholds are clamped to at least this (default 0.05).
    pub min_contrast: f64,
    /// Refractory period, seconds (default 50 µs).
    pub refractory_s: f64,
    /// 1-σ timestamp jitter, seconds (default 10 µs).
    pub jitter_sigma_s: f64,
    /// Background activity, events per pixel per second (default 0.05).
    pub background_rate_hz: f64,
    /// Fraction of hot pixels (default 1e-5).
    pub hot_pixel_fraction: f64,
    /// Firing rate of each hot pixel, Hz (default 50).
    pub hot_pixel_rate_hz: f64,
    /// Optical blur σ, pixels (default 0.5).
    pub blur_sigma_px: f64,
    /// Dark-current floor added to the radiance before the log (default 0.005).
    pub dark_radiance: f64,
    /// Largest image motion of a micro step, pixels (default 0.25).
    pub max_step_px: f64,
    /// Largest image motion of a macro step, pixels (default 2).
    pub macro_step_px: f64,
    /// Longest image length of an edge piece, pixels (default 8).
    pub max_piece_px: f64,
    /// Laser-spot gain `g` (default 5: a spot on ρ = 0.5 at 3 m over radiance 0.3 raises the
    /// log intensity by ≈ 0.7; 0 disables laser-spot events).
    pub laser_spot_gain: f64,
    /// How long a laser spot keeps the pixel bright, seconds (default 200 µs).
    pub laser_spot_duration_s: f64,
    /// Length of a parallel time block, seconds (default 0.05).
    pub block_s: f64,
    /// Random seed.
    pub seed: u64,
}

impl Default for EventCameraConfig {
    fn default() -> Self {
        EventCameraConfig {
            contrast_on: 0.25,
            contrast_off: 0.25,
            contrast_sigma: 0.03,
            min_contrast: 0.05,
            refractory_s: 50e-6,
            jitter_sigma_s: 10e-6,
            background_rate_hz: 0.05,
            hot_pixel_fraction: 1e-5,
            hot_pixel_rate_hz: 50.0,
            blur_sigma_px: 0.5,
            dark_radiance: 0.005,
            max_step_px: 0.25,
            macro_step_px: 2.0,
            max_piece_px: 8.0,
            laser_spot_gain: 5.0,
            laser_spot_duration_s: 200e-6,
            block_s: 0.05,
            seed: 0,
        }
    }
}

impl EventCameraConfig {
    /// The same settings without any noise source (ideal pixels: no mismatch, refractory,
    /// jitter, background activity, hot pixels or laser spots).
    pub fn ideal(mut self) -> Self {
        self.contrast_sigma = 0.0;
        self.refractory_s = 0.0;
        self.jitter_sigma_s = 0.0;
        self.background_rate_hz = 0.0;
        self.hot_pixel_fraction = 0.0;
        self.laser_spot_gain = 0.0;
        self
    }
}

/// A named event sensor: resolution and a focal length for a typical lens.
#[derive(Clone, Debug, PartialEq)]
pub struct EventSensorPreset {
    /// Kalibr-style name.
    pub name: &'static str,
    /// `[width, height]`.
    pub resolution: [u32; 2],
    /// Pixel pitch, metres.
    pub pixel_pitch_m: f64,
    /// Focal length in pixels with the lens the preset assumes.
    pub focal_px: f64,
}

impl EventSensorPreset {
    /// Prophesee EVK4 (Sony IMX636): 1280 × 720, 4.86 µm pixels; 8 mm lens → f ≈ 1646 px.
    pub fn evk4() -> Self {
        EventSensorPreset {
            name: "evk4",
            resolution: [1280, 720],
            pixel_pitch_m: 4.86e-6,
            focal_px: 8e-3 / 4.86e-6,
        }
    }

    /// iniVation DAVIS346: 346 × 260, 18.5 µm pixels; 4.5 mm lens → f ≈ 243 px.
    pub fn davis346() -> Self {
        EventSensorPreset {
            name: "davis346",
            resolution: [346, 260],
            pixel_pitch_m: 18.5e-6,
            focal_px: 4.5e-3 / 18.5e-6,
        }
    }
}

/// A laser spot the camera may see (from a lidar return).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LaserSpot {
    /// Firing time, seconds.
    pub t_s: f64,
    /// Spot position, world.
    pub world: Point3<f64>,
    /// Lidar reflectivity there.
    pub reflectivity: f64,
    /// Cosine of the laser's incidence angle.
    pub cos_incidence: f64,
}

impl From<&LidarPoint> for LaserSpot {
    fn from(p: &LidarPoint) -> Self {
        LaserSpot {
            t_s: p.t_s,
            world: p.hit_world,
            reflectivity: p.reflectivity as f64,
            cos_incidence: p.cos_incidence as f64,
        }
    }
}

/// Counts of what a simulation produced.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct EventStats {
    /// Events from scene edges.
    pub edge_events: u64,
    /// Events from laser spots.
    pub laser_events: u64,
    /// Background-activity events.
    pub background_events: u64,
    /// Hot-pixel events.
    pub hot_pixel_events: u64,
    /// Events suppressed by the refractory period.
    pub refractory_suppressed: u64,
    /// Pixel crossings processed.
    pub crossings: u64,
    /// Macro steps taken.
    pub macro_steps: u64,
    /// Events emitted in total.
    pub emitted: u64,
}

/// One edge passing one pixel centre.
#[derive(Clone, Copy, Debug, PartialEq)]
struct Crossing {
    t_s: f64,
    pixel: u32,
    dl: f32,
    /// Logistic blur time scale `s / v`, seconds.
    blur_s: f32,
    laser: bool,
}

/// An event camera on a rig.
pub struct EventCameraSim<'a> {
    /// Projection model (with distortion).
    pub camera: &'a dyn CameraProjection,
    /// `T_rig_cam`.
    pub t_rig_cam: Isometry3<f64>,
    /// Sensor settings.
    pub config: EventCameraConfig,
    /// Index of this camera in the rig (separates random streams of cameras sharing a seed).
    pub index: u64,
}

/// Per-pixel memory.
/// Per-pixel memory, one record per pixel so a crossing touches one cache line.
#[derive(Clone, Copy, Debug)]
struct Pixel {
    /// Time of the last event, seconds.
    last_event_s: f64,
    /// `L − L_ref`.
    residual: f32,
    /// ON threshold.
    c_on: f32,
    /// OFF threshold.
    c_off: f32,
}

/// Events are held back this long before emission so that offsets can reorder them.
const HOLD_BACK_S: f64 = 0.02;
/// Cap on the blur time scale `s/v` (very slow edges), seconds.
const MAX_BLUR_S: f64 = 2e-3;
const MAX_MICRO: usize = 64;
/// Events fire no earlier/later than where the blurred edge has covered 1 % / 99 % of its
/// contrast: blur offsets are bounded by `s·ln 99 ≈ 4.6 s` pixels.
const F_MIN: f64 = 0.01;

impl EventCameraSim<'_> {
    fn width(&self) -> u32 {
        self.camera.resolution()[0]
    }

    fn height(&self) -> u32 {
        self.camera.resolution()[1]
    }

    /// `T_cam_world(t)`.
    fn t_cam_world(&self, rig: &Trajectory, t: f64) -> Isometry3<f64> {
        (rig.pose(t) * self.t_rig_cam).inverse()
    }

    fn init_pixels(&self) -> (Vec<Pixel>, Vec<HotPixel>) {
        let c = &self.config;
        let n = self.width() as usize * self.height() as usize;
        let mut rng = stream(c.seed, Purpose::PixelMismatch, &[self.index]);
        let mut draw = |mean: f64| -> Vec<f32> {
            match Normal::new(mean, c.contrast_sigma.max(0.0)) {
                Ok(d) if c.contrast_sigma > 0.0 => (0..n)
                    .map(|_| d.sample(&mut rng).max(c.min_contrast) as f32)
                    .collect(),
                _ => vec![mean.max(c.min_contrast) as f32; n],
            }
        };
        let c_on = draw(c.contrast_on);
        let c_off = draw(c.contrast_off);
        let hot = choose_hot_pixels(&mut rng, self.camera.resolution(), c.hot_pixel_fraction);
        // A pixel's reference is the level of its last event, at an unknown time before the
        // recording: what it holds is uniform over (−C_off, C_on). Starting every pixel at 0
        // phase-locks the thresholds of all pixels that see one surface, and every edge
        // crossing them then fires at the same fraction of its contrast: a fixed offset per
        // edge and motion direction that no real sensor shows.
        let mut reference = stream(c.seed, Purpose::PixelReference, &[self.index]);
        (
            c_on.iter()
                .zip(&c_off)
                .map(|(&c_on, &c_off)| Pixel {
                    last_event_s: f64::NEG_INFINITY,
                    residual: reference.random::<f32>() * (c_on + c_off) - c_off,
                    c_on,
                    c_off,
                })
                .collect(),
            hot,
        )
    }

    /// The laser spots of `points` that project into this camera's image (pose at each
    /// spot's time; occlusion is checked later, during simulation). Filtering early keeps the
    /// spot list small: a camera sees a few per cent of a spinning lidar's returns.
    pub fn spots_in_view(&self, rig: &Trajectory, points: &[LidarPoint]) -> Vec<LaserSpot> {
        let [w, h] = self.camera.resolution();
        // a spinning lidar fires its beams in columns: consecutive points share a time, and
        // the pose is evaluated once per column
        let mut pose: Option<(f64, Isometry3<f64>)> = None;
        points
            .iter()
            .filter(|p| {
                let t_cam_world = match pose {
                    Some((t, iso)) if t == p.t_s => iso,
                    _ => {
                        let iso = self.t_cam_world(rig, p.t_s);
                        pose = Some((p.t_s, iso));
                        iso
                    }
                };
                let p_cam = t_cam_world * p.hit_world;
                self.camera.project(&p_cam.coords).is_some_and(|q| {
                    q.x >= -0.5 && q.y >= -0.5 && q.x < w as f64 - 0.5 && q.y < h as f64 - 0.5
                })
            })
            .map(LaserSpot::from)
            .collect()
    }

    /// Simulates `[0, duration_s)` and hands the events, in time order, to `sink` chunk by
    /// chunk (timestamps in nanoseconds from the recording start). `spots` are the laser spots
    /// of the rig's lidars (any order); pass `&[]` for none.
    pub fn simulate(
        &self,
        scene: &Scene,
        rig: &Trajectory,
        duration_s: f64,
        spots: &[LaserSpot],
        sink: &mut dyn FnMut(&EventChunk),
    ) -> EventStats {
        let c = &self.config;
        let mut stats = EventStats::default();
        if duration_s.is_nan() || duration_s <= 0.0 {
            return stats;
        }
        let (mut px, hot) = self.init_pixels();
        let block_s = c.block_s.max(1e-3);
        let n_blocks = (duration_s / block_s).ceil() as usize;
        let mut spots: Vec<LaserSpot> = if c.laser_spot_gain > 0.0 {
            spots
                .iter()
                .filter(|s| s.t_s >= 0.0 && s.t_s < duration_s)
                .copied()
                .collect()
        } else {
            Vec::new()
        };
        spots.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
        let fov = fov_tangents(self.camera, 0.05);
        let mut carry: Vec<SimEvent> = Vec::new();
        let mut watermark = 0_i64;
        let mut scratch: Vec<SimEvent> = Vec::new();
        let mut chunk = EventChunk::default();
        const GROUP: usize = 8;
        for g0 in (0..n_blocks).step_by(GROUP) {
            let g1 = (g0 + GROUP).min(n_blocks);
            let blocks: Vec<(Vec<Crossing>, u64)> = (g0..g1)
                .into_par_iter()
                .map(|b| {
                    let t0 = b as f64 * block_s;
                    let t1 = ((b + 1) as f64 * block_s).min(duration_s);
                    let lo = spots.partition_point(|s| s.t_s < t0);
                    let hi = spots.partition_point(|s| s.t_s < t1);
                    let mut laser = Vec::new();
                    self.laser_crossings(scene, rig, &spots[lo..hi], 0.5 * (t0 + t1), &mut laser);
                    laser.sort_unstable_by_key(|c| c.t_s.max(0.0).to_bits());
                    let mut out = Vec::new();
                    let steps = match fov {
                        Some(fov) => self.edge_crossings(scene, rig, t0, t1, fov, &laser, &mut out),
                        None => {
                            out = laser;
                            out.sort_unstable_by_key(crossing_order_key);
                            0
                        }
                    };
                    (out, steps)
                })
                .collect();
            for (k, (crossings, steps)) in blocks.into_iter().enumerate() {
                let b = g0 + k;
                let t0 = b as f64 * block_s;
                let t1 = ((b + 1) as f64 * block_s).min(duration_s);
                stats.macro_steps += steps;
                stats.crossings += crossings.len() as u64;
                let mut events = std::mem::take(&mut carry);
                self.apply_crossings(b as u64, &crossings, &mut px, &mut events, &mut stats);
                let mut rng = stream(c.seed, Purpose::EventNoise, &[self.index, b as u64]);
                stats.background_events += background_activity(
                    &mut rng,
                    self.camera.resolution(),
                    c.background_rate_hz,
                    t0,
                    t1,
                    &mut events,
                );
                stats.hot_pixel_events +=
                    hot_pixel_events(&mut rng, &hot, c.hot_pixel_rate_hz, t0, t1, &mut events);
                let last = b + 1 == n_blocks;
                let emit_before = if last {
                    i64::MAX
                } else {
                    to_ns(t1 - HOLD_BACK_S)
                };
                sort_events(&mut events, &mut scratch);
                let split = events.partition_point(|e| e.t_ns < emit_before);
                carry = events.split_off(split);
                chunk.clear();
                for e in &events {
                    if e.t_ns < 0 {
                        continue; // before the recording started
                    }
                    let t = e.t_ns.max(watermark);
                    watermark = t;
                    chunk.push(e.x, e.y, t, e.polarity);
                }
                stats.emitted += chunk.len() as u64;
                if !chunk.is_empty() {
                    sink(&chunk);
                }
            }
        }
        stats
    }

    /// Applies crossings (time-sorted) to the pixel state, appending the resulting events
    /// (jittered).
    fn apply_crossings(
        &self,
        block: u64,
        crossings: &[Crossing],
        px: &mut [Pixel],
        out: &mut Vec<SimEvent>,
        stats: &mut EventStats,
    ) {
        let c = &self.config;
        let w = self.width();
        let jitter = Normal::new(0.0, c.jitter_sigma_s.max(0.0))
            .expect("a non-negative, finite σ is a valid normal distribution");
        let mut rng = stream(c.seed, Purpose::EventJitter, &[self.index, block]);
        for x in crossings {
            let px = &mut px[x.pixel as usize];
            let r0 = px.residual as f64;
            let dl = x.dl as f64;
            let total = r0 + dl;
            let (thr, n, on) = if dl > 0.0 {
                let thr = px.c_on as f64;
                (thr, floor_to_i64(total / thr).max(0) as u64, true)
            } else {
                let thr = px.c_off as f64;
                (thr, floor_to_i64(-total / thr).max(0) as u64, false)
            };
            for m in 1..=n {
                let level = if on {
                    m as f64 * thr
                } else {
                    -(m as f64) * thr
                };
                let f = ((level - r0) / dl).clamp(F_MIN, 1.0 - F_MIN);
                let mut t = x.t_s + x.blur_s as f64 * (f / (1.0 - f)).ln();
                if (t - px.last_event_s).abs() < c.refractory_s {
                    stats.refractory_suppressed += 1;
                    continue;
                }
                px.last_event_s = t;
                if c.jitter_sigma_s > 0.0 {
                    t += jitter.sample(&mut rng);
                }
                out.push(SimEvent {
                    t_ns: to_ns(t),
                    x: (x.pixel % w) as u16,
                    y: (x.pixel / w) as u16,
                    polarity: on,
                });
                if x.laser {
                    stats.laser_events += 1;
                } else {
                    stats.edge_events += 1;
                }
            }
            let rest = if on {
                total - n as f64 * thr
            } else {
                total + n as f64 * thr
            };
            px.residual = rest as f32;
        }
    }

    /// The log intensity seen along a camera-frame ray.
    fn log_intensity(
        &self,
        posed: &PosedScene,
        t_world_cam: &Isometry3<f64>,
        ray_cam: &Vector3<f64>,
    ) -> f64 {
        let o = Point3::from(t_world_cam.translation.vector);
        let d = t_world_cam.rotation * ray_cam;
        (posed.radiance_along(&o, &d) + self.config.dark_radiance).ln()
    }

    /// Crossings of ON/OFF laser-spot pulses in one block.
    fn laser_crossings(
        &self,
        scene: &Scene,
        rig: &Trajectory,
        spots: &[LaserSpot],
        t_mid: f64,
        out: &mut Vec<Crossing>,
    ) {
        if spots.is_empty() {
            return;
        }
        let c = &self.config;
        let posed = scene.at(t_mid);
        let [w, h] = self.camera.resolution();
        for s in spots {
            let t_world_cam = rig.pose(s.t_s) * self.t_rig_cam;
            let p_cam = t_world_cam.inverse() * s.world;
            let Some(pxl) = self.camera.project(&p_cam.coords) else {
                continue;
            };
            let (x, y) = (pxl.x.round(), pxl.y.round());
            if x < 0.0 || y < 0.0 || x >= w as f64 || y >= h as f64 {
                continue;
            }
            let o = Point3::from(t_world_cam.translation.vector);
            let d = s.world - o;
            let dist = d.norm();
            let Some(hit) = posed.cast(&o, &d, 1e-6, f64::INFINITY) else {
                continue;
            };
            if (hit.distance - dist).abs() > 0.02 {
                continue; // hidden from this camera
            }
            let b = posed.radiance(&hit) + c.dark_radiance;
            let dl = (1.0
                + c.laser_spot_gain * s.reflectivity * s.cos_incidence / (dist * dist * b))
                .ln();
            let pixel = y as u32 * w + x as u32;
            for (t, sign) in [(s.t_s, 1.0), (s.t_s + c.laser_spot_duration_s, -1.0)] {
                out.push(Crossing {
                    t_s: t,
                    pixel,
                    dl: (sign * dl) as f32,
                    blur_s: 2e-6,
                    laser: true,
                });
            }
        }
    }

    /// Edge crossings in `[t0, t1)`, with the (time-sorted) `laser` crossings merged in;
    /// returns the number of macro steps. The output is grouped by macro step in time order,
    /// each group in [`crossing_order_key`] order (pixel, then time): per pixel, crossings are
    /// in time order.
    #[allow(clippy::too_many_arguments)]
    fn edge_crossings(
        &self,
        scene: &Scene,
        rig: &Trajectory,
        t0: f64,
        t1: f64,
        fov: [f64; 4],
        laser: &[Crossing],
        out: &mut Vec<Crossing>,
    ) -> u64 {
        let mut next_laser = 0;
        let c = &self.config;
        let mut t = t0;
        let mut dt = (t1 - t0).min(1e-3);
        let mut steps = 0;
        let mut proj: Vec<Vec<Vector2<f64>>> = Vec::new();
        while t < t1 - 1e-12 {
            dt = dt.min(t1 - t).max(1e-7);
            // Find a macro step whose motion is at most macro_step_px.
            let (pieces, motion) = loop {
                let tm = t + 0.5 * dt;
                let pieces = self.edge_pieces(scene, rig, tm, fov);
                let motion = self.max_motion(scene, rig, &pieces, t, t + dt);
                if motion <= c.macro_step_px || dt <= 1e-6 {
                    break (pieces, motion);
                }
                dt *= (0.9 * c.macro_step_px / motion).clamp(0.1, 0.9);
            };
            let mut m = ((motion / c.max_step_px).ceil() as usize).clamp(1, MAX_MICRO);
            // Project every piece point at every micro time; refine M if a micro step moves
            // more than max_step_px (non-uniform motion).
            loop {
                self.project_micro(scene, rig, &pieces, t, dt, m, &mut proj);
                let worst = micro_motion(&pieces, &proj, m);
                if worst <= c.max_step_px * 1.0001 || m >= MAX_MICRO {
                    break;
                }
                m = (m * 2).min(MAX_MICRO);
            }
            let first = out.len();
            self.rasterize(scene, rig, &pieces, &proj, t, dt, m, out);
            let last_step = t + dt >= t1 - 1e-12;
            while next_laser < laser.len() && (last_step || laser[next_laser].t_s < t + dt) {
                out.push(laser[next_laser]);
                next_laser += 1;
            }
            // Crossing times of this macro step lie in [t, t + dt], so ordering each step's
            // slice by pixel then time orders every pixel's crossings in time, and walks the
            // pixel memory sequentially.
            out[first..].sort_unstable_by_key(crossing_order_key);
            steps += 1;
            t += dt;
            let grow = if motion > 0.0 {
                c.macro_step_px / motion
            } else {
                4.0
            };
            dt = (dt * grow.clamp(0.5, 2.0)).min(0.02);
        }
        steps
    }

    /// Clips every scene edge to the widened frustum at `tm` and cuts it into pieces.
    fn edge_pieces(
        &self,
        scene: &Scene,
        rig: &Trajectory,
        tm: f64,
        fov: [f64; 4],
    ) -> Vec<EdgePieces> {
        let c = &self.config;
        let t_cam_world = self.t_cam_world(rig, tm);
        let t_cam_target = t_cam_world * scene.body_pose(super::scene::Body::Target, tm);
        let mut out = Vec::new();
        for e in scene.edges() {
            let t_cam_body = match e.body {
                super::scene::Body::World => t_cam_world,
                super::scene::Body::Target => t_cam_target,
            };
            let a = t_cam_body * e.a;
            let b = t_cam_body * e.b;
            let Some((l0, l1)) = clip_to_frustum(&a.coords, &b.coords, fov, 0.05) else {
                continue;
            };
            let pa = a.coords + (b - a) * l0;
            let pb = a.coords + (b - a) * l1;
            let (Some(qa), Some(qb)) = (self.camera.project(&pa), self.camera.project(&pb)) else {
                continue;
            };
            // Length estimate through the midpoint (distortion bends the projection).
            let mid = self
                .camera
                .project(&(0.5 * (pa + pb)))
                .unwrap_or(0.5 * (qa + qb));
            let len = (mid - qa).norm() + (qb - mid).norm();
            let n = ((len / c.max_piece_px).ceil() as usize).clamp(1, 4096);
            out.push(EdgePieces {
                edge: *e,
                l0,
                l1,
                n,
            });
        }
        out
    }

    /// Largest image displacement of any piece point between `ta` and `tb`.
    fn max_motion(
        &self,
        scene: &Scene,
        rig: &Trajectory,
        pieces: &[EdgePieces],
        ta: f64,
        tb: f64,
    ) -> f64 {
        let pa = self.poses(scene, rig, ta);
        let pb = self.poses(scene, rig, tb);
        let mut worst: f64 = 0.0;
        for p in pieces {
            for k in 0..=p.n {
                let x = p.point(k);
                let (ta_, tb_) = match p.edge.body {
                    super::scene::Body::World => (pa.0, pb.0),
                    super::scene::Body::Target => (pa.1, pb.1),
                };
                match (
                    self.camera.project(&(ta_ * x).coords),
                    self.camera.project(&(tb_ * x).coords),
                ) {
                    (Some(u), Some(v)) => worst = worst.max((u - v).norm()),
                    _ => return f64::INFINITY,
                }
            }
        }
        worst
    }

    /// `(T_cam_world, T_cam_target)` at `t`.
    fn poses(&self, scene: &Scene, rig: &Trajectory, t: f64) -> (Isometry3<f64>, Isometry3<f64>) {
        let t_cam_world = self.t_cam_world(rig, t);
        (
            t_cam_world,
            t_cam_world * scene.body_pose(super::scene::Body::Target, t),
        )
    }

    /// `proj[j][o + k]`: pixel of point `k` of piece set `i` (offset `o`) at micro time `j`.
    #[allow(clippy::too_many_arguments)]
    fn project_micro(
        &self,
        scene: &Scene,
        rig: &Trajectory,
        pieces: &[EdgePieces],
        t: f64,
        dt: f64,
        m: usize,
        proj: &mut Vec<Vec<Vector2<f64>>>,
    ) {
        proj.resize_with(m + 1, Vec::new);
        for (j, row) in proj.iter_mut().enumerate().take(m + 1) {
            row.clear();
            let (tw, tt) = self.poses(scene, rig, t + dt * j as f64 / m as f64);
            for p in pieces {
                let iso = match p.edge.body {
                    super::scene::Body::World => tw,
                    super::scene::Body::Target => tt,
                };
                for k in 0..=p.n {
                    let q = self
                        .camera
                        .project(&(iso * p.point(k)).coords)
                        .unwrap_or(Vector2::new(f64::NAN, f64::NAN));
                    row.push(q);
                }
            }
        }
    }

    /// Rasterises all pieces over one macro step.
    #[allow(clippy::too_many_arguments)]
    fn rasterize(
        &self,
        scene: &Scene,
        rig: &Trajectory,
        pieces: &[EdgePieces],
        proj: &[Vec<Vector2<f64>>],
        t: f64,
        dt: f64,
        m: usize,
        out: &mut Vec<Crossing>,
    ) {
        let c = &self.config;
        let tm = t + 0.5 * dt;
        let posed = scene.at(tm);
        let t_world_cam = rig.pose(tm) * self.t_rig_cam;
        let (t_cam_world, t_cam_target) = self.poses(scene, rig, tm);
        let [w, h] = self.camera.resolution();
        let blur_scale = c.blur_sigma_px * 3.0_f64.sqrt() / std::f64::consts::PI;
        let dt_micro = dt / m as f64;
        let mut offset = 0;
        for p in pieces {
            let iso = match p.edge.body {
                super::scene::Body::World => t_cam_world,
                super::scene::Body::Target => t_cam_target,
            };
            let mut a = [Vector2::zeros(); MAX_MICRO + 1];
            let mut b = [Vector2::zeros(); MAX_MICRO + 1];
            for k in 0..p.n {
                let i0 = offset + k;
                let (qa, qb) = (proj[m / 2][i0], proj[m / 2][i0 + 1]);
                let dir = qb - qa;
                let len = dir.norm();
                if len.is_nan() || len <= 1e-9 {
                    continue;
                }
                for j in 0..=m {
                    a[j] = proj[j][i0];
                    b[j] = proj[j][i0 + 1];
                }
                let (a, b) = (&a[..=m], &b[..=m]);
                if a.iter()
                    .chain(b.iter())
                    .any(|q| !q.x.is_finite() || !q.y.is_finite())
                {
                    continue;
                }
                let major_y = dir.y.abs() >= dir.x.abs();
                let (nr, nc) = if major_y { (h, w) } else { (w, h) };
                let rc = |v: &Vector2<f64>| if major_y { (v.y, v.x) } else { (v.x, v.y) };
                let (mut rmin, mut rmax) = (f64::INFINITY, f64::NEG_INFINITY);
                let (mut cmin, mut cmax) = (f64::INFINITY, f64::NEG_INFINITY);
                for q in a.iter().chain(b.iter()) {
                    let (r, c) = rc(q);
                    rmin = rmin.min(r);
                    rmax = rmax.max(r);
                    cmin = cmin.min(c);
                    cmax = cmax.max(c);
                }
                let r_lo = rmin.ceil().max(0.0) as i64;
                let r_hi = rmax.floor().min(nr as f64 - 1.0) as i64;
                // No crossing can come of a piece that stays off the sensor's rows or
                // columns, or does not move (every crossing column lies between the piece's
                // end points, give or take rounding: hence the 1e-3 px; and a crossing needs
                // a column that changes): skip its contrast (two undistortions and two ray
                // casts). The output is the same.
                let still = a.iter().all(|q| *q == a[0]) && b.iter().all(|q| *q == b[0]);
                if r_lo > r_hi || cmax < -1e-3 || cmin > nc as f64 - 1.0 + 1e-3 || still {
                    continue;
                }
                // Contrast across the piece at mid time.
                let mid3 = iso * (0.5 * (p.point(k) + p.point(k + 1).coords));
                let Some(qm) = self.camera.project(&mid3.coords) else {
                    continue;
                };
                let nrm = Vector2::new(-dir.y, dir.x) / len;
                let eps = 0.75;
                let (Some(rp), Some(rm)) = (
                    self.camera.unproject(&(qm + nrm * eps)),
                    self.camera.unproject(&(qm - nrm * eps)),
                ) else {
                    continue;
                };
                let l_plus = self.log_intensity(&posed, &t_world_cam, &rp);
                let l_minus = self.log_intensity(&posed, &t_world_cam, &rm);
                if (l_plus - l_minus).abs() < 1e-4 {
                    continue;
                }
                let mut cs = [f64::NAN; MAX_MICRO + 1];
                for r in r_lo..=r_hi {
                    let rf = r as f64;
                    for j in 0..=m {
                        let (ar, ac) = rc(&a[j]);
                        let (br, bc) = rc(&b[j]);
                        let (lo, hi) = if ar <= br { (ar, br) } else { (br, ar) };
                        cs[j] = if rf >= lo && rf < hi && hi > lo {
                            ac + (rf - ar) * (bc - ac) / (br - ar)
                        } else {
                            f64::NAN
                        };
                    }
                    for j in 0..m {
                        let (c0, c1) = (cs[j], cs[j + 1]);
                        if !(c0.is_finite() && c1.is_finite()) || c0 == c1 {
                            continue;
                        }
                        let (lo, hi) = if c0 < c1 { (c0, c1) } else { (c1, c0) };
                        let k_lo = ceil_to_i64(lo).max(0);
                        let k_hi = (ceil_to_i64(hi) - 1).min(nc as i64 - 1);
                        if k_lo > k_hi {
                            continue;
                        }
                        let seg = b[j] - a[j];
                        let sl = seg.norm();
                        let n_j = Vector2::new(-seg.y, seg.x) / sl.max(1e-12);
                        let n_c = if major_y { n_j.x.abs() } else { n_j.y.abs() };
                        let speed = (c1 - c0).abs() * n_c / dt_micro;
                        let blur_s = (blur_scale / speed.max(1e-3)).min(MAX_BLUR_S) as f32;
                        for kk in k_lo..=k_hi {
                            let cf = kk as f64;
                            let s = (cf - c0) / (c1 - c0);
                            let (x, y) = if major_y {
                                (kk as u32, r as u32)
                            } else {
                                (r as u32, kk as u32)
                            };
                            let pix = Vector2::new(x as f64, y as f64);
                            let side = n_j.dot(&(pix - a[j]));
                            let dl = if side > 0.0 {
                                l_minus - l_plus
                            } else {
                                l_plus - l_minus
                            };
                            out.push(Crossing {
                                t_s: t + dt_micro * (j as f64 + s),
                                pixel: y * w + x,
                                dl: dl as f32,
                                blur_s,
                                laser: false,
                            });
                        }
                    }
                }
            }
            offset += p.n + 1;
        }
    }
}

/// Processing order of crossings within a macro step: pixel, time, contrast. The input order
/// is deterministic, so the unstable sort is too.
fn crossing_order_key(c: &Crossing) -> u128 {
    ((c.pixel as u128) << 96) | ((c.t_s.max(0.0).to_bits() as u128) << 32) | c.dl.to_bits() as u128
}

/// Output order of events: time, row, column, polarity, packed into one integer (the
/// order of the tuple `(t_ns, y, x, polarity)`; the sign bit of `t_ns` flipped so that
/// negative times sort first). Equal keys are equal events, so an unstable sort is
/// deterministic.
fn event_order_key(e: &SimEvent) -> u128 {
    let t = (e.t_ns as u64) ^ (1 << 63);
    ((t as u128) << 64) | ((e.y as u128) << 32) | ((e.x as u128) << 1) | e.polarity as u128
}

/// Sorts events by [`event_order_key`]: a counting sort into ~1000-event time buckets, then
/// a small sort per bucket (cache-friendly; the input is nearly time-ordered anyway).
///
/// A block's events span well under 2³¹ ns, so each event packs into one `u64` that is
/// itself the event — `(t − t_min) · 2³³ + y · 2¹⁷ + x · 2 + polarity` — and the sort moves
/// 8-byte integers instead of comparing 128-bit keys of 16-byte structs; the order is the
/// same (the packing is monotone in the tuple). Wider spans take the general path.
fn sort_events(events: &mut Vec<SimEvent>, scratch: &mut Vec<SimEvent>) {
    let n = events.len();
    if n < 4096 {
        events.sort_unstable_by_key(event_order_key);
        return;
    }
    let (lo, hi) = events.iter().fold((i64::MAX, i64::MIN), |(a, b), e| {
        (a.min(e.t_ns), b.max(e.t_ns))
    });
    let span = hi.abs_diff(lo);
    // Bucket widths are a power of two (a shift, not a division per event), at least the
    // span over ~n/1024 buckets; each bucket is sorted whole, so the widths do not change
    // the result.
    let target = (span / (n / 1024 + 1) as u64 + 1)
        .checked_next_power_of_two()
        .unwrap_or(1 << 63);
    let shift = target.trailing_zeros();
    let buckets = (span >> shift) as usize + 1;
    if span < 1 << 31 {
        const T_SHIFT: u32 = 33;
        let keys: Vec<u64> = events
            .iter()
            .map(|e| {
                ((e.t_ns - lo) as u64) << T_SHIFT
                    | (e.y as u64) << 17
                    | (e.x as u64) << 1
                    | e.polarity as u64
            })
            .collect();
        let mut sorted = Vec::new();
        // n ≥ 4096 and span < 2³¹ give a width ≤ 2²⁹: the shift stays below 64
        bucket_sort(
            &keys,
            buckets,
            |&k| (k >> (T_SHIFT + shift)) as usize,
            |b| b.sort_unstable(),
            &mut sorted,
        );
        for (e, &k) in events.iter_mut().zip(&sorted) {
            *e = SimEvent {
                t_ns: lo + (k >> T_SHIFT) as i64,
                y: (k >> 17) as u16,
                x: (k >> 1) as u16,
                polarity: k & 1 == 1,
            };
        }
        return;
    }
    bucket_sort(
        events,
        buckets,
        |e| (e.t_ns.abs_diff(lo) >> shift) as usize,
        |b| b.sort_unstable_by_key(event_order_key),
        scratch,
    );
    std::mem::swap(events, scratch);
}

/// Counting sort of `items` into `buckets` ordered buckets (`bucket` must be monotone in the
/// order), then `sort` on each bucket; the result goes to `out`.
fn bucket_sort<T: Copy>(
    items: &[T],
    buckets: usize,
    bucket: impl Fn(&T) -> usize,
    sort: impl Fn(&mut [T]),
    out: &mut Vec<T>,
) {
    let mut start = vec![0usize; buckets + 1];
    for it in items {
        start[bucket(it) + 1] += 1;
    }
    for b in 0..buckets {
        start[b + 1] += start[b];
    }
    out.clear();
    let Some(&first) = items.first() else {
        return;
    };
    out.resize(items.len(), first);
    let mut fill = start.clone();
    for it in items {
        let b = bucket(it);
        out[fill[b]] = *it;
        fill[b] += 1;
    }
    for b in 0..buckets {
        sort(&mut out[start[b]..start[b + 1]]);
    }
}

/// A clipped scene edge cut into `n` pieces (`n + 1` points) between edge parameters `l0`
/// and `l1`.
#[derive(Clone, Copy, Debug)]
struct EdgePieces {
    edge: SceneEdge,
    l0: f64,
    l1: f64,
    n: usize,
}

impl EdgePieces {
    /// Point `k` (body frame).
    fn point(&self, k: usize) -> Point3<f64> {
        let l = self.l0 + (self.l1 - self.l0) * k as f64 / self.n as f64;
        self.edge.a + (self.edge.b - self.edge.a) * l
    }
}

/// Largest displacement of any point between consecutive micro times.
fn micro_motion(pieces: &[EdgePieces], proj: &[Vec<Vector2<f64>>], m: usize) -> f64 {
    let n: usize = pieces.iter().map(|p| p.n + 1).sum();
    let mut worst: f64 = 0.0;
    for j in 0..m {
        for (q0, q1) in proj[j][..n].iter().zip(&proj[j + 1][..n]) {
            let d = (q1 - q0).norm();
            if d.is_finite() {
                worst = worst.max(d);
            }
        }
    }
    worst
}

/// Parameter interval `[l0, l1] ⊂ [0, 1]` of the camera-frame segment `a + l (b − a)` inside
/// the frustum `x/z ∈ [fov0, fov1]`, `y/z ∈ [fov2, fov3]`, `z ≥ near`.
fn clip_to_frustum(
    a: &Vector3<f64>,
    b: &Vector3<f64>,
    fov: [f64; 4],
    near: f64,
) -> Option<(f64, f64)> {
    // Half-spaces g(p) ≥ 0.
    let g = |p: &Vector3<f64>| {
        [
            p.z - near,
            p.x - fov[0] * p.z,
            fov[1] * p.z - p.x,
            p.y - fov[2] * p.z,
            fov[3] * p.z - p.y,
        ]
    };
    let (ga, gb) = (g(a), g(b));
    let (mut l0, mut l1) = (0.0_f64, 1.0_f64);
    for (ga, gb) in ga.into_iter().zip(gb) {
        if ga < 0.0 && gb < 0.0 {
            return None;
        }
        if ga < 0.0 {
            l0 = l0.max(ga / (ga - gb));
        } else if gb < 0.0 {
            l1 = l1.min(ga / (ga - gb));
        }
    }
    (l1 > l0).then_some((l0, l1))
}

#[cfg(test)]
mod tests {
    use rand::Rng;

    use super::*;

    #[test]
    fn bucketed_event_sort_equals_a_plain_sort() {
        let mut rng = stream(1, Purpose::EventNoise, &[]);
        let mut ev: Vec<SimEvent> = (0..20_000)
            .map(|_| SimEvent {
                t_ns: rng.random_range(-1000..50_000_000),
                x: rng.random_range(0..4).max(rng.random_range(0..2) * 2000),
                y: rng.random_range(0..4).max(rng.random_range(0..2) * 1000),
                polarity: rng.random(),
            })
            .collect();
        // the packed key orders as the tuple it packs
        let mut expect = ev.clone();
        expect.sort_by_key(|e| (e.t_ns, e.y, e.x, e.polarity));
        sort_events(&mut ev, &mut Vec::new());
        assert_eq!(ev, expect);
        // spans beyond the packed path's 2^31 ns, and full-range coordinates on it
        for (span, max_xy) in [(1_i64 << 40, 7), (40_000_000, u16::MAX)] {
            let mut ev: Vec<SimEvent> = (0..20_000)
                .map(|_| SimEvent {
                    t_ns: rng.random_range(-span / 2..span / 2),
                    x: rng.random_range(0..=max_xy),
                    y: rng.random_range(0..=max_xy),
                    polarity: rng.random(),
                })
                .collect();
            let mut expect = ev.clone();
            expect.sort_by_key(|e| (e.t_ns, e.y, e.x, e.polarity));
            sort_events(&mut ev, &mut Vec::new());
            assert_eq!(ev, expect, "span {span} ns");
        }
    }

    #[test]
    fn frustum_clipping() {
        let fov = [-0.5, 0.5, -0.4, 0.4];
        let a = Vector3::new(0.0, 0.0, 1.0);
        assert_eq!(
            clip_to_frustum(&a, &Vector3::new(0.0, 0.0, 2.0), fov, 0.05),
            Some((0.0, 1.0))
        );
        // Half the segment leaves through x/z = 0.5.
        let (l0, l1) =
            clip_to_frustum(&a, &Vector3::new(1.0, 0.0, 1.0), fov, 0.05).expect("partly inside");
        assert!(l0 == 0.0 && (l1 - 0.5).abs() < 1e-12);
        assert!(
            clip_to_frustum(
                &Vector3::new(0.0, 0.0, -1.0),
                &Vector3::new(0.0, 0.0, -2.0),
                fov,
                0.05
            )
            .is_none()
        );
    }
}
