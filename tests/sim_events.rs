//! Event-camera simulator checks: event counts for a moving edge, event positions on the
//! projected scene edges, noise rates, refractory period, laser spots, determinism.

use nalgebra::{
    Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector2, Vector3,
};
use rigcal::events::hysteresis::{PolarityHistory, late_run_ends};
use rigcal::sim::camera_model::CameraProjection;
use rigcal::sim::{
    Body, EventCameraConfig, EventCameraSim, EventStats, Harmonic, LaserSpot, Material, Motion,
    Pinhole, RigCamera, Scene, Segment, Surface, Texture, Trajectory,
};
use rigcal::sources::EventChunk;

/// Camera looking along world +x (camera z = world x, camera x = world −y, camera y = world −z).
fn look_along_x(at: Vector3<f64>) -> Isometry3<f64> {
    let r = Matrix3::from_columns(&[-Vector3::y(), -Vector3::z(), Vector3::x()]);
    Isometry3::from_parts(
        Translation3::from(at),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r)),
    )
}

/// A huge wall at world x = 3 with a single vertical albedo step at world y = 0
/// (y < 0: `left`, y > 0: `right`).
fn step_wall(left: f64, right: f64) -> Scene {
    let mut s = Scene::new();
    s.add_surface(Surface {
        body: Body::World,
        origin: Point3::new(3.0, -20.0, -20.0),
        u_axis: nalgebra::Unit::new_normalize(Vector3::y()),
        v_axis: nalgebra::Unit::new_normalize(Vector3::z()),
        size: [40.0, 40.0],
        material: Material::textured(Texture::Stripes {
            period_m: 100.0,
            stripe_width_m: 50.0,
            offset_m: 20.0,
            along_u: false,
            background: left,
            stripe: right,
        }),
    });
    s
}

/// Camera translating along world y by `amp·sin(2π f τ)` over a quarter period (monotone).
fn lateral_motion(duration: f64, amp: f64) -> Trajectory {
    oscillation(duration, amp, 0.25)
}

/// Camera translating along world y by `amp·sin(2π·cycles·τ/duration)`; with whole cycles the
/// edge sweeps back and forth over the same pixels.
fn oscillation(duration: f64, amp: f64, cycles: f64) -> Trajectory {
    Trajectory::new(vec![Segment {
        start_s: 0.0,
        end_s: duration,
        base: look_along_x(Vector3::new(0.0, 0.0, 0.0)),
        motion: Motion::Oscillation {
            // Camera x = world −y, so translate along camera x.
            translation: [
                vec![Harmonic {
                    amplitude: amp,
                    frequency_hz: cycles / duration,
                    phase_rad: 0.0,
                }],
                vec![],
                vec![],
            ],
            rotation: [vec![], vec![], vec![]],
            ramp_s: 0.0,
        },
    }])
    .expect("one valid segment")
}

struct Events {
    x: Vec<u16>,
    y: Vec<u16>,
    t: Vec<i64>,
    p: Vec<bool>,
}

fn run(
    cam: &dyn CameraProjection,
    config: EventCameraConfig,
    scene: &Scene,
    rig: &Trajectory,
    duration: f64,
    spots: &[LaserSpot],
) -> (Events, EventStats) {
    let sim = EventCameraSim {
        camera: cam,
        t_rig_cam: Isometry3::identity(),
        config,
        index: 0,
    };
    let mut ev = Events {
        x: vec![],
        y: vec![],
        t: vec![],
        p: vec![],
    };
    let stats = sim.simulate(scene, rig, duration, spots, &mut |c| {
        ev.x.extend_from_slice(&c.x);
        ev.y.extend_from_slice(&c.y);
        ev.t.extend_from_slice(&c.t_ns);
        ev.p.extend_from_slice(&c.polarity);
    });
    assert!(
        ev.t.windows(2).all(|w| w[0] <= w[1]),
        "events out of time order"
    );
    (ev, stats)
}

fn ideal(c: f64) -> EventCameraConfig {
    EventCameraConfig {
        contrast_on: c,
        contrast_off: c,
        ..EventCameraConfig::default()
    }
    .ideal()
}

#[test]
fn moving_edge_gives_contrast_over_threshold_events_per_pixel_from_a_random_reference() {
    let cam = Pinhole::centred(300.0, [160, 120]);
    let scene = step_wall(0.2, 0.8);
    let (duration, amp) = (0.2, 0.1); // edge moves f·amp/Z = 10 px
    let rig = lateral_motion(duration, amp);
    let c = 0.3;
    let (ev, stats) = run(&cam, ideal(c), &scene, &rig, duration, &[]);
    // Both sides share the normal, so the shading factor k cancels but for the dark floor.
    let l = scene.lighting;
    let k =
        l.ambient + (1.0 - l.ambient) * Vector3::new(-1.0, 0.0, 0.0).dot(&l.towards_light).max(0.0);
    let dl = ((0.8 * k + 0.005) / (0.2 * k + 0.005)).ln();
    let per_pixel = (dl / c).floor() as usize;
    assert!(per_pixel >= 3);
    // Each pixel starts at a residual uniform over (−C, C) (the level of its last event before
    // the recording is unknown), so a crossing of |ΔL| fires ⌊|ΔL|/C + u⌋ times, u uniform over
    // (−1, 1): ⌊|ΔL|/C⌋ − 1 … ⌊|ΔL|/C⌋ + 1 times, |ΔL|/C − ½ on average.
    let mean_per_pixel = dl / c - 0.5;
    // Edge image column: x = cx + f·(−y_edge − (−cam_y))/Z ... the camera moves +x_cam by amp, so
    // the edge moves from cx to cx − f·amp/3.
    let x0 = cam.cx;
    let x1 = cam.cx - 300.0 * amp / 3.0;
    let cols = (x1.ceil() as i64..=x0.floor() as i64).count();
    let pixels = 120 * cols;
    let expected = pixels as f64 * mean_per_pixel;
    let n = ev.t.len();
    // one column of slack for the edge's end columns, and 4σ of the counts' spread (σ ≤ 0.71)
    let slack = 120.0 * (per_pixel + 1) as f64 + 4.0 * 0.71 * (pixels as f64).sqrt();
    assert!(
        (n as f64 - expected).abs() <= slack,
        "{n} events, expected {expected:.0} ({cols} columns x 120 rows x {mean_per_pixel:.2}); \
         {stats:?}"
    );
    // World y > 0 (bright) images left of the edge (camera x = world −y). The camera moves
    // along +x_cam, so the edge moves left and the pixels it passes go bright → dark: all OFF.
    assert!(ev.p.iter().all(|p| !*p), "all events OFF");
    // Every pixel crossed fired ⌊|ΔL|/C⌋ − 1 … ⌊|ΔL|/C⌋ + 1 times, and all three counts occur.
    let mut count = vec![0usize; 160 * 120];
    for i in 0..n {
        count[ev.y[i] as usize * 160 + ev.x[i] as usize] += 1;
    }
    let fired: Vec<usize> = count.into_iter().filter(|c| *c > 0).collect();
    assert!(
        fired
            .iter()
            .all(|c| (per_pixel - 1..=per_pixel + 1).contains(c)),
        "counts outside {}..={}",
        per_pixel - 1,
        per_pixel + 1
    );
    for k in per_pixel - 1..=per_pixel + 1 {
        assert!(fired.contains(&k), "no pixel fired {k} times");
    }
}

#[test]
fn events_lie_on_projected_edges_within_blur_and_jitter() {
    let cam = Pinhole::centred(300.0, [160, 120]);
    let scene = step_wall(0.15, 0.9);
    let (duration, amp) = (0.2, 0.1);
    let rig = lateral_motion(duration, amp);
    let jitter = 20e-6;
    let cfg = EventCameraConfig {
        jitter_sigma_s: jitter,
        ..ideal(0.2)
    };
    let (ev, _) = run(&cam, cfg, &scene, &rig, duration, &[]);
    assert!(ev.t.len() > 1000);
    let blur = 0.5 * 3f64.sqrt() / std::f64::consts::PI * 99f64.ln();
    let mut within_1px = 0;
    for i in 0..ev.t.len() {
        let t = ev.t[i] as f64 * 1e-9;
        let p_cam = rig.pose(t).inverse() * Point3::new(3.0, 0.0, 0.0);
        let edge_x = cam.project(&p_cam.coords).expect("edge in front").x;
        // Edge speed bounds the jitter's displacement: ≤ (2π f amp) f_px / Z.
        let speed = std::f64::consts::TAU * 0.25 / duration * amp * 300.0 / 3.0;
        let d = (ev.x[i] as f64 - edge_x).abs();
        assert!(
            d <= blur + 5.0 * jitter * speed + 0.05,
            "event {i} is {d} px off the edge"
        );
        if d <= 1.0 {
            within_1px += 1;
        }
    }
    assert!(within_1px as f64 > 0.9 * ev.t.len() as f64);
}

#[test]
fn events_lie_on_projected_edges_of_the_demo_room() {
    let cam = Pinhole::centred(250.0, [346, 260]);
    let scene = Scene::demo_room();
    let base = look_along_x(Vector3::new(-0.5, 0.0, 1.05));
    let rig = Trajectory::calibration_sweep(base, 0.0, 6.0, 0.4, 0.5);
    let (t0, dur) = (2.0, 0.1);
    // Start the simulation 2 s into the sweep by shifting the segments.
    let sim_rig = Trajectory::new(
        rig.segments()
            .iter()
            .map(|s| Segment {
                start_s: s.start_s - t0,
                end_s: s.end_s - t0,
                ..s.clone()
            })
            .collect(),
    )
    .expect("shifted segments stay contiguous");
    let (ev, stats) = run(&cam, ideal(0.2), &scene, &sim_rig, dur, &[]);
    assert!(ev.t.len() > 2000, "{stats:?}");
    let blur = 0.5 * 3f64.sqrt() / std::f64::consts::PI * 99f64.ln();
    let mut far = 0;
    for i in (0..ev.t.len()).step_by(3) {
        let t = ev.t[i] as f64 * 1e-9;
        let t_cam_world = sim_rig.pose(t).inverse();
        let t_cam_target = t_cam_world * scene.body_pose(Body::Target, t);
        let q = Vector2::new(ev.x[i] as f64, ev.y[i] as f64);
        let mut best = f64::INFINITY;
        for e in scene.edges() {
            let iso = if e.body == Body::World {
                t_cam_world
            } else {
                t_cam_target
            };
            let (a, b) = (iso * e.a, iso * e.b);
            // A pinhole maps the segment (clipped to z > 0.05) to a 2-D segment.
            let (mut a, mut b) = (a.coords, b.coords);
            if a.z < 0.05 && b.z < 0.05 {
                continue;
            }
            if a.z < 0.05 {
                a += (b - a) * ((0.05 - a.z) / (b.z - a.z));
            } else if b.z < 0.05 {
                b += (a - b) * ((0.05 - b.z) / (a.z - b.z));
            }
            let (Some(u), Some(v)) = (cam.project(&a), cam.project(&b)) else {
                continue;
            };
            let d = v - u;
            let s = ((q - u).dot(&d) / d.norm_squared().max(1e-12)).clamp(0.0, 1.0);
            best = best.min((u + d * s - q).norm());
        }
        if best > blur + 0.1 {
            far += 1;
        }
    }
    let checked = ev.t.len().div_ceil(3);
    assert!(
        far == 0,
        "{far} of {checked} events farther than {} px from every edge",
        blur + 0.1
    );
}

#[test]
fn events_follow_lens_distortion() {
    // Strong barrel distortion: straight edges image as curves; events must follow the curves.
    let params = [250.0, 250.0, 172.5, 129.5, -0.3, 0.08, 0.0, 0.0, 0.0];
    let cam = RigCamera::from_kalibr("pinhole-radtan", &params, [346, 260]).expect("valid model");
    let scene = Scene::demo_room();
    let base = look_along_x(Vector3::new(-0.5, 0.0, 1.05));
    let rig = Trajectory::calibration_sweep(base, 0.0, 6.0, 0.4, 0.5);
    let t0 = 2.0;
    let sim_rig = Trajectory::new(
        rig.segments()
            .iter()
            .map(|s| Segment {
                start_s: s.start_s - t0,
                end_s: s.end_s - t0,
                ..s.clone()
            })
            .collect(),
    )
    .expect("shifted segments stay contiguous");
    let (ev, stats) = run(&cam, ideal(0.2), &scene, &sim_rig, 0.05, &[]);
    assert!(ev.t.len() > 1000, "{stats:?}");
    let blur = 0.5 * 3f64.sqrt() / std::f64::consts::PI * 99f64.ln();
    let (mut far, mut checked) = (0, 0);
    for i in (0..ev.t.len()).step_by(97) {
        let t = ev.t[i] as f64 * 1e-9;
        let t_cam_world = sim_rig.pose(t).inverse();
        let t_cam_target = t_cam_world * scene.body_pose(Body::Target, t);
        let q = Vector2::new(ev.x[i] as f64, ev.y[i] as f64);
        let mut best = f64::INFINITY;
        for e in scene.edges() {
            let iso = if e.body == Body::World {
                t_cam_world
            } else {
                t_cam_target
            };
            let (a, b) = (iso * e.a, iso * e.b);
            // Sample the curved image of the segment densely near the event.
            let mut prev: Option<Vector2<f64>> = None;
            for k in 0..=300 {
                let p = a + (b - a) * (k as f64 / 300.0);
                let u = if p.z > 0.05 {
                    cam.project(&p.coords)
                } else {
                    None
                };
                if let (Some(u), Some(v)) = (u, prev) {
                    let d = u - v;
                    let s = ((q - v).dot(&d) / d.norm_squared().max(1e-12)).clamp(0.0, 1.0);
                    best = best.min((v + d * s - q).norm());
                }
                prev = u;
            }
        }
        checked += 1;
        if best > blur + 0.15 {
            far += 1;
        }
    }
    assert!(
        far == 0,
        "{far} of {checked} events off the distorted edges"
    );
}

#[test]
fn noise_rates_match_their_settings() {
    let cam = Pinhole::centred(200.0, [200, 100]);
    let scene = step_wall(0.3, 0.6);
    let rig = Trajectory::fixed(look_along_x(Vector3::zeros()));
    let cfg = EventCameraConfig {
        background_rate_hz: 2.0,
        hot_pixel_fraction: 0.001,
        hot_pixel_rate_hz: 500.0,
        laser_spot_gain: 0.0,
        seed: 5,
        ..EventCameraConfig::default()
    };
    let duration = 1.0;
    let (ev, stats) = run(&cam, cfg, &scene, &rig, duration, &[]);
    assert_eq!(stats.edge_events, 0, "a static scene has no edge events");
    let bg_expect = 2.0 * 200.0 * 100.0 * duration;
    assert!(
        (stats.background_events as f64 - bg_expect).abs() < 5.0 * bg_expect.sqrt(),
        "{stats:?}"
    );
    let hot_expect = 20.0 * 500.0 * duration;
    assert!(
        (stats.hot_pixel_events as f64 - hot_expect).abs() < 5.0 * hot_expect.sqrt(),
        "{stats:?}"
    );
    assert_eq!(
        ev.t.len() as u64,
        stats.background_events + stats.hot_pixel_events
    );
    let on = ev.p.iter().filter(|p| **p).count() as f64;
    let n = ev.t.len() as f64;
    assert!(on > 0.2 * n && on < 0.8 * n);
}

#[test]
fn refractory_period_separates_events_of_a_pixel() {
    let cam = Pinhole::centred(300.0, [160, 120]);
    let scene = step_wall(0.05, 0.95);
    let rig = lateral_motion(0.1, 0.1); // fast edge: events of a crossing are close in time
    let refr = 1e-3;
    let cfg = EventCameraConfig {
        refractory_s: refr,
        ..ideal(0.15)
    };
    let (ev, stats) = run(&cam, cfg, &scene, &rig, 0.1, &[]);
    assert!(stats.refractory_suppressed > 0, "{stats:?}");
    let mut last = vec![i64::MIN / 2; 160 * 120];
    for i in 0..ev.t.len() {
        let p = ev.y[i] as usize * 160 + ev.x[i] as usize;
        assert!(
            ev.t[i] - last[p] >= (refr * 1e9) as i64 - 1,
            "pixel {p}: {} then {}",
            last[p],
            ev.t[i]
        );
        last[p] = ev.t[i];
    }
}

#[test]
fn laser_spots_fire_more_on_more_reflective_surfaces() {
    let cam = Pinhole::centred(200.0, [200, 100]);
    let scene = step_wall(0.5, 0.5);
    let rig = Trajectory::fixed(look_along_x(Vector3::zeros()));
    let spot = |rho: f64, k: usize| LaserSpot {
        t_s: 0.001 + k as f64 * 0.001,
        world: Point3::new(3.0, 0.5 - 0.01 * k as f64, 0.2),
        reflectivity: rho,
        cos_incidence: 1.0,
    };
    let cfg = EventCameraConfig {
        laser_spot_gain: 10.0,
        ..ideal(0.2)
    };
    let cfg = EventCameraConfig {
        laser_spot_gain: 10.0,
        ..cfg
    };
    let low: Vec<LaserSpot> = (0..50).map(|k| spot(0.1, k)).collect();
    let high: Vec<LaserSpot> = (0..50).map(|k| spot(0.9, k)).collect();
    let (ev_low, s_low) = run(&cam, cfg.clone(), &scene, &rig, 0.1, &low);
    let (ev_high, s_high) = run(&cam, cfg, &scene, &rig, 0.1, &high);
    assert!(
        s_high.laser_events > s_low.laser_events,
        "{s_low:?} vs {s_high:?}"
    );
    assert!(s_low.laser_events > 0);
    // Events are at the spots' pixels, ON before OFF.
    for ev in [&ev_low, &ev_high] {
        for i in 0..ev.t.len() {
            let k = ((ev.t[i] as f64 * 1e-9 - 0.0005) / 0.001).floor() as usize;
            let s = spot(0.5, k.min(49));
            let u = cam
                .project(&(rig.pose(0.0).inverse() * s.world).coords)
                .expect("in view");
            assert!(
                (ev.x[i] as f64 - u.x).abs() <= 0.5 + 1e-9
                    && (ev.y[i] as f64 - u.y).abs() <= 0.5 + 1e-9
            );
        }
    }
    // A spot hidden from the camera (behind the wall) makes no events.
    let cfg_hidden = EventCameraConfig {
        laser_spot_gain: 10.0,
        ..ideal(0.2)
    };
    let hidden = [LaserSpot {
        world: Point3::new(4.0, 0.0, 0.0),
        ..spot(0.9, 0)
    }];
    let (_, s_hidden) = run(&cam, cfg_hidden, &scene, &rig, 0.1, &hidden);
    assert_eq!(s_hidden.laser_events, 0);
}

#[test]
fn output_is_identical_across_thread_counts() {
    let cam = Pinhole::centred(200.0, [200, 150]);
    let scene = Scene::demo_room();
    let base = look_along_x(Vector3::new(-0.5, 0.0, 1.05));
    let rig = Trajectory::calibration_sweep(base, 0.0, 4.0, 0.4, 0.5);
    let cfg = EventCameraConfig {
        background_rate_hz: 1.0,
        hot_pixel_fraction: 1e-3,
        seed: 3,
        block_s: 0.01,
        ..EventCameraConfig::default()
    };
    let go = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("a thread pool");
        pool.install(|| {
            let (ev, stats) = run(&cam, cfg.clone(), &scene, &rig, 0.08, &[]);
            (ev.t, ev.x, ev.y, ev.p, stats)
        })
    };
    let a = go(1);
    let b = go(3);
    assert!(a.0.len() > 100);
    assert_eq!(a.4, b.4);
    assert!(a.0 == b.0 && a.1 == b.1 && a.2 == b.2 && a.3 == b.3);
}

/// The pixel model's hysteresis, which real DVS pixels share: a pixel whose last event had
/// the other polarity holds a reference up to one threshold on the far side, so the next
/// crossing fires its first event one threshold late and every event of that run trails the
/// moving edge. Without the run's last event the rest sits on the edge. This is the source of
/// the per-edge, per-direction line offsets behind the demo's principal-point bias (see the
/// README's accuracy notes).
#[test]
fn runs_after_an_opposite_event_trail_the_edge_by_one_threshold() {
    let cam = Pinhole::centred(300.0, [160, 120]);
    let scene = step_wall(0.3, 0.6);
    let duration = 0.8;
    let rig = oscillation(duration, 0.1, 3.0);
    let cfg = EventCameraConfig {
        seed: 3,
        ..EventCameraConfig::default()
    };
    let (ev, _) = run(&cam, cfg, &scene, &rig, duration, &[]);
    let n = ev.t.len();
    assert!(n > 10_000, "{n} events");
    // Per event, in time order: does its run (same-polarity events of its pixel in a row)
    // follow an event of the other polarity, and is it that run's last event?
    let (chunk, after_opposite) = chunk_with_history(&ev, 160, 120);
    let late = late_run_ends(&chunk, &after_opposite, 160, 120);
    let edge_x = |t: f64| {
        let p_cam = rig.pose(t).inverse() * Point3::new(3.0, 0.0, 0.0);
        cam.project(&p_cam.coords).expect("edge in front").x
    };
    // Mean distance behind the moving edge (px) of the events after an opposite one: all of
    // them, and without each run's last event.
    let (mut all, mut kept) = ((0.0, 0usize), (0.0, 0usize));
    for i in 0..n {
        let t = ev.t[i] as f64 * 1e-9;
        let v = (edge_x(t + 1e-5) - edge_x(t - 1e-5)) / 2e-5;
        let behind = (ev.x[i] as f64 - edge_x(t)) * -v.signum();
        if !after_opposite[i] || v.abs() < 5.0 || behind.abs() > 3.0 {
            continue;
        }
        all = (all.0 + behind, all.1 + 1);
        if !late[i] {
            kept = (kept.0 + behind, kept.1 + 1);
        }
    }
    assert!(all.1 > 10_000 && kept.1 > 3_000, "{all:?} {kept:?}");
    let (all, kept) = (all.0 / all.1 as f64, kept.0 / kept.1 as f64);
    // measured: 0.266 px behind; 0.007 px without the last events
    assert!(all > 0.15, "runs after an opposite event trail by {all} px");
    assert!(kept.abs() < 0.03, "without their last events: {kept} px");
}

/// `ev` as an [`EventChunk`], with each event's [`PolarityHistory::observe`] flag (does its
/// run follow an event of the other polarity?) on a `width × height` sensor.
fn chunk_with_history(ev: &Events, width: u32, height: u32) -> (EventChunk, Vec<bool>) {
    let mut history = PolarityHistory::new(width, height);
    let mut chunk = EventChunk::default();
    let mut after = Vec::with_capacity(ev.t.len());
    for i in 0..ev.t.len() {
        after.push(history.observe(ev.x[i], ev.y[i], ev.p[i]));
        chunk.push(ev.x[i], ev.y[i], ev.t[i], ev.p[i]);
    }
    (chunk, after)
}

/// Mean distance behind the moving edge (px) of the events `keep` selects, over events of
/// `ev` within 3 px of the step edge of `step_wall` while it moves faster than 5 px/s, with the
/// count.
fn mean_behind(ev: &Events, keep: &[bool], cam: &Pinhole, rig: &Trajectory) -> (f64, usize) {
    let edge_x = |t: f64| {
        let p_cam = rig.pose(t).inverse() * Point3::new(3.0, 0.0, 0.0);
        cam.project(&p_cam.coords).expect("edge in front").x
    };
    let (mut sum, mut n) = (0.0, 0usize);
    for (i, &kept) in keep.iter().enumerate().take(ev.t.len()) {
        let t = ev.t[i] as f64 * 1e-9;
        let v = (edge_x(t + 1e-5) - edge_x(t - 1e-5)) / 2e-5;
        let behind = (ev.x[i] as f64 - edge_x(t)) * -v.signum();
        if kept && v.abs() >= 5.0 && behind.abs() <= 3.0 {
            sum += behind;
            n += 1;
        }
    }
    (sum / n.max(1) as f64, n)
}

/// One edge swept back and forth over the same pixels: every crossing follows the other
/// polarity with the reference a whole threshold away, so without each run's last event the
/// events are centred, while the runs' middles trail — the case where `drop_late_runs` is
/// the better choice (the demo box is the opposite case; see `events::hysteresis`). Run
/// middles keep a quarter of a high-contrast edge's events.
#[test]
fn run_middles_and_late_run_ends_on_one_edge_swept_back_and_forth() {
    use rigcal::events::hysteresis::{RUN_GAP_NS, run_middles};
    let cam = Pinhole::centred(300.0, [160, 120]);
    let duration = 0.8;
    let rig = oscillation(duration, 0.1, 3.0);
    for (dark, bright) in [(0.1, 0.6), (0.3, 0.6)] {
        let cfg = EventCameraConfig {
            seed: 3,
            ..EventCameraConfig::default()
        };
        let (ev, _) = run(&cam, cfg, &step_wall(dark, bright), &rig, duration, &[]);
        let n = ev.t.len();
        let (chunk, after) = chunk_with_history(&ev, 160, 120);
        let not_late: Vec<bool> = late_run_ends(&chunk, &after, 160, 120)
            .into_iter()
            .map(|l| !l)
            .collect();
        let middles = run_middles(&chunk, &after, 160, 120, RUN_GAP_NS);
        let (dropped, _) = mean_behind(&ev, &not_late, &cam, &rig);
        let (mid, kept) = mean_behind(&ev, &middles, &cam, &rig);
        println!(
            "albedo {dark} | {bright}: behind the edge without late run ends {dropped:+.3} px, \
             run middles {mid:+.3} px ({kept} of {n} events)"
        );
        // measured: 0.1 | 0.6: +0.012 / +0.071 px, 21705 of 87888 events;
        //           0.3 | 0.6: +0.041 / +0.245 px
        assert!(
            dropped.abs() < 0.06,
            "without late run ends: {dropped:+.3} px"
        );
        if dark < 0.2 {
            assert!(mid.abs() < 0.1, "run middles {mid:+.3} px behind the edge");
            assert!(kept * 3 < n, "run middles kept {kept} of {n} events");
        } else {
            assert!(mid > 0.15, "run middles {mid:+.3} px: no longer trailing?");
        }
    }
}
