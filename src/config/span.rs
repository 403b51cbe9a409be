//! Source positions in the rig file: a [`Spanned`] value wrapper that remembers the byte range
//! a value came from, and a [`SourceMap`] that turns byte offsets into 1-based line and column.
//!
//! Semantic checks run after serde has finished, so every value a check may need to point at
//! is kept as a [`Spanned`]. It wraps `toml::Spanned` (which the toml deserializer fills in)
//! and adds a JSON Schema that is the schema of the inner value, so spans stay invisible in
//! `schemas/rig.schema.json`.

use std::borrow::Cow;
use std::ops::{Deref, Range};

use schemars::{JsonSchema, Schema, SchemaGenerator};
use serde::{Deserialize, Serialize};

/// A value together with the byte range of its text in the rig file.
///
/// Dereferences to the value; equality and ordering ignore the span.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord, Hash, Deserialize, Serialize)]
#[serde(transparent)]
pub struct Spanned<T>(toml::Spanned<T>);

impl<T> Spanned<T> {
    /// Wraps `value` found at byte range `span` (mainly for tests and generated rigs).
    pub fn new(span: Range<usize>, value: T) -> Self {
        Spanned(toml::Spanned::new(span, value))
    }

    /// The byte range of the value's text in the rig file.
    pub fn span(&self) -> Range<usize> {
        self.0.span()
    }

    /// The value.
    pub fn get(&self) -> &T {
        self.0.get_ref()
    }

    /// The value, dropping the span.
    pub fn into_inner(self) -> T {
        self.0.into_inner()
    }
}

impl<T> Deref for Spanned<T> {
    type Target = T;
    fn deref(&self) -> &T {
        self.0.get_ref()
    }
}

impl<T: JsonSchema> JsonSchema for Spanned<T> {
    fn inline_schema() -> bool {
        T::inline_schema()
    }
    fn schema_name() -> Cow<'static, str> {
        T::schema_name()
    }
    fn schema_id() -> Cow<'static, str> {
        T::schema_id()
    }
    fn json_schema(generator: &mut SchemaGenerator) -> Schema {
        T::json_schema(generator)
    }
}

/// Line starts of a text, to turn byte offsets into 1-based (line, column) positions.
///
/// Columns count Unicode scalar values (characters), as editors do, not bytes.
#[derive(Debug, Clone)]
pub struct SourceMap<'a> {
    text: &'a str,
    line_starts: Vec<usize>,
}

/// A 1-based line and column in a text.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct LineCol {
    /// Line number, from 1.
    pub line: usize,
    /// Column in characters, from 1.
    pub column: usize,
}

impl<'a> SourceMap<'a> {
    /// Indexes the line starts of `text`.
    pub fn new(text: &'a str) -> Self {
        let mut line_starts = vec![0];
        line_starts.extend(text.match_indices('\n').map(|(i, _)| i + 1));
        SourceMap { text, line_starts }
    }

    /// The text this map indexes.
    pub fn text(&self) -> &'a str {
        self.text
    }

    /// Clamps `offset` into the text and onto a character boundary.
    fn clamp(&self, offset: usize) -> usize {
        let mut o = offset.min(self.text.len());
        while !self.text.is_char_boundary(o) {
            o -= 1;
        }
        o
    }

    /// 0-based index of the line holding byte `offset`.
    fn line_index(&self, offset: usize) -> usize {
        let offset = self.clamp(offset);
        match self.line_starts.binary_search(&offset) {
            Ok(i) => i,
            Err(i) => i - 1,
        }
    }

    /// The 1-based line and column of byte `offset` (clamped into the text).
    pub fn line_col(&self, offset: usize) -> LineCol {
        let offset = self.clamp(offset);
        let li = self.line_index(offset);
        let start = self.line_starts[li];
        LineCol {
            line: li + 1,
            column: self.text[start..offset].chars().count() + 1,
        }
    }

    /// The text of the 1-based `line`, without its line ending.
    pub fn line_text(&self, line: usize) -> &'a str {
        let Some(&start) = self.line_starts.get(line.saturating_sub(1)) else {
            return "";
        };
        let end = self
            .line_starts
            .get(line)
            .map(|&next| next - 1)
            .unwrap_or(self.text.len());
        self.text[start..end].trim_end_matches('\r')
    }

    /// The byte offset where the line holding `offset` ends (before its line ending).
    pub fn line_end(&self, offset: usize) -> usize {
        let li = self.line_index(offset);
        let end = self
            .line_starts
            .get(li + 1)
            .map(|&next| next - 1)
            .unwrap_or(self.text.len());
        let line = &self.text[self.line_starts[li]..end];
        self.line_starts[li] + line.trim_end_matches('\r').len()
    }

    /// Clamps a span into the text, onto character boundaries.
    pub fn clamp_span(&self, span: Range<usize>) -> Range<usize> {
        let start = self.clamp(span.start);
        let end = self.clamp(span.end.max(start));
        start..end
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_col_counts_characters_from_one() {
        let map = SourceMap::new("ab\nçd = 1\r\nlast");
        assert_eq!(map.line_col(0), LineCol { line: 1, column: 1 });
        assert_eq!(map.line_col(3), LineCol { line: 2, column: 1 });
        // `d` is after the two-byte `ç`: byte 5, column 2.
        assert_eq!(map.line_col(5), LineCol { line: 2, column: 2 });
        assert_eq!(map.line_text(2), "çd = 1");
        assert_eq!(map.line_text(3), "last");
        assert_eq!(map.line_col(10_000), LineCol { line: 3, column: 5 });
        // Offsets inside a multi-byte character snap back to its start.
        assert_eq!(map.line_col(4), LineCol { line: 2, column: 1 });
        assert_eq!(map.line_end(3), 3 + "çd = 1".len());
    }
}
