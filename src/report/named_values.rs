//! An ordered table of named numbers (`fx = …`, `k1 = …`), written in the model's parameter
//! order so that files read like the model's documentation and diff line by line.

use schemars::JsonSchema;
use serde::de::{MapAccess, Visitor};
use serde::ser::SerializeMap;
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// Named values in a fixed order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct NamedValues(pub Vec<(String, f64)>);

impl NamedValues {
    /// From names and values of equal length.
    pub fn from_pairs<S: AsRef<str>>(names: &[S], values: &[f64]) -> Self {
        NamedValues(
            names
                .iter()
                .zip(values)
                .map(|(n, v)| (n.as_ref().to_string(), *v))
                .collect(),
        )
    }

    /// The value named `name`.
    pub fn get(&self, name: &str) -> Option<f64> {
        self.0.iter().find(|(n, _)| n == name).map(|(_, v)| *v)
    }

    /// The names, in order.
    pub fn names(&self) -> impl Iterator<Item = &str> {
        self.0.iter().map(|(n, _)| n.as_str())
    }

    /// The values, in order.
    pub fn values(&self) -> Vec<f64> {
        self.0.iter().map(|(_, v)| *v).collect()
    }

    /// Whether there are no values.
    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    /// Puts the entries in the order of `names`; entries not in `names` go last, in their
    /// current order. Returns the names of `names` that are missing.
    pub fn reorder<S: AsRef<str>>(&mut self, names: &[S]) -> Vec<String> {
        let mut missing = Vec::new();
        let mut ordered = Vec::with_capacity(self.0.len());
        for name in names {
            match self.0.iter().position(|(n, _)| n == name.as_ref()) {
                Some(i) => ordered.push(self.0.remove(i)),
                None => missing.push(name.as_ref().to_string()),
            }
        }
        ordered.append(&mut self.0);
        self.0 = ordered;
        missing
    }

    /// Every value mapped by `f`.
    pub fn map(&self, f: impl Fn(f64) -> f64) -> Self {
        NamedValues(self.0.iter().map(|(n, v)| (n.clone(), f(*v))).collect())
    }
}

impl Serialize for NamedValues {
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut map = serializer.serialize_map(Some(self.0.len()))?;
        for (name, value) in &self.0 {
            map.serialize_entry(name, value)?;
        }
        map.end()
    }
}

impl<'de> Deserialize<'de> for NamedValues {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = NamedValues;
            fn expecting(&self, f: &mut std::fmt::Formatter) -> std::fmt::Result {
                f.write_str("a table of named numbers, e.g. { fx = 1650.0, fy = 1650.0 }")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<NamedValues, A::Error> {
                let mut out = Vec::new();
                while let Some((k, v)) = map.next_entry::<String, f64>()? {
                    if out.iter().any(|(n, _): &(String, f64)| *n == k) {
                        return Err(serde::de::Error::custom(format!("`{k}` given twice")));
                    }
                    out.push((k, v));
                }
                Ok(NamedValues(out))
            }
        }
        deserializer.deserialize_map(V)
    }
}

impl JsonSchema for NamedValues {
    fn schema_name() -> std::borrow::Cow<'static, str> {
        "NamedValues".into()
    }

    fn json_schema(generator: &mut schemars::SchemaGenerator) -> schemars::Schema {
        <std::collections::BTreeMap<String, f64>>::json_schema(generator)
    }
}
