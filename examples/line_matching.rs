//! Automatic line-to-target matching on synthetic views (issue 7, "Matching").
//!
//! ```text
//! CARGO_TARGET_DIR=/work/wt/release-target cargo run --release --example line_matching
//! ```
//!
//! Each row: 100 random views of the target 1–3 m in front of a 1280×720, f = 1650 px camera
//! (any orientation, centre within ±8° of the optical axis), visible edges projected, clipped,
//! shortened to a random 60–100 % of their length, endpoint noise σ = 0.5 px; then
//! `occluded` visible edges dropped and uniformly random spurious segments (30–400 px) added
//! until they are the given fraction of all detections; the `room` rows add that many edges
//! of a room instead (3-D segments along the axes of one randomly turned frame, 2–6 m away:
//! they share three vanishing points, as floor, wall and door edges do). Views showing fewer
//! than 5 edges are skipped (no match is required there). The matcher gets `K` with the given
//! focal error.
//!
//! Columns: views matched; correct-assignment rate (pairs whose model line, projected with the
//! estimated pose, lies on the true model line's image — up to the target's symmetry);
//! recall (correct pairs / true detections); median and 95th-percentile rotation error (deg,
//! up to symmetry) and translation error (% of the distance); median time per view (ms, one
//! thread).
//!
//! Part 2 runs the real pipeline on simulated raw events: `sim::Recording::demo` (left EVK4,
//! k1 = −0.08 left uncorrected, the box target of `Scene::demo_room` with a checkerboard face
//! and textured walls behind it), 20 ms windows over 0.3–0.7 s of the sweep,
//! `events::detect_lines_in_windows`, `events::tracking::track_lines`, then
//! `init::match_windows` with the guess `K` (true focal length, principal point at the image
//! centre). It prints the matched fraction of windows, the fraction of pairs on the right model
//! edge (the true pose, up to the box symmetry, projects that edge within 8 px of both
//! endpoints) and the pose errors against the simulator's truth.

use std::time::Instant;

use nalgebra::{Isometry3, Matrix3, Translation3, Vector2, Vector3};
use rigcal::events::tracking::{TrackingParams, track_lines};
use rigcal::events::{LineParams, Windowing, detect_lines_in_windows};
use rigcal::geometry::camera::CameraModel;
use rigcal::geometry::{SE3, SO3};
use rigcal::init::{ObservedLine, SequenceOptions, match_windows};
use rigcal::sim::Recording;
use rigcal::sources::EventChunk;

use rigcal::config::TargetShape;
use rigcal::init::{MatchOptions, TargetModel, match_view};
use rigcal::rng::SplitMix64;
use rigcal::testing::line_matching::{
    FOCAL_PX, ViewSpec, assignment_accuracy, k_with_focal, synthetic_view,
};

fn percentile(v: &mut [f64], p: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p).round() as usize]
}

fn row(name: &str, model: &TargetModel, spec: &ViewSpec, focal_error: f64, seed: u64) {
    let guess = k_with_focal(FOCAL_PX * (1.0 + focal_error));
    let opts = MatchOptions::default();
    let mut rng = SplitMix64(seed);
    let (mut attempted, mut matched, mut correct, mut pairs, mut true_lines) = (0, 0, 0, 0, 0);
    let (mut rot, mut trans, mut ms) = (vec![], vec![], vec![]);
    while attempted < 100 {
        let view = synthetic_view(model, spec, &mut rng);
        if view.truth.iter().flatten().count() < 5 {
            continue;
        }
        attempted += 1;
        let start = Instant::now();
        let result = match_view(&view.observed, model, &guess, None, &opts);
        ms.push(start.elapsed().as_secs_f64() * 1e3);
        true_lines += view.truth.iter().flatten().count();
        if let Ok(m) = result {
            let acc = assignment_accuracy(model, &view, &m, &guess);
            matched += 1;
            correct += acc.correct_pairs;
            pairs += acc.pairs;
            rot.push(acc.rotation_deg);
            trans.push(100.0 * acc.translation_rel);
        }
    }
    println!(
        "{name:<13} {:>5.0} % {:>4}  {:>6}/100 {:>8.1} % {:>7.1} % {:>6.2} {:>6.2} {:>6.2} {:>6.2} {:>7.1}",
        100.0 * spec.spurious_fraction,
        spec.occluded_lines,
        matched,
        100.0 * correct as f64 / pairs.max(1) as f64,
        100.0 * correct as f64 / true_lines.max(1) as f64,
        percentile(&mut rot.clone(), 0.5),
        percentile(&mut rot, 0.95),
        percentile(&mut trans.clone(), 0.5),
        percentile(&mut trans, 0.95),
        percentile(&mut ms, 0.5),
    );
}

fn main() {
    let boxed = TargetModel::from_shape(&TargetShape::Box {
        size_m: [0.6, 0.4, 0.3],
    });
    let board = TargetModel::from_shape(&TargetShape::Checkerboard {
        inner_corners: [7, 5],
        square_m: 0.08,
    });
    if std::env::args().nth(1).as_deref() == Some("sim") {
        simulated_pipeline();
        return;
    }
    println!(
        "target        spur. occl. matched  correct   recall  rot50  rot95  tr50%  tr95%  ms/view"
    );
    let spec = |spurious_fraction, occluded_lines| ViewSpec {
        spurious_fraction,
        occluded_lines,
        ..ViewSpec::default()
    };
    // spurious lines that are a room's edges (three shared vanishing points), not random
    let room = |room_lines| ViewSpec {
        spurious_fraction: 0.0,
        room_lines,
        ..ViewSpec::default()
    };
    for (name, model, s, focal, seed) in [
        ("box", &boxed, spec(0.0, 0), 0.0, 1),
        ("box", &boxed, spec(0.3, 0), 0.0, 2),
        ("box", &boxed, spec(0.5, 0), 0.0, 3),
        ("box", &boxed, spec(0.3, 3), 0.0, 4),
        ("box", &boxed, spec(0.5, 3), 0.0, 5),
        ("box f+3%", &boxed, spec(0.3, 0), 0.03, 6),
        ("box f-3%", &boxed, spec(0.5, 3), -0.03, 7),
        ("board 7x5", &board, spec(0.3, 0), 0.0, 8),
        ("board 7x5", &board, spec(0.5, 3), 0.0, 9),
        ("board f+3%", &board, spec(0.3, 0), 0.03, 10),
        ("box room25", &boxed, room(25), 0.0, 11),
        ("box room40", &boxed, room(40), 0.03, 12),
    ] {
        row(name, model, &s, focal, seed);
    }
    simulated_pipeline();
}

fn simulated_pipeline() {
    let mut rec = Recording::demo(1.0, 7);
    rec.event_cameras.truncate(1);
    rec.lidars.clear();
    let cam = &rec.event_cameras[0];
    let [w, h] = cam.camera.resolution;
    let params: Vec<f64> = cam.camera.model.params().iter().copied().collect();
    let k = Matrix3::new(
        params[0],
        0.0,
        (w as f64 - 1.0) / 2.0,
        0.0,
        params[0],
        (h as f64 - 1.0) / 2.0,
        0.0,
        0.0,
        1.0,
    );
    let t0 = Instant::now();
    let chunk = std::sync::Mutex::new(EventChunk::default());
    rec.simulate(
        |_, _| Ok::<(), ()>(()),
        |_| {
            Box::new(|c: &EventChunk| {
                let mut out = chunk.lock().expect("not poisoned");
                for i in 0..c.len() {
                    if (300_000_000..700_000_000).contains(&c.t_ns[i]) {
                        out.push(c.x[i], c.y[i], c.t_ns[i], c.polarity[i]);
                    }
                }
                Ok(())
            })
        },
    )
    .expect("infallible sink");
    let chunk = chunk.into_inner().expect("not poisoned");
    let sim_s = t0.elapsed().as_secs_f64();
    let t1 = Instant::now();
    let mut windows = detect_lines_in_windows(
        &chunk,
        Windowing::Duration { ns: 20_000_000 },
        &LineParams::for_sensor(w, h),
    )
    .expect("valid simulated events");
    track_lines(&mut windows, &TrackingParams::default());
    let detect_s = t1.elapsed().as_secs_f64();
    let observed: Vec<Vec<ObservedLine>> = windows
        .iter()
        .map(|wl| {
            wl.lines
                .iter()
                .map(|l| ObservedLine {
                    id: l.index,
                    a: Vector2::from(l.start.endpoints[0]),
                    b: Vector2::from(l.start.endpoints[1]),
                    support: l.support_count(),
                    track: l.track_id,
                })
                .collect()
        })
        .collect();
    // The demo box: size [0.3, 0.6, 0.4] with its corner at (1.85, −0.3, 0.85) of the target
    // body, so the centred model frame sits at (2.0, 0.0, 1.05).
    let model = TargetModel::from_shape(&TargetShape::Box {
        size_m: [0.3, 0.6, 0.4],
    });
    let t_body_model = Isometry3::from_parts(
        Translation3::new(2.0, 0.0, 1.05),
        nalgebra::UnitQuaternion::identity(),
    );
    let t2 = Instant::now();
    let matches = match_windows(&observed, &model, &k, &SequenceOptions::default());
    let match_s = t2.elapsed().as_secs_f64();
    let (mut matched, mut correct, mut pairs, mut lines) = (0, 0, 0, 0);
    let (mut rot, mut trans) = (vec![], vec![]);
    for (wl, (obs, m)) in windows.iter().zip(observed.iter().zip(&matches)) {
        lines += obs.len();
        let Some(m) = m else {
            if std::env::var_os("VERBOSE").is_some() {
                let scratch = rigcal::init::match_view(obs, &model, &k, None, &Default::default());
                println!(
                    "window {}: {} lines, unmatched: {}",
                    wl.window,
                    obs.len(),
                    scratch
                        .err()
                        .map_or("matched alone".into(), |e| e.to_string())
                );
            }
            continue;
        };
        matched += 1;
        let t_s = wl.t_start_ns as f64 * 1e-9;
        let t_world_cam = rec.rig.pose(t_s) * cam.t_ref_cam;
        let t_world_model = rec.scene.target_motion.pose(t_s) * t_body_model;
        let truth = SE3::from_isometry(&(t_world_cam.inverse() * t_world_model));
        // the symmetric truth closest to the estimate
        let (mut best, mut best_deg) = (truth, f64::INFINITY);
        for s in &model.symmetries {
            let sr = SO3::from_matrix(&s.rotation).expect("a rotation");
            let cand = truth * SE3::from_parts(sr, Vector3::zeros());
            let deg = cand
                .rotation()
                .inverse()
                .compose(m.t_cam_target.rotation())
                .angle()
                .to_degrees();
            if deg < best_deg {
                (best, best_deg) = (cand, deg);
            }
        }
        if std::env::var_os("VERBOSE").is_some() {
            let scratch = rigcal::init::match_view(obs, &model, &k, None, &Default::default());
            println!(
                "window {}: {} lines, {} pairs, rms {:.2} px, rotation error {best_deg:.2}°; from scratch: {:?}",
                wl.window,
                obs.len(),
                m.pairs.len(),
                m.rms_px,
                scratch
                    .as_ref()
                    .map(|s| (s.pairs.len(), s.rms_px))
                    .map_err(|e| e.to_string())
            );
        }
        rot.push(best_deg);
        trans.push(
            100.0 * (m.t_cam_target.translation() - best.translation()).norm()
                / best.translation().norm(),
        );
        let project = |p: &Vector3<f64>| {
            let q = k * best.act(p);
            Vector2::new(q.x / q.z, q.y / q.z)
        };
        for &(id, j) in &m.pairs {
            pairs += 1;
            let Some(o) = obs.iter().find(|o| o.id == id) else {
                continue;
            };
            let (p, q) = (project(&model.lines[j][0]), project(&model.lines[j][1]));
            let d = (q - p).normalize();
            let off = |e: &Vector2<f64>| ((e - p).x * d.y - (e - p).y * d.x).abs();
            if off(&o.a) < 8.0 && off(&o.b) < 8.0 {
                correct += 1;
            }
        }
    }
    println!();
    println!(
        "simulated demo (left EVK4, 0.3-0.7 s): {} events, simulated in {sim_s:.1} s, lines in \
         {detect_s:.1} s, matched in {match_s:.2} s",
        chunk.len()
    );
    println!(
        "windows matched {matched}/{}; detections {lines}, pairs {pairs}, on the right edge {:.1} %; \
         rotation error median {:.2}° / max {:.2}°, translation median {:.2} % / max {:.2} %",
        windows.len(),
        100.0 * correct as f64 / pairs.max(1) as f64,
        percentile(&mut rot.clone(), 0.5),
        percentile(&mut rot, 1.0),
        percentile(&mut trans.clone(), 0.5),
        percentile(&mut trans, 1.0),
    );
}
