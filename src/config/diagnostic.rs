//! A [`Diagnostic`]: one problem in the rig file, with the place it is at, rendered rustc-style
//! without colours:
//!
//! ```text
//! error: unknown key `resolutoin`, did you mean `resolution`?
//!   --> rigs/bad.toml:7:1
//!    |
//!  7 | resolutoin = [1280, 720]
//!    | ^^^^^^^^^^
//! ```
//!
//! Diagnostics are plain data: later stages (`plan`, `solve`) can point into the rig file the
//! same way through [`LoadedRig::diagnostic`](super::LoadedRig::diagnostic).

use std::fmt;
use std::ops::Range;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::Serialize;

use super::span::{LineCol, SourceMap};

/// A secondary place that explains a diagnostic ("first defined here").
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Related {
    /// Byte range in the rig file.
    pub span: Range<usize>,
    /// Text shown under the span.
    pub message: String,
}

/// One problem in a rig file: where it is, what is wrong, and how to fix it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Diagnostic {
    /// The rig file, as the user named it (kept relative so messages are stable).
    pub file: PathBuf,
    /// The rig file's text, when it could be read as UTF-8 (needed to show the snippet).
    pub source: Option<Arc<str>>,
    /// Byte range of the offending text, when the problem has a place.
    pub span: Option<Range<usize>>,
    /// What is wrong, one line, lower case, no trailing full stop.
    pub message: String,
    /// Optional text printed under the caret.
    pub label: Option<String>,
    /// Optional hint that says how to fix it.
    pub help: Option<String>,
    /// Secondary places, rendered after the main snippet.
    pub related: Vec<Related>,
}

impl Diagnostic {
    /// A diagnostic at `span` of `file` (whose text is `source`).
    pub fn new(
        file: impl Into<PathBuf>,
        source: Option<Arc<str>>,
        span: Option<Range<usize>>,
        message: impl Into<String>,
    ) -> Self {
        Diagnostic {
            file: file.into(),
            source,
            span,
            message: message.into(),
            label: None,
            help: None,
            related: Vec::new(),
        }
    }

    /// Adds a help line.
    #[must_use]
    pub fn with_help(mut self, help: impl Into<String>) -> Self {
        self.help = Some(help.into());
        self
    }

    /// Adds a label printed after the caret.
    #[must_use]
    pub fn with_label(mut self, label: impl Into<String>) -> Self {
        self.label = Some(label.into());
        self
    }

    /// Adds a secondary place.
    #[must_use]
    pub fn with_related(mut self, span: Range<usize>, message: impl Into<String>) -> Self {
        self.related.push(Related {
            span,
            message: message.into(),
        });
        self
    }

    /// The 1-based start position, when the diagnostic has a place and the text is known.
    pub fn position(&self) -> Option<LineCol> {
        let (Some(source), Some(span)) = (&self.source, &self.span) else {
            return None;
        };
        Some(SourceMap::new(source).line_col(span.start))
    }

    /// A machine-readable form (for `rigcal check --json`).
    pub fn to_json(&self) -> DiagnosticJson {
        let pos = self.position();
        DiagnosticJson {
            severity: "error",
            file: self.file.display().to_string(),
            line: pos.map(|p| p.line),
            column: pos.map(|p| p.column),
            message: self.message.clone(),
            help: self.help.clone(),
            rendered: self.to_string(),
        }
    }
}

/// The JSON form of a [`Diagnostic`].
#[derive(Debug, Clone, Serialize)]
pub struct DiagnosticJson {
    /// Always `"error"` for now.
    pub severity: &'static str,
    /// The rig file.
    pub file: String,
    /// 1-based line of the start of the offending text.
    pub line: Option<usize>,
    /// 1-based column (characters) of the start of the offending text.
    pub column: Option<usize>,
    /// What is wrong.
    pub message: String,
    /// How to fix it.
    pub help: Option<String>,
    /// The text rendering, exactly as `rigcal check` prints it.
    pub rendered: String,
}

/// Longest source line shown whole; longer lines are cut to a window around the span.
const MAX_SNIPPET_CHARS: usize = 240;

/// Characters shown before the span when a long line is cut.
const SNIPPET_CONTEXT_CHARS: usize = 80;

/// Writes one snippet: the line holding `span` and an underline made of `mark`.
fn write_snippet(
    f: &mut fmt::Formatter<'_>,
    map: &SourceMap<'_>,
    span: Range<usize>,
    mark: char,
    label: Option<&str>,
    width: usize,
) -> fmt::Result {
    let span = map.clamp_span(span);
    let start = map.line_col(span.start);
    // Underline only on the first line of a multi-line span.
    let end = span.end.min(map.line_end(span.start));
    let end_col = map.line_col(end).column;
    let chars: Vec<char> = map
        .line_text(start.line)
        .chars()
        .map(|c| if c == '\t' { ' ' } else { c })
        .collect();
    let col0 = (start.column - 1).min(chars.len());
    let mut len = end_col.saturating_sub(start.column).max(1);
    // Cut very long lines (minified or garbage input) to a window around the span.
    let (from, to) = if chars.len() > MAX_SNIPPET_CHARS {
        let from = col0.saturating_sub(SNIPPET_CONTEXT_CHARS);
        (from, (from + MAX_SNIPPET_CHARS).min(chars.len()))
    } else {
        (0, chars.len())
    };
    let prefix = if from > 0 { "..." } else { "" };
    let suffix = if to < chars.len() { "..." } else { "" };
    let shown: String = chars[from..to].iter().collect();
    len = len.min((to.max(col0 + 1)) - col0);
    writeln!(f, "{:>width$} | {prefix}{shown}{suffix}", start.line)?;
    let pad = " ".repeat(col0 - from + prefix.len());
    let marks: String = std::iter::repeat_n(mark, len).collect();
    match label {
        Some(label) => writeln!(f, "{:width$} | {pad}{marks} {label}", ""),
        None => writeln!(f, "{:width$} | {pad}{marks}", ""),
    }
}

impl fmt::Display for Diagnostic {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "error: {}", self.message)?;
        let file = self.file.display();
        match (&self.source, &self.span) {
            (Some(source), Some(span)) => {
                let map = SourceMap::new(source);
                let pos = map.line_col(span.start);
                let last_line = std::iter::once(span.start)
                    .chain(self.related.iter().map(|r| r.span.start))
                    .map(|o| map.line_col(o).line)
                    .max()
                    .unwrap_or(pos.line);
                // Gutter: one space, the widest line number, one space.
                let width = last_line.to_string().len() + 1;
                writeln!(f, "{:width$}--> {file}:{}:{}", "", pos.line, pos.column)?;
                writeln!(f, "{:width$} |", "")?;
                write_snippet(f, &map, span.clone(), '^', self.label.as_deref(), width)?;
                for related in &self.related {
                    writeln!(f, "{:width$} |", "")?;
                    write_snippet(
                        f,
                        &map,
                        related.span.clone(),
                        '-',
                        Some(&related.message),
                        width,
                    )?;
                }
                if let Some(help) = &self.help {
                    writeln!(f, "{:width$} = help: {help}", "")?;
                }
            }
            _ => {
                writeln!(f, "  --> {file}")?;
                if let Some(help) = &self.help {
                    writeln!(f, "   = help: {help}")?;
                }
            }
        }
        Ok(())
    }
}

/// All problems found in one rig file, in the order of their place in the file.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Diagnostics {
    /// The rig file.
    pub file: PathBuf,
    /// The problems; never empty when returned as an error.
    pub items: Vec<Diagnostic>,
}

impl Diagnostics {
    /// Sorts by position (problems without a place first), keeping the order of equals.
    pub fn new(file: &Path, mut items: Vec<Diagnostic>) -> Self {
        items.sort_by_key(|d| d.span.as_ref().map(|s| s.start));
        items.dedup();
        Diagnostics {
            file: file.to_path_buf(),
            items,
        }
    }
}

impl fmt::Display for Diagnostics {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for d in &self.items {
            writeln!(f, "{d}")?;
        }
        let n = self.items.len();
        write!(
            f,
            "error: `{}` is not a valid rig file: {n} error{}",
            self.file.display(),
            if n == 1 { "" } else { "s" }
        )
    }
}

impl std::error::Error for Diagnostics {}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn renders_caret_under_the_offending_text() {
        let text: Arc<str> = "version = 1\n\n\n\n\n\nresolutoin = [1280, 720]\n".into();
        let d = Diagnostic::new(
            "rigs/bad.toml",
            Some(text),
            Some(17..27),
            "unknown key `resolutoin`, did you mean `resolution`?",
        );
        assert_eq!(
            d.to_string(),
            "error: unknown key `resolutoin`, did you mean `resolution`?\n  \
             --> rigs/bad.toml:7:1\n   |\n 7 | resolutoin = [1280, 720]\n   | ^^^^^^^^^^\n"
        );
    }

    #[test]
    fn long_lines_are_cut_around_the_span() {
        let line = format!("a = [{}", "[".repeat(10_000));
        let text: Arc<str> = line.clone().into();
        let d = Diagnostic::new("deep.toml", Some(text), Some(5000..5001), "too deep");
        let s = d.to_string();
        assert!(s.len() < 700, "{} bytes", s.len());
        let lines: Vec<&str> = s.lines().collect();
        assert_eq!(
            lines[3],
            format!(" 1 | ...{}...", "[".repeat(MAX_SNIPPET_CHARS))
        );
        // The caret sits under byte 5000: 80 characters into the window, after the `...`.
        assert_eq!(
            lines[4],
            format!("   | {}^", " ".repeat(SNIPPET_CONTEXT_CHARS + 3))
        );
    }

    #[test]
    fn renders_related_places_and_help_with_a_common_gutter() {
        let text: Arc<str> = format!("name = \"a\"\n{}name = \"a\"\n", "\n".repeat(9)).into();
        let d = Diagnostic::new(
            "r.toml",
            Some(text),
            Some(27..30),
            "duplicate sensor name `a`",
        )
        .with_related(7..10, "first defined here")
        .with_help("give each sensor its own name");
        let s = d.to_string();
        assert!(s.contains("   --> r.toml:11:8\n"), "{s}");
        assert!(s.contains(" 11 | name = \"a\"\n    |        ^^^\n"), "{s}");
        assert!(
            s.contains("  1 | name = \"a\"\n    |        --- first defined here\n"),
            "{s}"
        );
        assert!(
            s.ends_with("    = help: give each sensor its own name\n"),
            "{s}"
        );
    }
}
