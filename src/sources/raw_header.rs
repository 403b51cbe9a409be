//! The ASCII header of a Prophesee `.raw` file: `% key value` lines before the binary body.
//!
//! The header ends at the first byte of a line that is not `%` (Metavision writes a closing
//! `% end` line; older files do not). It gives the encoding and the sensor size:
//!
//! - `% format EVT3;height=720;width=1280` (Metavision ≥ 4), or `% evt 3.0` / `% evt 2.0`;
//! - `% geometry 1280x720`, or `% width` / `% height` lines;
//! - else the plugin name, with the table of OpenEB's RAW-file plugin map
//!   (`hal_plugin_gen3*` / `gen31*` → 640x480, `gen4*` / `gen41*` / `imx636*` → 1280x720,
//!   `genx320` / `imx320` → 320x320); `hal_plugin_gen3*` and the Gen 3.1 FX3 / EVK2 plugins
//!   imply EVT 2.0 (the only encoding they have), `imx636` plugins EVT 3.0 (their default);
//!   other plugins support both, so the file must say which.
//!
//! Headers that contradict themselves (`% format EVT2` with `% evt 3.0`, two geometries) are
//! errors naming the line.

use super::DecodeError;
use super::events::{EventFormat, Resolution};

/// Longest header accepted (real headers are a few hundred bytes).
pub const MAX_HEADER_BYTES: usize = 1 << 20;

/// A parsed `.raw` header.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RawHeader {
    /// Body encoding.
    pub format: EventFormat,
    /// Sensor size.
    pub resolution: Resolution,
    /// Bytes of the header; the body starts here.
    pub body_offset: u64,
    /// All `key value` pairs in order (the key is the first word after `% `).
    pub fields: Vec<(String, String)>,
}

impl RawHeader {
    /// The value of the first field named `key`.
    pub fn get(&self, key: &str) -> Option<&str> {
        self.fields
            .iter()
            .find(|(k, _)| k == key)
            .map(|(_, v)| v.as_str())
    }
}

/// Whether `head` starts with a `%` header that names a `.raw` encoding or sensor.
pub fn looks_like_raw_header(head: &[u8]) -> bool {
    head.split(|&c| c == b'\n')
        .take_while(|l| l.first() == Some(&b'%'))
        .any(|l| {
            let l = String::from_utf8_lossy(l);
            let key = l.trim_start_matches('%').split_whitespace().next();
            matches!(
                key,
                Some("evt" | "format" | "geometry" | "plugin_name" | "system_ID")
            )
        })
}

/// Splits a header off `bytes` (the start of a file): the `%` lines, up to
/// [`MAX_HEADER_BYTES`]. Returns the header length.
pub fn header_len(bytes: &[u8]) -> Result<usize, DecodeError> {
    let mut pos = 0usize;
    while pos < bytes.len() && bytes[pos] == b'%' {
        match bytes[pos..].iter().position(|&c| c == b'\n') {
            Some(n) => pos += n + 1,
            None => {
                return Err(DecodeError::new(
                    pos as u64,
                    if bytes.len() >= MAX_HEADER_BYTES {
                        format!(
                            "header longer than {MAX_HEADER_BYTES} bytes; expected `% key value` lines"
                        )
                    } else {
                        "header line without a newline: the file ends inside its header".into()
                    },
                ));
            }
        }
        if pos > MAX_HEADER_BYTES {
            return Err(DecodeError::new(
                0,
                format!(
                    "header longer than {MAX_HEADER_BYTES} bytes; expected `% key value` lines"
                ),
            ));
        }
    }
    Ok(pos)
}

fn parse_wxh(s: &str) -> Option<Resolution> {
    let (w, h) = s.trim().split_once(['x', 'X'])?;
    let (width, height) = (w.trim().parse().ok()?, h.trim().parse().ok()?);
    (width > 0 && height > 0).then_some(Resolution { width, height })
}

/// Sensor size implied by a plugin name (OpenEB's RAW plugin map, extended with IMX636 and
/// GenX320 names).
pub fn plugin_resolution(plugin: &str) -> Option<Resolution> {
    let p = plugin.to_ascii_lowercase();
    let r = |width, height| Some(Resolution { width, height });
    if p.contains("gen31") || p.contains("gen3_") || p.ends_with("gen3") {
        r(640, 480)
    } else if p.contains("gen41") || p.contains("gen4") || p.contains("imx636") {
        r(1280, 720)
    } else if p.contains("genx320") || p.contains("imx320") {
        r(320, 320)
    } else {
        None
    }
}

/// Parses the header at the start of `bytes` (which must hold at least the whole header; the
/// first [`MAX_HEADER_BYTES`] + 1 bytes of the file are enough).
pub fn parse_raw_header(bytes: &[u8]) -> Result<RawHeader, DecodeError> {
    let len = header_len(bytes)?;
    let mut fields = Vec::new();
    let mut format: Option<(EventFormat, u64)> = None;
    let mut resolution: Option<(Resolution, u64, &'static str)> = None;
    let (mut width, mut height) = (None, None);
    let mut line_start = 0usize;
    for line in bytes[..len].split_inclusive(|&c| c == b'\n') {
        let at = line_start as u64;
        line_start += line.len();
        let text = String::from_utf8_lossy(line);
        let text = text.trim_start_matches('%').trim();
        let (key, value) = match text.split_once(char::is_whitespace) {
            Some((k, v)) => (k.to_string(), v.trim().to_string()),
            None => (text.to_string(), String::new()),
        };
        let mut set_format = |f: EventFormat, what: &str| -> Result<(), DecodeError> {
            match format {
                Some((g, _)) if g != f => Err(DecodeError::new(
                    at,
                    format!("header line `{what}` says {f}, but an earlier line says {g}"),
                )),
                _ => {
                    format = Some((f, at));
                    Ok(())
                }
            }
        };
        let mut set_res = |r: Resolution, what: &'static str| -> Result<(), DecodeError> {
            match resolution {
                Some((q, _, w)) if q != r => Err(DecodeError::new(
                    at,
                    format!("header `{what}` gives {r}, but `{w}` gave {q}"),
                )),
                _ => {
                    resolution = Some((r, at, what));
                    Ok(())
                }
            }
        };
        match key.as_str() {
            "evt" => match value.as_str() {
                "3.0" | "3" => set_format(EventFormat::Evt3, "% evt")?,
                "2.0" | "2" => set_format(EventFormat::Evt2, "% evt")?,
                v => {
                    return Err(DecodeError::new(
                        at,
                        format!("unsupported `% evt {v}`; rigcal reads EVT 2.0 and EVT 3.0"),
                    ));
                }
            },
            "format" => {
                let mut parts = value.split(';');
                let name = parts.next().unwrap_or("").trim().to_ascii_uppercase();
                match name.as_str() {
                    "EVT3" | "EVT3.0" => set_format(EventFormat::Evt3, "% format")?,
                    "EVT2" | "EVT2.0" => set_format(EventFormat::Evt2, "% format")?,
                    v => {
                        return Err(DecodeError::new(
                            at,
                            format!(
                                "unsupported `% format {v}`; rigcal reads EVT2 and EVT3 raw files"
                            ),
                        ));
                    }
                }
                let (mut fw, mut fh) = (None, None);
                for p in parts {
                    if let Some((k, v)) = p.split_once('=') {
                        match k.trim() {
                            "width" => fw = v.trim().parse::<u16>().ok(),
                            "height" => fh = v.trim().parse::<u16>().ok(),
                            _ => {}
                        }
                    }
                }
                if let (Some(width), Some(height)) = (fw, fh)
                    && width > 0
                    && height > 0
                {
                    set_res(Resolution { width, height }, "% format")?;
                }
            }
            "geometry" => {
                let r = parse_wxh(&value).ok_or_else(|| {
                    DecodeError::new(
                        at,
                        format!("expected `% geometry WIDTHxHEIGHT`, found `% geometry {value}`"),
                    )
                })?;
                set_res(r, "% geometry")?;
            }
            "width" => width = value.parse::<u16>().ok().filter(|&w| w > 0),
            "height" => height = value.parse::<u16>().ok().filter(|&h| h > 0),
            _ => {}
        }
        fields.push((key, value));
    }
    if let (Some(width), Some(height)) = (width, height) {
        // Checked against the others only if they exist: a differing pair is an error.
        if let Some((q, at, w)) = resolution {
            if q != (Resolution { width, height }) {
                return Err(DecodeError::new(
                    at,
                    format!(
                        "header `{w}` gives {q}, but `% width`/`% height` give {width}x{height}"
                    ),
                ));
            }
        } else {
            resolution = Some((Resolution { width, height }, 0, "% width/height"));
        }
    }
    let plugin = fields
        .iter()
        .find(|(k, _)| k == "plugin_name")
        .map(|(_, v)| v.clone());
    let resolution = match (resolution, plugin.as_deref().and_then(plugin_resolution)) {
        (Some((r, _, _)), _) => r,
        (None, Some(r)) => r,
        (None, None) => {
            return Err(DecodeError::new(
                0,
                format!(
                    "the header gives no sensor size: expected `% geometry WxH`, `% format \
                     EVT3;width=…;height=…` or a known `% plugin_name`{}",
                    plugin
                        .map(|p| format!(" (found `{p}`)"))
                        .unwrap_or_default()
                ),
            ));
        }
    };
    let format = match format {
        Some((f, _)) => f,
        None => match plugin.as_deref() {
            Some(p)
                if p.contains("gen3_") || p.contains("gen31_fx3") || p.contains("gen31_evk2") =>
            {
                EventFormat::Evt2
            }
            Some(p) if p.contains("imx636") => EventFormat::Evt3,
            _ => {
                return Err(DecodeError::new(
                    0,
                    "the header gives no encoding: expected `% evt 3.0`, `% evt 2.0` or `% format \
                     EVT3;…`",
                ));
            }
        },
    };
    Ok(RawHeader {
        format,
        resolution,
        body_offset: len as u64,
        fields,
    })
}

/// Writes a header that Metavision and rigcal both read: date, `evt`, `format`, `geometry`,
/// integrator and plugin lines, then `% end`.
pub fn write_raw_header(format: EventFormat, resolution: Resolution) -> String {
    let (evt, name) = match format {
        EventFormat::Evt2 => ("2.0", "EVT2"),
        _ => ("3.0", "EVT3"),
    };
    let Resolution { width, height } = resolution;
    format!(
        "% camera_integrator_name Prophesee\n% date 1970-01-01 00:00:00\n% evt {evt}\n\
         % format {name};height={height};width={width}\n% geometry {width}x{height}\n\
         % generator rigcal {}\n% end\n",
        env!("CARGO_PKG_VERSION")
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_plugin_only_headers() {
        let h =
            parse_raw_header(b"% Date x\n% evt 3.0\n% plugin_name hal_plugin_gen41_evk3\n\x00\x80")
                .unwrap();
        assert_eq!(h.format, EventFormat::Evt3);
        assert_eq!(
            h.resolution,
            Resolution {
                width: 1280,
                height: 720
            }
        );
        assert_eq!(h.body_offset, 55);
        let h = parse_raw_header(b"% plugin_name hal_plugin_gen3_fx3\n% evt 2.0\n").unwrap();
        assert_eq!((h.format, h.resolution.width), (EventFormat::Evt2, 640));
        let h = parse_raw_header(b"% plugin_name hal_plugin_gen3_fx3\n").unwrap();
        assert_eq!(h.format, EventFormat::Evt2);
        let h = parse_raw_header(b"% plugin_name hal_plugin_imx636_evk4\n").unwrap();
        assert_eq!((h.format, h.resolution.height), (EventFormat::Evt3, 720));
        let e = parse_raw_header(b"% plugin_name hal_plugin_gen41_evk3\n").unwrap_err();
        assert!(e.what.contains("no encoding"), "{e}");
    }

    #[test]
    fn format_line_and_conflicts() {
        let h =
            parse_raw_header(b"% format EVT3;height=480;width=640\n% geometry 640x480\n% end\n")
                .unwrap();
        assert_eq!(
            h.resolution,
            Resolution {
                width: 640,
                height: 480
            }
        );
        let e = parse_raw_header(b"% format EVT3;height=480;width=640\n% geometry 1280x720\n")
            .unwrap_err();
        assert_eq!(e.offset, 35);
        let e = parse_raw_header(b"% evt 2.0\n% format EVT3;height=1;width=1\n").unwrap_err();
        assert!(e.what.contains("earlier"), "{e}");
        assert!(parse_raw_header(b"% evt 2.1\n% geometry 1x1\n").is_err());
        assert!(
            parse_raw_header(b"% evt 3.0\n")
                .unwrap_err()
                .what
                .contains("sensor size")
        );
        assert!(
            parse_raw_header(b"% evt 3.0\n% geometry 1x1").is_err(),
            "unterminated"
        );
    }

    #[test]
    fn written_header_round_trips() {
        let r = Resolution {
            width: 346,
            height: 260,
        };
        let s = write_raw_header(EventFormat::Evt3, r);
        let h = parse_raw_header(s.as_bytes()).unwrap();
        assert_eq!(
            (h.format, h.resolution, h.body_offset),
            (EventFormat::Evt3, r, s.len() as u64)
        );
        assert!(looks_like_raw_header(s.as_bytes()));
        assert!(!looks_like_raw_header(
            b"% Data file containing events\n% Version 2\n"
        ));
    }
}
