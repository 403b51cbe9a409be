//! Text to [`RigFile`], keeping every problem: syntax errors (the toml parser recovers and
//! reports them all), then type and unknown-key errors, collected per top-level item so that
//! one misspelt key in `[[event_camera]]` does not hide another in `[target]`.

use std::path::Path;
use std::sync::Arc;

use serde::Deserialize;
use serde::de::DeserializeOwned;
use toml::de::{DeTable, DeValue, ValueDeserializer};

use super::diagnostic::Diagnostic;
use super::rig::RigFile;
use super::suggest::{nearest, one_of, rewrite_serde_message};
use super::unknown_keys::strip_unknown_keys;

/// Most diagnostics reported for one file; beyond this the file is most likely not a rig file.
pub const MAX_DIAGNOSTICS: usize = 50;

/// Top-level keys written as arrays of tables (`[[event_camera]]`).
const ARRAY_OF_TABLES_KEYS: &[&str] = &[
    "event_camera",
    "frame_camera",
    "lidar",
    "stereo",
    "lidar_camera",
    "capture",
];

/// The top-level keys of a version 1 rig file, in the order the schema lists them.
pub const TOP_LEVEL_KEYS: &[&str] = &[
    "version",
    "name",
    "reference",
    "guess_from",
    "event_camera",
    "frame_camera",
    "lidar",
    "stereo",
    "lidar_camera",
    "target",
    "capture",
    "solve",
    "output",
    "simulation",
];

/// The rig file's JSON Schema as a JSON value, generated once.
fn schema_value() -> &'static serde_json::Value {
    static SCHEMA: std::sync::OnceLock<serde_json::Value> = std::sync::OnceLock::new();
    SCHEMA.get_or_init(|| {
        serde_json::to_value(super::schema::rig_schema()).expect("a schemars Schema is plain JSON")
    })
}

/// A toml error as a diagnostic, with serde's words rewritten for rig-file users.
fn toml_error(file: &Path, text: &Arc<str>, e: &toml::de::Error) -> Diagnostic {
    let r = rewrite_serde_message(e.message());
    let mut d = Diagnostic::new(file, Some(text.clone()), e.span(), r.message);
    d.help = r.help;
    d
}

/// Deserializes one value as `T`, returning its error.
fn check_value<T: DeserializeOwned>(value: &toml::Spanned<DeValue<'_>>) -> Option<toml::de::Error> {
    T::deserialize(ValueDeserializer::from(value.clone())).err()
}

/// Deserializes each element of an array of tables as `T` (or the whole value as `Vec<T>`
/// when it is not an array, to get the type error).
fn check_elements<T: DeserializeOwned>(value: &toml::Spanned<DeValue<'_>>) -> Vec<toml::de::Error> {
    match value.get_ref() {
        DeValue::Array(items) => items.iter().filter_map(check_value::<T>).collect(),
        _ => check_value::<Vec<T>>(value).into_iter().collect(),
    }
}

/// `[event_camera]` written for `[[event_camera]]`: say so instead of "expected an array".
fn single_table_for_array(
    file: &Path,
    text: &Arc<str>,
    key: &str,
    value: &toml::Spanned<DeValue<'_>>,
) -> Option<Diagnostic> {
    matches!(value.get_ref(), DeValue::Table(_)).then(|| {
        Diagnostic::new(
            file,
            Some(text.clone()),
            Some(value.span()),
            format!("`{key}` is a list of tables, but this is a single table"),
        )
        .with_help(format!(
            "write `[[{key}]]` (double brackets), once per entry"
        ))
    })
}

/// Every type and key error of the document, one or more per top-level item.
fn collect_item_errors(
    file: &Path,
    text: &Arc<str>,
    table: &toml::Spanned<DeTable<'_>>,
) -> Vec<Diagnostic> {
    use super::{camera, capture, lidar, output, pair, simulation, solve, target};
    let mut out = Vec::new();
    for (key, value) in table.get_ref().iter() {
        let k: &str = key.get_ref();
        if ARRAY_OF_TABLES_KEYS.contains(&k)
            && let Some(d) = single_table_for_array(file, text, k, value)
        {
            out.push(d);
            continue;
        }
        let errors: Vec<toml::de::Error> = match k {
            "version" => check_value::<i64>(value).into_iter().collect(),
            "name" | "reference" => check_value::<String>(value).into_iter().collect(),
            "event_camera" => check_elements::<camera::EventCamera>(value),
            "frame_camera" => check_elements::<camera::FrameCamera>(value),
            "lidar" => check_elements::<lidar::Lidar>(value),
            "stereo" => check_elements::<pair::StereoPair>(value),
            "lidar_camera" => check_elements::<pair::LidarCameraPair>(value),
            "target" => check_value::<target::Target>(value).into_iter().collect(),
            "capture" => check_elements::<capture::Capture>(value),
            "solve" => check_value::<solve::SolveOptions>(value)
                .into_iter()
                .collect(),
            "output" => check_value::<output::OutputOptions>(value)
                .into_iter()
                .collect(),
            "simulation" => check_value::<simulation::Simulation>(value)
                .into_iter()
                .collect(),
            other => {
                let message = match nearest(other, TOP_LEVEL_KEYS.iter().copied()) {
                    Some(best) => format!("unknown key `{other}`, did you mean `{best}`?"),
                    None => format!("unknown key `{other}`"),
                };
                out.push(
                    Diagnostic::new(file, Some(text.clone()), Some(key.span()), message)
                        .with_help(format!("expected {}", one_of(TOP_LEVEL_KEYS))),
                );
                Vec::new()
            }
        };
        out.extend(errors.iter().map(|e| toml_error(file, text, e)));
    }
    for required in ["version", "name"] {
        if !table.get_ref().contains_key(required) {
            let help = match required {
                "version" => "start the rig file with `version = 1`",
                _ => "name the rig, e.g. `name = \"car-07\"`",
            };
            out.push(
                Diagnostic::new(
                    file,
                    Some(text.clone()),
                    None,
                    format!("missing key `{required}`"),
                )
                .with_help(help),
            );
        }
    }
    out
}

/// Parses `text` (the contents of `file`) into a [`RigFile`], or every problem found.
pub fn parse_rig(file: &Path, text: &Arc<str>) -> Result<RigFile, Vec<Diagnostic>> {
    let (table, errors) = DeTable::parse_recoverable(text);
    if !errors.is_empty() {
        return Err(errors
            .iter()
            .take(MAX_DIAGNOSTICS)
            .map(|e| toml_error(file, text, e))
            .collect());
    }
    let mut table = table;
    let unknown = strip_unknown_keys(file, text, table.get_mut(), schema_value());
    match RigFile::deserialize(toml::de::Deserializer::from(table.clone())) {
        Ok(rig) if unknown.is_empty() => Ok(rig),
        result => {
            let mut all = unknown;
            let mut typed = collect_item_errors(file, text, &table);
            // The walk already reported unknown keys; keep serde's other errors, except a
            // missing key that an unknown key's "did you mean" already names.
            typed.retain(|d| {
                let suggested = d.message.strip_prefix("missing key ").is_some_and(|k| {
                    all.iter()
                        .any(|u| u.message.ends_with(&format!("did you mean {k}?")))
                });
                !suggested && !all.iter().any(|u| u.span == d.span)
            });
            all.extend(typed);
            if all.is_empty()
                && let Err(first) = result
            {
                all.push(toml_error(file, text, &first));
            }
            all.truncate(MAX_DIAGNOSTICS);
            Err(all)
        }
    }
}
