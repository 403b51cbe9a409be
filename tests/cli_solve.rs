//! `rigcal plan` and `rigcal solve` from the command line: what they print, their exit codes,
//! and that a solve that cannot run writes nothing.

use std::path::Path;
use std::process::{Command, Output};

fn rigcal(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rigcal"))
        .args(args)
        .env(
            "RIGCAL_CACHE",
            std::env::temp_dir().join("rigcal-test-cache-unused"),
        )
        .output()
        .expect("rigcal runs")
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

const RIG: &str = r#"
version = 1
name = "two-cams"
reference = "left"

[[event_camera]]
name = "left"
resolution = [640, 480]
model = "pinhole-radtan"
guess = { fx = 500, fy = 500 }
source = { raw = "left.raw" }

[[event_camera]]
name = "right"
resolution = [640, 480]
model = "pinhole-radtan"
guess = { fx = 500, fy = 500, xyz_m = [0.1, 0, 0] }
source = { raw = "right.raw" }

[[stereo]]
left = "left"
right = "right"

[target]
kind = "box"
size_m = [0.6, 0.4, 0.3]

[[capture]]
name = "sweep"
span_s = [0.0, 1.0]
use = ["lines"]
"#;

#[test]
fn plan_lists_variables_factors_and_steps_of_the_demo_rig() {
    let rig = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/rigs/demo-stereo-evk4-os1.toml"
    );
    let o = rigcal(&["plan", rig]);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(0), "{t}");
    for want in [
        "evk4_left/intrinsics",
        "T_os1_evk4_right",
        "point_to_plane",
        "1. camera_lines",
        "5. joint",
    ] {
        assert!(t.contains(want), "missing `{want}` in:\n{t}");
    }
    let o = rigcal(&["plan", rig, "--json"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("plan --json is JSON");
    assert_eq!(v["reference"], "os1");
    assert_eq!(v["cameras"][0]["model"], "pinhole-radtan");
}

#[test]
fn solve_with_a_missing_recording_names_it_and_writes_nothing() {
    let dir = tempfile::tempdir().expect("tempdir");
    let rig = dir.path().join("two-cams.toml");
    std::fs::write(&rig, RIG).expect("write rig");
    // `right.raw` exists (empty), `left.raw` does not
    std::fs::write(dir.path().join("right.raw"), b"").expect("write");
    let out = dir.path().join("out.calib.toml");
    let o = rigcal(&[
        "solve",
        rig.to_str().expect("utf-8"),
        "--out",
        out.to_str().expect("utf-8"),
    ]);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(1), "{t}");
    assert!(t.contains("left.raw"), "the missing file is named:\n{t}");
    assert!(!out.exists(), "nothing is written");
    assert!(!Path::new(&dir.path().join("two-cams.calib.toml")).exists());
}

#[test]
fn solve_refuses_zero_views_as_a_usage_error() {
    let dir = tempfile::tempdir().expect("tempdir");
    let rig = dir.path().join("two-cams.toml");
    std::fs::write(&rig, RIG).expect("write rig");
    let o = rigcal(&["solve", rig.to_str().expect("utf-8"), "--max-views", "0"]);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(2), "{t}");
    assert!(t.contains("--max-views"), "the option is named:\n{t}");
}

#[test]
fn solve_with_unusable_recordings_says_why_for_every_camera() {
    let dir = tempfile::tempdir().expect("tempdir");
    let rig = dir.path().join("two-cams.toml");
    std::fs::write(&rig, RIG).expect("write rig");
    // both recordings exist but hold no events
    for f in ["left.raw", "right.raw"] {
        std::fs::write(dir.path().join(f), b"").expect("write");
    }
    let o = rigcal(&["solve", rig.to_str().expect("utf-8")]);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(1), "{t}");
    assert!(t.contains("nothing could be calibrated"), "{t}");
    assert!(
        t.contains("camera `left`") && t.contains("camera `right`"),
        "{t}"
    );
    assert!(!dir.path().join("two-cams.calib.toml").exists());
}

#[test]
fn plan_takes_the_guesses_of_a_guess_from_calib_file_and_rejects_a_foreign_one() {
    let dir = tempfile::tempdir().expect("tempdir");
    let rig = dir.path().join("two-cams.toml");
    let rig_text = RIG.replacen(
        "reference = \"left\"",
        "reference = \"left\"\nguess_from = \"last.calib.toml\"",
        1,
    );
    std::fs::write(&rig, &rig_text).expect("write rig");
    let mut calib = rigcal::testing::sample_calib::sample();
    calib.reference = "left".into();
    calib.lidars.clear();
    calib.stereo.clear();
    for (c, name) in calib.cameras.iter_mut().zip(["left", "right"]) {
        c.name = name.into();
        c.resolution = [640, 480];
    }
    let calib_text = calib.to_toml_string().expect("finite");
    std::fs::write(dir.path().join("last.calib.toml"), &calib_text).expect("write calib");
    let rig_s = rig.to_str().expect("utf-8");
    let o = rigcal(&["plan", rig_s, "--json"]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("plan --json is JSON");
    assert_eq!(v["guess_from"], "last.calib.toml");
    let written = rigcal::report::CalibFile::from_toml_str(&calib_text, "last").expect("valid");
    for (i, name) in ["left", "right"].iter().enumerate() {
        let fx = written.cameras[i].intrinsics.get("fx").expect("fx");
        assert_eq!(v["cameras"][i]["name"], *name);
        assert_eq!(
            v["cameras"][i]["guess"][0].as_f64(),
            Some(fx),
            "not the rig's 500"
        );
    }
    let (xyz, _) = v["cameras"][1]["extrinsic_guess"]
        .as_array()
        .map(|a| (a[0].clone(), a[1].clone()))
        .expect("an extrinsic guess");
    assert_eq!(xyz[0].as_f64(), Some(written.cameras[1].extrinsic.xyz_m[0]));

    // A calib file relative to another sensor: exit 1, both files named.
    let foreign = calib_text.replacen("reference = \"left\"", "reference = \"right\"", 1);
    std::fs::write(dir.path().join("last.calib.toml"), foreign).expect("write calib");
    let o = rigcal(&["plan", rig_s]);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(1), "{t}");
    assert!(
        t.contains("two-cams.toml:5:14: guess_from: ") && t.contains("last.calib.toml:"),
        "{t}"
    );
}

#[test]
fn solve_that_cannot_finish_writes_no_report() {
    let dir = tempfile::tempdir().expect("tempdir");
    let rig = dir.path().join("two-cams.toml");
    std::fs::write(&rig, RIG).expect("write rig");
    for f in ["left.raw", "right.raw"] {
        std::fs::write(dir.path().join(f), b"").expect("write");
    }
    let report = dir.path().join("report.html");
    let o = rigcal(&[
        "solve",
        rig.to_str().expect("utf-8"),
        "--report",
        report.to_str().expect("utf-8"),
        "--allow-incomplete",
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    assert!(!report.exists(), "no report without a calibration");
}
