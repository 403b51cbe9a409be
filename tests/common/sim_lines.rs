//! Line-extraction accuracy on simulator recordings (`rigcal::sim`): an EVK4 with the demo's
//! radtan lens moving in front of a box whose faces have different albedos, events from the
//! event-camera simulator, truth from the box edges projected at mid-window. Shared by
//! `tests/lines_sim.rs` (bounds) and `examples/line_accuracy.rs` (the table).
//!
//! Truth: each of the 12 box edges is sampled at 81 points; a sample is visible when it
//! projects into the image and the ray from the camera centre reaches it unobstructed. The
//! visible samples, projected through the *pinhole* (ideal pixels), give the true segment.
//! Detections are compared after [`rigcal::events::DetectedLine::undistorted_at`] with the
//! true intrinsics, at mid-window, so lens distortion does not count as error.
#![allow(dead_code)]

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector2, Vector3};
use rigcal::events::window::Window;
use rigcal::events::{LineParams, detect_lines};
use rigcal::geometry::camera::CameraModel;
use rigcal::sim::{
    Body, EventCameraConfig, EventCameraSim, Material, RigCamera, Scene, Trajectory,
};
use rigcal::sources::EventChunk;

/// The scene, camera and rig motion of the experiment.
pub struct SimSetup {
    pub scene: Scene,
    pub camera: RigCamera,
    pub rig: Trajectory,
}

pub fn setup() -> SimSetup {
    let mut scene = Scene::new();
    let m = Material::uniform;
    scene.add_box(
        Body::World,
        Isometry3::from_parts(
            Translation3::new(-0.25, -0.15, 1.6),
            UnitQuaternion::from_euler_angles(0.45, 0.55, 0.1),
        ),
        [0.5, 0.35, 0.3],
        [m(0.9), m(0.15), m(0.45), m(0.25), m(0.7), m(0.3)],
    );
    let camera = RigCamera::from_kalibr(
        "pinhole-radtan",
        &[1646.0, 1647.6, 637.5, 361.0, -0.08, 0.02, 2e-4, -1e-4, 0.0],
        [1280, 720],
    )
    .expect("valid demo intrinsics");
    let rig = Trajectory::calibration_sweep(Isometry3::identity(), 0.05, 2.0, 0.2, 0.2);
    SimSetup { scene, camera, rig }
}

/// The simulator's default noise scaled by `level` (1 = default): pixel mismatch, timing
/// jitter, background activity, hot pixels.
pub fn noise(level: f64, seed: u64) -> EventCameraConfig {
    let d = EventCameraConfig::default();
    EventCameraConfig {
        contrast_sigma: d.contrast_sigma * level,
        jitter_sigma_s: d.jitter_sigma_s * level,
        background_rate_hz: d.background_rate_hz * level,
        hot_pixel_fraction: d.hot_pixel_fraction * level,
        laser_spot_gain: 0.0,
        seed,
        ..d
    }
}

/// Events of `[t0, t1)` seconds.
pub fn simulate(s: &SimSetup, config: EventCameraConfig, t0: f64, t1: f64) -> EventChunk {
    let sim = EventCameraSim {
        camera: &s.camera,
        t_rig_cam: Isometry3::identity(),
        config,
        index: 0,
    };
    let mut all = EventChunk::default();
    let (a, b) = ((t0 * 1e9) as i64, (t1 * 1e9) as i64);
    sim.simulate(&s.scene, &s.rig, t1, &[], &mut |c| {
        for i in 0..c.len() {
            if c.t_ns[i] >= a && c.t_ns[i] < b {
                all.push(c.x[i], c.y[i], c.t_ns[i], c.polarity[i]);
            }
        }
    });
    all
}

/// A true segment in ideal pixels.
#[derive(Clone, Copy, Debug)]
pub struct TrueSegment {
    /// Index of the scene edge.
    pub edge: usize,
    /// |log radiance ratio| across the edge at its midpoint (3 px to either side).
    pub log_contrast: f64,
    pub a: [f64; 2],
    pub b: [f64; 2],
}

impl TrueSegment {
    pub fn length(&self) -> f64 {
        (self.b[0] - self.a[0]).hypot(self.b[1] - self.a[1])
    }
    /// `[a, b, c]`, `a² + b² = 1`.
    pub fn line(&self) -> [f64; 3] {
        let d = [self.b[0] - self.a[0], self.b[1] - self.a[1]];
        let n = [-d[1] / self.length(), d[0] / self.length()];
        [n[0], n[1], -(n[0] * self.a[0] + n[1] * self.a[1])]
    }
}

/// The simulator's default dark radiance (see `EventCameraConfig::dark_radiance`).
const DARK_RADIANCE: f64 = 0.005;

/// The visible parts of the box edges at `t` seconds, in ideal pixels.
pub fn true_segments(s: &SimSetup, t: f64) -> Vec<TrueSegment> {
    let t_world_cam = s.rig.pose(t);
    let t_cam_world = t_world_cam.inverse();
    let centre = t_world_cam * Point3::origin();
    let posed = s.scene.at(t);
    let k = s.camera.model.pinhole();
    let [w, h] = s.camera.resolution;
    let mut out = Vec::new();
    for (ei, e) in s.scene.edges().iter().enumerate() {
        let iso = s.scene.body_pose(e.body, t);
        let (a, b) = (iso * e.a, iso * e.b);
        let mut vis: Vec<[f64; 2]> = Vec::new();
        for j in 0..=80 {
            let p = a + (b - a) * (j as f64 / 80.0);
            let pc = t_cam_world * p;
            let Some(raw) = s.camera.model.project(&pc.coords) else {
                continue;
            };
            if raw.x < 0.0 || raw.y < 0.0 || raw.x > w as f64 - 1.0 || raw.y > h as f64 - 1.0 {
                continue;
            }
            let d: Vector3<f64> = p - centre;
            let dist = d.norm();
            if posed.cast(&centre, &d, 1e-6, dist - 2e-3).is_some() {
                continue;
            }
            let ideal = k.to_pixel(&Vector2::new(pc.x / pc.z, pc.y / pc.z));
            vis.push([ideal.x, ideal.y]);
        }
        if vis.len() >= 2 {
            let (p, q) = (vis[0], vis[vis.len() - 1]);
            let len = (q[0] - p[0]).hypot(q[1] - p[1]).max(1e-9);
            let n = [-(q[1] - p[1]) / len, (q[0] - p[0]) / len];
            let m = [(p[0] + q[0]) / 2.0, (p[1] + q[1]) / 2.0];
            let side = |sgn: f64| {
                let px = Vector2::new(m[0] + sgn * 3.0 * n[0], m[1] + sgn * 3.0 * n[1]);
                let xn = k.to_normalized(&px);
                let dir = t_world_cam.rotation * Vector3::new(xn.x, xn.y, 1.0);
                posed.radiance_along(&centre, &dir) + DARK_RADIANCE
            };
            let log_contrast = (side(1.0) / side(-1.0)).ln().abs();
            out.push(TrueSegment {
                edge: ei,
                log_contrast,
                a: vis[0],
                b: vis[vis.len() - 1],
            });
        }
    }
    out
}

/// Scores of one or more windows.
#[derive(Clone, Copy, Debug, Default)]
pub struct SimScore {
    /// True segments ≥ `min_len` px.
    pub edges: usize,
    /// Of those, matched by a detection.
    pub matched_edges: usize,
    /// Detections.
    pub detections: usize,
    /// Detections matching some true segment (any length).
    pub correct: usize,
    /// Σ squared perpendicular distances and their count (matched detections of long edges).
    pub sum_d2: f64,
    pub n_d2: usize,
    /// Largest angle error of a matched detection, degrees.
    pub worst_angle_deg: f64,
    /// The same over detections at least `min_len` px long themselves (a short fragment of a
    /// long edge has a shorter lever arm).
    pub worst_angle_long_deg: f64,
}

impl SimScore {
    pub fn recall(&self) -> f64 {
        self.matched_edges as f64 / self.edges.max(1) as f64
    }
    pub fn precision(&self) -> f64 {
        self.correct as f64 / self.detections.max(1) as f64
    }
    pub fn rms_px(&self) -> f64 {
        (self.sum_d2 / self.n_d2.max(1) as f64).sqrt()
    }
    pub fn add(&mut self, o: &SimScore) {
        self.edges += o.edges;
        self.matched_edges += o.matched_edges;
        self.detections += o.detections;
        self.correct += o.correct;
        self.sum_d2 += o.sum_d2;
        self.n_d2 += o.n_d2;
        self.worst_angle_deg = self.worst_angle_deg.max(o.worst_angle_deg);
        self.worst_angle_long_deg = self.worst_angle_long_deg.max(o.worst_angle_long_deg);
    }
}

/// Detects the window `[t0, t1)` and scores it against the truth at mid-window.
pub fn score_window(
    s: &SimSetup,
    level: f64,
    seed: u64,
    t0: f64,
    t1: f64,
    min_len: f64,
) -> SimScore {
    let chunk = simulate(s, noise(level, seed), t0, t1);
    let params = LineParams::for_sensor(1280, 720);
    let w = Window {
        range: 0..chunk.len(),
        t_start_ns: (t0 * 1e9) as i64,
        t_end_ns: (t1 * 1e9) as i64,
    };
    let out = detect_lines(&chunk, &w, 0, &params).expect("simulated events are valid");
    let t_mid = (w.t_start_ns + w.t_end_ns) / 2;
    let truth = true_segments(s, t_mid as f64 * 1e-9);
    let dets: Vec<_> = out
        .lines
        .iter()
        .filter_map(|l| l.undistorted_at(&s.camera.model, t_mid, &params))
        .collect();
    let mut sc = SimScore {
        detections: out.lines.len(),
        ..Default::default()
    };
    // A detection matches a true segment: normals within 2°, its midpoint within 3 px of the
    // true line and inside the true segment's extent.
    let matches = |d: &rigcal::events::ImageLine, t: &TrueSegment| -> Option<f64> {
        let tl = t.line();
        let cross = (d.coeffs[0] * tl[1] - d.coeffs[1] * tl[0]).abs().min(1.0);
        let ang = cross.asin().to_degrees();
        let m = d.midpoint();
        let off = (tl[0] * m[0] + tl[1] * m[1] + tl[2]).abs();
        let dir = [-tl[1], tl[0]];
        let s = |p: [f64; 2]| dir[0] * p[0] + dir[1] * p[1];
        let (lo, hi) = (s(t.a).min(s(t.b)), s(t.a).max(s(t.b)));
        (ang < 2.0 && off < 3.0 && s(m) > lo - 3.0 && s(m) < hi + 3.0).then_some(ang)
    };
    // Normal displacement of each true line over the window (px): an edge sliding along
    // itself fires (almost) no events.
    let (tr0, tr1) = (true_segments(s, t0), true_segments(s, t1));
    let moved: Vec<f64> = truth
        .iter()
        .map(|t| {
            let find = |v: &[TrueSegment]| v.iter().find(|x| x.edge == t.edge).copied();
            match (find(&tr0), find(&tr1)) {
                (Some(a), Some(b)) => {
                    let la = a.line();
                    let m = [(b.a[0] + b.b[0]) / 2.0, (b.a[1] + b.b[1]) / 2.0];
                    (la[0] * m[0] + la[1] * m[1] + la[2]).abs()
                }
                _ => f64::INFINITY,
            }
        })
        .collect();
    // An edge counts for recall when it can fire: at least `min_len` px, a log contrast above
    // the simulator's 0.25 threshold (with margin for pixel mismatch) and at least 2 px of
    // normal motion over the window. Detections of any true edge count as correct.
    let counts =
        |i: usize| truth[i].length() >= min_len && truth[i].log_contrast >= 0.35 && moved[i] >= 2.0;
    sc.edges = (0..truth.len()).filter(|&i| counts(i)).count();
    let mut matched = vec![false; truth.len()];
    for d in &dets {
        let mut ok = false;
        for (ti, t) in truth.iter().enumerate() {
            let Some(ang) = matches(d, t) else { continue };
            ok = true;
            matched[ti] = true;
            if counts(ti) {
                if std::env::var_os("SIM_LINES_VERBOSE").is_some() {
                    eprintln!(
                        "  detection of edge {:2} (len {:5.0}, det len {:5.0}): angle {:.3}°",
                        t.edge,
                        t.length(),
                        d.length(),
                        ang
                    );
                }
                sc.worst_angle_deg = sc.worst_angle_deg.max(ang);
                if d.length() >= min_len {
                    sc.worst_angle_long_deg = sc.worst_angle_long_deg.max(ang);
                }
                let tl = t.line();
                for j in 0..=10 {
                    let f = j as f64 / 10.0;
                    let [p, q] = d.endpoints;
                    let x = [p[0] + f * (q[0] - p[0]), p[1] + f * (q[1] - p[1])];
                    sc.sum_d2 += (tl[0] * x[0] + tl[1] * x[1] + tl[2]).powi(2);
                    sc.n_d2 += 1;
                }
            }
        }
        sc.correct += ok as usize;
    }
    if std::env::var_os("SIM_LINES_VERBOSE").is_some() {
        for (i, t) in truth.iter().enumerate() {
            eprintln!(
                "  edge {:2} len {:5.0} contrast {:4.2} moved {:6.2} px matched {}",
                t.edge,
                t.length(),
                t.log_contrast,
                moved[i],
                matched[i]
            );
        }
    }
    sc.matched_edges = (0..truth.len())
        .filter(|&i| matched[i] && counts(i))
        .count();
    sc
}
