//! Data sources: exactly one kind that fits the sensor, topics for bag formats only, no stream
//! read twice, and the simulator's per-sensor truth (preset, intrinsics, extrinsic).

use super::*;

/// The source kinds a sensor kind can read.
pub(super) fn allowed_sources(kind: SensorKind) -> &'static [SourceKindName] {
    use SourceKindName::*;
    match kind {
        SensorKind::EventCamera => &[Mcap, Rosbag2, Raw, Dat, Aedat4, Text, Simulate],
        SensorKind::FrameCamera => &[Images, Mcap, Rosbag2, Simulate],
        SensorKind::Lidar => &[Mcap, Rosbag2, PcdDir, KittiDir, Simulate],
    }
}

pub(super) fn check_sources(c: &mut Checker<'_>, rig: &RigFile) {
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
                let keys: Vec<String> = kinds
                    .iter()
                    .map(|k| format!("`{}`", k.name().key()))
                    .collect();
                c.at(
                    s.source,
                    format!(
                        "{what} `{name}`: the source has {n} kinds ({}); give exactly one",
                        keys.join(" and ")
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
            let help = format!("{} {what} reads {}", article(&what), one_of(&allowed));
            c.error(
                Some(span),
                format!(
                    "{what} `{name}` cannot read {} `{}` source",
                    article(kn.key()),
                    kn.key()
                ),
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
pub(super) fn check_shared_data(c: &mut Checker<'_>, rig: &RigFile) {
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

pub(super) fn check_topic(
    c: &mut Checker<'_>,
    what: &str,
    name: &str,
    source: &Spanned<DataSource>,
) {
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

pub(super) fn check_simulated_sensor(
    c: &mut Checker<'_>,
    rig: &RigFile,
    kind: SensorKind,
    name: &Spanned<String>,
    sim: &Spanned<crate::config::simulation::SimulatedSensor>,
) {
    let n = name.as_str();
    let preset: SensorPreset = *sim.preset;
    let preset_kind = preset.sensor_kind();
    if preset_kind != kind {
        let valid = SensorPreset::keys_for(kind);
        let preset_what = preset_kind.key().replace('_', "-");
        c.at(
            &sim.preset,
            format!(
                "`{}` is {} {preset_what} preset but `{n}` is {} {}",
                preset.key(),
                article(&preset_what),
                article(kind.key()),
                kind.key().replace('_', " ")
            ),
        )
        .hint(format!("expected {}", one_of(&valid)));
        return;
    }
    if let Some(rate) = &sim.rate_hz {
        match preset.max_frame_rate_hz() {
            None => {
                c.at(
                    rate,
                    format!(
                        "{} `{n}`: only frame cameras have a `rate_hz`",
                        kind.key().replace('_', " ")
                    ),
                );
            }
            Some(max) if !(rate.is_finite() && **rate > 0.0 && **rate <= max) => {
                c.at(
                    rate,
                    format!(
                        "frame camera `{n}`: simulated `rate_hz` = {} is outside (0, {max}], the `{}` preset's range",
                        **rate,
                        preset.key()
                    ),
                );
            }
            Some(_) => {}
        }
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
    let accepted = preset.accepted_resolutions();
    if let Some(expected) = accepted.first()
        && !accepted.contains(&**cam.resolution())
    {
        let d = c
            .at(
                cam.resolution(),
                format!(
                    "camera `{n}`: resolution {} does not match the `{}` preset's {}",
                    fmt_arr(&**cam.resolution()),
                    preset.key(),
                    fmt_arr(expected)
                ),
            )
            .also(sim.preset.span(), "preset chosen here");
        if cam.kind() == CameraKind::Frame {
            let binned: Vec<String> = accepted[1..].iter().map(|r| fmt_arr(r)).collect();
            d.hint(format!("with binning: {}", binned.join(" or ")));
        }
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
