//! "Did you mean …?": the nearest valid name for a misspelt key or value, and the rewriting of
//! serde's error messages into rig-file words (keys, values) with such a suggestion.

use strsim::jaro_winkler;

/// The candidate closest to `input`, when it is close enough to be a plausible typo.
///
/// Uses Jaro–Winkler similarity (prefix-weighted, like clap) with a 0.8 threshold; ties go to
/// the earlier candidate, so the result is deterministic. Failing that, the first candidate
/// that contains `input` (of four or more characters).
pub fn nearest<'a>(input: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    let candidates: Vec<&str> = candidates.into_iter().collect();
    let mut best: Option<(&str, f64)> = None;
    for &c in &candidates {
        let score = jaro_winkler(&input.to_lowercase(), &c.to_lowercase());
        if score > 0.8 && best.is_none_or(|(_, s)| score > s) {
            best = Some((c, score));
        }
    }
    // A shortened name (`camera` for `event_camera`) is a plausible slip too.
    best.map(|(c, _)| c).or_else(|| {
        (input.len() >= 4)
            .then(|| candidates.iter().copied().find(|c| c.contains(input)))
            .flatten()
    })
}

/// `` `a`, `b` or `c` `` for a help line.
pub fn one_of(names: &[&str]) -> String {
    let quoted: Vec<String> = names.iter().map(|n| format!("`{n}`")).collect();
    match quoted.len() {
        0 => "nothing".to_string(),
        1 => quoted[0].clone(),
        n => format!("{} or {}", quoted[..n - 1].join(", "), quoted[n - 1]),
    }
}

/// A serde message rewritten for rig-file users: the message and an optional help line.
pub struct Rewritten {
    /// The message.
    pub message: String,
    /// Help text (the valid names).
    pub help: Option<String>,
}

/// Splits serde's "expected one of `a`, `b`" / "expected `a` or `b`" / "expected `a`" lists.
fn parse_expected(rest: &str) -> Vec<String> {
    let mut out = Vec::new();
    let mut parts = rest.split('`');
    // Names sit at the odd positions between backticks.
    parts.next();
    while let Some(name) = parts.next() {
        out.push(name.to_string());
        if parts.next().is_none() {
            break;
        }
    }
    out
}

/// Rewrites serde's messages about unknown fields, unknown variants, missing fields and
/// primitive type names into rig-file words, adding a suggestion for typos.
pub fn rewrite_serde_message(message: &str) -> Rewritten {
    let message = message.trim_end();
    for (prefix, what) in [("unknown field `", "key"), ("unknown variant `", "value")] {
        let Some(rest) = message.strip_prefix(prefix) else {
            continue;
        };
        let Some((name, tail)) = rest.split_once('`') else {
            continue;
        };
        let expected = parse_expected(tail);
        let names: Vec<&str> = expected.iter().map(String::as_str).collect();
        let msg = match nearest(name, names.iter().copied()) {
            Some(best) => format!("unknown {what} `{name}`, did you mean `{best}`?"),
            None => format!("unknown {what} `{name}`"),
        };
        let help = if names.is_empty() {
            Some(format!("no {what}s are allowed here"))
        } else {
            Some(format!("expected {}", one_of(&names)))
        };
        return Rewritten { message: msg, help };
    }
    if let Some(rest) = message.strip_prefix("missing field `") {
        let name = rest.split('`').next().unwrap_or(rest);
        return Rewritten {
            message: format!("missing key `{name}`"),
            help: None,
        };
    }
    Rewritten {
        message: plain_type_names(message),
        help: None,
    }
}

/// Replaces Rust type names in "expected u32" style messages by words.
fn plain_type_names(message: &str) -> String {
    let Some((head, expected)) = message.rsplit_once(", expected ") else {
        return message.to_string();
    };
    // TOML words: a serde map is a table, a sequence an array.
    let head = match head {
        "invalid type: map" => "invalid type: table",
        "invalid type: sequence" => "invalid type: array",
        other => other,
    };
    let words = match expected {
        "u8" | "u16" | "u32" | "u64" | "usize" => "a non-negative integer",
        "i8" | "i16" | "i32" | "i64" | "isize" => "an integer",
        "f32" | "f64" => "a number",
        "a boolean" | "bool" => "`true` or `false`",
        "a sequence" => "an array",
        "a map" => "a table",
        other => other,
    };
    format!("{head}, expected {words}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn suggests_the_nearest_key() {
        let r = rewrite_serde_message(
            "unknown field `resolutoin`, expected one of `name`, `resolution`, `model`",
        );
        assert_eq!(
            r.message,
            "unknown key `resolutoin`, did you mean `resolution`?"
        );
        assert_eq!(
            r.help.as_deref(),
            Some("expected `name`, `resolution` or `model`")
        );
    }

    #[test]
    fn no_suggestion_for_unrelated_names() {
        let r = rewrite_serde_message("unknown variant `zebra`, expected `huber` or `cauchy`");
        assert_eq!(r.message, "unknown value `zebra`");
        assert_eq!(r.help.as_deref(), Some("expected `huber` or `cauchy`"));
    }

    #[test]
    fn type_names_become_words() {
        let r = rewrite_serde_message("invalid value: integer `-3`, expected u32");
        assert_eq!(
            r.message,
            "invalid value: integer `-3`, expected a non-negative integer"
        );
        assert_eq!(
            nearest("pinhole-radtn", ["pinhole-none", "pinhole-radtan"]),
            Some("pinhole-radtan")
        );
    }
}
