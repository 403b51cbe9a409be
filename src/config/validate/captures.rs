//! `[[capture]]`: names, time spans (ordered, disjoint, inside a simulated recording), and
//! uses that the rig's sensors and target can serve.

use super::*;

pub(super) fn check_captures(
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
                    // Mutual information compares a still lidar scan with still events.
                    if let Some(sim) = &rig.simulation {
                        let [start, end] = *cap.span_s;
                        if let Some(m) = sim.motion.iter().find(|m| {
                            *m.kind != crate::config::simulation::MotionKind::Static
                                && m.span_s[0] < end
                                && start < m.span_s[1]
                        }) {
                            c.at(
                                u,
                                format!(
                                    "capture `{cn}` uses `mutual_information`, but the simulated rig moves within its span [{start}, {end}] s"
                                ),
                            )
                            .also(m.span_s.span(), "the rig moves here")
                            .hint("mutual information needs the rig to stand still; move the capture into a static segment");
                        }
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
