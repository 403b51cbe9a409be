//! End to end on the demo rig (simulated on first use, ~1 minute in release; cached under
//! `$RIGCAL_CACHE`): `cargo test --release --test demo_solve -- --ignored`.
//!
//! The bounds are the issues' targets against the simulator's truth (focal 0.1 %, principal
//! point 0.5 px, k1 0.005, stereo 0.05° and 1 mm, lidar–camera 0.1° and 5 mm), and every
//! estimated parameter must lie within 3σ of the truth. The comments give what this version
//! reaches (seed 7).
//!
//! The second test solves the same recording with a lidar that never sees the target (its
//! minimum range beyond the box): the cameras and the stereo pair are still calibrated, and
//! the lidar is reported as not estimated, with the reason.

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
        // focal: 0.1 % (this version, left / right: fx −0.11 / −0.01 px, fy −0.29 / −0.21 px);
        // k1: 0.005 (+0.00002 / −0.0012)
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
        // principal point: 0.5 px (this version: cx +0.23 / +0.16 px, cy +0.07 / +0.13 px)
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
        // lidar–camera: 0.1° and 5 mm (this version: 0.019° / 0.020°, 0.70 / 0.63 mm)
        assert!(rot < 0.1 && trans < 0.005, "os1→{name}: {rot}° {trans} m");
    }
    let (rot, trans) = pose_error(&result.calib, truth, "evk4_left", "evk4_right");
    // stereo: 0.05° and 1 mm (this version: 0.003° and 0.07 mm)
    assert!(trans < 0.001, "stereo translation {trans} m");
    assert!(rot < 0.05, "stereo rotation {rot}°");
}

#[test]
#[ignore = "needs the demo recording (simulated on first use, ~1 min release); run with --ignored"]
fn demo_rig_whose_lidar_never_sees_the_target_still_calibrates_the_cameras() {
    let demo = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/rigs/demo-stereo-evk4-os1.toml"
    ))
    .expect("the demo rig");
    // The box stands 1.4 m ahead: a 3.5 m minimum range drops every return from it (the
    // walls stay). Processing options do not reach the simulator, so the recording is the
    // demo's own.
    let line = "min_range_m = 0.5";
    assert!(demo.contains(line), "the demo rig sets {line}");
    let dir = tempfile::tempdir().expect("tempdir");
    let rig = dir.path().join("blind-lidar.toml");
    std::fs::write(&rig, demo.replacen(line, "min_range_m = 3.5", 1)).expect("write rig");
    let loaded = rigcal::config::load(&rig).expect("the rig is valid");
    let result = calibrate(&loaded, &PipelineOptions::default(), &NoProgress)
        .expect("the cameras can still be calibrated");
    println!("{}", result.report);
    assert!(
        result
            .incomplete
            .iter()
            .any(|i| i.contains("lidar `os1`") && i.contains("target was not found in any scan")),
        "the lidar is reported with the reason: {:?}",
        result.incomplete
    );
    assert_eq!(
        result.incomplete.len(),
        1,
        "the lidar is missing, once: {:?}",
        result.incomplete
    );
    assert!(
        result.report.contains("INCOMPLETE"),
        "the summary says the calibration is incomplete"
    );
    // the poses are relative to a camera, and the file and the truth say which
    let frame = result.calib.reference.clone();
    assert!(
        frame.starts_with("evk4_"),
        "a camera is the reference: {frame}"
    );
    let t = result.calib.extrinsic(&frame).and_then(|e| e.pose());
    assert!(
        t.is_some_and(|t| t.log().norm() == 0.0),
        "T_{frame}_{frame} is the identity"
    );
    assert!(result.calib.lidars.is_empty(), "no lidar pose is written");
    let truth = result.truth.as_ref().expect("a simulated rig has a truth");
    assert_eq!(
        truth.reference, frame,
        "the truth is compared in the same frame"
    );
    // the other camera's pose in that frame, against the truth re-expressed in it
    let other = ["evk4_left", "evk4_right"]
        .into_iter()
        .find(|n| *n != frame)
        .expect("two cameras");
    let est = result
        .calib
        .extrinsic(other)
        .and_then(|e| e.pose())
        .expect("pose");
    let tru = truth
        .extrinsic(other)
        .and_then(|e| e.pose())
        .expect("truth");
    let d = tru.inverse().compose(&est);
    assert!(
        d.rotation().angle().to_degrees() < 0.05 && d.translation().norm() < 0.001,
        "T_{frame}_{other} against the truth: {}°, {} m",
        d.rotation().angle().to_degrees(),
        d.translation().norm()
    );
    for name in ["evk4_left", "evk4_right"] {
        let cam = result.calib.camera(name).expect("calibrated");
        let tcam = truth.camera(name).expect("truth");
        for n in ["fx", "fy", "cx", "cy"] {
            let e =
                cam.intrinsics.get(n).expect("estimate") - tcam.intrinsics.get(n).expect("truth");
            // this version, left / right: fx −0.06 / −0.05, cx +0.05 / −0.13, cy +0.05 / +0.30 px
            assert!(e.abs() < 0.5, "{name} {n} error {e} px");
        }
    }
    let (rot, trans) = pose_error(&result.calib, truth, "evk4_left", "evk4_right");
    assert!(rot < 0.05 && trans < 0.001, "stereo {rot}° {trans} m");
}
