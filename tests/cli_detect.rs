//! `rigcal detect`: per-window JSON and overlay PNG from a rig file's event source (a synthetic
//! EVT3 `.raw`, a real Event Camera Dataset text slice), and its errors on bad input.

mod common;

use std::path::Path;
use std::process::{Command, Output};

use rigcal::sources::Resolution;
use rigcal::sources::evt3_writer::RawFileWriter;

fn detect(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_rigcal"))
        .arg("detect")
        .args(args)
        .output()
        .expect("run rigcal")
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// A one-camera rig with `source` and a capture `wave` over `span`.
fn write_rig(dir: &Path, res: [u32; 2], source: &str, window_ms: f64, span: [f64; 2]) -> String {
    let rig = format!(
        r#"version = 1
name = "detect-test"

[[event_camera]]
name = "cam"
resolution = [{}, {}]
model = "pinhole-radtan"
source = {source}
line_detection = {{ window_ms = {window_ms} }}

[target]
kind = "box"
size_m = [0.4, 0.3, 0.25]

[[capture]]
name = "wave"
span_s = [{}, {}]
use = ["lines"]
"#,
        res[0], res[1], span[0], span[1]
    );
    let path = dir.join("rig.toml");
    std::fs::write(&path, rig).expect("write rig");
    path.display().to_string()
}

fn synthetic_raw(dir: &Path) -> std::path::PathBuf {
    let chunk = common::generate(
        &common::evk4_scene(),
        1280,
        720,
        0.06,
        1_000_000,
        common::Noise::default_level(),
        9,
    );
    let path = dir.join("scene.raw");
    let mut w = RawFileWriter::create(
        &path,
        Resolution {
            width: 1280,
            height: 720,
        },
    )
    .expect("create raw");
    w.write_chunk(&chunk).expect("write events");
    w.finish().expect("finish raw");
    path
}

#[test]
fn a_synthetic_raw_gives_tracked_lines_per_window() {
    let dir = tempfile::tempdir().expect("tempdir");
    synthetic_raw(dir.path());
    let rig = write_rig(
        dir.path(),
        [1280, 720],
        "{ raw = \"scene.raw\" }",
        20.0,
        [0.0, 0.06],
    );
    let o = detect(&[&rig]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert_eq!(
        t.matches("\nwindow ").count() + t.starts_with("window ") as usize,
        3,
        "{t}"
    );
    assert!(t.contains("3 windows of `cam` (capture `wave`)"), "{t}");
    let out = dir.path().join("rig.detect");
    for k in 0..3 {
        let json: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(out.join(format!("window_{k:04}.json"))).expect("json"),
        )
        .expect("valid JSON");
        let lines = json["lines"].as_array().expect("lines");
        // The 7 polygon edges, each followed through the three windows.
        assert_eq!(lines.len(), 7, "window {k}: {json}");
        for l in lines {
            assert!(l["track_id"].as_u64().is_some(), "{l}");
            assert!(l["support_count"].as_u64().expect("count") >= 40, "{l}");
        }
        let png = std::fs::read(out.join(format!("window_{k:04}.png"))).expect("png");
        assert_eq!(&png[1..4], b"PNG");
    }
    // --max-windows and --out.
    let o2 = dir.path().join("two");
    let o = detect(&[
        &rig,
        "--max-windows",
        "1",
        "--out",
        o2.to_str().expect("utf-8 temp path"),
    ]);
    assert!(o.status.success(), "{}", text(&o));
    assert!(o2.join("window_0000.json").exists() && !o2.join("window_0001.json").exists());
}

#[test]
fn wrong_names_and_an_empty_span_are_clear_errors() {
    let dir = tempfile::tempdir().expect("tempdir");
    synthetic_raw(dir.path());
    let rig = write_rig(
        dir.path(),
        [1280, 720],
        "{ raw = \"scene.raw\" }",
        20.0,
        [5.0, 6.0],
    );
    let o = detect(&[&rig, "--sensor", "camx"]);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(1), "{t}");
    assert!(
        t.contains("no event camera `camx` (did you mean `cam`?)"),
        "{t}"
    );
    let o = detect(&[&rig, "--capture", "wav"]);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(1), "{t}");
    assert!(
        t.contains("no capture `wav` for `cam` (did you mean `wave`?)"),
        "{t}"
    );
    // The recording is 60 ms long: the capture [5, 6] s is empty.
    let o = detect(&[&rig]);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(1), "{t}");
    assert!(
        t.contains("capture `wave` [5, 6] s holds no events of `cam`"),
        "{t}"
    );
    // Events outside the rig's resolution.
    let rig = write_rig(
        dir.path(),
        [640, 480],
        "{ raw = \"scene.raw\" }",
        20.0,
        [0.0, 0.06],
    );
    let o = detect(&[&rig]);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(1), "{t}");
    assert!(t.contains("`cam`") && t.contains("640"), "{t}");
}

#[test]
fn a_simulate_source_that_cannot_be_simulated_says_why() {
    // the davis346 demo rig without its [simulation] table: nothing to simulate from
    let text_rig = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/rigs/davis346-box.toml"
    ))
    .expect("the davis346 rig");
    let cut = text_rig
        .find("\n[simulation]")
        .expect("the rig has a [simulation] table");
    let dir = tempfile::tempdir().expect("tempdir");
    let rig = dir.path().join("davis.toml");
    std::fs::write(&rig, &text_rig[..cut]).expect("write the rig");
    let o = detect(&[rig.to_str().expect("utf-8 path")]);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(1), "{t}");
    assert!(t.contains("davis") && t.contains("simulat"), "{t}");
}

#[test]
fn an_ecd_text_slice_gives_lines() {
    let Some(events) =
        rigcal::testing::data_file("ecd_rotation_slices_tubrip/shapes_rotation/events.txt")
    else {
        return;
    };
    let dir = tempfile::tempdir().expect("tempdir");
    let src = format!("{{ text = \"{}\" }}", events.display());
    let rig = write_rig(dir.path(), [240, 180], &src, 25.0, [0.0, 0.1]);
    let o = detect(&[&rig]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(t.contains("4 windows of `cam`"), "{t}");
    let json: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(dir.path().join("rig.detect/window_0001.json")).expect("json"),
    )
    .expect("valid JSON");
    let lines = json["lines"].as_array().expect("lines");
    assert!(lines.len() >= 4, "{t}\n{json}");
}

/// The events `rigcal detect` reports per window, from its progress lines.
fn window_events(t: &str) -> Vec<usize> {
    t.lines()
        .filter(|l| l.starts_with("window "))
        .map(|l| {
            let words: Vec<&str> = l.split_whitespace().collect();
            let at = words
                .iter()
                .position(|w| *w == "events")
                .expect("an events count");
            words[at - 1].parse().expect("a number of events")
        })
        .collect()
}

/// `rigcal detect` with `line_detection.<key> = true` against the solve's reader with
/// `selection`: the same events per window. 2 ms windows over [0.02, 0.05] s, 15 of them, so
/// that detect's batches (2 × threads windows) are flushed and drained mid-stream too.
fn selection_matches_the_solves(key: &str, selection: rigcal::events::hysteresis::RunSelection) {
    use rigcal::pipeline::inputs::read_event_spans_by_runs;
    let dir = tempfile::tempdir().expect("tempdir");
    let raw = synthetic_raw(dir.path());
    // a capture that starts after the first event: the pixels' history and the runs
    // before the first window count
    let plain = write_rig(
        dir.path(),
        [1280, 720],
        "{ raw = \"scene.raw\" }",
        2.0,
        [0.02, 0.05],
    );
    let o = detect(&[&plain]);
    assert!(o.status.success(), "{}", text(&o));
    let all = window_events(&text(&o));
    let text_of_rig = std::fs::read_to_string(&plain).expect("the rig");
    std::fs::write(
        &plain,
        text_of_rig.replace(
            "line_detection = { window_ms = 2 }",
            &format!("line_detection = {{ window_ms = 2, {key} = true }}"),
        ),
    )
    .expect("rewrite the rig");
    let o = detect(&[&plain]);
    let t = text(&o);
    assert!(o.status.success(), "{t}");
    assert!(
        !t.contains("note:"),
        "detect applies the selection now: {t}"
    );
    let selected = window_events(&t);
    assert_eq!((all.len(), selected.len()), (15, 15), "{t}");
    // the solve's reader, on the same windows of the recording
    let mut stream = rigcal::sources::open_event_file(&raw).expect("the raw opens");
    let mut first = rigcal::sources::EventChunk::default();
    assert!(stream.read_chunk(&mut first).expect("reads"), "events");
    let t0 = first.t_ns[0];
    stream.seek(t0).expect("seeks back");
    let spans: Vec<(i64, i64)> = (0..15)
        .map(|k| {
            let a = t0 + 20_000_000 + k * 2_000_000;
            (a, a + 2_000_000)
        })
        .collect();
    let by_runs = read_event_spans_by_runs(stream.as_mut(), &spans, [1280, 720], selection)
        .expect("the solve's reader reads them");
    let solve: Vec<usize> = by_runs.iter().map(|c| c.len()).collect();
    assert_eq!(
        selected, solve,
        "{key}: detect's windows against the solve's (all: {all:?})"
    );
    assert!(
        selected.iter().sum::<usize>() < all.iter().sum::<usize>(),
        "{key} keeps fewer events: {selected:?} of {all:?}"
    );
}

#[test]
fn run_middles_select_the_events_as_the_solve_reads_them() {
    selection_matches_the_solves(
        "run_middles",
        rigcal::events::hysteresis::RunSelection::Middles,
    );
}

#[test]
fn drop_late_runs_select_the_events_as_the_solve_reads_them() {
    selection_matches_the_solves(
        "drop_late_runs",
        rigcal::events::hysteresis::RunSelection::WithoutLateEnds,
    );
}
