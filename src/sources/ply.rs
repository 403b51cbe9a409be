//! PLY reader (`format ascii 1.0`, `binary_little_endian 1.0`, `binary_big_endian 1.0`) for
//! the `vertex` element, and a binary little-endian PLY writer.
//!
//! Elements before `vertex` (rare, but allowed) are skipped, including list properties.
//! Vertex list properties are rejected (a point cloud has none). Property types: `char`/`int8`,
//! `uchar`/`uint8`, `short`/`int16`, `ushort`/`uint16`, `int`/`int32`, `uint`/`uint32`,
//! `float`/`float32`, `double`/`float64`. Field names map to the [`PointCloud`] fields as in
//! PCD (`intensity`, `reflectivity`, `ring`, per-point time names).

use std::path::Path;

use super::error::{DecodeError, SourceError};
use super::pcd::push_text_value;
use super::pointcloud::{
    FieldLayout, PointCloud, RowLayout, Scalar, all_f32_exact, decode_interleaved,
};

/// Header bytes read at most before `end_header`.
const MAX_HEADER_BYTES: usize = 64 * 1024;

/// PLY body encodings.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PlyFormat {
    /// Text.
    Ascii,
    /// Binary, little-endian.
    BinaryLittleEndian,
    /// Binary, big-endian.
    BinaryBigEndian,
}

#[derive(Clone, Debug)]
enum Prop {
    Scalar(String, Scalar),
    List(String, Scalar, Scalar),
}

#[derive(Clone, Debug)]
struct Element {
    name: String,
    count: u64,
    props: Vec<Prop>,
}

fn ply_scalar(s: &str) -> Option<Scalar> {
    Some(match s {
        "char" | "int8" => Scalar::I8,
        "uchar" | "uint8" => Scalar::U8,
        "short" | "int16" => Scalar::I16,
        "ushort" | "uint16" => Scalar::U16,
        "int" | "int32" => Scalar::I32,
        "uint" | "uint32" => Scalar::U32,
        "float" | "float32" => Scalar::F32,
        "double" | "float64" => Scalar::F64,
        _ => return None,
    })
}

/// Reads a PLY file's vertices.
pub fn read_ply(path: impl AsRef<Path>) -> Result<PointCloud, SourceError> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|e| SourceError::io(path, e))?;
    parse_ply(&bytes).map_err(|e| SourceError::corrupt(path, 0, e))
}

/// Parses a PLY file held in memory.
pub fn parse_ply(bytes: &[u8]) -> Result<PointCloud, DecodeError> {
    let (format, elements, body_off) = parse_header(bytes)?;
    let body = &bytes[body_off..];
    let shift = |e: DecodeError| DecodeError::new(body_off as u64 + e.offset, e.what);
    let vi = elements
        .iter()
        .position(|e| e.name == "vertex")
        .ok_or_else(|| DecodeError::new(0, "PLY has no `element vertex`"))?;
    let vertex = &elements[vi];
    let mut fields = Vec::new();
    let mut step = 0usize;
    for p in &vertex.props {
        match p {
            Prop::Scalar(name, s) => {
                fields.push(FieldLayout {
                    name: name.clone(),
                    offset: step,
                    scalar: *s,
                    count: 1,
                });
                step += s.size();
            }
            Prop::List(name, ..) => {
                return Err(DecodeError::new(
                    0,
                    format!("vertex list property `{name}` is not supported in a point cloud"),
                ));
            }
        }
    }
    let n = vertex.count;
    let n32 = u32::try_from(n)
        .map_err(|_| DecodeError::new(0, format!("vertex count {n} exceeds 2^32-1")))?;
    let layout = |big_endian| RowLayout {
        width: n32,
        height: 1,
        point_step: step,
        row_step: (n as usize).saturating_mul(step),
        big_endian,
    };
    match format {
        PlyFormat::Ascii => {
            let mut pos = 0usize;
            let next_line = |pos: &mut usize| -> Option<(usize, &str)> {
                loop {
                    if *pos >= body.len() {
                        return None;
                    }
                    let end = body[*pos..]
                        .iter()
                        .position(|&b| b == b'\n')
                        .map_or(body.len(), |e| *pos + e);
                    let at = *pos;
                    let line = std::str::from_utf8(&body[*pos..end])
                        .unwrap_or("\u{FFFD}")
                        .trim();
                    *pos = end + 1;
                    if !line.is_empty() {
                        return Some((at, line));
                    }
                }
            };
            for e in &elements[..vi] {
                for k in 0..e.count {
                    if next_line(&mut pos).is_none() {
                        return Err(DecodeError::new(
                            bytes.len() as u64,
                            format!(
                                "ascii body ends in element `{}` at item {k} of {}",
                                e.name, e.count
                            ),
                        ));
                    }
                }
            }
            let mut rows = Vec::new();
            for k in 0..n {
                let (at, line) = next_line(&mut pos).ok_or_else(|| {
                    DecodeError::new(
                        bytes.len() as u64,
                        format!("ascii body ends after {k} of {n} vertices"),
                    )
                })?;
                let mut toks = line.split_whitespace();
                for f in &fields {
                    let t = toks.next().ok_or_else(|| {
                        shift(DecodeError::new(
                            at as u64,
                            format!("vertex {k}: missing `{}`", f.name),
                        ))
                    })?;
                    push_text_value(&mut rows, f.scalar, t).map_err(|w| {
                        shift(DecodeError::new(
                            at as u64,
                            format!("vertex {k}, `{}`: {w}", f.name),
                        ))
                    })?;
                }
            }
            decode_interleaved(&rows, layout(false), &fields).map_err(shift)
        }
        PlyFormat::BinaryLittleEndian | PlyFormat::BinaryBigEndian => {
            let be = format == PlyFormat::BinaryBigEndian;
            let mut pos = 0usize;
            for e in &elements[..vi] {
                for _ in 0..e.count {
                    for p in &e.props {
                        match p {
                            Prop::Scalar(_, s) => pos += s.size(),
                            Prop::List(name, cs, is) => {
                                let b = body.get(pos..pos + cs.size()).ok_or_else(|| {
                                    shift(DecodeError::new(
                                        pos as u64,
                                        format!(
                                            "body ends in list `{name}` of element `{}`",
                                            e.name
                                        ),
                                    ))
                                })?;
                                let c = read_count(*cs, b, be);
                                pos += cs.size();
                                pos = pos.saturating_add((c as usize).saturating_mul(is.size()));
                            }
                        }
                        if pos > body.len() {
                            return Err(DecodeError::new(
                                bytes.len() as u64,
                                format!("binary body ends in element `{}`", e.name),
                            ));
                        }
                    }
                }
            }
            let need = (n as usize).saturating_mul(step);
            let rest = &body[pos.min(body.len())..];
            if rest.len() < need {
                return Err(DecodeError::new(
                    bytes.len() as u64,
                    format!(
                        "binary body has {} vertex bytes; {n} vertices of {step} bytes need {need}",
                        rest.len()
                    ),
                ));
            }
            decode_interleaved(rest, layout(be), &fields)
                .map_err(|e| DecodeError::new((body_off + pos) as u64 + e.offset, e.what))
        }
    }
}

fn read_count(s: Scalar, b: &[u8], be: bool) -> u64 {
    let v = |a: &[u8]| -> u64 {
        let mut x = 0u64;
        if be {
            for &c in a {
                x = (x << 8) | u64::from(c);
            }
        } else {
            for &c in a.iter().rev() {
                x = (x << 8) | u64::from(c);
            }
        }
        x
    };
    match s {
        Scalar::F32 | Scalar::F64 => u64::MAX,
        _ => v(&b[..s.size()]),
    }
}

fn parse_header(bytes: &[u8]) -> Result<(PlyFormat, Vec<Element>, usize), DecodeError> {
    if !bytes.starts_with(b"ply") {
        return Err(DecodeError::new(
            0,
            "not a PLY file: expected the magic line `ply`",
        ));
    }
    let mut pos = 0usize;
    let mut format = None;
    let mut elements: Vec<Element> = Vec::new();
    loop {
        if pos >= bytes.len() || pos > MAX_HEADER_BYTES {
            return Err(DecodeError::new(
                pos as u64,
                "PLY header ends without `end_header`",
            ));
        }
        let end = bytes[pos..]
            .iter()
            .position(|&b| b == b'\n')
            .map_or(bytes.len(), |e| pos + e);
        let at = pos as u64;
        let line = std::str::from_utf8(&bytes[pos..end])
            .map_err(|_| DecodeError::new(at, "PLY header line is not UTF-8"))?
            .trim();
        pos = end + 1;
        let t: Vec<&str> = line.split_whitespace().collect();
        match t.as_slice() {
            ["ply"] | [] => {}
            ["comment", ..] | ["obj_info", ..] => {}
            ["format", f, _v] => {
                format = Some(match *f {
                    "ascii" => PlyFormat::Ascii,
                    "binary_little_endian" => PlyFormat::BinaryLittleEndian,
                    "binary_big_endian" => PlyFormat::BinaryBigEndian,
                    other => {
                        return Err(DecodeError::new(
                            at,
                            format!(
                                "PLY format `{other}`: expected ascii, binary_little_endian or binary_big_endian"
                            ),
                        ));
                    }
                })
            }
            ["element", name, count] => elements.push(Element {
                name: name.to_string(),
                count: count.parse().map_err(|_| {
                    DecodeError::new(at, format!("element count `{count}` is not an integer"))
                })?,
                props: Vec::new(),
            }),
            ["property", "list", c, i, name] => {
                let (Some(c), Some(i)) = (ply_scalar(c), ply_scalar(i)) else {
                    return Err(DecodeError::new(
                        at,
                        format!("list property `{name}` has an unknown type"),
                    ));
                };
                elements
                    .last_mut()
                    .ok_or_else(|| DecodeError::new(at, "property before any element"))?
                    .props
                    .push(Prop::List(name.to_string(), c, i));
            }
            ["property", ty, name] => {
                let s = ply_scalar(ty).ok_or_else(|| {
                    DecodeError::new(
                        at,
                        format!("property `{name}` type `{ty}` is not a PLY type"),
                    )
                })?;
                elements
                    .last_mut()
                    .ok_or_else(|| DecodeError::new(at, "property before any element"))?
                    .props
                    .push(Prop::Scalar(name.to_string(), s));
            }
            ["end_header"] => {
                let f = format
                    .ok_or_else(|| DecodeError::new(at, "PLY header has no `format` line"))?;
                return Ok((f, elements, pos.min(bytes.len())));
            }
            _ => {
                return Err(DecodeError::new(
                    at,
                    format!("unexpected PLY header line `{line}`"),
                ));
            }
        }
    }
}

/// Encodes a cloud as binary little-endian PLY: `x y z` as `float` when exact (else
/// `double`), then `intensity float`, `reflectivity float`, `ring ushort` as present. Per-point
/// time is written as `t double` seconds (PLY has no 64-bit integer).
pub fn encode_ply(cloud: &PointCloud) -> Result<Vec<u8>, String> {
    cloud.check()?;
    let f32_xyz = all_f32_exact(&cloud.x) && all_f32_exact(&cloud.y) && all_f32_exact(&cloud.z);
    let ty = if f32_xyz { "float" } else { "double" };
    let mut h = format!(
        "ply\nformat binary_little_endian 1.0\ncomment written by rigcal\nelement vertex {}\nproperty {ty} x\nproperty {ty} y\nproperty {ty} z\n",
        cloud.len()
    );
    if cloud.intensity.is_some() {
        h.push_str("property float intensity\n");
    }
    if cloud.reflectivity.is_some() {
        h.push_str("property float reflectivity\n");
    }
    if cloud.ring.is_some() {
        h.push_str("property ushort ring\n");
    }
    if cloud.t_ns.is_some() {
        h.push_str("property double t\n");
    }
    h.push_str("end_header\n");
    let mut out = h.into_bytes();
    for i in 0..cloud.len() {
        for v in [cloud.x[i], cloud.y[i], cloud.z[i]] {
            if f32_xyz {
                out.extend_from_slice(&(v as f32).to_le_bytes());
            } else {
                out.extend_from_slice(&v.to_le_bytes());
            }
        }
        if let Some(v) = &cloud.intensity {
            out.extend_from_slice(&v[i].to_le_bytes());
        }
        if let Some(v) = &cloud.reflectivity {
            out.extend_from_slice(&v[i].to_le_bytes());
        }
        if let Some(v) = &cloud.ring {
            out.extend_from_slice(&v[i].to_le_bytes());
        }
        if let Some(v) = &cloud.t_ns {
            out.extend_from_slice(&(v[i] as f64 * 1e-9).to_le_bytes());
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ascii_and_big_endian_with_a_face_element_first() {
        let text = b"ply\nformat ascii 1.0\nelement face 1\nproperty list uchar int vertex_indices\nelement vertex 2\nproperty float x\nproperty float y\nproperty float z\nproperty uchar intensity\nend_header\n3 0 1 1\n1 2 3 200\n-1 -2 -3 7\n";
        let c = parse_ply(text).expect("valid ascii");
        assert_eq!(c.x, vec![1.0, -1.0]);
        assert_eq!(c.intensity, Some(vec![200.0, 7.0]));

        let mut b = b"ply\nformat binary_big_endian 1.0\nelement face 1\nproperty list uchar int vertex_indices\nelement vertex 1\nproperty double x\nproperty double y\nproperty double z\nend_header\n".to_vec();
        b.push(2);
        b.extend_from_slice(&5i32.to_be_bytes());
        b.extend_from_slice(&6i32.to_be_bytes());
        for v in [0.1f64, 0.2, 0.3] {
            b.extend_from_slice(&v.to_be_bytes());
        }
        let c = parse_ply(&b).expect("valid binary");
        assert_eq!((c.x[0], c.y[0], c.z[0]), (0.1, 0.2, 0.3));
        let e = parse_ply(&b[..b.len() - 1]).expect_err("truncated");
        assert!(e.what.contains("need"), "{e}");
    }
}
