//! `rigcal export` and `rigcal diff` through the binary: outputs, exit codes, and that inputs
//! are never overwritten.

use std::path::Path;
use std::process::Command;

use rigcal::testing::sample_calib::sample;

fn rigcal(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_rigcal"))
        .args(args)
        .output()
        .expect("run rigcal")
}

fn write_sample(dir: &Path, name: &str, calib: &rigcal::report::CalibFile) -> String {
    let path = dir.join(name);
    std::fs::write(&path, calib.to_toml_string().unwrap()).unwrap();
    path.to_str().unwrap().to_string()
}

#[test]
fn export_writes_each_format_and_refuses_bad_input() {
    let dir = tempfile::tempdir().unwrap();
    let calib = write_sample(dir.path(), "car.calib.toml", &sample());
    for format in ["opencv", "tf", "json"] {
        let out = rigcal(&["export", &calib, "--format", format]);
        assert!(
            out.status.success(),
            "{format}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(!out.stdout.is_empty());
    }
    // ROS: one file per camera in the --out directory.
    let ros = dir.path().join("ros");
    let out = rigcal(&[
        "export",
        &calib,
        "--format",
        "ros",
        "--out",
        ros.to_str().unwrap(),
    ]);
    assert!(out.status.success());
    assert!(ros.join("evk4_left.yaml").is_file() && ros.join("evk4_right.yaml").is_file());
    // The sample has k3 = 0, so Kalibr works; an unknown format is a usage error.
    assert!(
        rigcal(&["export", &calib, "--format", "kalibr"])
            .status
            .success()
    );
    assert_eq!(
        rigcal(&["export", &calib, "--format", "yaml"])
            .status
            .code(),
        Some(2)
    );
    // Writing over the input is refused and the input is intact.
    let before = std::fs::read(&calib).unwrap();
    let out = rigcal(&["export", &calib, "--format", "json", "--out", &calib]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("input"));
    assert_eq!(std::fs::read(&calib).unwrap(), before);
    // A file that is not a calibration: exit 1 with the file named.
    let rig = dir.path().join("rig.toml");
    std::fs::write(&rig, "version = 1\n").unwrap();
    let out = rigcal(&["export", rig.to_str().unwrap(), "--format", "json"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("rig.toml"));
}

#[test]
fn diff_reports_and_gates_on_sigma() {
    let dir = tempfile::tempdir().unwrap();
    let a = write_sample(dir.path(), "a.calib.toml", &sample());
    let mut moved = sample();
    moved.cameras[1].intrinsics.0[0].1 += 2.0; // fx +2 px, σ 0.2123 each: 6.7σ
    let b = write_sample(dir.path(), "b.calib.toml", &moved);
    let out = rigcal(&["diff", &a, &b]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("evk4_right"), "{text}");
    assert!(text.contains("largest difference: 6.66 sigma"), "{text}");
    assert_eq!(
        rigcal(&["diff", &a, &b, "--fail-above-sigma", "5"])
            .status
            .code(),
        Some(1)
    );
    assert!(
        rigcal(&["diff", &a, &b, "--fail-above-sigma", "7"])
            .status
            .success()
    );
    let json = rigcal(&["diff", &a, &b, "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&json.stdout).unwrap();
    assert_eq!(v["sensors"].as_array().unwrap().len(), 3);
    // git external-diff form: path old hex mode new hex mode.
    let out = rigcal(&[
        "diff",
        "--git",
        "car.calib.toml",
        &a,
        "0",
        "100644",
        &b,
        "0",
        "100644",
    ]);
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).starts_with("rigcal diff car.calib.toml"));
    assert_eq!(rigcal(&["diff", &a]).status.code(), Some(2));
}
