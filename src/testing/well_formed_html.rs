//! A small structural check of generated HTML/SVG for tests: every element is closed in order
//! (void elements written self-closing, `<br/>`), attribute values are quoted, and text holds no
//! raw `<` or stray `&`. Not a full HTML parser — it checks the subset the report writes.

/// Element names allowed without a closing tag when written `<name .../>`; any element may be
/// self-closing, but these may not appear as a bare open tag either.
const VOID: [&str; 4] = ["meta", "br", "img", "hr"];

/// `Ok(())` when `html` is well formed (see the module documentation), else what is wrong and
/// its byte offset.
pub fn check_well_formed(html: &str) -> Result<(), String> {
    let b = html.as_bytes();
    let mut stack: Vec<String> = Vec::new();
    let mut i = 0;
    let text_check = |from: usize, to: usize| -> Result<(), String> {
        let text = &html[from..to];
        for (k, _) in text.match_indices('&') {
            let rest = &text[k + 1..];
            let end = rest.find(';').filter(|e| *e > 0 && *e <= 8);
            let ok = end.is_some_and(|e| {
                let name = &rest[..e];
                name.chars().all(|c| c.is_ascii_alphanumeric() || c == '#')
            });
            if !ok {
                return Err(format!("byte {}: `&` that starts no entity", from + k));
            }
        }
        Ok(())
    };
    let mut text_from = 0;
    while i < b.len() {
        if b[i] != b'<' {
            i += 1;
            continue;
        }
        text_check(text_from, i)?;
        let start = i;
        if html[i..].starts_with("<!--") {
            let end = html[i..]
                .find("-->")
                .ok_or(format!("byte {i}: unclosed comment"))?;
            i += end + 3;
            text_from = i;
            continue;
        }
        if html[i..].starts_with("<!") {
            let end = html[i..]
                .find('>')
                .ok_or(format!("byte {i}: unclosed declaration"))?;
            i += end + 1;
            text_from = i;
            continue;
        }
        // Find the tag's end, skipping quoted attribute values.
        let mut j = i + 1;
        let mut quote: Option<u8> = None;
        while j < b.len() {
            match (quote, b[j]) {
                (None, b'"') | (None, b'\'') => quote = Some(b[j]),
                (Some(q), c) if c == q => quote = None,
                (None, b'<') => {
                    return Err(format!("byte {j}: `<` inside the tag at byte {start}"));
                }
                (None, b'>') => break,
                _ => {}
            }
            j += 1;
        }
        if j >= b.len() {
            return Err(format!("byte {start}: unterminated tag"));
        }
        let inner = &html[i + 1..j];
        i = j + 1;
        text_from = i;
        if let Some(name) = inner.strip_prefix('/') {
            let name = name.trim();
            match stack.pop() {
                Some(open) if open == name => {}
                Some(open) => {
                    return Err(format!("byte {start}: `</{name}>` closes `<{open}>`"));
                }
                None => return Err(format!("byte {start}: `</{name}>` closes nothing")),
            }
            continue;
        }
        let self_closing = inner.ends_with('/');
        let body = inner.trim_end_matches('/');
        let name: String = body
            .chars()
            .take_while(|c| c.is_ascii_alphanumeric() || *c == '-')
            .collect();
        if name.is_empty() {
            return Err(format!("byte {start}: tag without a name"));
        }
        check_attributes(&body[name.len()..])
            .map_err(|e| format!("byte {start}: <{name}>: {e}"))?;
        if self_closing {
            continue;
        }
        if VOID.contains(&name.as_str()) {
            return Err(format!(
                "byte {start}: void element `<{name}>` not written `<{name}/>`"
            ));
        }
        if name == "style" || name == "script" {
            let close = format!("</{name}>");
            let end = html[i..]
                .find(&close)
                .ok_or(format!("byte {start}: `<{name}>` never closed"))?;
            i += end + close.len();
            text_from = i;
            continue;
        }
        stack.push(name);
    }
    text_check(text_from, b.len())?;
    match stack.pop() {
        Some(open) => Err(format!("`<{open}>` never closed")),
        None => Ok(()),
    }
}

/// Attributes as `name="value"` pairs separated by white space.
fn check_attributes(mut rest: &str) -> Result<(), String> {
    loop {
        rest = rest.trim_start();
        if rest.is_empty() {
            return Ok(());
        }
        let name_len = rest
            .find(|c: char| !(c.is_ascii_alphanumeric() || c == '-' || c == ':' || c == '_'))
            .unwrap_or(rest.len());
        if name_len == 0 {
            return Err(format!("unexpected `{}`", &rest[..rest.len().min(10)]));
        }
        rest = &rest[name_len..];
        let Some(value) = rest.strip_prefix("=\"") else {
            return Err("attribute without a double-quoted value".to_string());
        };
        let end = value
            .find('"')
            .ok_or_else(|| "unterminated attribute value".to_string())?;
        rest = &value[end + 1..];
    }
}

#[cfg(test)]
mod tests {
    use super::check_well_formed;

    #[test]
    fn accepts_nested_and_self_closing_markup() {
        let ok = "<!DOCTYPE html>\n<html><head><meta charset=\"utf-8\"/><style>a > b {}</style></head>\
                  <body><p class=\"x\">a &amp; b<br/></p><svg><line x1=\"0\"/></svg></body></html>";
        assert_eq!(check_well_formed(ok), Ok(()));
    }

    #[test]
    fn rejects_unclosed_misnested_and_raw_markup() {
        for bad in [
            "<p>text",
            "<p><b>x</p></b>",
            "</p>",
            "<meta charset=\"utf-8\">",
            "<p a=1>x</p>",
            "<p>fish & chips</p>",
            "<p x=\"1\"",
        ] {
            assert!(check_well_formed(bad).is_err(), "{bad}");
        }
    }
}
