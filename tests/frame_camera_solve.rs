//! Frame cameras through `rigcal solve` (issue 7): an event camera and a frame camera in front
//! of a waved checkerboard, simulated, solved jointly, compared with the simulator's truth.
//!
//! - `two_frame_cameras_small_rig_against_the_truth` (ignored: ~35 s in release, longer in
//!   debug): the fixture `tests/fixtures/sim-two-frame-board-solve.toml` (two BFS-U3-16S2M
//!   binned 4×4);
//! - `demo_frame_checkerboard_rig_against_the_truth` (ignored, release): the demo rig
//!   `rigs/demo-frame-checkerboard.toml` (EVK4 + BFS-U3-16S2M at 1440×1080):
//!   `cargo test --release --test frame_camera_solve -- --ignored` (the demo simulates for
//!   ~20 min on a loaded 2-core machine, then solves in ~4 min).
//!
//! Bounds are what this version reaches, measured against the simulator's truth (numbers in
//! the comments); every estimated parameter must also lie within 3σ of the truth.

use rigcal::pipeline::{Calibration, NoProgress, PipelineOptions, calibrate};
use rigcal::report::calib_file::CalibFile;

/// Rotation (deg) and translation (m) between two poses of the calib files' sensors.
fn pose_error(est: &CalibFile, truth: &CalibFile, a: &str, b: &str) -> (f64, f64) {
    let rel = |c: &CalibFile| {
        let pa = c.extrinsic(a).and_then(|e| e.pose()).expect("pose a");
        let pb = c.extrinsic(b).and_then(|e| e.pose()).expect("pose b");
        pa.inverse().compose(&pb)
    };
    let d = rel(truth).inverse().compose(&rel(est));
    (d.rotation().angle().to_degrees(), d.translation().norm())
}

/// Bounds for one camera.
struct Bounds {
    /// Relative focal error, fraction.
    focal: f64,
    /// Principal point, px.
    pp_px: f64,
    /// k1, absolute.
    k1: f64,
}

/// Solves `rig` and checks the cameras against the truth; returns the result.
fn solve_and_check(rig: &str, cameras: &[(&str, Bounds)]) -> Calibration {
    let loaded = rigcal::config::load(rig).expect("the rig is valid");
    let result = calibrate(&loaded, &PipelineOptions::default(), &NoProgress).expect("solves");
    println!("{}", result.report);
    assert!(result.incomplete.is_empty(), "{:?}", result.incomplete);
    let truth = result.truth.as_ref().expect("a simulated rig has a truth");
    for (name, b) in cameras {
        let cam = result.calib.camera(name).expect("calibrated");
        let tcam = truth.camera(name).expect("truth");
        let get = |c: &rigcal::report::calib_file::CameraCalib, n: &str| {
            c.intrinsics.get(n).or_else(|| c.distortion.get(n))
        };
        let err = |n: &str| get(cam, n).expect("estimate") - get(tcam, n).expect("truth");
        let sigma = |n: &str| {
            let s = cam.intrinsics_sigma.as_ref().and_then(|s| s.get(n));
            s.or_else(|| cam.distortion_sigma.as_ref().and_then(|s| s.get(n)))
                .expect("σ")
        };
        let f = get(tcam, "fx").expect("truth fx");
        for n in ["fx", "fy"] {
            assert!(err(n).abs() / f < b.focal, "{name} {n} error {}", err(n));
        }
        for n in ["cx", "cy"] {
            assert!(err(n).abs() < b.pp_px, "{name} {n} error {}", err(n));
        }
        assert!(err("k1").abs() < b.k1, "{name} k1 error {}", err("k1"));
        for n in ["fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2"] {
            assert!(
                err(n).abs() < 3.0 * sigma(n),
                "{name} {n}: error {} beyond 3σ = {}",
                err(n),
                3.0 * sigma(n)
            );
        }
    }
    result
}

#[test]
#[ignore = "simulates 4 s of two 360×270 cameras (~35 s release); run with --ignored"]
fn two_frame_cameras_small_rig_against_the_truth() {
    let rig = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/fixtures/sim-two-frame-board-solve.toml"
    );
    // measured: focal ≤ 0.036 %, pp ≤ 0.44 px, k1 ≤ 0.0036; extrinsic 0.058° / 0.71 mm
    let b = || Bounds {
        focal: 0.001,
        pp_px: 1.0,
        k1: 0.015,
    };
    let result = solve_and_check(rig, &[("left", b()), ("right", b())]);
    let truth = result.truth.as_ref().expect("truth");
    let (rot, trans) = pose_error(&result.calib, truth, "left", "right");
    assert!(rot < 0.2 && trans < 0.002, "left→right: {rot}° {trans} m");
}

#[test]
#[ignore = "simulates 12 s of EVK4 + 1440×1080 images (release); run with --ignored"]
fn demo_frame_checkerboard_rig_against_the_truth() {
    let rig = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/rigs/demo-frame-checkerboard.toml"
    );
    let result = solve_and_check(
        rig,
        &[
            (
                "evk4",
                // measured: fx 0.044 %, fy 0.040 %, cx 0.37 px, cy 0.53 px, k1 0.0075
                Bounds {
                    focal: 0.001,
                    pp_px: 1.5,
                    k1: 0.015,
                },
            ),
            (
                "bfs",
                // measured: fx 0.0003 %, fy 0.0004 %, cx 0.01 px, cy 0.09 px, k1 7e-5
                Bounds {
                    focal: 0.0002,
                    pp_px: 0.5,
                    k1: 0.002,
                },
            ),
        ],
    );
    let truth = result.truth.as_ref().expect("truth");
    let (rot, trans) = pose_error(&result.calib, truth, "evk4", "bfs");
    // measured: 0.038° / 0.81 mm
    assert!(rot < 0.15 && trans < 0.0025, "evk4→bfs: {rot}° {trans} m");
}
