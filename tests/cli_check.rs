//! `rigcal check` and `rigcal schema` end to end: exit codes 0/1/2, text and JSON output, and
//! the data-source check on every rig in `rigs/` and on small folders made here.

use std::path::Path;
use std::process::{Command, Output};

use rigcal::config;
use serde_json::Value;

fn rigcal(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rigcal"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("run rigcal")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

const DEMO: &str = "rigs/demo-stereo-evk4-os1.toml";
const TEMPLATE: &str = "rigs/template-stereo-evk4-ouster-mcap.toml";

#[test]
fn valid_demo_rig_exits_0_with_a_summary() {
    let out = rigcal(&["check", DEMO]);
    let stdout = text(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{stdout}{}", text(&out.stderr));
    assert!(stdout.contains("rig `demo-stereo-evk4-os1`"), "{stdout}");
    assert!(stdout.contains("evk4_left (event_camera pinhole-radtan 1280x720) <- simulate evk4"));
    assert!(stdout.contains("os1 (lidar) <- simulate os1-64"));
    assert!(stdout.contains("evk4_left + evk4_right"));
    assert!(stdout.contains("target: box 0.6 x 0.4 x 0.3 m"));
    assert!(stdout.contains("static [15.3 s, 16.3 s]: mutual_information"));
    assert!(stdout.ends_with("ok: rig file and data are valid\n"));
    assert!(out.stderr.is_empty());
}

#[test]
fn bad_rig_exits_1_with_the_golden_message() {
    let path = "tests/bad_rigs/01-unknown-key.toml";
    let out = rigcal(&["check", path]);
    assert_eq!(out.status.code(), Some(1));
    let golden =
        std::fs::read_to_string("tests/bad_rigs/01-unknown-key.expected").expect("golden exists");
    assert_eq!(text(&out.stderr), golden);
    assert!(out.stdout.is_empty());
}

#[test]
fn missing_rig_file_exits_2() {
    let out = rigcal(&["check", "rigs/no-such-rig.toml"]);
    assert_eq!(out.status.code(), Some(2));
    let stderr = text(&out.stderr);
    assert!(
        stderr.starts_with("rigcal: cannot read rig file `rigs/no-such-rig.toml`:"),
        "{stderr}"
    );
}

#[test]
fn directory_exits_2() {
    let out = rigcal(&["check", "rigs"]);
    assert_eq!(out.status.code(), Some(2));
    assert!(
        text(&out.stderr).contains("is a directory"),
        "{}",
        text(&out.stderr)
    );
}

#[test]
fn non_utf8_rig_exits_1() {
    let out = rigcal(&["check", "tests/bad_rigs/27-not-utf8.toml"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(text(&out.stderr).contains("is not UTF-8 text: invalid byte at offset 26"));
}

#[test]
fn usage_errors_exit_2_and_help_documents_exit_codes() {
    assert_eq!(rigcal(&["check"]).status.code(), Some(2));
    assert_eq!(rigcal(&["frobnicate"]).status.code(), Some(2));
    let help = rigcal(&["check", "--help"]);
    assert_eq!(help.status.code(), Some(0));
    let h = text(&help.stdout);
    assert!(h.contains("Exit codes:"), "{h}");
    assert!(h.contains("0  the rig file and its data are valid"), "{h}");
    assert!(
        h.contains("1  invalid rig file, or missing/unreadable data"),
        "{h}"
    );
    assert!(
        h.contains("2  usage error, or the rig file cannot be read"),
        "{h}"
    );
    assert!(text(&rigcal(&["--help"]).stdout).contains("Exit codes:"));
}

#[test]
fn json_summary_of_the_demo_rig() {
    let out = rigcal(&["check", DEMO, "--json"]);
    assert_eq!(out.status.code(), Some(0));
    let v: Value = serde_json::from_slice(&out.stdout).expect("--json prints JSON");
    assert_eq!(v["valid"], Value::Bool(true));
    assert_eq!(v["summary"]["reference"], "os1");
    let sensors = v["summary"]["sensors"].as_array().expect("sensors");
    assert_eq!(sensors.len(), 3);
    assert_eq!(sensors[0]["resolution"], serde_json::json!([1280, 720]));
    assert_eq!(
        v["summary"]["lidar_camera"].as_array().map(Vec::len),
        Some(2)
    );
    assert_eq!(v["summary"]["lidar_camera_default"], Value::Bool(true));
    assert_eq!(v["errors"].as_array().map(Vec::len), Some(0));
}

#[test]
fn json_errors_of_a_bad_rig_carry_line_and_column() {
    let out = rigcal(&["check", "tests/bad_rigs/38-many-problems.toml", "--json"]);
    assert_eq!(out.status.code(), Some(1));
    let v: Value = serde_json::from_slice(&out.stdout).expect("--json prints JSON");
    assert_eq!(v["valid"], Value::Bool(false));
    let errors = v["errors"].as_array().expect("errors");
    assert_eq!(errors.len(), 7);
    assert_eq!(errors[0]["line"], 4);
    assert_eq!(errors[0]["column"], 13);
    assert!(
        errors[0]["message"]
            .as_str()
            .is_some_and(|m| m.contains("did you mean `evk4_left`?"))
    );
}

#[test]
fn template_rig_is_valid_but_its_recording_is_missing() {
    let out = rigcal(&["check", TEMPLATE, "--json"]);
    assert_eq!(out.status.code(), Some(1));
    let v: Value = serde_json::from_slice(&out.stdout).expect("--json prints JSON");
    // Parsed and validated (a summary exists), but the data is not there.
    assert_eq!(v["summary"]["name"], "evk4-stereo-ouster");
    assert_eq!(v["valid"], Value::Bool(false));
    let errors = v["errors"].as_array().expect("errors");
    let messages: Vec<&str> = errors
        .iter()
        .filter_map(|e| e["message"].as_str())
        .collect();
    assert_eq!(
        messages,
        vec![
            "sensor `evk4_left`: data file `rigs/drive.mcap` not found",
            "sensor `evk4_right`: data file `rigs/drive.mcap` not found",
            "sensor `ouster`: data file `rigs/drive.mcap` not found",
        ]
    );
    let lines: Vec<i64> = errors.iter().filter_map(|e| e["line"].as_i64()).collect();
    assert_eq!(lines.len(), 3);
}

/// Runs the `check` logic on every rig in `rigs/`: each must parse and validate; its data must
/// be complete, except the real-world template whose recording is not in the repository.
#[test]
fn every_rig_in_rigs_passes_check() {
    let mut checked = 0;
    for e in std::fs::read_dir("rigs").expect("rigs/ exists") {
        let path = e.expect("entry").path();
        if path.extension().is_none_or(|e| e != "toml") {
            continue;
        }
        let path = Path::new("rigs").join(path.file_name().expect("name"));
        let loaded = config::load(&path).unwrap_or_else(|e| panic!("{}:\n{e}", path.display()));
        let (found, problems) = config::check_data_files(&loaded);
        if path == Path::new(TEMPLATE) {
            assert_eq!(problems.len(), 3, "{problems:?}");
            assert!(found.is_empty());
            assert!(
                problems
                    .iter()
                    .all(|p| p.message.ends_with("`rigs/drive.mcap` not found"))
            );
        } else {
            let rendered: Vec<String> = problems.iter().map(|p| p.to_string()).collect();
            assert!(
                problems.is_empty(),
                "{}:\n{}",
                path.display(),
                rendered.join("\n")
            );
        }
        checked += 1;
    }
    assert!(checked >= 3);
}

#[test]
fn schema_command_prints_the_committed_schema() {
    let out = rigcal(&["schema"]);
    assert_eq!(out.status.code(), Some(0));
    let committed = std::fs::read("schemas/rig.schema.json").expect("schema file");
    assert!(
        out.stdout == committed,
        "regenerate: cargo run -- schema > schemas/rig.schema.json"
    );
}

/// A rig in `dir/rig/rig.toml` whose sources are given relative to that folder.
fn write_rig(dir: &Path, sources: &[(&str, &str)]) -> std::path::PathBuf {
    let mut s = String::from("version = 1\nname = \"t\"\nreference = \"s0\"\n");
    for (i, (table, source)) in sources.iter().enumerate() {
        s.push_str(&format!("\n[[{table}]]\nname = \"s{i}\"\n"));
        if *table != "lidar" {
            s.push_str("resolution = [640, 480]\nmodel = \"pinhole-none\"\n");
        }
        s.push_str(&format!("source = {source}\n"));
    }
    std::fs::create_dir_all(dir.join("rig")).expect("mkdir");
    let path = dir.join("rig/rig.toml");
    std::fs::write(&path, s).expect("write rig");
    path
}

#[test]
fn data_sources_resolve_relative_to_the_rig_file() {
    let tmp = tempfile::tempdir().expect("tempdir");
    let d = tmp.path();
    std::fs::create_dir_all(d.join("data/scans")).expect("mkdir");
    std::fs::create_dir_all(d.join("data/empty")).expect("mkdir");
    std::fs::create_dir_all(d.join("data/rgb")).expect("mkdir");
    std::fs::write(d.join("data/left.raw"), b"% evt 3.0\n").expect("write");
    std::fs::write(d.join("data/scans/000.pcd"), b"x").expect("write");
    std::fs::write(d.join("data/scans/001.pcd"), b"x").expect("write");
    std::fs::write(d.join("data/rgb/a.png"), b"x").expect("write");
    let rig = write_rig(
        d,
        &[
            ("event_camera", r#"{ raw = "../data/left.raw" }"#),
            ("lidar", r#"{ pcd_dir = "../data/scans" }"#),
            ("frame_camera", r#"{ images = "../data/rgb/*.png" }"#),
            ("frame_camera", r#"{ images = "../data/rgb" }"#),
        ],
    );
    let loaded = config::load(&rig).expect("valid rig");
    let (found, problems) = config::check_data_files(&loaded);
    assert!(problems.is_empty(), "{problems:?}");
    let files: Vec<usize> = found.iter().map(|f| f.files).collect();
    assert_eq!(files, vec![1, 1, 1, 2]);

    let rig = write_rig(
        d,
        &[
            ("event_camera", r#"{ raw = "../data/missing.raw" }"#),
            ("event_camera", r#"{ dat = "../data/scans" }"#),
            ("lidar", r#"{ pcd_dir = "../data/empty" }"#),
            ("lidar", r#"{ kitti_dir = "../data/left.raw" }"#),
            ("frame_camera", r#"{ images = "../data/rgb/*.jpg" }"#),
        ],
    );
    let out = rigcal(&["check", rig.to_str().expect("utf-8 temp path")]);
    assert_eq!(out.status.code(), Some(1));
    let stderr = text(&out.stderr);
    for want in [
        "sensor `s0`: data file ",
        "missing.raw` not found",
        "scans` is a folder, but a `dat` source is one file",
        "empty` has no .pcd files",
        "left.raw` is a file, but a `kitti_dir` source is a folder",
        "sensor `s4`: no file matches ",
        "error: 5 data sources of ",
    ] {
        assert!(stderr.contains(want), "missing `{want}` in\n{stderr}");
    }
}

/// A reader that stops early (`rigcal simulate rig.toml | head -1`): standard output is a pipe
/// whose read end is already closed, so every write fails (EPIPE). No command panics; those
/// whose printout is a summary finish with their own exit code, and `schema`, whose printout
/// is its product, reports the failed write (exit 2).
#[test]
fn a_closed_stdout_pipe_is_not_a_panic() {
    let dir = tempfile::tempdir().expect("a temporary folder");
    let out_dir = dir.path().join("sim");
    let out_dir = out_dir.to_str().expect("a UTF-8 path");
    let simulate = ["simulate", DEMO, "--duration-s", "0.05", "--out", out_dir];
    let cases: [(&[&str], i32); 4] = [
        (&simulate, 0),
        (&["plan", DEMO], 0),
        (&["check", DEMO], 0),
        (&["schema"], 2),
    ];
    for (args, code) in cases {
        let (reader, writer) = std::io::pipe().expect("a pipe");
        drop(reader);
        let out = Command::new(env!("CARGO_BIN_EXE_rigcal"))
            .args(args)
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .stdout(writer)
            .stderr(std::process::Stdio::piped())
            .output()
            .expect("run rigcal");
        let stderr = text(&out.stderr);
        assert!(!stderr.contains("panicked"), "{args:?}: {stderr}");
        assert_eq!(out.status.code(), Some(code), "{args:?}: {stderr}");
        if code == 2 {
            assert!(stderr.contains("cannot write the schema"), "{stderr}");
        }
    }
}
