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
use super::simulation::{SensorPreset, Simulation};
use super::source::{DataSource, SourceKind, SourceKindName};
use super::span::Spanned;
use super::suggest::{nearest, one_of};
use super::target::{Target, TargetKind};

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
        if !(**value > 0.0 && value.is_finite()) {
            self.at(value, format!("{what} must be positive, found {}", **value));
        }
    }

    /// `value ≥ 0` (and finite).
    fn non_negative(&mut self, value: &Spanned<f64>, what: &str) {
        if !(**value >= 0.0 && value.is_finite()) {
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
    for cam in &rig.event_camera {
        let ld = &cam.line_detection;
        for (key, v) in ld.positive_entries() {
            c.positive(v, &format!("line_detection.{key}"));
        }
        if let Some(k) = &ld.k_neighbours
            && **k < 3
        {
            c.at(
                k,
                format!(
                    "line_detection.k_neighbours must be at least 3, found {}",
                    **k
                ),
            )
            .hint("a plane normal needs 3 or more neighbours; the method suggests 20–50");
        }
    }
    for cam in &rig.frame_camera {
        let ld = &cam.line_detection;
        if let Some(v) = &ld.min_length_px {
            c.positive(v, "line_detection.min_length_px");
        }
        if let Some(s) = &ld.stride
            && **s == 0
        {
            c.at(s, "line_detection.stride must be at least 1, found 0");
        }
    }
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

/// Checks names (unique, well-formed) and returns the first definition of each.
fn check_sensor_names<'r>(
    c: &mut Checker<'_>,
    rig: &'r RigFile,
) -> HashMap<&'r str, (SensorKind, &'r Spanned<String>)> {
    let mut seen: HashMap<&str, (SensorKind, &Spanned<String>)> = HashMap::new();
    for s in rig.sensors() {
        let name = s.name.as_str();
        if name.is_empty() {
            c.at(s.name, "sensor name is empty");
            continue;
        }
        if !name
            .chars()
            .all(|ch| ch.is_ascii_alphanumeric() || ch == '_' || ch == '-')
        {
            c.at(
                s.name,
                format!("sensor name `{name}` may only contain ASCII letters, digits, `_` and `-`"),
            )
            .hint("names become keys and file names, e.g. `T_lidar_top_evk4_left`");
        }
        match seen.get(name) {
            Some((_, first)) => {
                let first_span = first.span();
                c.at(s.name, format!("duplicate sensor name `{name}`"))
                    .also(first_span, "first defined here")
                    .hint("every sensor needs its own name");
            }
            None => {
                seen.insert(name, (s.kind, s.name));
            }
        }
    }
    seen
}

/// An error for a name that does not refer to a sensor, with the nearest one.
fn unknown_sensor(
    c: &mut Checker<'_>,
    at: &Spanned<String>,
    role: &str,
    names: &HashMap<&str, (SensorKind, &Spanned<String>)>,
    candidates: impl Fn(SensorKind) -> bool,
) {
    let mut valid: Vec<(&str, usize)> = names
        .iter()
        .filter(|(_, (k, _))| candidates(*k))
        .map(|(n, (_, s))| (*n, s.span().start))
        .collect();
    valid.sort_by_key(|(_, start)| *start);
    let valid: Vec<&str> = valid.into_iter().map(|(n, _)| n).collect();
    let msg = match nearest(at, valid.iter().copied()) {
        Some(best) => format!(
            "{role} `{}` is not a sensor of this rig, did you mean `{best}`?",
            at.as_str()
        ),
        None => format!("{role} `{}` is not a sensor of this rig", at.as_str()),
    };
    let d = c.at(at, msg);
    if !valid.is_empty() {
        d.help = Some(format!("expected {}", one_of(&valid)));
    }
}

fn check_reference(
    c: &mut Checker<'_>,
    rig: &RigFile,
    names: &HashMap<&str, (SensorKind, &Spanned<String>)>,
) {
    match &rig.reference {
        Some(r) => {
            if !names.contains_key(r.as_str()) {
                unknown_sensor(c, r, "reference", names, |_| true);
            }
        }
        None => {
            let sensors = rig.sensors();
            if sensors.len() > 1 {
                c.error(
                    None,
                    format!(
                        "a rig with {} sensors needs a `reference` sensor",
                        sensors.len()
                    ),
                )
                .hint(format!(
                    "add e.g. `reference = \"{}\"` at the top: extrinsics are expressed relative to it",
                    sensors[0].name.as_str()
                ));
            }
        }
    }
}

fn check_camera(c: &mut Checker<'_>, rig: &RigFile, cam: &dyn CameraConfig) {
    let name = cam.name().as_str();
    let res = cam.resolution();
    if res[0] == 0 || res[1] == 0 {
        c.at(
            res,
            format!(
                "camera `{name}`: resolution must be positive, found {}",
                fmt_arr(&**res)
            ),
        )
        .hint("resolution is `[width, height]` in pixels");
    }
    let model: CameraModel = **cam.model();
    let params = model.parameters();
    let mut fixed_seen: HashMap<&str, &Spanned<String>> = HashMap::new();
    let guess = cam.guess();
    for f in cam.fixed() {
        let p = f.as_str();
        if !model.has_parameter(p) {
            let msg = match nearest(p, params.iter().copied()) {
                Some(best) if best != p => format!(
                    "camera `{name}`: `{p}` is not a parameter of `{}`, did you mean `{best}`?",
                    model.key()
                ),
                _ => format!(
                    "camera `{name}`: `{p}` is not a parameter of `{}`",
                    model.key()
                ),
            };
            let others = models_with(p);
            let help = if others.is_empty() {
                format!("`{}` has {}", model.key(), one_of(params))
            } else {
                format!(
                    "`{}` has {}; `{p}` belongs to {}",
                    model.key(),
                    one_of(params),
                    one_of(&others)
                )
            };
            c.at(f, msg).hint(help);
            continue;
        }
        if let Some(first) = fixed_seen.get(p) {
            let span = first.span();
            c.at(
                f,
                format!("camera `{name}`: `{p}` is listed twice in `fixed`"),
            )
            .also(span, "first listed here");
            continue;
        }
        fixed_seen.insert(p, f);
        let guessed = guess.is_some_and(|g| g.intrinsic_entries().iter().any(|(n, _)| *n == p));
        if (p == "fx" || p == "fy") && !guessed {
            c.at(f, format!("camera `{name}`: fixed `{p}` needs a guess"))
                .hint(format!(
                    "a fixed parameter is held at its guess; add `guess = {{ {p} = … }}` (cx, cy default to the image centre, distortion to zero)"
                ));
        }
    }
    if let Some(g) = guess {
        for (p, v) in g.intrinsic_entries() {
            if !model.has_parameter(p) {
                c.at(
                    v,
                    format!(
                        "camera `{name}`: guess of `{p}`, which `{}` does not have",
                        model.key()
                    ),
                )
                .hint(format!(
                    "`{}` has {}; `{p}` belongs to {}",
                    model.key(),
                    one_of(params),
                    one_of(&models_with(p))
                ));
                continue;
            }
            if !v.is_finite() {
                c.at(
                    v,
                    format!("camera `{name}`: guess of `{p}` must be a finite number"),
                );
                continue;
            }
            if (p == "fx" || p == "fy") && **v <= 0.0 {
                c.at(
                    v,
                    format!(
                        "camera `{name}`: focal length guess `{p}` must be positive, found {}",
                        **v
                    ),
                );
            }
        }
        for (p, v, axis) in [("cx", &g.cx, 0usize), ("cy", &g.cy, 1usize)] {
            if let Some(v) = v {
                let size = res[axis] as f64;
                if size > 0.0 && v.is_finite() && !(-0.5..=size - 0.5).contains(&**v) {
                    c.at(
                        v,
                        format!(
                            "camera `{name}`: principal point guess `{p}` = {} is outside the image (0 to {})",
                            **v,
                            size - 1.0
                        ),
                    )
                    .hint("pixels follow OpenCV: the centre of the top-left pixel is (0, 0)");
                }
            }
        }
        c.finite3(&g.xyz_m, &format!("camera `{name}`: guess xyz_m"));
        c.finite3(&g.rpy_deg, &format!("camera `{name}`: guess rpy_deg"));
        if g.extrinsic().is_some() && rig.reference_name() == Some(name) {
            let span = g.xyz_m.as_ref().or(g.rpy_deg.as_ref()).map(|v| v.span());
            c.error(
                span,
                format!("camera `{name}` is the reference sensor and has no extrinsic to guess"),
            )
            .hint("extrinsics are relative to the reference; remove `xyz_m`/`rpy_deg` here");
        }
    }
}

fn check_lidar(c: &mut Checker<'_>, rig: &RigFile, lidar: &super::lidar::Lidar) {
    let name = lidar.name.as_str();
    if let Some(v) = &lidar.min_range_m {
        c.non_negative(v, &format!("lidar `{name}`: min_range_m"));
    }
    if let Some(v) = &lidar.max_range_m {
        c.positive(v, &format!("lidar `{name}`: max_range_m"));
        if lidar.max_range_m() <= lidar.min_range_m() && **v > 0.0 {
            let d = c.at(
                v,
                format!(
                    "lidar `{name}`: max_range_m ({}) must be greater than min_range_m ({})",
                    lidar.max_range_m(),
                    lidar.min_range_m()
                ),
            );
            if let Some(min) = &lidar.min_range_m {
                d.related.push(super::diagnostic::Related {
                    span: min.span(),
                    message: "min_range_m set here".into(),
                });
            }
        }
    }
    if let Some(f) = &lidar.intensity_field
        && f.trim().is_empty()
    {
        c.at(f, format!("lidar `{name}`: intensity_field is empty"));
    }
    if let Some(g) = &lidar.guess {
        c.finite3(&g.xyz_m, &format!("lidar `{name}`: guess xyz_m"));
        c.finite3(&g.rpy_deg, &format!("lidar `{name}`: guess rpy_deg"));
        if rig.reference_name() == Some(name) && (g.xyz_m.is_some() || g.rpy_deg.is_some()) {
            c.at(
                g,
                format!("lidar `{name}` is the reference sensor and has no extrinsic to guess"),
            )
            .hint("extrinsics are relative to the reference; remove this guess");
        }
    }
}

/// The source kinds a sensor kind can read.
fn allowed_sources(kind: SensorKind) -> &'static [SourceKindName] {
    use SourceKindName::*;
    match kind {
        SensorKind::EventCamera => &[Mcap, Rosbag2, Raw, Dat, Aedat4, Text, Simulate],
        SensorKind::FrameCamera => &[Images, Mcap, Rosbag2],
        SensorKind::Lidar => &[Mcap, Rosbag2, PcdDir, KittiDir, Simulate],
    }
}

fn check_sources(c: &mut Checker<'_>, rig: &RigFile) {
    let mut simulated: Vec<&Spanned<String>> = Vec::new();
    let mut recorded: Vec<&Spanned<String>> = Vec::new();
    for s in rig.sensors() {
        let name = s.name.as_str();
        let what = s.kind.key().replace('_', " ");
        let kinds = s.source.kinds();
        let allowed: Vec<&str> = allowed_sources(s.kind).iter().map(|k| k.key()).collect();
        let kind = match kinds.len() {
            0 => {
                c.at(
                    s.source,
                    format!("{what} `{name}`: the source names no data"),
                )
                .hint(format!("give one of {}", one_of(&allowed)));
                continue;
            }
            1 => kinds[0],
            n => {
                let keys: Vec<&str> = kinds.iter().map(|k| k.name().key()).collect();
                c.at(
                    s.source,
                    format!(
                        "{what} `{name}`: the source has {n} kinds ({}); give exactly one",
                        one_of(&keys)
                    ),
                );
                continue;
            }
        };
        let kn = kind.name();
        if !allowed_sources(s.kind).contains(&kn) {
            let span = match kind {
                SourceKind::Path { path, .. } => path.span(),
                SourceKind::Simulate(sim) => sim.span(),
            };
            let help = if s.kind == SensorKind::FrameCamera && kn == SourceKindName::Simulate {
                "the simulator has no frame-camera model yet".to_string()
            } else {
                format!("{} {what} reads {}", article(&what), one_of(&allowed))
            };
            c.error(
                Some(span),
                format!("{what} `{name}` cannot read a `{}` source", kn.key()),
            )
            .hint(help);
            continue;
        }
        check_topic(c, &what, name, s.source);
        match kind {
            SourceKind::Path { path, .. } => {
                recorded.push(s.name);
                if path.trim().is_empty() {
                    c.at(
                        path,
                        format!("{what} `{name}`: the `{}` path is empty", kn.key()),
                    );
                }
            }
            SourceKind::Simulate(sim) => {
                simulated.push(s.name);
                check_simulated_sensor(c, rig, s.kind, s.name, sim);
            }
        }
    }
    check_shared_data(c, rig);
    if let (Some(sim), Some(rec)) = (simulated.first(), recorded.first()) {
        let span = rec.span();
        c.at(
            *sim,
            format!(
                "sensor `{}` is simulated but `{}` is recorded; a rig is either all simulated or all recorded",
                sim.as_str(),
                rec.as_str()
            ),
        )
        .also(span, "recorded sensor")
        .hint("simulated and recorded data share no clock");
    }
    if !simulated.is_empty() && rig.simulation.is_none() {
        c.at(
            simulated[0],
            format!(
                "sensor `{}` is simulated but the rig has no `[simulation]` table",
                simulated[0].as_str()
            ),
        )
        .hint("add `[simulation]` with at least `duration_s`");
    }
}

/// Two sensors reading the same file (and topic) is a copy-paste slip: each sensor has its
/// own stream.
fn check_shared_data(c: &mut Checker<'_>, rig: &RigFile) {
    /// (path, topic) → (first sensor's name, where it names the stream).
    type FirstReader<'r> = (&'r Spanned<String>, Range<usize>);
    let mut seen: HashMap<(String, Option<String>), FirstReader<'_>> = HashMap::new();
    for s in rig.sensors() {
        let Some(SourceKind::Path { path, topic, .. }) = s.source.kind() else {
            continue;
        };
        let key = (
            path.trim_start_matches("./").to_string(),
            topic.map(|t| t.to_string()),
        );
        let at = topic.map_or(path.span(), |t| t.span());
        match seen.get(&key) {
            Some((first, first_at)) => {
                let what = match topic {
                    Some(t) => format!("topic `{}` of `{}`", t.as_str(), path.as_str()),
                    None => format!("`{}`", path.as_str()),
                };
                let (first_name, first_at) = (first.to_string(), first_at.clone());
                c.error(
                    Some(at),
                    format!(
                        "sensors `{first_name}` and `{}` both read {what}",
                        s.name.as_str()
                    ),
                )
                .also(first_at, format!("`{first_name}` reads it here"))
                .hint("each sensor has its own stream; is this a copy-paste slip?");
            }
            None => {
                seen.insert(key, (s.name, at));
            }
        }
    }
}

fn check_topic(c: &mut Checker<'_>, what: &str, name: &str, source: &Spanned<DataSource>) {
    let Some(kind) = source.kind() else { return };
    match (kind.name().needs_topic(), &source.topic) {
        (true, None) => {
            c.at(
                source,
                format!(
                    "{what} `{name}`: a `{}` source needs a `topic`",
                    kind.name().key()
                ),
            )
            .hint("e.g. `topic = \"/evk4_left/events\"`");
        }
        (true, Some(t)) if !t.starts_with('/') => {
            c.at(
                t,
                format!(
                    "{what} `{name}`: topic `{}` must start with `/`",
                    t.as_str()
                ),
            );
        }
        (false, Some(t)) => {
            c.at(
                t,
                format!(
                    "{what} `{name}`: a `{}` source has no topics",
                    kind.name().key()
                ),
            )
            .hint("`topic` goes with `mcap` and `rosbag2` sources only");
        }
        _ => {}
    }
}

fn check_simulated_sensor(
    c: &mut Checker<'_>,
    rig: &RigFile,
    kind: SensorKind,
    name: &Spanned<String>,
    sim: &Spanned<super::simulation::SimulatedSensor>,
) {
    let n = name.as_str();
    let preset: SensorPreset = *sim.preset;
    if kind.is_camera() == preset.is_lidar() {
        let valid: &[&str] = if kind.is_camera() {
            &["evk4", "davis346"]
        } else {
            &["os1-64", "os1-128", "vlp-16"]
        };
        c.at(
            &sim.preset,
            format!(
                "`{}` is a {} preset but `{n}` is {} {}",
                preset.key(),
                if preset.is_lidar() { "lidar" } else { "camera" },
                article(kind.key()),
                kind.key().replace('_', " ")
            ),
        )
        .hint(format!("expected {}", one_of(valid)));
        return;
    }
    let reference = rig.reference_name() == Some(n);
    if reference
        && (sim.xyz_m().iter().any(|v| *v != 0.0) || sim.rpy_deg().iter().any(|v| *v != 0.0))
    {
        let span = sim
            .xyz_m
            .as_ref()
            .or(sim.rpy_deg.as_ref())
            .map(|v| v.span());
        c.error(
            span,
            format!("`{n}` is the reference sensor; its true extrinsic must be zero"),
        )
        .hint("give the other sensors' poses relative to the reference");
    }
    c.finite3(&sim.xyz_m, &format!("`{n}`: simulate.xyz_m"));
    c.finite3(&sim.rpy_deg, &format!("`{n}`: simulate.rpy_deg"));
    if preset.is_lidar() {
        if let Some(i) = &sim.intrinsics {
            c.at(
                i,
                format!("lidar `{n}`: a simulated lidar has no intrinsics"),
            );
        }
        return;
    }
    let Some(cam) = rig
        .cameras()
        .into_iter()
        .find(|cam| cam.name().as_str() == n)
    else {
        return;
    };
    if cam.kind() == CameraKind::Event
        && let Some(expected) = preset.camera_resolution()
        && **cam.resolution() != expected
    {
        c.at(
            cam.resolution(),
            format!(
                "camera `{n}`: resolution {} does not match the `{}` preset's {}",
                fmt_arr(&**cam.resolution()),
                preset.key(),
                fmt_arr(&expected)
            ),
        )
        .also(sim.preset.span(), "preset chosen here");
    }
    let Some(intr) = &sim.intrinsics else {
        c.at(
            sim,
            format!("camera `{n}`: a simulated camera needs its true `intrinsics`"),
        )
        .hint("add `intrinsics = { fx = …, fy = …, cx = …, cy = … }` inside `simulate`");
        return;
    };
    for (p, v) in [("fx", &intr.fx), ("fy", &intr.fy)] {
        c.positive(v, &format!("camera `{n}`: simulated {p}"));
    }
    let res = cam.resolution();
    for (p, v, axis) in [("cx", &intr.cx, 0usize), ("cy", &intr.cy, 1usize)] {
        let size = res[axis] as f64;
        if !(v.is_finite() && (-0.5..=size - 0.5).contains(&**v)) {
            c.at(
                v,
                format!(
                    "camera `{n}`: simulated `{p}` = {} is outside the image (0 to {})",
                    **v,
                    size - 1.0
                ),
            );
        }
    }
    let model = **cam.model();
    for (p, v) in intr.distortion_entries() {
        if !model.has_parameter(p) {
            c.at(
                v,
                format!(
                    "camera `{n}`: simulated `{p}`, which `{}` does not have",
                    model.key()
                ),
            )
            .hint(format!(
                "`{}` has {}",
                model.key(),
                one_of(model.parameters())
            ));
        }
    }
}

fn check_pairs(
    c: &mut Checker<'_>,
    rig: &RigFile,
    names: &HashMap<&str, (SensorKind, &Spanned<String>)>,
) {
    let mut seen: HashMap<(String, String), Range<usize>> = HashMap::new();
    for pair in &rig.stereo {
        let mut ok = true;
        for (role, member) in [("stereo.left", &pair.left), ("stereo.right", &pair.right)] {
            match names.get(member.as_str()) {
                None => {
                    unknown_sensor(c, member, role, names, SensorKind::is_camera);
                    ok = false;
                }
                Some((kind, _)) if !kind.is_camera() => {
                    c.at(
                        member,
                        format!("{role} `{}` is a lidar, not a camera", member.as_str()),
                    )
                    .hint("a stereo pair is two cameras; pair lidars with `[[lidar_camera]]`");
                    ok = false;
                }
                _ => {}
            }
        }
        if !ok {
            continue;
        }
        if pair.left.as_str() == pair.right.as_str() {
            let span = pair.left.span();
            c.at(
                &pair.right,
                format!(
                    "stereo pair of `{}` with itself; a stereo pair is two distinct cameras",
                    pair.left.as_str()
                ),
            )
            .also(span, "left camera");
            continue;
        }
        let mut key = [pair.left.to_string(), pair.right.to_string()];
        key.sort();
        let key = (key[0].clone(), key[1].clone());
        match seen.get(&key) {
            Some(first) => {
                let first = first.clone();
                c.at(
                    &pair.left,
                    format!(
                        "stereo pair `{}`–`{}` is listed twice",
                        pair.left.as_str(),
                        pair.right.as_str()
                    ),
                )
                .also(first, "first listed here");
            }
            None => {
                seen.insert(key, pair.left.span());
            }
        }
    }
    let Some(pairs) = &rig.lidar_camera else {
        return;
    };
    let mut seen: HashMap<(String, String), Range<usize>> = HashMap::new();
    for pair in pairs {
        let mut ok = true;
        match names.get(pair.lidar.as_str()) {
            None => {
                unknown_sensor(c, &pair.lidar, "lidar_camera.lidar", names, |k| {
                    k == SensorKind::Lidar
                });
                ok = false;
            }
            Some((kind, _)) if *kind != SensorKind::Lidar => {
                c.at(
                    &pair.lidar,
                    format!(
                        "lidar_camera.lidar `{}` is a camera, not a lidar",
                        pair.lidar.as_str()
                    ),
                );
                ok = false;
            }
            _ => {}
        }
        match names.get(pair.camera.as_str()) {
            None => {
                unknown_sensor(
                    c,
                    &pair.camera,
                    "lidar_camera.camera",
                    names,
                    SensorKind::is_camera,
                );
                ok = false;
            }
            Some((kind, _)) if !kind.is_camera() => {
                c.at(
                    &pair.camera,
                    format!(
                        "lidar_camera.camera `{}` is a lidar, not a camera",
                        pair.camera.as_str()
                    ),
                );
                ok = false;
            }
            _ => {}
        }
        if !ok {
            continue;
        }
        let key = (pair.lidar.to_string(), pair.camera.to_string());
        match seen.get(&key) {
            Some(first) => {
                let first = first.clone();
                c.at(
                    &pair.lidar,
                    format!(
                        "lidar–camera pair `{}`–`{}` is listed twice",
                        pair.lidar.as_str(),
                        pair.camera.as_str()
                    ),
                )
                .also(first, "first listed here");
            }
            None => {
                seen.insert(key, pair.lidar.span());
            }
        }
    }
}

/// Whether all points lie in one plane (relative tolerance 1e-9 of the extent).
fn coplanar(points: &[[f64; 3]]) -> bool {
    let sub = |a: [f64; 3], b: [f64; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    let cross = |a: [f64; 3], b: [f64; 3]| {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    };
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let p0 = points[0];
    let extent = points
        .iter()
        .map(|p| dot(sub(*p, p0), sub(*p, p0)).sqrt())
        .fold(0.0, f64::max);
    if extent == 0.0 {
        return true;
    }
    // Find the best-conditioned normal from p0 and pairs of other points.
    let mut best = [0.0; 3];
    let mut best_norm = 0.0;
    for (i, a) in points.iter().enumerate() {
        for b in &points[i + 1..] {
            let n = cross(sub(*a, p0), sub(*b, p0));
            let norm = dot(n, n).sqrt();
            if norm > best_norm {
                best_norm = norm;
                best = n;
            }
        }
    }
    if best_norm <= 1e-12 * extent * extent {
        return true; // all collinear
    }
    let n = [
        best[0] / best_norm,
        best[1] / best_norm,
        best[2] / best_norm,
    ];
    points
        .iter()
        .all(|p| dot(sub(*p, p0), n).abs() <= 1e-9 * extent)
}

fn check_target(c: &mut Checker<'_>, t: &Target) {
    let kind = *t.kind;
    let k = kind.key();
    let needs: &[&str] = match kind {
        TargetKind::Box => &["size_m"],
        TargetKind::Checkerboard => &["inner_corners", "square_m"],
        TargetKind::PlanarLines | TargetKind::Lines => &["lines"],
    };
    let present: [(&str, Option<Range<usize>>); 4] = [
        ("size_m", t.size_m.as_ref().map(|v| v.span())),
        ("inner_corners", t.inner_corners.as_ref().map(|v| v.span())),
        ("square_m", t.square_m.as_ref().map(|v| v.span())),
        (
            "lines",
            t.lines.as_ref().and_then(|l| l.first()).map(|v| v.span()),
        ),
    ];
    for (key, span) in &present {
        let given = span.is_some() || (*key == "lines" && t.lines.is_some());
        if needs.contains(key) && !given {
            c.at(&t.kind, format!("a `{k}` target needs `{key}`"));
        } else if !needs.contains(key) && given {
            let span = span.clone().or(Some(t.kind.span()));
            c.error(span, format!("`{key}` does not apply to a `{k}` target"))
                .hint(format!("a `{k}` target takes {}", one_of(needs)));
        }
    }
    if let (TargetKind::Box, Some(s)) = (kind, &t.size_m)
        && s.iter().any(|v| !(*v > 0.0 && v.is_finite()))
    {
        c.at(
            s,
            format!("box size_m must be positive, found {}", fmt_arr(&**s)),
        );
    }
    if kind == TargetKind::Checkerboard {
        if let Some(ic) = &t.inner_corners
            && (ic[0] < 2 || ic[1] < 2)
        {
            c.at(
                ic,
                format!(
                    "checkerboard inner_corners must be at least [2, 2], found {}",
                    fmt_arr(&**ic)
                ),
            )
            .hint("count the inner corners (where four squares meet), not the squares");
        }
        if let Some(s) = &t.square_m {
            c.positive(s, "checkerboard square_m");
        }
    }
    if let (TargetKind::PlanarLines | TargetKind::Lines, Some(lines)) = (kind, &t.lines) {
        let min = if kind == TargetKind::PlanarLines {
            4
        } else {
            6
        };
        if lines.len() < min {
            let span = lines.first().map(|l| l.span()).unwrap_or(t.kind.span());
            c.error(
                Some(span),
                format!(
                    "a `{k}` target needs at least {min} lines, found {}",
                    lines.len()
                ),
            )
            .hint(
                "the DLT initialisation needs 4 planar or 6 non-planar lines; 8 or more are robust",
            );
        }
        let mut usable = true;
        for l in lines {
            let [a, b] = **l;
            if a.iter().chain(b.iter()).any(|v| !v.is_finite()) {
                c.at(l, "line endpoints must be finite numbers");
                usable = false;
            } else if a == b {
                c.at(l, "line has zero length: both endpoints are the same point");
                usable = false;
            }
        }
        if usable && lines.len() >= 3 {
            let points: Vec<[f64; 3]> = lines.iter().flat_map(|l| [l[0], l[1]]).collect();
            let planar = coplanar(&points);
            if kind == TargetKind::PlanarLines && !planar {
                c.at(
                    &t.kind,
                    "the lines of a `planar_lines` target are not in one plane",
                )
                .hint("use `kind = \"lines\"` for non-planar line sets");
            }
            if kind == TargetKind::Lines && planar {
                c.at(
                    &t.kind,
                    "the lines of a `lines` target all lie in one plane",
                )
                .hint("use `kind = \"planar_lines\"`: a non-planar DLT cannot use them");
            }
        }
    }
}

fn check_captures(
    c: &mut Checker<'_>,
    rig: &RigFile,
    names: &HashMap<&str, (SensorKind, &Spanned<String>)>,
) {
    let mut seen: HashMap<&str, Range<usize>> = HashMap::new();
    let mut spans: Vec<(f64, f64, &Spanned<[f64; 2]>, &str)> = Vec::new();
    let has_lidar = !rig.lidar.is_empty();
    let has_camera = !rig.cameras().is_empty();
    let has_event = !rig.event_camera.is_empty();
    for cap in &rig.capture {
        let cn = cap.name.as_str();
        if cn.trim().is_empty() {
            c.at(&cap.name, "capture name is empty");
        } else if let Some(first) = seen.get(cn) {
            let first = first.clone();
            c.at(&cap.name, format!("duplicate capture name `{cn}`"))
                .also(first, "first defined here");
        } else {
            seen.insert(cn, cap.name.span());
        }
        let [start, end] = *cap.span_s;
        if !(start.is_finite() && end.is_finite()) {
            c.at(
                &cap.span_s,
                format!("capture `{cn}`: span_s must be finite numbers"),
            );
        } else if start < 0.0 {
            c.at(
                &cap.span_s,
                format!("capture `{cn}`: span_s starts before the recording ({start} s)"),
            )
            .hint("times are seconds from the start of the recording");
        } else if end <= start {
            c.at(
                &cap.span_s,
                format!(
                    "capture `{cn}`: span_s [{start}, {end}] is {}",
                    if end < start { "reversed" } else { "empty" }
                ),
            )
            .hint("span_s is `[start, end]` with start < end, in seconds");
        } else {
            spans.push((start, end, &cap.span_s, cn));
            if let Some(sim) = &rig.simulation
                && end > *sim.duration_s
            {
                c.at(
                    &cap.span_s,
                    format!(
                        "capture `{cn}`: span_s ends at {end} s, after the simulated recording ({} s)",
                        *sim.duration_s
                    ),
                )
                .also(sim.duration_s.span(), "duration set here");
            }
        }
        if cap.uses.is_empty() {
            c.at(&cap.uses, format!("capture `{cn}` has no uses"))
                .hint("list any of `lines`, `planes`, `edges`, `mutual_information`");
        }
        let mut uses_seen: Vec<CaptureUse> = Vec::new();
        for u in cap.uses.iter() {
            let use_ = **u;
            if uses_seen.contains(&use_) {
                c.at(
                    u,
                    format!("capture `{cn}`: `{}` is listed twice", use_.key()),
                );
                continue;
            }
            uses_seen.push(use_);
            let target_kind = rig.target.as_ref().map(|t| *t.kind);
            match use_ {
                CaptureUse::Lines => {
                    if target_kind.is_none() {
                        c.at(
                            u,
                            format!("capture `{cn}` uses `lines` but the rig has no `[target]`"),
                        )
                        .hint("describe the target's lines: a box, a checkerboard or a line set");
                    }
                    if !has_camera {
                        c.at(
                            u,
                            format!("capture `{cn}` uses `lines` but the rig has no camera"),
                        );
                    }
                }
                CaptureUse::Planes | CaptureUse::Edges => {
                    if !has_lidar {
                        c.at(
                            u,
                            format!(
                                "capture `{cn}` uses `{}` but the rig has no lidar",
                                use_.key()
                            ),
                        );
                    }
                    match target_kind {
                        None => {
                            c.at(
                                u,
                                format!(
                                    "capture `{cn}` uses `{}` but the rig has no `[target]`",
                                    use_.key()
                                ),
                            )
                            .hint("lidar planes and edges come from a box or checkerboard target");
                        }
                        Some(k) if !k.has_planes() => {
                            c.at(
                                u,
                                format!(
                                    "capture `{cn}` uses `{}` but a `{}` target has no planes a lidar sees",
                                    use_.key(),
                                    k.key()
                                ),
                            )
                            .hint("use a `box` or `checkerboard` target");
                        }
                        _ => {}
                    }
                }
                CaptureUse::MutualInformation => {
                    if !(has_lidar && has_event) {
                        c.at(
                            u,
                            format!(
                                "capture `{cn}` uses `mutual_information`, which needs a lidar and an event camera"
                            ),
                        );
                    }
                }
            }
        }
        if let Some(sensors) = &cap.sensors {
            let mut listed: Vec<&str> = Vec::new();
            for s in sensors {
                if !names.contains_key(s.as_str()) {
                    unknown_sensor(c, s, &format!("capture `{cn}`: sensor"), names, |_| true);
                } else if listed.contains(&s.as_str()) {
                    c.at(
                        s,
                        format!("capture `{cn}`: sensor `{}` is listed twice", s.as_str()),
                    );
                } else {
                    listed.push(s.as_str());
                }
            }
        }
    }
    spans.sort_by(|a, b| a.0.total_cmp(&b.0));
    for w in spans.windows(2) {
        let (a, b) = (&w[0], &w[1]);
        if b.0 < a.1 {
            let first = a.2.span();
            c.at(
                b.2,
                format!(
                    "capture `{}` [{}, {}] overlaps capture `{}` [{}, {}]",
                    b.3, b.0, b.1, a.3, a.0, a.1
                ),
            )
            .also(first, format!("`{}` spans this", a.3))
            .hint("captures are disjoint time segments; shorten one of them");
        }
    }
}

fn check_solve(c: &mut Checker<'_>, rig: &RigFile) {
    let s = &rig.solve;
    if let Some(loss) = &s.loss
        && let Some(scale) = &loss.scale
    {
        c.positive(scale, "solve.loss.scale");
        if *loss.kind == super::solve::LossKind::Trivial {
            c.at(scale, "the `trivial` loss has no scale")
                .hint("remove `scale` or choose `huber` or `cauchy`");
        }
    }
    for (key, v) in [
        ("function_tolerance", &s.function_tolerance),
        ("gradient_tolerance", &s.gradient_tolerance),
        ("parameter_tolerance", &s.parameter_tolerance),
        ("time_limit_s", &s.time_limit_s),
    ] {
        if let Some(v) = v {
            c.positive(v, &format!("solve.{key}"));
        }
    }
    if let Some(v) = &s.max_iterations
        && **v == 0
    {
        c.at(v, "solve.max_iterations must be at least 1, found 0");
    }
}

fn check_output(c: &mut Checker<'_>, rig: &RigFile) {
    let o = &rig.output;
    if let Some(calib) = &o.calib {
        if calib.trim().is_empty() {
            c.at(calib, "output.calib is empty");
        } else {
            let rig_file_name = c.file.file_name().map(|n| n.to_string_lossy().to_string());
            if Path::new(calib.as_str())
                .file_name()
                .map(|n| n.to_string_lossy().to_string())
                == rig_file_name
                && Path::new(calib.as_str())
                    .parent()
                    .is_none_or(|p| p.as_os_str().is_empty())
            {
                c.at(calib, "output.calib would overwrite the rig file itself")
                    .hint("the default is `<rig>.calib.toml` beside the rig file");
            }
        }
    }
    let mut seen = Vec::new();
    for e in &o.exports {
        if seen.contains(&**e) {
            c.at(e, format!("export `{}` is listed twice", e.key()));
        } else {
            seen.push(**e);
        }
    }
}

fn check_simulation(c: &mut Checker<'_>, rig: &RigFile, sim: &Simulation) {
    c.positive(&sim.duration_s, "simulation.duration_s");
    if let Some(n) = &sim.noise_scale {
        c.non_negative(n, "simulation.noise_scale");
    }
    let has_sim_source = rig.sensors().iter().any(|s| s.source.simulate.is_some());
    if !has_sim_source {
        c.at(
            &sim.duration_s,
            "`[simulation]` is set but no sensor has a `simulate` source",
        )
        .hint("give sensors `source = { simulate = { preset = … } }`, or remove `[simulation]`");
    }
    let room = sim.scene.room_size_m();
    if let Some(r) = &sim.scene.room_size_m
        && r.iter().any(|v| !(*v > 0.0 && v.is_finite()))
    {
        c.at(
            r,
            format!(
                "simulation.scene.room_size_m must be positive, found {}",
                fmt_arr(&**r)
            ),
        );
    }
    c.finite3(&sim.scene.target_xyz_m, "simulation.scene.target_xyz_m");
    c.finite3(&sim.scene.target_rpy_deg, "simulation.scene.target_rpy_deg");
    if let Some(t) = &sim.scene.target_xyz_m
        && t.iter().zip(room).any(|(p, s)| p.abs() >= s / 2.0)
    {
        c.at(
            t,
            format!(
                "simulation.scene.target_xyz_m {} is outside the room {} (centred on the reference)",
                fmt_arr(&**t),
                fmt_arr(&room)
            ),
        );
    }
    let duration = *sim.duration_s;
    let mut spans: Vec<(f64, f64, &Spanned<[f64; 2]>)> = Vec::new();
    for m in &sim.motion {
        let [start, end] = *m.span_s;
        if !(start.is_finite() && end.is_finite() && start >= 0.0 && end > start) {
            c.at(
                &m.span_s,
                format!("simulation.motion span_s [{start}, {end}] must satisfy 0 ≤ start < end"),
            );
        } else {
            if end > duration {
                c.at(
                    &m.span_s,
                    format!(
                        "simulation.motion span_s ends at {end} s, after duration_s ({duration} s)"
                    ),
                );
            }
            spans.push((start, end, &m.span_s));
        }
        if let Some(p) = &m.period_s {
            c.positive(p, "simulation.motion period_s");
        }
        if let Some(a) = &m.amplitude_m {
            c.non_negative(a, "simulation.motion amplitude_m");
        }
        if let Some(a) = &m.amplitude_deg {
            c.non_negative(a, "simulation.motion amplitude_deg");
        }
    }
    spans.sort_by(|a, b| a.0.total_cmp(&b.0));
    for w in spans.windows(2) {
        if w[1].0 < w[0].1 {
            let first = w[0].2.span();
            c.at(w[1].2, "simulation.motion segments overlap")
                .also(first, "overlapping segment");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::coplanar;

    #[test]
    fn coplanarity_of_points() {
        let square = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
        ];
        assert!(coplanar(&square));
        let mut cube = square.to_vec();
        cube.push([0.0, 0.0, 1.0]);
        assert!(!coplanar(&cube));
        // A tilted plane: z = x + 2y.
        let tilted: Vec<[f64; 3]> = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [3.0, 5.0]]
            .iter()
            .map(|[x, y]| [*x, *y, x + 2.0 * y])
            .collect();
        assert!(coplanar(&tilted));
    }
}
