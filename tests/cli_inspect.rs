//! `rigcal inspect` end to end: text and JSON output on real bags and PCDs, exit codes.

use std::process::Command;

use rigcal::testing::data_file;

fn inspect(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_rigcal"))
        .arg("inspect")
        .args(args)
        .output()
        .expect("runs the binary");
    (
        out.status.code().expect("exit code"),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn json_reports_mcap_topics_counts_span_and_events() {
    let Some(p) = data_file("ecpy_mcap_events/test_events_2_0.mcap") else {
        return;
    };
    let (code, out, err) = inspect(&[p.to_str().expect("utf-8 path"), "--json", "--count"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).expect("JSON");
    let f = &v[0];
    assert_eq!(f["format"], "mcap");
    assert_eq!(f["bag"]["messages"], 100);
    assert_eq!(f["bag"]["time_span_ns"][0], 1744227144744197147i64);
    let t = &f["bag"]["topics"][0];
    assert_eq!(t["topic"], "/event_camera/events");
    assert_eq!(t["message_type"], "event_camera_msgs/msg/EventPacket");
    assert_eq!(t["resolution"], serde_json::json!([346, 260]));
    assert_eq!(t["encoding"], "libcaer_cmp");
    assert_eq!(t["events"], 360_223 + 211_043);
    assert!(t["event_rate_hz"].as_f64().expect("rate") > 0.0);
}

#[test]
fn text_reports_pcd_fields_and_db3_topics_without_decoding_events() {
    let Some(pcd) = data_file("opencalib_lidar2cam/calib.pcd") else {
        return;
    };
    let Some(db3) = data_file("ecc_rosbag2_db3/libcaer_rollover") else {
        return;
    };
    let (code, out, err) = inspect(&[pcd.to_str().expect("utf-8"), db3.to_str().expect("utf-8")]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("pcd binary_compressed"), "{out}");
    assert!(out.contains("101340 points (101340 finite)"), "{out}");
    assert!(
        out.contains("fields: x y z intensity ring timestamp"),
        "{out}"
    );
    assert!(out.contains("rosbag2 sqlite3"), "{out}");
    assert!(out.contains("201 msgs  640x480  libcaer"), "{out}");
    assert!(
        !out.contains("events ("),
        "events are counted only with --count: {out}"
    );
}

#[test]
fn exit_codes_io_and_corrupt_data() {
    let dir = tempfile::tempdir().expect("temp dir");
    let missing = dir.path().join("missing.pcd");
    let (code, _, err) = inspect(&[missing.to_str().expect("utf-8")]);
    assert_eq!(code, 2, "I/O error: {err}");
    assert!(err.contains("missing.pcd"), "{err}");

    let bad = dir.path().join("bad.pcd");
    std::fs::write(
        &bad,
        b"VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 3\nDATA binary\n\0\0",
    )
    .expect("write");
    let (code, _, err) = inspect(&[bad.to_str().expect("utf-8")]);
    assert_eq!(code, 1, "invalid data: {err}");
    assert!(err.contains("bad.pcd") && err.contains("need 36"), "{err}");

    let unknown = dir.path().join("notes.txt");
    std::fs::write(&unknown, b"hello").expect("write");
    let (code, _, err) = inspect(&[unknown.to_str().expect("utf-8")]);
    assert_eq!(code, 2, "{err}");

    let (code, _, _) = inspect(&[]);
    assert_eq!(code, 2, "usage error without files");
}

#[test]
fn event_files_report_format_resolution_and_counts() {
    let Some(evt3) = data_file("expelliarmus_evt/evt3_sample.raw") else {
        return;
    };
    let Some(evt2) = data_file("expelliarmus_evt/evt2_sample.raw") else {
        return;
    };
    let (code, out, err) = inspect(&[
        evt3.to_str().expect("utf-8"),
        evt2.to_str().expect("utf-8"),
        "--json",
        "--count",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(&out).expect("JSON");
    assert_eq!(v[0]["format"], "Prophesee RAW EVT 3.0");
    assert_eq!(v[0]["events"]["resolution"], serde_json::json!([1280, 720]));
    // shared/data README: 219,596 CD events (EVT3), 539,481 events (EVT2).
    assert_eq!(v[0]["events"]["events"], 219_596);
    assert_eq!(v[1]["format"], "Prophesee RAW EVT 2.0");
    assert_eq!(v[1]["events"]["events"], 539_481);
    let (code, out, _) = inspect(&[evt3.to_str().expect("utf-8")]);
    assert_eq!(code, 0);
    assert!(
        out.contains("1280x720  first event at") && !out.contains("events,"),
        "{out}"
    );
}
