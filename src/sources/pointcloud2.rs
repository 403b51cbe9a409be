//! `sensor_msgs/msg/PointCloud2` decoding and encoding (CDR).
//!
//! Any field layout is read: fields at any offset, `point_step` with padding, `row_step` with
//! row padding, either `is_bigendian`, every datatype of `sensor_msgs/msg/PointField`
//! (INT8 … FLOAT64). Fields of unknown datatypes are skipped. Which field names map to
//! intensity, reflectivity, ring and per-point time, and how time is normalised to ns, is in
//! [`super::pointcloud`] (`t`, `time`, `timestamp`, `time_stamp`, `offset_time`,
//! `time_offset`, `ts`).
//!
//! The encoder writes `x y z` as FLOAT32 when exact (else FLOAT64), `intensity` and
//! `reflectivity` FLOAT32, `ring` UINT16, and time as `t` UINT32 nanoseconds when every
//! value fits in `0..=u32::MAX` (the Ouster convention: offsets from the stamp), else as
//! `timestamp` FLOAT64 seconds (exact to ~0.24 µs for absolute epoch times — PointField has
//! no 64-bit integer type).

use super::cdr::{CdrReader, CdrWriter, RosHeader};
use super::error::DecodeError;
use super::pointcloud::{
    FieldLayout, PointCloud, RowLayout, Scalar, all_f32_exact, decode_interleaved,
};

/// The ROS 2 message type name.
pub const POINTCLOUD2_TYPE: &str = "sensor_msgs/msg/PointCloud2";

/// `sensor_msgs/msg/PointField` datatype codes.
pub fn scalar_from_datatype(d: u8) -> Option<Scalar> {
    Some(match d {
        1 => Scalar::I8,
        2 => Scalar::U8,
        3 => Scalar::I16,
        4 => Scalar::U16,
        5 => Scalar::I32,
        6 => Scalar::U32,
        7 => Scalar::F32,
        8 => Scalar::F64,
        _ => return None,
    })
}

fn datatype_of(s: Scalar) -> u8 {
    match s {
        Scalar::I8 => 1,
        Scalar::U8 => 2,
        Scalar::I16 => 3,
        Scalar::U16 => 4,
        Scalar::I32 => 5,
        Scalar::U32 => 6,
        Scalar::F32 => 7,
        Scalar::F64 | Scalar::I64 | Scalar::U64 => 8,
    }
}

/// One `sensor_msgs/msg/PointField` as found in a message.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PointField {
    /// Field name.
    pub name: String,
    /// Byte offset inside a point.
    pub offset: u32,
    /// Datatype code (1 INT8 … 8 FLOAT64).
    pub datatype: u8,
    /// Element count.
    pub count: u32,
}

/// The layout part of a PointCloud2 message (everything but the data), for `rigcal inspect`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct PointCloud2Layout {
    /// Header.
    pub header: RosHeader,
    /// Rows.
    pub height: u32,
    /// Points per row.
    pub width: u32,
    /// Fields in message order.
    pub fields: Vec<PointField>,
    /// Byte order of the data.
    pub is_bigendian: bool,
    /// Bytes per point.
    pub point_step: u32,
    /// Bytes per row.
    pub row_step: u32,
}

/// Decodes the layout and returns the data slice.
pub fn decode_pointcloud2_layout(
    msg: &[u8],
) -> Result<(PointCloud2Layout, &[u8], bool), DecodeError> {
    let mut r = CdrReader::new(msg)?;
    let header = RosHeader::read(&mut r)?;
    let height = r.read_u32()?;
    let width = r.read_u32()?;
    // A PointField is at least 4 (name len) + 1 (NUL) + 4 + 1 + 4 bytes.
    let nf = r.read_seq_len(13)?;
    let mut fields = Vec::with_capacity(nf);
    for _ in 0..nf {
        let name = r.read_string()?.to_string();
        let offset = r.read_u32()?;
        let datatype = r.read_u8()?;
        let count = r.read_u32()?;
        fields.push(PointField {
            name,
            offset,
            datatype,
            count,
        });
    }
    let is_bigendian = r.read_bool()?;
    let point_step = r.read_u32()?;
    let row_step = r.read_u32()?;
    let data = r.read_bytes()?;
    let is_dense = r.read_bool().unwrap_or(false);
    Ok((
        PointCloud2Layout {
            header,
            height,
            width,
            fields,
            is_bigendian,
            point_step,
            row_step,
        },
        data,
        is_dense,
    ))
}

/// Decodes a CDR-serialised `sensor_msgs/msg/PointCloud2` into a [`PointCloud`]. Error
/// offsets are relative to the start of `msg`.
pub fn decode_pointcloud2(msg: &[u8]) -> Result<PointCloud, DecodeError> {
    let (l, data, _) = decode_pointcloud2_layout(msg)?;
    let data_off = (data.as_ptr() as usize - msg.as_ptr() as usize) as u64;
    let fields: Vec<FieldLayout> = l
        .fields
        .iter()
        .filter_map(|f| {
            scalar_from_datatype(f.datatype).map(|scalar| FieldLayout {
                name: f.name.clone(),
                offset: f.offset as usize,
                scalar,
                count: f.count as usize,
            })
        })
        .collect();
    let layout = RowLayout {
        width: l.width,
        height: l.height,
        point_step: l.point_step as usize,
        row_step: l.row_step as usize,
        big_endian: l.is_bigendian,
    };
    let mut cloud = decode_interleaved(data, layout, &fields)
        .map_err(|e| DecodeError::new(data_off + e.offset, e.what))?;
    cloud.source_fields = l.fields.iter().map(|f| f.name.clone()).collect();
    cloud.stamp_ns = Some(l.header.stamp_ns);
    cloud.frame_id = l.header.frame_id;
    Ok(cloud)
}

/// Encodes a cloud as a CDR `sensor_msgs/msg/PointCloud2` (little-endian CDR and data).
/// The header stamp is `cloud.stamp_ns` (0 when absent) and the frame `cloud.frame_id`.
pub fn encode_pointcloud2(cloud: &PointCloud) -> Result<Vec<u8>, String> {
    let header = RosHeader {
        stamp_ns: cloud.stamp_ns.unwrap_or(0),
        frame_id: cloud.frame_id.clone(),
    };
    encode_pointcloud2_with_header(cloud, &header)
}

/// As [`encode_pointcloud2`] with an explicit header (the cloud's stamp and frame are ignored).
pub fn encode_pointcloud2_with_header(
    cloud: &PointCloud,
    header: &RosHeader,
) -> Result<Vec<u8>, String> {
    cloud.check()?;
    let n = cloud.len();
    let xyz = if all_f32_exact(&cloud.x) && all_f32_exact(&cloud.y) && all_f32_exact(&cloud.z) {
        Scalar::F32
    } else {
        Scalar::F64
    };
    let mut fields: Vec<(String, Scalar)> =
        vec![("x".into(), xyz), ("y".into(), xyz), ("z".into(), xyz)];
    if cloud.intensity.is_some() {
        fields.push(("intensity".into(), Scalar::F32));
    }
    if cloud.reflectivity.is_some() {
        fields.push(("reflectivity".into(), Scalar::F32));
    }
    if cloud.ring.is_some() {
        fields.push(("ring".into(), Scalar::U16));
    }
    let t_u32 = cloud
        .t_ns
        .as_ref()
        .map(|t| t.iter().all(|&v| (0..=i64::from(u32::MAX)).contains(&v)));
    match t_u32 {
        Some(true) => fields.push(("t".into(), Scalar::U32)),
        Some(false) => fields.push(("timestamp".into(), Scalar::F64)),
        None => {}
    }
    let mut offs = Vec::with_capacity(fields.len());
    let mut step = 0usize;
    for (_, s) in &fields {
        offs.push(step);
        step += s.size();
    }
    let mut data = Vec::with_capacity(n * step);
    for i in 0..n {
        for v in [cloud.x[i], cloud.y[i], cloud.z[i]] {
            if xyz == Scalar::F32 {
                data.extend_from_slice(&(v as f32).to_le_bytes());
            } else {
                data.extend_from_slice(&v.to_le_bytes());
            }
        }
        if let Some(v) = &cloud.intensity {
            data.extend_from_slice(&v[i].to_le_bytes());
        }
        if let Some(v) = &cloud.reflectivity {
            data.extend_from_slice(&v[i].to_le_bytes());
        }
        if let Some(v) = &cloud.ring {
            data.extend_from_slice(&v[i].to_le_bytes());
        }
        if let Some(v) = &cloud.t_ns {
            if t_u32 == Some(true) {
                data.extend_from_slice(&(v[i] as u32).to_le_bytes());
            } else {
                data.extend_from_slice(&(v[i] as f64 * 1e-9).to_le_bytes());
            }
        }
    }
    let mut w = CdrWriter::new(false);
    header.write(&mut w);
    w.write_u32(cloud.height);
    w.write_u32(cloud.width);
    w.write_seq_len(fields.len());
    for ((name, s), off) in fields.iter().zip(&offs) {
        w.write_string(name);
        w.write_u32(*off as u32);
        w.write_u8(datatype_of(*s));
        w.write_u32(1);
    }
    w.write_bool(false);
    w.write_u32(step as u32);
    w.write_u32((step * cloud.width as usize) as u32);
    w.write_bytes(&data);
    w.write_bool(cloud.finite_count() == n);
    Ok(w.into_bytes())
}

/// The `ros2msg` schema text of `sensor_msgs/msg/PointCloud2` with its dependencies, as MCAP
/// files written by ROS 2 carry it.
pub const POINTCLOUD2_MSG_DEFINITION: &str = "\
std_msgs/Header header
uint32 height
uint32 width
PointField[] fields
bool    is_bigendian
uint32  point_step
uint32  row_step
uint8[] data
bool is_dense
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
================================================================================
MSG: sensor_msgs/PointField
uint8 INT8    = 1
uint8 UINT8   = 2
uint8 INT16   = 3
uint8 UINT16  = 4
uint8 INT32   = 5
uint8 UINT32  = 6
uint8 FLOAT32 = 7
uint8 FLOAT64 = 8
string name
uint32 offset
uint8  datatype
uint32 count
";

#[cfg(test)]
mod tests {
    use super::*;

    /// A hand-built big-endian CDR message with an Ouster-like padded layout.
    #[test]
    fn decodes_big_endian_padded_ouster_layout() {
        let mut w = CdrWriter::new(true);
        RosHeader {
            stamp_ns: 5_000_000_123,
            frame_id: "os_lidar".into(),
        }
        .write(&mut w);
        w.write_u32(2); // height
        w.write_u32(1); // width
        let fields = [
            ("x", 0u32, 7u8),
            ("y", 4, 7),
            ("z", 8, 7),
            ("t", 16, 6),
            ("reflectivity", 20, 4),
            ("ring", 22, 4),
        ];
        w.write_seq_len(fields.len());
        for (n, o, d) in fields {
            w.write_string(n);
            w.write_u32(o);
            w.write_u8(d);
            w.write_u32(1);
        }
        w.write_bool(true);
        w.write_u32(32); // point_step with padding
        w.write_u32(40); // row_step with padding
        let mut data = Vec::new();
        for r in 0..2u32 {
            let mut p = vec![0u8; 40];
            p[0..4].copy_from_slice(&(1.0f32 + r as f32).to_be_bytes());
            p[4..8].copy_from_slice(&2.0f32.to_be_bytes());
            p[8..12].copy_from_slice(&3.0f32.to_be_bytes());
            p[16..20].copy_from_slice(&(1000u32 * (r + 1)).to_be_bytes());
            p[20..22].copy_from_slice(&(r as u16 + 40).to_be_bytes());
            p[22..24].copy_from_slice(&(r as u16 + 7).to_be_bytes());
            data.extend_from_slice(&p);
        }
        w.write_bytes(&data);
        w.write_bool(true);
        let c = decode_pointcloud2(&w.into_bytes()).expect("valid");
        assert_eq!(c.x, vec![1.0, 2.0]);
        assert_eq!(c.t_ns, Some(vec![1000, 2000]));
        assert_eq!(c.reflectivity, Some(vec![40.0, 41.0]));
        assert_eq!(c.ring, Some(vec![7, 8]));
        assert_eq!(c.stamp_ns, Some(5_000_000_123));
        assert_eq!(c.frame_id, "os_lidar");
        assert_eq!((c.width, c.height), (1, 2));
    }

    #[test]
    fn encode_decode_round_trip() {
        let mut c = PointCloud::with_capacity(3);
        c.x = vec![0.5, -1.25, 3.0];
        c.y = vec![0.1, 0.2, 0.3];
        c.z = vec![f64::NAN, 1.0, 2.0];
        c.width = 3;
        c.intensity = Some(vec![1.0, 2.0, 3.0]);
        c.t_ns = Some(vec![0, 50_000, 99_999]);
        c.stamp_ns = Some(1_700_000_000_000_000_000);
        c.frame_id = "lidar".into();
        let back = decode_pointcloud2(&encode_pointcloud2(&c).expect("ok")).expect("own output");
        assert_eq!(back.x, c.x);
        assert_eq!(back.y, c.y);
        assert!(back.z[0].is_nan() && back.z[1..] == c.z[1..]);
        assert_eq!(back.t_ns, c.t_ns);
        assert_eq!(back.intensity, c.intensity);
        assert_eq!(back.stamp_ns, c.stamp_ns);
    }
}
