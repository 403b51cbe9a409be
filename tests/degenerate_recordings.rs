//! Degenerate recordings end to end (issue 7's third criterion): `rigcal solve` on a simulated
//! DAVIS346 that slides sideways, without turning, in front of a square-on checkerboard
//! (`tests/fixtures/sim-davis-board-slide.toml`). An event camera sees no edge that runs
//! along its motion, so the board's horizontal lines make no events:
//! - sliding exactly along the rows, only vertical lines are detected: the solve refuses,
//!   names the intrinsics that lines of one direction leave unobservable, and writes nothing;
//! - sliding slightly off the rows, a few horizontal lines are detected and the target is
//!   matched, but the board never turns: the focal lengths trade with its distance. The solve
//!   writes its answer with a large σ and a warning naming fx and fy and the cause, and the
//!   answer is within 3σ of the truth rather than confidently wrong.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

const FIXTURE: &str = "tests/fixtures/sim-davis-board-slide.toml";

/// The fixture with its slide axis replaced by `axis`, in a fresh directory (the simulation
/// cache too), and `rigcal solve` run on it.
fn solve_sliding_along(axis: &str) -> (tempfile::TempDir, PathBuf, Output) {
    let text = std::fs::read_to_string(FIXTURE).expect("the fixture is readable");
    let original = "axis = [1.0, 0.0, 0.0]";
    assert!(text.contains(original), "the fixture slides along x");
    let dir = tempfile::tempdir().expect("a temporary directory");
    let rig = dir.path().join("slide.toml");
    std::fs::write(&rig, text.replace(original, &format!("axis = {axis}")))
        .expect("the rig is written");
    let out = Command::new(env!("CARGO_BIN_EXE_rigcal"))
        .arg("solve")
        .arg(&rig)
        .env("RIGCAL_CACHE", dir.path().join("cache"))
        .output()
        .expect("rigcal runs");
    (dir, rig, out)
}

fn text(o: &Output) -> String {
    format!(
        "{}{}",
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

fn calib_beside(rig: &Path) -> PathBuf {
    rig.with_file_name("slide.calib.toml")
}

#[test]
fn sliding_along_the_boards_rows_is_refused_naming_the_unobservable_intrinsics() {
    let (_dir, rig, out) = solve_sliding_along("[1.0, 0.0, 0.0]");
    let t = text(&out);
    assert_eq!(out.status.code(), Some(1), "{t}");
    assert!(t.contains("nothing could be calibrated"), "{t}");
    // every detection is vertical: 90° from the image's x axis
    assert!(
        t.contains("100 % of the detected line length")
            && t.contains("runs within ±3° of one image direction (90° from the image's x axis)"),
        "{t}"
    );
    assert!(
        t.contains("lines of one direction leave fx, fy, cx, cy and the distortion unobservable"),
        "{t}"
    );
    assert!(
        t.contains("an event camera sees no edge that runs along its motion"),
        "{t}"
    );
    assert!(
        !calib_beside(&rig).exists(),
        "a refused solve writes no calib file"
    );
}

#[test]
fn sliding_slightly_off_the_rows_warns_that_the_focal_lengths_are_weak() {
    // 2.9° off the rows: the horizontal edges move by 5 % of the speed of the vertical ones
    let (_dir, rig, out) = solve_sliding_along("[1.0, 0.05, 0.0]");
    let t = text(&out);
    assert!(out.status.success(), "{t}");
    assert!(
        t.contains(
            "camera `davis`: the focal length trades with the planar target's distance, the sign \
             of views that barely tilt the target"
        ) && t.contains("tilt the target or the camera by 20° or more between views"),
        "{t}"
    );
    assert!(t.contains("fx and fy are weakly observed"), "{t}");
    let calib: toml::Table = std::fs::read_to_string(calib_beside(&rig))
        .expect("the calib file is written")
        .parse()
        .expect("the calib file is TOML");
    let warnings = calib["warnings"].as_array().expect("warnings listed");
    assert!(
        warnings.iter().any(|w| w
            .as_str()
            .is_some_and(|w| w.contains("fx and fy are weakly observed"))),
        "the warning is in the calib file: {warnings:?}"
    );
    let camera = &calib["camera"].as_array().expect("cameras")[0];
    let value = |table: &str, key: &str| -> f64 {
        camera[table][key]
            .as_float()
            .unwrap_or_else(|| panic!("{table}.{key} is a number"))
    };
    // the truth is fx = 251.3, fy = 250.8 px; a slide leaves them to tens of pixels, and
    // the σ says so: the estimate is within 3σ, not 0.1 % off with a σ of 0.2 px
    for (key, truth) in [("fx", 251.3), ("fy", 250.8)] {
        let (est, sigma) = (value("intrinsics", key), value("intrinsics_sigma", key));
        assert!(sigma > 20.0, "{key}: σ {sigma} px should be large");
        assert!(
            (est - truth).abs() < 3.0 * sigma,
            "{key}: {est} ± {sigma} px against the truth {truth} px"
        );
    }
}
