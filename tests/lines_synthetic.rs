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
    let lines = common::lines_at(&out.lines, t_mid);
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

/// Lines at mid-window of `chunk` (50 ms from 0) scored against `scene`'s edges ≥ 50 px.
fn score_window(
    chunk: &rigcal::sources::EventChunk,
    scene: &[common::MovingPolygon],
    params: &LineParams,
) -> common::Score {
    let w = Window {
        range: 0..chunk.len(),
        t_start_ns: 0,
        t_end_ns: 50_000_000,
    };
    let out = detect_lines(chunk, &w, 0, params).unwrap();
    let lines = common::lines_at(&out.lines, 25_000_000);
    let edges: Vec<_> = scene.iter().flat_map(|p| p.edges_at(0.025)).collect();
    score(&lines, &edges, 50.0)
}

#[test]
fn a_dense_window_is_segmented_on_a_sample_without_losing_accuracy() {
    let scene = common::dense_evk4_scene();
    let chunk = generate(&scene, 1280, 720, 0.05, 0, Noise::default_level(), 3);
    let thinned = LineParams::for_sensor(1280, 720);
    assert!(
        chunk.len() > 2 * thinned.segmentation_max_events,
        "{} events: the window must be thinned (stride ≥ 3)",
        chunk.len()
    );
    let full = LineParams {
        segmentation_max_events: 0,
        ..thinned.clone()
    };
    let (a, b) = (
        score_window(&chunk, &scene, &thinned),
        score_window(&chunk, &scene, &full),
    );
    eprintln!("thinned {a:?}\nfull    {b:?}");
    assert_eq!(a.true_edges, 48);
    for s in [&a, &b] {
        assert_eq!(s.matched_edges, s.true_edges, "{s:?}");
        assert_eq!(s.correct_detections, s.detections, "{s:?}");
        assert!(s.rms_px <= 0.03, "{s:?}");
        assert!(s.max_angle_deg <= 0.1, "{s:?}");
    }
    // The fit reads every event either way: the thinned lines are as accurate.
    assert!(a.rms_px <= 1.25 * b.rms_px + 0.002, "{a:?} vs {b:?}");
}

#[test]
fn corner_tracks_are_not_lines() {
    // The corners of the dense scene's fast rectangles sweep long straight bands of events: long
    // over the window, a point at every instant. At 3x noise some of them become planes; the
    // instant-length check drops them. Measured over these 6 seeds: 5 spurious lines with it,
    // 19 without.
    let scene = common::dense_evk4_scene();
    let params = LineParams::for_sensor(1280, 720);
    let mut spurious = 0;
    for seed in 100..106 {
        let noise = Noise::default_level().scaled(3.0);
        let chunk = generate(&scene, 1280, 720, 0.05, 0, noise, seed);
        let s = score_window(&chunk, &scene, &params);
        assert_eq!(s.matched_edges, 48, "seed {seed}: {s:?}");
        spurious += s.detections - s.correct_detections;
    }
    assert!(spurious <= 8, "{spurious} spurious lines in 6 windows");
}
