//! End to end on the demo rig (simulated on first use, ~1 minute in release; cached under
//! `$RIGCAL_CACHE`): `cargo test --release --test demo_solve -- --ignored`.
//!
//! Bounds are what this version reaches, measured against the simulator's truth; they guard
//! against regressions and are the targets where those are met (k1, stereo and
//! lidar–camera translation).
//! Every estimated parameter must also lie within 3σ of the truth.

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
#[ignore = "simulates 20 s of stereo EVK4 + OS1-64 (~1 min release); run with --ignored"]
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
        // focal: 0.1 % is the target (met: this version 0.038–0.043 % in both cameras); k1: 0.005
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
        // principal point: 0.5 px is the target; this version: cx +2.0/+2.5 px, cy +1.4/+1.3
        // px (left/right), a detection bias (the same with other seeds; none with exact lines)
        assert!(err("cx").abs() < 3.0 && err("cy").abs() < 3.0, "{name} pp");
        for n in ["fx", "fy", "cx", "cy", "k1", "k2", "p1", "p2"] {
            assert!(
                err(n).abs() < 3.0 * sigma(n),
                "{name} {n}: error {} beyond 3σ = {}",
                err(n),
                3.0 * sigma(n)
            );
        }
        let (rot, trans) = pose_error(&result.calib, truth, "os1", name);
        // lidar–camera: 0.1° and 5 mm are the targets; this version: 0.12–0.13°, 1.3 mm
        assert!(rot < 0.15 && trans < 0.005, "os1→{name}: {rot}° {trans} m");
    }
    let (rot, trans) = pose_error(&result.calib, truth, "evk4_left", "evk4_right");
    // stereo: 0.05° and 1 mm are the targets (met: this version 0.015° and 0.16 mm)
    assert!(trans < 0.001, "stereo translation {trans} m");
    assert!(rot < 0.05, "stereo rotation {rot}°");
}
