//! PCD (Point Cloud Library) reader: `DATA ascii`, `binary` and `binary_compressed` (LZF,
//! field-major), every `TYPE`/`SIZE` pair, `COUNT` > 1 and `_` padding fields.
//!
//! The header's `WIDTH · HEIGHT` is the point count (`POINTS` must agree). Every size the
//! header claims is checked against the bytes that are really there before anything is
//! allocated: a binary body must hold `points · point_step` bytes; a compressed body's
//! uncompressed size must equal `points · point_step` and be reachable by LZF from the
//! compressed size (at most [`LZF_MAX_RATIO`] times it). The LZF decompressor is written here,
//! with bounds checks on every read and back-reference.

use std::path::Path;

use super::error::{DecodeError, SourceError};
use super::pointcloud::{FieldLayout, PointCloud, RowLayout, Scalar, decode_interleaved};

/// The largest expansion LZF can encode: a 3-byte back-reference yields at most 264 bytes.
pub const LZF_MAX_RATIO: u64 = 88;

/// Header bytes read at most before `DATA` must have appeared.
const MAX_HEADER_BYTES: usize = 64 * 1024;

/// How a PCD body is stored.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PcdData {
    /// One point per text line.
    Ascii,
    /// Row-major little-endian records.
    Binary,
    /// LZF-compressed, field-major (all x, then all y, …).
    BinaryCompressed,
}

impl PcdData {
    /// The `DATA` keyword.
    pub fn as_str(self) -> &'static str {
        match self {
            PcdData::Ascii => "ascii",
            PcdData::Binary => "binary",
            PcdData::BinaryCompressed => "binary_compressed",
        }
    }
}

/// One `FIELDS` entry with its `SIZE`, `TYPE` and `COUNT`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PcdField {
    /// Field name (`_` for padding).
    pub name: String,
    /// Element datatype from `TYPE` and `SIZE`.
    pub scalar: Scalar,
    /// Elements per point.
    pub count: usize,
}

/// A parsed PCD header.
#[derive(Clone, Debug, PartialEq)]
pub struct PcdHeader {
    /// `VERSION` (e.g. `0.7`), empty when absent.
    pub version: String,
    /// The fields in order.
    pub fields: Vec<PcdField>,
    /// `WIDTH`.
    pub width: u32,
    /// `HEIGHT`.
    pub height: u32,
    /// `VIEWPOINT` (tx ty tz qw qx qy qz), the identity when absent.
    pub viewpoint: [f64; 7],
    /// `DATA`.
    pub data: PcdData,
    /// Byte offset of the body (just after the `DATA` line).
    pub body_offset: usize,
}

impl PcdHeader {
    /// Number of points, `WIDTH · HEIGHT`.
    pub fn points(&self) -> u64 {
        u64::from(self.width) * u64::from(self.height)
    }

    /// Bytes per point.
    pub fn point_step(&self) -> usize {
        self.fields.iter().map(|f| f.scalar.size() * f.count).sum()
    }

    fn layout(&self) -> Vec<FieldLayout> {
        let mut off = 0;
        self.fields
            .iter()
            .map(|f| {
                let l = FieldLayout {
                    name: f.name.clone(),
                    offset: off,
                    scalar: f.scalar,
                    count: f.count,
                };
                off += f.scalar.size() * f.count;
                l
            })
            .collect()
    }
}

/// Reads a PCD file.
pub fn read_pcd(path: impl AsRef<Path>) -> Result<PointCloud, SourceError> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|e| SourceError::io(path, e))?;
    parse_pcd(&bytes)
        .map(|(_, c)| c)
        .map_err(|e| SourceError::corrupt(path, 0, e))
}

/// Reads only the header of a PCD file (for `rigcal inspect`).
pub fn read_pcd_header(path: impl AsRef<Path>) -> Result<PcdHeader, SourceError> {
    use std::io::Read;
    let path = path.as_ref();
    let mut buf = Vec::new();
    std::fs::File::open(path)
        .and_then(|f| f.take(MAX_HEADER_BYTES as u64).read_to_end(&mut buf))
        .map_err(|e| SourceError::io(path, e))?;
    parse_pcd_header(&buf).map_err(|e| SourceError::corrupt(path, 0, e))
}

/// Parses the header at the start of `bytes`.
pub fn parse_pcd_header(bytes: &[u8]) -> Result<PcdHeader, DecodeError> {
    let mut pos = 0usize;
    let mut version = String::new();
    let mut names: Option<Vec<String>> = None;
    let mut sizes: Option<Vec<usize>> = None;
    let mut types: Option<Vec<char>> = None;
    let mut counts: Option<Vec<usize>> = None;
    let mut width: Option<u32> = None;
    let mut height: Option<u32> = None;
    let mut points: Option<u64> = None;
    let mut viewpoint = [0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0];
    loop {
        if pos >= bytes.len() || pos > MAX_HEADER_BYTES {
            return Err(DecodeError::new(
                pos as u64,
                "PCD header ends without a DATA line (expected `DATA ascii|binary|binary_compressed`)",
            ));
        }
        let end = bytes[pos..]
            .iter()
            .position(|&b| b == b'\n')
            .map_or(bytes.len(), |e| pos + e);
        let line_off = pos as u64;
        let line = std::str::from_utf8(&bytes[pos..end])
            .map_err(|_| DecodeError::new(line_off, "PCD header line is not UTF-8 text"))?
            .trim();
        pos = (end + 1).min(bytes.len().max(end));
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let mut it = line.split_whitespace();
        let key = it.next().unwrap_or_default();
        let rest: Vec<&str> = it.collect();
        let num = |s: &str| -> Result<u64, DecodeError> {
            s.parse::<u64>().map_err(|_| {
                DecodeError::new(
                    line_off,
                    format!("{key}: `{s}` is not a non-negative integer"),
                )
            })
        };
        match key {
            "VERSION" => version = rest.join(" "),
            "FIELDS" | "COLUMNS" => names = Some(rest.iter().map(|s| s.to_string()).collect()),
            "SIZE" => {
                sizes = Some(
                    rest.iter()
                        .map(|s| num(s).map(|v| v as usize))
                        .collect::<Result<_, _>>()?,
                )
            }
            "TYPE" => {
                types = Some(
                    rest.iter()
                        .map(|s| {
                            let mut c = s.chars();
                            match (c.next(), c.next()) {
                                (Some(ch @ ('F' | 'I' | 'U')), None) => Ok(ch),
                                _ => Err(DecodeError::new(
                                    line_off,
                                    format!("TYPE `{s}`: expected F, I or U"),
                                )),
                            }
                        })
                        .collect::<Result<_, _>>()?,
                )
            }
            "COUNT" => {
                counts = Some(
                    rest.iter()
                        .map(|s| num(s).map(|v| v as usize))
                        .collect::<Result<_, _>>()?,
                )
            }
            "WIDTH" | "HEIGHT" => {
                let v = rest
                    .first()
                    .ok_or_else(|| DecodeError::new(line_off, format!("{key} has no value")))?;
                let v = u32::try_from(num(v)?)
                    .map_err(|_| DecodeError::new(line_off, format!("{key} {v} exceeds 2^32-1")))?;
                if key == "WIDTH" {
                    width = Some(v)
                } else {
                    height = Some(v)
                }
            }
            "POINTS" => {
                let v = rest
                    .first()
                    .ok_or_else(|| DecodeError::new(line_off, "POINTS has no value"))?;
                points = Some(num(v)?);
            }
            "VIEWPOINT" => {
                if rest.len() != 7 {
                    return Err(DecodeError::new(
                        line_off,
                        format!(
                            "VIEWPOINT has {} values, expected 7 (tx ty tz qw qx qy qz)",
                            rest.len()
                        ),
                    ));
                }
                for (v, s) in viewpoint.iter_mut().zip(&rest) {
                    *v = s.parse().map_err(|_| {
                        DecodeError::new(line_off, format!("VIEWPOINT value `{s}` is not a number"))
                    })?;
                }
            }
            "DATA" => {
                let data = match rest.first().copied() {
                    Some("ascii") => PcdData::Ascii,
                    Some("binary") => PcdData::Binary,
                    Some("binary_compressed") => PcdData::BinaryCompressed,
                    other => {
                        return Err(DecodeError::new(
                            line_off,
                            format!(
                                "DATA `{}`: expected ascii, binary or binary_compressed",
                                other.unwrap_or("")
                            ),
                        ));
                    }
                };
                let names = names
                    .ok_or_else(|| DecodeError::new(line_off, "no FIELDS line before DATA"))?;
                let sizes =
                    sizes.ok_or_else(|| DecodeError::new(line_off, "no SIZE line before DATA"))?;
                let types =
                    types.ok_or_else(|| DecodeError::new(line_off, "no TYPE line before DATA"))?;
                let counts = counts.unwrap_or_else(|| vec![1; names.len()]);
                if sizes.len() != names.len()
                    || types.len() != names.len()
                    || counts.len() != names.len()
                {
                    return Err(DecodeError::new(
                        line_off,
                        format!(
                            "FIELDS has {} entries but SIZE {}, TYPE {}, COUNT {}",
                            names.len(),
                            sizes.len(),
                            types.len(),
                            counts.len()
                        ),
                    ));
                }
                let mut fields = Vec::with_capacity(names.len());
                for (((name, size), ty), count) in
                    names.into_iter().zip(sizes).zip(types).zip(counts)
                {
                    let scalar = Scalar::from_pcd(ty, size).ok_or_else(|| {
                        DecodeError::new(line_off, format!("field `{name}`: TYPE {ty} SIZE {size} is not a PCD datatype (F 4/8, I/U 1/2/4/8)"))
                    })?;
                    if count == 0 || count > 1 << 16 {
                        return Err(DecodeError::new(
                            line_off,
                            format!("field `{name}`: COUNT {count} outside 1..=65536"),
                        ));
                    }
                    fields.push(PcdField {
                        name,
                        scalar,
                        count,
                    });
                }
                let width =
                    width.ok_or_else(|| DecodeError::new(line_off, "no WIDTH line before DATA"))?;
                let height = height.unwrap_or(1);
                let n = u64::from(width) * u64::from(height);
                if let Some(p) = points
                    && p != n
                {
                    return Err(DecodeError::new(
                        line_off,
                        format!("POINTS {p} disagrees with WIDTH {width} x HEIGHT {height} = {n}"),
                    ));
                }
                return Ok(PcdHeader {
                    version,
                    fields,
                    width,
                    height,
                    viewpoint,
                    data,
                    body_offset: pos,
                });
            }
            other => {
                return Err(DecodeError::new(
                    line_off,
                    format!(
                        "unknown PCD header key `{other}` (expected VERSION, FIELDS, SIZE, TYPE, COUNT, WIDTH, HEIGHT, VIEWPOINT, POINTS or DATA)"
                    ),
                ));
            }
        }
    }
}

/// Parses a whole PCD file held in memory.
pub fn parse_pcd(bytes: &[u8]) -> Result<(PcdHeader, PointCloud), DecodeError> {
    let header = parse_pcd_header(bytes)?;
    let body = &bytes[header.body_offset.min(bytes.len())..];
    let base = header.body_offset as u64;
    let step = header.point_step();
    let n = header.points();
    let fields = header.layout();
    let need = n
        .checked_mul(step as u64)
        .ok_or_else(|| DecodeError::new(base, format!("{n} points x {step} bytes overflows")))?;
    let layout = RowLayout {
        width: header.width,
        height: header.height,
        point_step: step,
        row_step: (header.width as usize).saturating_mul(step),
        big_endian: false,
    };
    let shift = |e: DecodeError| DecodeError::new(base + e.offset, e.what);
    let cloud = match header.data {
        PcdData::Binary => {
            if (body.len() as u64) < need {
                return Err(DecodeError::new(
                    bytes.len() as u64,
                    format!(
                        "binary body has {} bytes; {n} points of {step} bytes need {need}",
                        body.len()
                    ),
                ));
            }
            decode_interleaved(body, layout, &fields).map_err(shift)?
        }
        PcdData::BinaryCompressed => {
            if body.len() < 8 {
                return Err(DecodeError::new(
                    bytes.len() as u64,
                    "binary_compressed body ends before its 8-byte size prefix",
                ));
            }
            let csize = u32::from_le_bytes([body[0], body[1], body[2], body[3]]) as u64;
            let usize_ = u32::from_le_bytes([body[4], body[5], body[6], body[7]]) as u64;
            if usize_ != need {
                return Err(DecodeError::new(
                    base + 4,
                    format!("uncompressed size {usize_} != {n} points x {step} bytes = {need}"),
                ));
            }
            if csize > (body.len() - 8) as u64 {
                return Err(DecodeError::new(
                    base,
                    format!(
                        "compressed size {csize} exceeds the {} bytes left in the file",
                        body.len() - 8
                    ),
                ));
            }
            if usize_ > csize.saturating_mul(LZF_MAX_RATIO) + 16 {
                return Err(DecodeError::new(
                    base + 4,
                    format!(
                        "uncompressed size {usize_} is more than LZF can produce from {csize} bytes"
                    ),
                ));
            }
            let field_major = lzf_decompress(&body[8..8 + csize as usize], usize_ as usize)
                .map_err(|e| DecodeError::new(base + 8 + e.offset, e.what))?;
            let rows = transpose_field_major(&field_major, n as usize, &header.fields);
            decode_interleaved(&rows, layout, &fields).map_err(shift)?
        }
        PcdData::Ascii => {
            let rows = ascii_to_rows(body, &header).map_err(shift)?;
            decode_interleaved(&rows, layout, &fields).map_err(shift)?
        }
    };
    Ok((header, cloud))
}

/// Field-major (PCD binary_compressed) to row-major.
fn transpose_field_major(src: &[u8], n: usize, fields: &[PcdField]) -> Vec<u8> {
    let step: usize = fields.iter().map(|f| f.scalar.size() * f.count).sum();
    let mut out = vec![0u8; n * step];
    let mut src_off = 0;
    let mut dst_off = 0;
    for f in fields {
        let w = f.scalar.size() * f.count;
        for i in 0..n {
            out[i * step + dst_off..i * step + dst_off + w]
                .copy_from_slice(&src[src_off + i * w..src_off + (i + 1) * w]);
        }
        src_off += w * n;
        dst_off += w;
    }
    out
}

/// Parses an ascii body into row-major little-endian records; the buffer grows with the lines
/// actually present (never pre-sized from the header).
fn ascii_to_rows(body: &[u8], h: &PcdHeader) -> Result<Vec<u8>, DecodeError> {
    let n = h.points();
    let elems: usize = h.fields.iter().map(|f| f.count).sum();
    let mut out = Vec::new();
    let mut got = 0u64;
    let mut pos = 0usize;
    while got < n {
        if pos >= body.len() {
            return Err(DecodeError::new(
                body.len() as u64,
                format!("ascii body ends after {got} of {n} points"),
            ));
        }
        let end = body[pos..]
            .iter()
            .position(|&b| b == b'\n')
            .map_or(body.len(), |e| pos + e);
        let off = pos as u64;
        let line = std::str::from_utf8(&body[pos..end])
            .map_err(|_| DecodeError::new(off, "ascii point line is not UTF-8"))?
            .trim();
        pos = end + 1;
        if line.is_empty() {
            continue;
        }
        let mut toks = line.split_whitespace();
        for f in &h.fields {
            for _ in 0..f.count {
                let t = toks.next().ok_or_else(|| {
                    DecodeError::new(off, format!("point {got}: fewer than {elems} values"))
                })?;
                push_text_value(&mut out, f.scalar, t).map_err(|w| {
                    DecodeError::new(off, format!("point {got}, field `{}`: {w}", f.name))
                })?;
            }
        }
        got += 1;
    }
    Ok(out)
}

/// Parses one text token as `scalar` and appends it little-endian (shared with the PLY reader).
pub(crate) fn push_text_value(out: &mut Vec<u8>, scalar: Scalar, t: &str) -> Result<(), String> {
    let bad = || format!("`{t}` is not a valid {scalar:?}");
    match scalar {
        Scalar::F32 => out.extend_from_slice(&t.parse::<f32>().map_err(|_| bad())?.to_le_bytes()),
        Scalar::F64 => out.extend_from_slice(&t.parse::<f64>().map_err(|_| bad())?.to_le_bytes()),
        Scalar::I8 => out.extend_from_slice(&t.parse::<i8>().map_err(|_| bad())?.to_le_bytes()),
        Scalar::U8 => out.extend_from_slice(&t.parse::<u8>().map_err(|_| bad())?.to_le_bytes()),
        Scalar::I16 => out.extend_from_slice(&t.parse::<i16>().map_err(|_| bad())?.to_le_bytes()),
        Scalar::U16 => out.extend_from_slice(&t.parse::<u16>().map_err(|_| bad())?.to_le_bytes()),
        Scalar::I32 => out.extend_from_slice(&t.parse::<i32>().map_err(|_| bad())?.to_le_bytes()),
        Scalar::U32 => out.extend_from_slice(&t.parse::<u32>().map_err(|_| bad())?.to_le_bytes()),
        Scalar::I64 => out.extend_from_slice(&t.parse::<i64>().map_err(|_| bad())?.to_le_bytes()),
        Scalar::U64 => out.extend_from_slice(&t.parse::<u64>().map_err(|_| bad())?.to_le_bytes()),
    }
    Ok(())
}

/// Decompresses an LZF stream (liblzf format) into exactly `out_len` bytes.
///
/// Control byte `c`: `c < 32` is a literal run of `c + 1` bytes; otherwise a back-reference of
/// length `(c >> 5) + 2` (7 means an extension byte follows) at distance
/// `((c & 31) << 8) + next + 1`. Every read, back-reference and write is bounds-checked; the
/// error offset is relative to `input`.
pub fn lzf_decompress(input: &[u8], out_len: usize) -> Result<Vec<u8>, DecodeError> {
    let mut out = Vec::with_capacity(out_len);
    let mut ip = 0usize;
    while ip < input.len() {
        let at = ip as u64;
        let ctrl = input[ip] as usize;
        ip += 1;
        if ctrl < 32 {
            let len = ctrl + 1;
            if ip + len > input.len() {
                return Err(DecodeError::new(
                    at,
                    "LZF literal run reaches past the input",
                ));
            }
            if out.len() + len > out_len {
                return Err(DecodeError::new(
                    at,
                    format!("LZF output exceeds the declared {out_len} bytes"),
                ));
            }
            out.extend_from_slice(&input[ip..ip + len]);
            ip += len;
        } else {
            let mut len = ctrl >> 5;
            if len == 7 {
                let e = *input
                    .get(ip)
                    .ok_or_else(|| DecodeError::new(at, "LZF back-reference truncated"))?;
                len += e as usize;
                ip += 1;
            }
            let lo = *input
                .get(ip)
                .ok_or_else(|| DecodeError::new(at, "LZF back-reference truncated"))?;
            ip += 1;
            let dist = ((ctrl & 0x1f) << 8) + lo as usize + 1;
            let len = len + 2;
            if dist > out.len() {
                return Err(DecodeError::new(
                    at,
                    format!(
                        "LZF back-reference {dist} bytes back, before the start of the output ({} bytes)",
                        out.len()
                    ),
                ));
            }
            if out.len() + len > out_len {
                return Err(DecodeError::new(
                    at,
                    format!("LZF output exceeds the declared {out_len} bytes"),
                ));
            }
            let start = out.len() - dist;
            for k in 0..len {
                let b = out[start + k];
                out.push(b);
            }
        }
    }
    if out.len() != out_len {
        return Err(DecodeError::new(
            input.len() as u64,
            format!(
                "LZF stream produced {} bytes, header declared {out_len}",
                out.len()
            ),
        ));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lzf_literal_and_overlapping_backref() {
        // "abc" literal, then back-reference dist 3 len 6 -> "abcabcabc".
        let input = [2, b'a', b'b', b'c', (4 << 5), 2];
        assert_eq!(lzf_decompress(&input, 9).expect("valid"), b"abcabcabc");
        // Same stream with a wrong declared size.
        assert!(lzf_decompress(&input, 8).is_err());
        // Back-reference before the start.
        assert!(lzf_decompress(&[(1 << 5), 0], 3).is_err());
    }

    #[test]
    fn ascii_pcd_with_count_and_padding() {
        let text = b"# comment\nVERSION 0.7\nFIELDS x y z _ intensity\nSIZE 4 4 4 1 4\nTYPE F F F U F\nCOUNT 1 1 1 2 1\nWIDTH 2\nHEIGHT 1\nPOINTS 2\nDATA ascii\n1 2 3 0 0 9\n4 5 nan 0 0 10\n";
        let (h, c) = parse_pcd(text).expect("valid");
        assert_eq!(h.point_step(), 4 * 4 + 2);
        assert_eq!(c.x, vec![1.0, 4.0]);
        assert!(c.z[1].is_nan());
        assert_eq!(c.intensity, Some(vec![9.0, 10.0]));
        assert_eq!(c.finite_count(), 1);
    }

    #[test]
    fn header_errors_name_line_offsets() {
        let e =
            parse_pcd(b"VERSION 0.7\nFIELDS x y z\nSIZE 4 4\nTYPE F F F\nWIDTH 1\nDATA binary\n")
                .expect_err("SIZE too short");
        assert!(e.what.contains("SIZE 2"), "{e}");
        assert_eq!(e.offset, 53);
        let e = parse_pcd(
            b"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nWIDTH 4000000000\nHEIGHT 1\nDATA binary\n",
        )
        .expect_err("huge");
        assert!(e.what.contains("need"), "{e}");
    }
}
