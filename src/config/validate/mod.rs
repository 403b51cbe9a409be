//! Semantic checks of a parsed [`RigFile`]: everything serde cannot see. Every problem is
//! reported (not just the first), each pointing at the offending value.

use std::collections::HashMap;
use std::ops::Range;
use std::path::Path;
use std::sync::Arc;

use super::camera::{CameraConfig, CameraKind};
use super::camera_model::{CameraModel, models_with};
use super::capture::CaptureUse;
use super::diagnostic::Diagnostic;
use super::rig::{RIG_FILE_VERSION, RigFile, SensorKind};
use super::simulation::{MotionKind, MotionSegment, SensorPreset, Simulation};
use super::source::{DataSource, SourceKind, SourceKindName};
use super::span::Spanned;
use super::suggest::{nearest, one_of};
use super::target::{Target, TargetKind};

mod captures;
mod names;
mod options;
mod pairs;
mod sensors;
mod sources;
mod target;

use captures::check_captures;
use names::{check_reference, check_sensor_names, unknown_sensor};
use options::{check_output, check_simulation, check_solve};
use pairs::check_pairs;
use sensors::{check_camera, check_lidar, check_line_detection};
use sources::check_sources;
use target::check_target;

/// In-place builders for diagnostics held by the [`Checker`].
trait DiagnosticExt {
    /// Sets the help line.
    fn hint(&mut self, help: impl Into<String>) -> &mut Self;
    /// Adds a secondary place.
    fn also(&mut self, span: Range<usize>, message: impl Into<String>) -> &mut Self;
}
impl DiagnosticExt for Diagnostic {
    fn hint(&mut self, help: impl Into<String>) -> &mut Self {
        self.help = Some(help.into());
        self
    }
    fn also(&mut self, span: Range<usize>, message: impl Into<String>) -> &mut Self {
        self.related.push(super::diagnostic::Related {
            span,
            message: message.into(),
        });
        self
    }
}

/// Collects diagnostics for one file.
struct Checker<'a> {
    file: &'a Path,
    text: &'a Arc<str>,
    out: Vec<Diagnostic>,
}
impl Checker<'_> {
    fn error(&mut self, span: Option<Range<usize>>, message: impl Into<String>) -> &mut Diagnostic {
        self.out.push(Diagnostic::new(
            self.file,
            Some(self.text.clone()),
            span,
            message,
        ));
        self.out.last_mut().expect("just pushed")
    }

    fn at<T>(&mut self, value: &Spanned<T>, message: impl Into<String>) -> &mut Diagnostic {
        self.error(Some(value.span()), message)
    }

    /// `value > 0` (and finite), else an error naming `what`.
    fn positive(&mut self, value: &Spanned<f64>, what: &str) {
        if !value.is_finite() {
            self.at(
                value,
                format!("{what} must be a finite number, found {}", **value),
            );
        } else if **value <= 0.0 {
            self.at(value, format!("{what} must be positive, found {}", **value));
        }
    }

    /// `value ≥ 0` (and finite).
    fn non_negative(&mut self, value: &Spanned<f64>, what: &str) {
        if !value.is_finite() {
            self.at(
                value,
                format!("{what} must be a finite number, found {}", **value),
            );
        } else if **value < 0.0 {
            self.at(
                value,
                format!("{what} must be zero or positive, found {}", **value),
            );
        }
    }

    /// Every component finite.
    fn finite3(&mut self, value: &Option<Spanned<[f64; 3]>>, what: &str) {
        if let Some(v) = value
            && v.iter().any(|x| !x.is_finite())
        {
            self.at(v, format!("{what} must be finite numbers"));
        }
    }
}

/// "a" or "an" before `word`.
fn article(word: &str) -> &'static str {
    if word.starts_with(['a', 'e', 'i', 'o', 'u']) {
        "an"
    } else {
        "a"
    }
}

/// `[a, b]` for messages.
fn fmt_arr<T: std::fmt::Display>(v: &[T]) -> String {
    let items: Vec<String> = v.iter().map(|x| x.to_string()).collect();
    format!("[{}]", items.join(", "))
}

/// Runs every semantic check; returns the problems found (empty when the rig is valid).
pub fn validate_rig(file: &Path, text: &Arc<str>, rig: &RigFile) -> Vec<Diagnostic> {
    let mut c = Checker {
        file,
        text,
        out: Vec::new(),
    };
    check_header(&mut c, rig);
    let names = check_sensor_names(&mut c, rig);
    check_reference(&mut c, rig, &names);
    for cam in rig.cameras() {
        check_camera(&mut c, rig, cam);
    }
    check_line_detection(&mut c, rig);
    for lidar in &rig.lidar {
        check_lidar(&mut c, rig, lidar);
    }
    check_sources(&mut c, rig);
    check_pairs(&mut c, rig, &names);
    if let Some(t) = &rig.target {
        check_target(&mut c, t);
    }
    check_captures(&mut c, rig, &names);
    check_solve(&mut c, rig);
    check_output(&mut c, rig);
    if let Some(sim) = &rig.simulation {
        check_simulation(&mut c, rig, sim);
    }
    c.out
}

fn check_header(c: &mut Checker<'_>, rig: &RigFile) {
    if *rig.version != RIG_FILE_VERSION {
        c.at(
            &rig.version,
            format!(
                "unsupported rig file version {}; this rigcal reads version {RIG_FILE_VERSION}",
                *rig.version
            ),
        );
    }
    if rig.name.trim().is_empty() {
        c.at(&rig.name, "the rig name is empty");
    }
    if rig.sensors().is_empty() {
        c.error(None, "the rig has no sensors")
            .hint("add at least one `[[event_camera]]`, `[[frame_camera]]` or `[[lidar]]`");
    }
}
