//! The rig file: serde model of `rig.toml` (version 1), validation with source spans, and its
//! JSON Schema. This module reads the rig file and nothing else.
