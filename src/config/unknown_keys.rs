//! Every unknown key of a document, found in one walk guided by the rig file's JSON Schema.
//!
//! serde stops at the first error of a table, so a misspelt key would hide the next one. This
//! walk reports every key the schema does not allow (with the nearest valid key) and removes
//! it, so that serde then sees the real type errors behind it. The schema is generated from
//! the same serde types, so the walk and the deserializer agree on what a key is.

use std::path::Path;
use std::sync::Arc;

use serde_json::Value;
use toml::de::{DeTable, DeValue};

use super::diagnostic::Diagnostic;
use super::suggest::{nearest, one_of};

/// Follows `$ref`s of the form `#/$defs/Name`.
fn follow<'s>(mut schema: &'s Value, root: &'s Value) -> &'s Value {
    for _ in 0..16 {
        let Some(r) = schema.get("$ref").and_then(Value::as_str) else {
            break;
        };
        let Some(name) = r.strip_prefix("#/$defs/") else {
            break;
        };
        match root.get("$defs").and_then(|d| d.get(name)) {
            Some(s) => schema = s,
            None => break,
        }
    }
    schema
}

/// The schema itself and its `anyOf`/`oneOf` branches, all with references followed.
fn branches<'s>(schema: &'s Value, root: &'s Value) -> Vec<&'s Value> {
    let schema = follow(schema, root);
    let mut out = vec![schema];
    for key in ["anyOf", "oneOf"] {
        if let Some(list) = schema.get(key).and_then(Value::as_array) {
            out.extend(list.iter().map(|b| follow(b, root)));
        }
    }
    out
}

/// Walks a value against its schema.
struct Walker<'a> {
    file: &'a Path,
    text: &'a Arc<str>,
    root: &'a Value,
    out: Vec<Diagnostic>,
}

impl Walker<'_> {
    fn value(
        &mut self,
        spanned: &mut toml::Spanned<DeValue<'_>>,
        schema: &Value,
        key: Option<&str>,
    ) {
        let root = self.root;
        let span = spanned.span();
        match spanned.get_mut() {
            DeValue::Table(table) => {
                if let Some(obj) = branches(schema, root)
                    .into_iter()
                    .find(|b| b.get("properties").is_some())
                {
                    self.table(table, obj);
                }
            }
            DeValue::Array(items) => {
                self.length(items.len(), span, schema, key);
                if let Some(item_schema) = branches(schema, root)
                    .into_iter()
                    .find_map(|b| b.get("items"))
                {
                    for item in items.iter_mut() {
                        self.value(item, item_schema, None);
                    }
                }
            }
            _ => {}
        }
    }

    /// Fixed-size arrays (`[w, h]`, `[x, y, z]`): the toml deserializer ignores extra
    /// elements, so the length is checked here against the schema's `minItems`/`maxItems`.
    fn length(
        &mut self,
        len: usize,
        span: std::ops::Range<usize>,
        schema: &Value,
        key: Option<&str>,
    ) {
        let Some(array) = branches(schema, self.root)
            .into_iter()
            .find(|b| b.get("items").is_some())
        else {
            return;
        };
        let min = array.get("minItems").and_then(Value::as_u64);
        let max = array.get("maxItems").and_then(Value::as_u64);
        let len64 = len as u64;
        let expected = match (min, max) {
            (Some(lo), Some(hi)) if lo == hi && len64 != lo => format!("{lo} elements"),
            (Some(lo), _) if len64 < lo => format!("at least {lo} elements"),
            (_, Some(hi)) if len64 > hi => format!("at most {hi} elements"),
            _ => return,
        };
        let message = match key {
            Some(k) => format!("`{k}` must have {expected}, found {len}"),
            None => format!("expected an array of {expected}, found {len}"),
        };
        let mut d = Diagnostic::new(self.file, Some(self.text.clone()), Some(span), message);
        if let Some(desc) = schema.get("description").and_then(Value::as_str) {
            d.help = Some(desc.split_whitespace().collect::<Vec<_>>().join(" "));
        }
        self.out.push(d);
    }

    fn table(&mut self, table: &mut DeTable<'_>, schema: &Value) {
        let Some(props) = schema.get("properties").and_then(Value::as_object) else {
            return;
        };
        let closed = schema.get("additionalProperties") == Some(&Value::Bool(false));
        if closed {
            let names: Vec<&str> = props.keys().map(String::as_str).collect();
            let mut unknown = Vec::new();
            for (key, _) in table.iter() {
                let k: &str = key.get_ref();
                if !props.contains_key(k) {
                    let message = match nearest(k, names.iter().copied()) {
                        Some(best) => format!("unknown key `{k}`, did you mean `{best}`?"),
                        None => format!("unknown key `{k}`"),
                    };
                    self.out.push(
                        Diagnostic::new(
                            self.file,
                            Some(self.text.clone()),
                            Some(key.span()),
                            message,
                        )
                        .with_help(format!("expected {}", one_of(&names))),
                    );
                    unknown.push(k.to_string());
                }
            }
            for k in &unknown {
                table.remove(k.as_str());
            }
        }
        for (key, value) in table.iter_mut() {
            let k: &str = key.get_ref();
            if let Some(sub) = props.get(k) {
                self.value(value, sub, Some(k));
            }
        }
    }
}

/// Reports every key `schema` does not allow and removes it from `table`.
pub fn strip_unknown_keys(
    file: &Path,
    text: &Arc<str>,
    table: &mut DeTable<'_>,
    schema: &Value,
) -> Vec<Diagnostic> {
    let mut w = Walker {
        file,
        text,
        root: schema,
        out: Vec::new(),
    };
    w.table(table, schema);
    w.out
}
