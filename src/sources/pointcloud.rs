//! The one point-cloud type every lidar reader produces (PCD, PLY, KITTI `.bin`, ROS 2
//! `sensor_msgs/msg/PointCloud2`), and the shared machinery that turns a row-major buffer of
//! typed fields into it.
//!
//! The cloud is struct-of-arrays: `x`, `y`, `z` as `f64` (every `f32` source value is exactly
//! representable, so nothing is lost), plus named optional per-point fields. Fields rigcal does
//! not use (normals, colours, ambient, padding) are skipped; their names stay listed in
//! [`PointCloud::source_fields`] so `rigcal inspect` can show the full layout.
//!
//! # Per-point time
//! The first field whose name is one of [`TIME_FIELD_NAMES`] (`t`, `time`, `timestamp`,
//! `time_stamp`, `offset_time`, `time_offset`, `ts`) becomes [`PointCloud::t_ns`], normalised to
//! nanoseconds by its datatype, the convention of the drivers that write these names:
//! - integer fields are nanoseconds already (Ouster `t` u32, Livox `offset_time` u32);
//! - floating fields are seconds (Velodyne `time` f32 relative to the sweep, Hesai and Robosense
//!   `timestamp` f64 absolute), multiplied by 1e9 and rounded to the nearest ns — unless their
//!   magnitude exceeds 1e11, which as seconds would be 3000 years away, so such values are
//!   taken as nanoseconds stored in a float (livox_ros_driver2 `timestamp`).
//!
//! Whether times are relative to the message stamp or absolute is the sensor driver's
//! convention; rigcal keeps the values as given and records the source name in
//! [`PointCloud::time_field`].

use super::error::DecodeError;

/// Field names recognised as per-point time, in order of preference.
pub const TIME_FIELD_NAMES: [&str; 7] = [
    "t",
    "time",
    "timestamp",
    "time_stamp",
    "offset_time",
    "time_offset",
    "ts",
];

/// A point cloud: struct-of-arrays coordinates in metres and optional named fields.
///
/// Invariant: every present field has `len()` entries.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PointCloud {
    /// x coordinates, metres, in the sensor frame.
    pub x: Vec<f64>,
    /// y coordinates, metres.
    pub y: Vec<f64>,
    /// z coordinates, metres.
    pub z: Vec<f64>,
    /// Return strength as the sensor calls it `intensity` (also KITTI's reflectance).
    pub intensity: Option<Vec<f32>>,
    /// Calibrated reflectivity (Ouster `reflectivity`), kept apart from `intensity`.
    pub reflectivity: Option<Vec<f32>>,
    /// Laser ring (beam) index.
    pub ring: Option<Vec<u16>>,
    /// Per-point time in nanoseconds (see the module docs for the normalisation).
    pub t_ns: Option<Vec<i64>>,
    /// Name of the source field `t_ns` came from (`t`, `time`, …).
    pub time_field: Option<String>,
    /// Organised clouds: points per row (`width`) and rows (`height`); unorganised clouds have
    /// `height == 1` and `width == len()`.
    pub width: u32,
    /// Rows of an organised cloud, 1 otherwise.
    pub height: u32,
    /// Message time stamp in ns, when the cloud came from a ROS message.
    pub stamp_ns: Option<i64>,
    /// Coordinate frame, when the cloud came from a ROS message.
    pub frame_id: String,
    /// Every field of the source layout, in source order, including the skipped ones.
    pub source_fields: Vec<String>,
}

impl PointCloud {
    /// An empty unorganised cloud with room for `n` points in x, y, z.
    pub fn with_capacity(n: usize) -> Self {
        PointCloud {
            x: Vec::with_capacity(n),
            y: Vec::with_capacity(n),
            z: Vec::with_capacity(n),
            height: 1,
            ..Default::default()
        }
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.x.len()
    }

    /// Whether the cloud has no points.
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Number of points whose x, y and z are all finite (lidars mark missing returns with NaN).
    pub fn finite_count(&self) -> usize {
        (0..self.len())
            .filter(|&i| self.x[i].is_finite() && self.y[i].is_finite() && self.z[i].is_finite())
            .count()
    }

    /// Names of the fields present besides x, y, z, in a fixed order.
    pub fn field_names(&self) -> Vec<&'static str> {
        let mut v = vec!["x", "y", "z"];
        if self.intensity.is_some() {
            v.push("intensity");
        }
        if self.reflectivity.is_some() {
            v.push("reflectivity");
        }
        if self.ring.is_some() {
            v.push("ring");
        }
        if self.t_ns.is_some() {
            v.push("t_ns");
        }
        v
    }

    /// Checks the struct-of-arrays invariant (every field has `len()` entries, and
    /// `width · height == len()`).
    pub fn check(&self) -> Result<(), String> {
        let n = self.len();
        let lens = [
            ("y", Some(self.y.len())),
            ("z", Some(self.z.len())),
            ("intensity", self.intensity.as_ref().map(Vec::len)),
            ("reflectivity", self.reflectivity.as_ref().map(Vec::len)),
            ("ring", self.ring.as_ref().map(Vec::len)),
            ("t_ns", self.t_ns.as_ref().map(Vec::len)),
        ];
        for (name, len) in lens {
            if let Some(len) = len
                && len != n
            {
                return Err(format!("field {name} has {len} values for {n} points"));
            }
        }
        if u64::from(self.width) * u64::from(self.height) != n as u64 {
            return Err(format!(
                "width {} x height {} does not match {n} points",
                self.width, self.height
            ));
        }
        Ok(())
    }
}

/// A scalar datatype of a point field (PCD `TYPE`/`SIZE`, PLY property types, PointCloud2
/// `datatype`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scalar {
    /// Signed 8-bit integer.
    I8,
    /// Unsigned 8-bit integer.
    U8,
    /// Signed 16-bit integer.
    I16,
    /// Unsigned 16-bit integer.
    U16,
    /// Signed 32-bit integer.
    I32,
    /// Unsigned 32-bit integer.
    U32,
    /// Signed 64-bit integer.
    I64,
    /// Unsigned 64-bit integer.
    U64,
    /// IEEE 754 single.
    F32,
    /// IEEE 754 double.
    F64,
}

impl Scalar {
    /// Size in bytes.
    pub fn size(self) -> usize {
        match self {
            Scalar::I8 | Scalar::U8 => 1,
            Scalar::I16 | Scalar::U16 => 2,
            Scalar::I32 | Scalar::U32 | Scalar::F32 => 4,
            Scalar::I64 | Scalar::U64 | Scalar::F64 => 8,
        }
    }

    /// Whether the type is floating point.
    pub fn is_float(self) -> bool {
        matches!(self, Scalar::F32 | Scalar::F64)
    }

    /// The PCD `TYPE` letter and `SIZE`, e.g. `F 4`, when the pair is valid.
    pub fn from_pcd(kind: char, size: usize) -> Option<Scalar> {
        Some(match (kind, size) {
            ('I', 1) => Scalar::I8,
            ('U', 1) => Scalar::U8,
            ('I', 2) => Scalar::I16,
            ('U', 2) => Scalar::U16,
            ('I', 4) => Scalar::I32,
            ('U', 4) => Scalar::U32,
            ('I', 8) => Scalar::I64,
            ('U', 8) => Scalar::U64,
            ('F', 4) => Scalar::F32,
            ('F', 8) => Scalar::F64,
            _ => return None,
        })
    }

    /// Reads one value as `f64` from the first `size()` bytes of `b` (caller checks length).
    #[inline]
    fn read_f64(self, b: &[u8], big_endian: bool) -> f64 {
        macro_rules! rd {
            ($t:ty, $n:expr) => {{
                let mut a = [0u8; $n];
                a.copy_from_slice(&b[..$n]);
                (if big_endian {
                    <$t>::from_be_bytes(a)
                } else {
                    <$t>::from_le_bytes(a)
                }) as f64
            }};
        }
        match self {
            Scalar::I8 => b[0] as i8 as f64,
            Scalar::U8 => b[0] as f64,
            Scalar::I16 => rd!(i16, 2),
            Scalar::U16 => rd!(u16, 2),
            Scalar::I32 => rd!(i32, 4),
            Scalar::U32 => rd!(u32, 4),
            Scalar::I64 => rd!(i64, 8),
            Scalar::U64 => rd!(u64, 8),
            Scalar::F32 => rd!(f32, 4),
            Scalar::F64 => rd!(f64, 8),
        }
    }

    /// Reads one integer value exactly (u64 values above `i64::MAX` saturate); floats are
    /// truncated toward zero. Used for ring and integer time fields.
    #[inline]
    fn read_i64(self, b: &[u8], big_endian: bool) -> i64 {
        macro_rules! rd {
            ($t:ty, $n:expr) => {{
                let mut a = [0u8; $n];
                a.copy_from_slice(&b[..$n]);
                if big_endian {
                    <$t>::from_be_bytes(a)
                } else {
                    <$t>::from_le_bytes(a)
                }
            }};
        }
        match self {
            Scalar::I8 => i64::from(b[0] as i8),
            Scalar::U8 => i64::from(b[0]),
            Scalar::I16 => i64::from(rd!(i16, 2)),
            Scalar::U16 => i64::from(rd!(u16, 2)),
            Scalar::I32 => i64::from(rd!(i32, 4)),
            Scalar::U32 => i64::from(rd!(u32, 4)),
            Scalar::I64 => rd!(i64, 8),
            Scalar::U64 => i64::try_from(rd!(u64, 8)).unwrap_or(i64::MAX),
            Scalar::F32 | Scalar::F64 => self.read_f64(b, big_endian) as i64,
        }
    }
}

/// One field of an interleaved (row-major) point layout.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FieldLayout {
    /// Field name as the source spells it.
    pub name: String,
    /// Byte offset of the field's first element inside a point.
    pub offset: usize,
    /// Element datatype.
    pub scalar: Scalar,
    /// Number of elements (PCD `COUNT`, PointCloud2 `count`); only the first is read.
    pub count: usize,
}

/// Seconds-or-nanoseconds threshold for floating time fields (see the module docs).
const FLOAT_TIME_NS_THRESHOLD: f64 = 1e11;

/// Converts one time value of a field of type `scalar` to nanoseconds.
#[inline]
fn time_to_ns(scalar: Scalar, b: &[u8], big_endian: bool) -> i64 {
    if scalar.is_float() {
        let v = scalar.read_f64(b, big_endian);
        if !v.is_finite() {
            return 0;
        }
        if v.abs() > FLOAT_TIME_NS_THRESHOLD {
            v.round() as i64
        } else {
            (v * 1e9).round() as i64
        }
    } else {
        scalar.read_i64(b, big_endian)
    }
}

/// The geometry of an interleaved buffer: `height` rows of `width` points, `point_step` bytes
/// per point, `row_step` bytes per row (≥ `width · point_step`; the rest of a row is padding).
#[derive(Clone, Copy, Debug)]
pub struct RowLayout {
    /// Points per row.
    pub width: u32,
    /// Rows.
    pub height: u32,
    /// Bytes per point.
    pub point_step: usize,
    /// Bytes per row.
    pub row_step: usize,
    /// Whether multi-byte values are big-endian.
    pub big_endian: bool,
}

/// Decodes an interleaved buffer into a [`PointCloud`].
///
/// Checks that every field lies inside the point, that rows fit in `row_step`, and that
/// `data` holds `height · row_step` bytes, before any allocation (so the allocation is bounded
/// by the buffer the caller already holds). Errors name the byte offset in `data` (0 for layout
/// errors) and what was expected. Requires fields named `x`, `y` and `z`.
pub fn decode_interleaved(
    data: &[u8],
    layout: RowLayout,
    fields: &[FieldLayout],
) -> Result<PointCloud, DecodeError> {
    let RowLayout {
        width,
        height,
        point_step,
        row_step,
        big_endian,
    } = layout;
    for f in fields {
        let end = f
            .offset
            .checked_add(f.scalar.size())
            .ok_or_else(|| DecodeError::new(0, format!("field `{}` offset overflows", f.name)))?;
        if end > point_step {
            return Err(DecodeError::new(
                0,
                format!(
                    "field `{}` at offset {} size {} does not fit in point_step {point_step}",
                    f.name,
                    f.offset,
                    f.scalar.size()
                ),
            ));
        }
    }
    let row_bytes = (width as usize).checked_mul(point_step).ok_or_else(|| {
        DecodeError::new(
            0,
            format!("width {width} x point_step {point_step} overflows"),
        )
    })?;
    if row_bytes > row_step {
        return Err(DecodeError::new(
            0,
            format!("row_step {row_step} is smaller than width {width} x point_step {point_step}"),
        ));
    }
    let need = (height as usize).checked_mul(row_step).ok_or_else(|| {
        DecodeError::new(
            0,
            format!("height {height} x row_step {row_step} overflows"),
        )
    })?;
    // A zero point_step with points would claim points from no bytes.
    if point_step == 0 && width as u64 * height as u64 > 0 {
        return Err(DecodeError::new(
            0,
            "point_step is 0 but the cloud has points",
        ));
    }
    if data.len() < need {
        return Err(DecodeError::new(
            data.len() as u64,
            format!(
                "data ends after {} bytes; {height} rows of row_step {row_step} need {need}",
                data.len()
            ),
        ));
    }
    let find = |names: &[&str]| -> Option<&FieldLayout> {
        names
            .iter()
            .find_map(|n| fields.iter().find(|f| f.name == *n))
    };
    let missing = |n: &str| {
        DecodeError::new(
            0,
            format!(
                "no field `{n}`; fields present: {}",
                fields
                    .iter()
                    .map(|f| f.name.as_str())
                    .collect::<Vec<_>>()
                    .join(" ")
            ),
        )
    };
    let fx = find(&["x"]).ok_or_else(|| missing("x"))?;
    let fy = find(&["y"]).ok_or_else(|| missing("y"))?;
    let fz = find(&["z"]).ok_or_else(|| missing("z"))?;
    let fi = find(&["intensity", "i", "signal"]);
    let fr = find(&["reflectivity", "reflectance"]);
    let fring = find(&["ring", "channel", "laser_id", "line"]);
    let ft = find(&TIME_FIELD_NAMES);

    let n = width as usize * height as usize;
    let mut cloud = PointCloud::with_capacity(n);
    cloud.width = width;
    cloud.height = height;
    cloud.source_fields = fields.iter().map(|f| f.name.clone()).collect();
    let mut inten = fi.map(|_| Vec::with_capacity(n));
    let mut refl = fr.map(|_| Vec::with_capacity(n));
    let mut ring = fring.map(|_| Vec::with_capacity(n));
    let mut t = ft.map(|_| Vec::with_capacity(n));
    for r in 0..height as usize {
        let row = &data[r * row_step..r * row_step + row_bytes];
        for p in row.chunks_exact(point_step.max(1)).take(width as usize) {
            cloud
                .x
                .push(fx.scalar.read_f64(&p[fx.offset..], big_endian));
            cloud
                .y
                .push(fy.scalar.read_f64(&p[fy.offset..], big_endian));
            cloud
                .z
                .push(fz.scalar.read_f64(&p[fz.offset..], big_endian));
            if let (Some(f), Some(v)) = (fi, inten.as_mut()) {
                v.push(f.scalar.read_f64(&p[f.offset..], big_endian) as f32);
            }
            if let (Some(f), Some(v)) = (fr, refl.as_mut()) {
                v.push(f.scalar.read_f64(&p[f.offset..], big_endian) as f32);
            }
            if let (Some(f), Some(v)) = (fring, ring.as_mut()) {
                let r = f.scalar.read_i64(&p[f.offset..], big_endian);
                v.push(r.clamp(0, i64::from(u16::MAX)) as u16);
            }
            if let (Some(f), Some(v)) = (ft, t.as_mut()) {
                v.push(time_to_ns(f.scalar, &p[f.offset..], big_endian));
            }
        }
    }
    cloud.intensity = inten;
    cloud.reflectivity = refl;
    cloud.ring = ring;
    cloud.t_ns = t;
    cloud.time_field = ft.map(|f| f.name.clone());
    Ok(cloud)
}

/// Whether every value is exactly representable as `f32` (so a writer may store 4 bytes).
pub(crate) fn all_f32_exact(v: &[f64]) -> bool {
    v.iter().all(|&a| (a as f32) as f64 == a || a.is_nan())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn f(name: &str, offset: usize, scalar: Scalar) -> FieldLayout {
        FieldLayout {
            name: name.into(),
            offset,
            scalar,
            count: 1,
        }
    }

    #[test]
    fn decodes_padded_big_endian_rows() {
        // 2 rows x 1 point, point_step 16 (x y z f32 + u16 ring + 2 pad), row_step 20.
        let mut data = Vec::new();
        for r in 0..2u16 {
            for v in [1.5f32 + r as f32, -2.0, 3.25] {
                data.extend_from_slice(&v.to_be_bytes());
            }
            data.extend_from_slice(&(7 + r).to_be_bytes());
            data.extend_from_slice(&[0xAA; 2 + 4]);
        }
        let fields = [
            f("x", 0, Scalar::F32),
            f("y", 4, Scalar::F32),
            f("z", 8, Scalar::F32),
            f("ring", 12, Scalar::U16),
        ];
        let layout = RowLayout {
            width: 1,
            height: 2,
            point_step: 16,
            row_step: 20,
            big_endian: true,
        };
        let c = decode_interleaved(&data, layout, &fields).expect("valid layout");
        assert_eq!(c.x, vec![1.5, 2.5]);
        assert_eq!(c.z, vec![3.25, 3.25]);
        assert_eq!(c.ring, Some(vec![7, 8]));
        assert!(c.intensity.is_none());
        c.check().expect("consistent");
    }

    #[test]
    fn time_normalisation_by_type() {
        assert_eq!(time_to_ns(Scalar::U32, &5u32.to_le_bytes(), false), 5);
        assert_eq!(
            time_to_ns(Scalar::F32, &0.25f32.to_le_bytes(), false),
            250_000_000
        );
        let abs_s = 1_700_000_000.123_456_7f64;
        assert_eq!(
            time_to_ns(Scalar::F64, &abs_s.to_le_bytes(), false),
            (abs_s * 1e9).round() as i64
        );
        let ns = 1.7e18f64;
        assert_eq!(
            time_to_ns(Scalar::F64, &ns.to_le_bytes(), false),
            1_700_000_000_000_000_000
        );
    }

    #[test]
    fn rejects_short_data_and_field_outside_point() {
        let fields = [
            f("x", 0, Scalar::F32),
            f("y", 4, Scalar::F32),
            f("z", 8, Scalar::F64),
        ];
        let layout = RowLayout {
            width: 1_000_000_000,
            height: 1_000_000_000,
            point_step: 16,
            row_step: 16_000_000_000,
            big_endian: false,
        };
        let e = decode_interleaved(&[0; 64], layout, &fields).expect_err("too short");
        assert!(e.what.contains("data ends"), "{e}");
        let layout = RowLayout {
            width: 1,
            height: 1,
            point_step: 12,
            row_step: 12,
            big_endian: false,
        };
        let e = decode_interleaved(&[0; 64], layout, &fields).expect_err("z outside");
        assert!(e.what.contains("does not fit"), "{e}");
    }
}
