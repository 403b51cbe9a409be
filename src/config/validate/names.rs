//! Sensor names: unique and well formed, and every name that refers to a sensor
//! (`reference`, pair members, capture sensors) resolved with a "did you mean".

use super::*;

/// Checks names (unique, well-formed) and returns the first definition of each.
pub(super) fn check_sensor_names<'r>(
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
pub(super) fn unknown_sensor(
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

pub(super) fn check_reference(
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
