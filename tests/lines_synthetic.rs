//! Line extraction against the known edges of translating polygons (tests/common generator).

mod common;

use common::{Noise, evk4_scene, generate, score};
use rigcal::events::window::Window;
use rigcal::events::{LineParams, detect_lines};

fn run(noise: Noise, seed: u64) -> common::Score {
    let scene = evk4_scene();
    let dur = 0.05;
    let t0 = 1_000_000_000;
    let chunk = generate(&scene, 1280, 720, dur, t0, noise, seed);
    let params = LineParams::for_sensor(1280, 720);
    let w = Window {
        range: 0..chunk.len(),
        t_start_ns: t0,
        t_end_ns: t0 + 50_000_000,
    };
    let out = detect_lines(&chunk, &w, 0, &params).unwrap();
    let t_mid = t0 + 25_000_000;
    let lines: Vec<_> = out
        .lines
        .iter()
        .map(|l| {
            let c = l.plane.line_at(t_mid).unwrap();
            let m0 = l.start.midpoint();
            let m1 = l.end.midpoint();
            (c, [(m0[0] + m1[0]) / 2.0, (m0[1] + m1[1]) / 2.0])
        })
        .collect();
    let edges: Vec<_> = scene.iter().flat_map(|p| p.edges_at(0.025)).collect();
    let s = score(&lines, &edges, 50.0);
    eprintln!("events {} -> {s:?}", chunk.len());
    s
}

#[test]
fn default_noise_meets_the_accuracy_targets() {
    let s = run(Noise::default_level(), 7);
    assert_eq!(s.true_edges, 7);
    let recall = s.matched_edges as f64 / s.true_edges as f64;
    let precision = s.correct_detections as f64 / s.detections.max(1) as f64;
    assert!(recall >= 0.95, "recall {recall}: {s:?}");
    assert!(precision >= 0.90, "precision {precision}: {s:?}");
    assert!(s.rms_px <= 0.3, "rms {} px", s.rms_px);
    assert!(s.max_angle_deg <= 0.2, "angle {}°", s.max_angle_deg);
}

#[test]
fn triple_noise_degrades_gracefully() {
    let s = run(Noise::default_level().scaled(3.0), 11);
    let recall = s.matched_edges as f64 / s.true_edges as f64;
    let precision = s.correct_detections as f64 / s.detections.max(1) as f64;
    assert!(recall >= 0.85, "recall {recall}: {s:?}");
    assert!(precision >= 0.85, "precision {precision}: {s:?}");
    assert!(s.rms_px <= 0.5, "rms {} px", s.rms_px);
    assert!(s.max_angle_deg <= 0.4, "angle {}°", s.max_angle_deg);
}
