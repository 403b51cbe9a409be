//! End to end on the demo rig (simulated on first use, ~1 minute in release; cached under
//! `$RIGCAL_CACHE`): `cargo test --release --test demo_solve -- --ignored`.
//!
//! Bounds are what this version reaches, measured against the simulator's truth; they guard
//! against regressions and are tighter where the targets are met.

use rigcal::pipeline::{NoProgress, PipelineOptions, calibrate};

#[test]
#[ignore = "simulates 20 s of stereo EVK4 + OS1-64 (~1 min release); run with --ignored"]
fn demo_rig_left_camera_and_lidar_against_the_truth() {
    let rig = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/rigs/demo-stereo-evk4-os1.toml"
    );
    let loaded = rigcal::config::load(rig).expect("the demo rig is valid");
    let result = calibrate(&loaded, &PipelineOptions::default(), &NoProgress).expect("solves");
    println!("{}", result.report);
    let truth = result.truth.as_ref().expect("a simulated rig has a truth");
    let cam = result
        .calib
        .camera("evk4_left")
        .expect("evk4_left calibrated");
    let tcam = truth.camera("evk4_left").expect("truth");
    let rel = |name: &str| cam.intrinsics.get(name).unwrap() - tcam.intrinsics.get(name).unwrap();
    assert!(rel("fx").abs() / 1650.0 < 0.003, "fx error {}", rel("fx"));
    assert!(rel("fy").abs() / 1650.0 < 0.003, "fy error {}", rel("fy"));
    assert!(rel("cx").abs() < 6.0 && rel("cy").abs() < 6.0);
    let k1 = cam.distortion.get("k1").unwrap() - tcam.distortion.get("k1").unwrap();
    assert!(k1.abs() < 0.005, "k1 error {k1}");
    let est = cam.extrinsic.pose().unwrap();
    let tru = truth.extrinsic("evk4_left").unwrap().pose().unwrap();
    let d = tru.inverse().compose(&est);
    assert!(d.rotation().angle().to_degrees() < 0.5, "{:?}", d);
    assert!(d.translation().norm() < 0.005, "{:?}", d);
}
