//! `[solve]`, `[output]` and `[simulation]` options: positive tolerances and durations, no
//! output over the rig file, a consistent simulated scene and motion.

use super::*;

pub(super) fn check_solve(c: &mut Checker<'_>, rig: &RigFile) {
    let s = &rig.solve;
    if let Some(loss) = &s.loss
        && let Some(scale) = &loss.scale
    {
        c.positive(scale, "solve.loss.scale");
        if *loss.kind == crate::config::solve::LossKind::Trivial {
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
    if let Some(v) = &s.max_views
        && **v == 0
    {
        c.at(v, "solve.max_views must be at least 1, found 0");
    }
}

pub(super) fn check_output(c: &mut Checker<'_>, rig: &RigFile) {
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

pub(super) fn check_simulation(c: &mut Checker<'_>, rig: &RigFile, sim: &Simulation) {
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
    check_motion(c, &sim.motion, "simulation.motion", *sim.duration_s);
    check_motion(
        c,
        &sim.target_motion,
        "simulation.target_motion",
        *sim.duration_s,
    );
}

/// The segments of `simulation.motion` or `simulation.target_motion` (`what`): spans inside
/// the recording and apart, positive periods and amplitudes, and a slide's `axis` (only a
/// slide has one, and it does not turn).
fn check_motion(c: &mut Checker<'_>, segments: &[MotionSegment], what: &str, duration: f64) {
    let mut spans: Vec<(f64, f64, &Spanned<[f64; 2]>)> = Vec::new();
    for m in segments {
        let [start, end] = *m.span_s;
        if !(start.is_finite() && end.is_finite() && start >= 0.0 && end > start) {
            c.at(
                &m.span_s,
                format!("{what} span_s [{start}, {end}] must satisfy 0 ≤ start < end"),
            );
        } else {
            if end > duration {
                c.at(
                    &m.span_s,
                    format!("{what} span_s ends at {end} s, after duration_s ({duration} s)"),
                );
            }
            spans.push((start, end, &m.span_s));
        }
        if let Some(p) = &m.period_s {
            c.positive(p, &format!("{what} period_s"));
        }
        if let Some(a) = &m.amplitude_m {
            c.non_negative(a, &format!("{what} amplitude_m"));
        }
        if let Some(a) = &m.amplitude_deg {
            c.non_negative(a, &format!("{what} amplitude_deg"));
        }
        let slide = *m.kind == MotionKind::Slide;
        match &m.axis {
            None if slide => {
                c.at(
                    &m.kind,
                    format!("a `slide` segment of {what} needs an `axis`"),
                )
                .hint("e.g. `axis = [1.0, 0.0, 0.0]` slides along the moving frame's x");
            }
            Some(axis) if !slide => {
                c.at(
                    axis,
                    format!(
                        "`axis` applies only to `kind = \"slide\"`, this {what} segment is `{}`",
                        m.kind.key()
                    ),
                )
                .also(m.kind.span(), "the segment's kind");
            }
            // the simulator normalises the axis with the same bound
            Some(axis)
                if nalgebra::Vector3::from(**axis)
                    .try_normalize(crate::config::simulation::SLIDE_AXIS_MIN_NORM)
                    .is_none_or(|u| u.iter().any(|v| !v.is_finite())) =>
            {
                c.at(
                    axis,
                    format!(
                        "{what} axis must be a finite direction of length > {:e}, found {}",
                        crate::config::simulation::SLIDE_AXIS_MIN_NORM,
                        fmt_arr(&**axis)
                    ),
                );
            }
            Some(_) | None => {}
        }
        if slide && let Some(a) = &m.amplitude_deg {
            c.at(
                a,
                format!(
                    "a `slide` segment of {what} does not turn: `amplitude_deg` does not apply"
                ),
            )
            .hint("use `kind = \"sweep\"` for a motion that turns");
        }
    }
    spans.sort_by(|a, b| a.0.total_cmp(&b.0));
    for w in spans.windows(2) {
        if w[1].0 < w[0].1 {
            let first = w[0].2.span();
            c.at(w[1].2, format!("{what} segments overlap"))
                .also(first, "overlapping segment");
        }
    }
}
