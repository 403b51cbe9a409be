//! `rigcal report` through the binary: the HTML written from a calib file, its structure, the
//! default output path, and refusals (bad calib file, overwriting the input).

use std::path::Path;
use std::process::Command;

use rigcal::testing::sample_calib::sample;
use rigcal::testing::well_formed_html::check_well_formed;

fn rigcal(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_rigcal"))
        .args(args)
        .output()
        .expect("run rigcal")
}

fn write_sample(dir: &Path) -> String {
    let path = dir.join("car-07.calib.toml");
    std::fs::write(&path, sample().to_toml_string().unwrap()).unwrap();
    path.to_str().unwrap().to_string()
}

#[test]
fn report_writes_a_well_formed_self_contained_file() {
    let dir = tempfile::tempdir().unwrap();
    let calib = write_sample(dir.path());
    let out = dir.path().join("r.html");
    let run = rigcal(&["report", &calib, "--out", out.to_str().unwrap()]);
    assert!(
        run.status.success(),
        "{}",
        String::from_utf8_lossy(&run.stderr)
    );
    let html = std::fs::read_to_string(&out).unwrap();
    assert_eq!(check_well_formed(&html), Ok(()));
    for id in [
        "camera-evk4_left",
        "camera-evk4_right",
        "lidar-os1",
        "extrinsics",
        "warnings",
    ] {
        assert!(html.contains(&format!("id=\"{id}\"")), "#{id}");
    }
    assert!(html.contains("1650.21") && html.contains("car-07"));
    assert!(html.contains("rigcal solve --report"));
    assert!(!html.contains("http://") && !html.contains("https://"));
    // Same input, same bytes; the default output sits beside the calib file.
    let run = rigcal(&["report", &calib]);
    assert!(run.status.success());
    let default = std::fs::read_to_string(dir.path().join("car-07.report.html")).unwrap();
    assert_eq!(default, html);
}

#[test]
fn report_refuses_bad_input_and_never_overwrites_it() {
    let dir = tempfile::tempdir().unwrap();
    let calib = write_sample(dir.path());
    let before = std::fs::read(&calib).unwrap();
    let run = rigcal(&["report", &calib, "--out", &calib]);
    assert_eq!(run.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&run.stderr).contains("it is an input"));
    assert_eq!(std::fs::read(&calib).unwrap(), before);

    let missing = dir.path().join("nope.calib.toml");
    let run = rigcal(&["report", missing.to_str().unwrap()]);
    assert_eq!(run.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&run.stderr).contains("nope.calib.toml"));

    let broken = dir.path().join("broken.calib.toml");
    let text = String::from_utf8(before)
        .unwrap()
        .replace("format = ", "formt = ");
    std::fs::write(&broken, text).unwrap();
    let run = rigcal(&["report", broken.to_str().unwrap()]);
    assert_eq!(run.status.code(), Some(1));
    let err = String::from_utf8_lossy(&run.stderr);
    assert!(err.contains("broken.calib.toml:3:"), "{err}");
    assert!(!dir.path().join("broken.report.html").exists());
}
