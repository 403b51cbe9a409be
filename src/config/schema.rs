//! The JSON Schema of the rig file, generated from the serde types (schemars) so that it can
//! never drift from what the loader accepts. Editors (Taplo, Even Better TOML) pick it up from
//! the `#:schema ../schemas/rig.schema.json` first line of a rig file.

use super::rig::RigFile;

/// The JSON Schema (draft 2020-12) of rig file version 1.
pub fn rig_schema() -> schemars::Schema {
    schemars::schema_for!(RigFile)
}

/// The schema as pretty-printed JSON with a trailing newline — the exact bytes of
/// `schemas/rig.schema.json` (`cargo run -- schema > schemas/rig.schema.json`).
pub fn rig_schema_json() -> String {
    let mut s = serde_json::to_string_pretty(&rig_schema())
        .expect("a schemars Schema is plain JSON and always serialises");
    s.push('\n');
    s
}
