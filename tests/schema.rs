//! The committed JSON Schema must be exactly what the code generates, and must describe the
//! rig file faithfully (closed objects, documented keys).

use rigcal::config;
use serde_json::Value;

const SCHEMA_PATH: &str = "schemas/rig.schema.json";

#[test]
fn committed_schema_matches_the_code() {
    let committed = std::fs::read_to_string(SCHEMA_PATH).expect("schemas/rig.schema.json exists");
    let generated = config::rig_schema_json();
    assert!(
        committed == generated,
        "{SCHEMA_PATH} is out of date with the rig file types; regenerate it with\n    \
         cargo run -- schema > schemas/rig.schema.json\nand commit the result"
    );
}

fn schema() -> Value {
    serde_json::from_str(&config::rig_schema_json()).expect("the schema is JSON")
}

#[test]
fn top_level_keys_are_the_schema_properties() {
    let s = schema();
    let mut props: Vec<&str> = s["properties"]
        .as_object()
        .expect("root has properties")
        .keys()
        .map(String::as_str)
        .collect();
    props.sort();
    let mut keys = config::TOP_LEVEL_KEYS.to_vec();
    keys.sort();
    assert_eq!(props, keys);
    let required: Vec<&str> = s["required"]
        .as_array()
        .expect("root has required keys")
        .iter()
        .filter_map(Value::as_str)
        .collect();
    assert_eq!(required, vec!["version", "name"]);
}

/// Every object schema in the document, with its path.
fn objects<'a>(v: &'a Value, path: String, out: &mut Vec<(String, &'a Value)>) {
    match v {
        Value::Object(map) => {
            if map.contains_key("properties") {
                out.push((path.clone(), v));
            }
            for (k, sub) in map {
                objects(sub, format!("{path}/{k}"), out);
            }
        }
        Value::Array(items) => {
            for (i, sub) in items.iter().enumerate() {
                objects(sub, format!("{path}/{i}"), out);
            }
        }
        _ => {}
    }
}

#[test]
fn every_table_is_closed_and_every_key_documented() {
    let s = schema();
    let mut found = Vec::new();
    objects(&s, String::new(), &mut found);
    assert!(found.len() >= 20, "only {} object schemas", found.len());
    for (path, obj) in found {
        assert_eq!(
            obj.get("additionalProperties"),
            Some(&Value::Bool(false)),
            "{path} accepts unknown keys (missing deny_unknown_fields?)"
        );
        for (key, prop) in obj["properties"]
            .as_object()
            .expect("properties is an object")
        {
            let described = prop.get("description").and_then(Value::as_str);
            assert!(
                described.is_some_and(|d| !d.trim().is_empty()),
                "{path}/properties/{key} has no description (add a /// doc comment)"
            );
        }
    }
}

#[test]
fn enums_list_the_rig_file_spellings() {
    let s = schema();
    let defs = &s["$defs"];
    let text = serde_json::to_string(defs).expect("JSON");
    for value in [
        "pinhole-radtan",
        "pinhole-equi",
        "pinhole-none",
        "evk4",
        "davis346",
        "os1-64",
        "os1-128",
        "vlp-16",
        "mutual_information",
        "planar_lines",
        "huber",
        "cauchy",
        "ros2_static_tf",
    ] {
        assert!(
            text.contains(&format!("\"{value}\"")),
            "schema lacks `{value}`"
        );
    }
}

#[test]
fn every_rig_points_at_the_schema() {
    let mut n = 0;
    for e in std::fs::read_dir("rigs").expect("rigs/ exists") {
        let p = e.expect("entry").path();
        if p.extension().is_some_and(|e| e == "toml") {
            let text = std::fs::read_to_string(&p).expect("readable rig");
            assert!(
                text.starts_with("#:schema ../schemas/rig.schema.json\n"),
                "{} does not start with `#:schema ../schemas/rig.schema.json`",
                p.display()
            );
            n += 1;
        }
    }
    assert!(n >= 3, "only {n} rigs");
}
