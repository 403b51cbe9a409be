//! `rigcal detect` outputs: per-window JSON and overlay PNG, and tracking over a sequence.

mod common;

use rigcal::events::detect_output::write_detections;
use rigcal::events::tracking::{TrackingParams, track_lines};
use rigcal::events::{LineParams, Windowing, detect_lines_in_windows};

#[test]
fn windows_are_tracked_and_written_as_json_and_png() {
    let scene = common::evk4_scene();
    let chunk = common::generate(
        &scene,
        1280,
        720,
        0.06,
        0,
        common::Noise::default_level(),
        9,
    );
    let p = LineParams::for_sensor(1280, 720);
    let mut windows =
        detect_lines_in_windows(&chunk, Windowing::Duration { ns: 20_000_000 }, &p).unwrap();
    assert_eq!(windows.len(), 3);
    let tracks = track_lines(&mut windows, &TrackingParams::default());
    // The 7 polygon edges are each followed through all three windows.
    let full: Vec<_> = tracks.iter().filter(|t| t.members.len() == 3).collect();
    assert_eq!(full.len(), 7, "{tracks:?}");
    let dir = tempfile::tempdir().unwrap();
    let files = write_detections(dir.path(), "scene", &chunk, &windows, 1280, 720, false).unwrap();
    assert_eq!(files.len(), 6);
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&files[0]).unwrap()).unwrap();
    let lines = json["lines"].as_array().unwrap();
    assert_eq!(lines.len(), windows[0].lines.len());
    assert!(lines[0]["support_count"].as_u64().unwrap() > 100);
    assert!(lines[0].get("support").is_none());
    assert_eq!(lines[0]["start"]["coeffs"].as_array().unwrap().len(), 3);
    let png = std::fs::read(&files[1]).unwrap();
    assert_eq!(&png[1..4], b"PNG");
}
