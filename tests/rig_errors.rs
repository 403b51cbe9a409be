//! Golden tests of the rig-file loader's error messages: every `tests/bad_rigs/NN-what.toml`
//! must fail to load with exactly the text in `NN-what.expected`.
//!
//! After a deliberate change of a message, regenerate with
//! `UPDATE_GOLDEN=1 cargo test --test rig_errors` and review every changed golden by eye.

use std::io::Write;
use std::path::{Path, PathBuf};

use rigcal::config::{self, LoadError};

const DIR: &str = "tests/bad_rigs";

/// The bad rig files (files and the directory case), sorted by name, relative to the crate root.
fn cases() -> Vec<PathBuf> {
    let mut out: Vec<PathBuf> = std::fs::read_dir(DIR)
        .expect("tests/bad_rigs exists")
        .map(|e| e.expect("readable entry").path())
        .filter(|p| p.extension().is_some_and(|e| e == "toml"))
        .map(|p| Path::new(DIR).join(p.file_name().expect("entry has a name")))
        .collect();
    out.sort();
    out
}

fn rendered(path: &Path) -> String {
    match config::load(path) {
        Ok(_) => panic!("{} loaded, but it is a bad rig file", path.display()),
        Err(e) => format!("{e}\n"),
    }
}

#[test]
fn bad_rigs_match_their_goldens() {
    let update = std::env::var_os("UPDATE_GOLDEN").is_some();
    let cases = cases();
    assert!(cases.len() >= 25, "only {} bad rig files", cases.len());
    let mut failures = Vec::new();
    for case in &cases {
        let got = rendered(case);
        let golden = case.with_extension("expected");
        if update {
            std::fs::write(&golden, &got).expect("write golden");
            continue;
        }
        match std::fs::read_to_string(&golden) {
            Ok(want) if want == got => {}
            Ok(want) => failures.push(format!(
                "{}: output differs from {}\n--- expected\n{want}--- got\n{got}",
                case.display(),
                golden.display()
            )),
            Err(_) => failures.push(format!(
                "{}: no golden {}",
                case.display(),
                golden.display()
            )),
        }
    }
    assert!(
        failures.is_empty(),
        "{}\n(regenerate with UPDATE_GOLDEN=1 cargo test --test rig_errors, then review)",
        failures.join("\n")
    );
}

#[test]
fn every_golden_has_its_rig_file() {
    for e in std::fs::read_dir(DIR).expect("tests/bad_rigs exists") {
        let p = e.expect("readable entry").path();
        if p.extension().is_some_and(|e| e == "expected") {
            assert!(
                p.with_extension("toml").exists(),
                "orphan golden {}",
                p.display()
            );
        }
    }
}

#[test]
fn multi_error_file_reports_every_problem() {
    let err = config::load(Path::new(DIR).join("38-many-problems.toml")).unwrap_err();
    let d = err.diagnostics().expect("an invalid rig, not an I/O error");
    assert!(d.items.len() >= 7, "{} problems:\n{err}", d.items.len());
    // Sorted by place in the file.
    let starts: Vec<usize> = d
        .items
        .iter()
        .filter_map(|i| i.span.clone())
        .map(|s| s.start)
        .collect();
    assert!(starts.windows(2).all(|w| w[0] <= w[1]));
}

#[test]
fn directory_is_an_io_error() {
    let err = config::load(Path::new(DIR).join("39-directory.toml")).unwrap_err();
    assert!(matches!(err, LoadError::Io { .. }), "{err}");
}

#[test]
fn missing_file_is_an_io_error_naming_the_file() {
    let err = config::load("tests/bad_rigs/does-not-exist.toml").unwrap_err();
    assert!(matches!(err, LoadError::Io { .. }));
    assert!(
        err.to_string()
            .contains("tests/bad_rigs/does-not-exist.toml"),
        "{err}"
    );
}

#[test]
fn huge_file_is_refused_without_reading_it() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("huge.toml");
    let f = std::fs::File::create(&path).expect("create");
    // 100 MB, sparse: the loader must refuse it from its size, not parse it.
    f.set_len(100 * 1024 * 1024).expect("set_len");
    let err = config::load(&path).unwrap_err();
    let text = err.to_string();
    assert!(
        text.contains("larger than 16 MiB (104857600 bytes"),
        "{text}"
    );
}

#[test]
fn megabyte_of_binary_garbage_is_not_utf8() {
    let dir = tempfile::tempdir().expect("tempdir");
    let path = dir.path().join("garbage.toml");
    // Deterministic pseudo-random bytes (xorshift).
    let mut x: u64 = 0x9E37_79B9_7F4A_7C15;
    let mut bytes = Vec::with_capacity(1 << 20);
    for _ in 0..(1 << 20) {
        x ^= x << 13;
        x ^= x >> 7;
        x ^= x << 17;
        bytes.push((x >> 24) as u8);
    }
    std::fs::File::create(&path)
        .and_then(|mut f| f.write_all(&bytes))
        .expect("write");
    let text = config::load(&path).unwrap_err().to_string();
    assert!(
        text.contains("is not UTF-8 text: invalid byte at offset"),
        "{text}"
    );
}

#[test]
fn megabyte_of_text_garbage_reports_a_bounded_number_of_errors() {
    let mut garbage = String::new();
    let mut x: u32 = 12345;
    while garbage.len() < (1 << 20) {
        x = x.wrapping_mul(1_103_515_245).wrapping_add(12345);
        const ALPHABET: &[u8] = b"=[]{}\"'#.,\n abc123";
        let c = ALPHABET[(x >> 16) as usize % ALPHABET.len()] as char;
        garbage.push(c);
    }
    let err = config::load_str(Path::new("garbage.toml"), &garbage).unwrap_err();
    let d = err.diagnostics().expect("invalid rig");
    assert!(!d.items.is_empty() && d.items.len() <= config::MAX_DIAGNOSTICS);
}

#[test]
fn truncated_valid_rig_never_panics() {
    let path = Path::new("rigs/demo-stereo-evk4-os1.toml");
    let text = std::fs::read_to_string(path).expect("demo rig");
    let mut invalid = 0;
    for end in (0..text.len())
        .step_by(13)
        .filter(|e| text.is_char_boundary(*e))
    {
        if config::load_str(path, &text[..end]).is_err() {
            invalid += 1;
        }
    }
    // Most prefixes lack required tables or break a value; the loader must say so, not panic.
    assert!(invalid > 10, "{invalid}");
}

#[test]
fn deeply_nested_input_is_an_error_not_a_stack_overflow() {
    for text in [
        format!("a = {}", "[".repeat(200_000)),
        format!("a = {}", "{b=".repeat(100_000)),
    ] {
        let err = config::load_str(Path::new("deep.toml"), &text).unwrap_err();
        let rendered = err.to_string();
        assert!(rendered.contains("deep.toml:1:"), "{rendered}");
        // Long lines are cut around the span: the message stays small.
        assert!(rendered.len() < 4000, "{} bytes", rendered.len());
    }
}

mod properties {
    use std::path::Path;

    use proptest::prelude::*;
    use rigcal::config;

    const DEMO: &str = include_str!("../rigs/demo-stereo-evk4-os1.toml");

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]

        /// Any text either loads or gives diagnostics that render; never a panic.
        #[test]
        fn arbitrary_text_never_panics(text in "\\PC{0,400}") {
            if let Err(e) = config::load_str(Path::new("p.toml"), &text) {
                prop_assert!(e.to_string().contains("error"));
            }
        }

        /// One character of the demo rig replaced by TOML punctuation or a digit.
        #[test]
        fn mutated_demo_rig_never_panics(pos in 0usize..DEMO.len(), pick in 0usize..16) {
            let replacement = ['[', ']', '{', '}', '=', '"', '\'', ',', '.', '#', '\n', '-', '0', '9', 'x', ' '][pick];
            let mut text = DEMO.to_string();
            let mut at = pos.min(text.len() - 1);
            while !text.is_char_boundary(at) {
                at -= 1;
            }
            let len = text[at..].chars().next().map_or(0, char::len_utf8);
            text.replace_range(at..at + len, &replacement.to_string());
            match config::load_str(Path::new("rigs/demo.toml"), &text) {
                Ok(l) => prop_assert!(!l.rig.sensors().is_empty()),
                Err(e) => {
                    let d = e.diagnostics().expect("text input cannot give an I/O error");
                    prop_assert!(!d.items.is_empty());
                    prop_assert!(!e.to_string().is_empty());
                }
            }
        }
    }
}

#[test]
fn crlf_line_endings_render_like_lf() {
    let path = Path::new(DIR).join("38-many-problems.toml");
    let lf = std::fs::read_to_string(&path).expect("bad rig");
    let crlf = lf.replace('\n', "\r\n");
    let got = config::load_str(&path, &crlf).unwrap_err().to_string();
    let want = config::load_str(&path, &lf).unwrap_err().to_string();
    assert_eq!(got, want);
    assert!(!got.contains('\r'));
}
