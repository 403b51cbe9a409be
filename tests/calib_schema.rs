//! `schemas/calib.schema.json` must equal the schema the code generates.
//! Regenerate with `UPDATE_SCHEMAS=1 cargo test --test calib_schema`.

use std::path::PathBuf;

#[test]
fn committed_calib_schema_matches_the_code() {
    let path = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("schemas/calib.schema.json");
    let generated = serde_json::to_string_pretty(&rigcal::report::calib_file::json_schema())
        .expect("schema serialises")
        + "\n";
    if std::env::var_os("UPDATE_SCHEMAS").is_some() {
        std::fs::write(&path, &generated).expect("write schema");
    }
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    assert!(
        committed == generated,
        "schemas/calib.schema.json is out of date with the calib file types; regenerate it with \
         `UPDATE_SCHEMAS=1 cargo test --test calib_schema` and commit it"
    );
}
