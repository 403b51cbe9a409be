//! End to end on the demo rig (simulated on first use, ~1 minute in release; cached under
//! `$RIGCAL_CACHE`): `cargo test --release --test demo_solve -- --ignored`.
//!
//! The bounds are the issues' targets against the simulator's truth (focal 0.1 %, principal
//! point 0.5 px, k1 0.005, stereo 0.05° and 1 mm, lidar–camera 0.1° and 5 mm), and every
//! estimated parameter must lie within 3σ of the truth. The comments give what this version
//! reaches.

use rigcal::pipeline::{NoProgress, PipelineOptions, calibrate};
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

#[test]
#[ignore = "simulates 16.5 s of stereo EVK4 + OS1-64 (~1 min release); run with --ignored"]
fn demo_rig_stereo_cameras_and_lidar_against_the_truth() {
    let rig = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/rigs/demo-stereo-evk4-os1.toml"
    );
    let loaded = rigcal::config::load(rig).expect("the demo rig is valid");
    let result = calibrate(&loaded, &PipelineOptions::default(), &NoProgress).expect("solves");
    println!("{}", result.report);
    assert!(result.incomplete.is_empty(), "{:?}", result.incomplete);
    let truth = result.truth.as_ref().expect("a simulated rig has a truth");
    for name in ["evk4_left", "evk4_right"] {
        let cam = result.calib.camera(name).expect("calibrated");
        let tcam = truth.camera(name).expect("truth");
        let err = |n: &str| {
            let v = cam.intrinsics.get(n).or_else(|| cam.distortion.get(n));
            let t = tcam.intrinsics.get(n).or_else(|| tcam.distortion.get(n));
            v.expect("estimate") - t.expect("truth")
        };
        let sigma = |n: &str| {
            let s = cam.intrinsics_sigma.as_ref().and_then(|s| s.get(n));
            s.or_else(|| cam.distortion_sigma.as_ref().and_then(|s| s.get(n)))
                .expect("σ")
        };
        // focal: 0.1 % (this version: fx +0.08 / +0.09 px, 0.006 %); k1: 0.005 (−0.0002 / −0.0015)
        assert!(
            err("fx").abs() / 1650.0 < 0.001,
            "{name} fx error {}",
            err("fx")
        );
        assert!(
            err("fy").abs() / 1650.0 < 0.001,
            "{name} fy error {}",
            err("fy")
        );
        assert!(err("k1").abs() < 0.005, "{name} k1 error {}", err("k1"));
        // principal point: 0.5 px (this version: cx +0.09 / +0.17 px, cy −0.11 / +0.18 px)
        assert!(
            err("cx").abs() < 0.5 && err("cy").abs() < 0.5,
            "{name} principal point error ({}, {}) px",
            err("cx"),
            err("cy")
        );
        for n in ["fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2"] {
            assert!(
                err(n).abs() < 3.0 * sigma(n),
                "{name} {n}: error {} beyond 3σ = {}",
                err(n),
                3.0 * sigma(n)
            );
        }
        let (rot, trans) = pose_error(&result.calib, truth, "os1", name);
        // lidar–camera: 0.1° and 5 mm (this version: 0.008° / 0.014°, 0.5 mm)
        assert!(rot < 0.1 && trans < 0.005, "os1→{name}: {rot}° {trans} m");
    }
    let (rot, trans) = pose_error(&result.calib, truth, "evk4_left", "evk4_right");
    // stereo: 0.05° and 1 mm (this version: 0.010° and 0.03 mm)
    assert!(trans < 0.001, "stereo translation {trans} m");
    assert!(rot < 0.05, "stereo rotation {rot}°");
}
