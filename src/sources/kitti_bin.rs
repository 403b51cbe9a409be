//! KITTI Velodyne scans (`.bin`): a headerless array of little-endian `f32` quadruples
//! `x y z reflectance`, 16 bytes per point. The reflectance (0‥1 in KITTI) goes to
//! [`PointCloud::intensity`], as KITTI's own tools treat it.

use std::path::Path;

use super::error::{DecodeError, SourceError};
use super::pointcloud::PointCloud;

/// Bytes per KITTI point.
pub const KITTI_POINT_BYTES: usize = 16;

/// Reads a KITTI `.bin` scan.
pub fn read_kitti_bin(path: impl AsRef<Path>) -> Result<PointCloud, SourceError> {
    let path = path.as_ref();
    let bytes = std::fs::read(path).map_err(|e| SourceError::io(path, e))?;
    parse_kitti_bin(&bytes).map_err(|e| SourceError::corrupt(path, 0, e))
}

/// Parses a KITTI scan held in memory; the length must be a multiple of 16.
pub fn parse_kitti_bin(bytes: &[u8]) -> Result<PointCloud, DecodeError> {
    if !bytes.len().is_multiple_of(KITTI_POINT_BYTES) {
        return Err(DecodeError::new(
            (bytes.len() - bytes.len() % KITTI_POINT_BYTES) as u64,
            format!(
                "KITTI scan of {} bytes is not a whole number of 16-byte points (x y z reflectance as f32)",
                bytes.len()
            ),
        ));
    }
    let n = bytes.len() / KITTI_POINT_BYTES;
    let n32 = u32::try_from(n).map_err(|_| DecodeError::new(0, "more than 2^32-1 points"))?;
    let mut c = PointCloud::with_capacity(n);
    let mut inten = Vec::with_capacity(n);
    let f = |b: &[u8]| f32::from_le_bytes([b[0], b[1], b[2], b[3]]);
    for p in bytes.chunks_exact(KITTI_POINT_BYTES) {
        c.x.push(f64::from(f(&p[0..4])));
        c.y.push(f64::from(f(&p[4..8])));
        c.z.push(f64::from(f(&p[8..12])));
        inten.push(f(&p[12..16]));
    }
    c.intensity = Some(inten);
    c.width = n32;
    c.source_fields = ["x", "y", "z", "reflectance"].map(String::from).to_vec();
    Ok(c)
}

/// Encodes x, y, z and intensity (0 when absent) as a KITTI scan. Coordinates are rounded to
/// `f32`, the format's only type.
pub fn encode_kitti_bin(cloud: &PointCloud) -> Result<Vec<u8>, String> {
    cloud.check()?;
    let mut out = Vec::with_capacity(cloud.len() * KITTI_POINT_BYTES);
    for i in 0..cloud.len() {
        for v in [cloud.x[i], cloud.y[i], cloud.z[i]] {
            out.extend_from_slice(&(v as f32).to_le_bytes());
        }
        let r = cloud.intensity.as_ref().map_or(0.0, |v| v[i]);
        out.extend_from_slice(&r.to_le_bytes());
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trip_and_rejects_ragged_length() {
        let mut c = PointCloud::with_capacity(2);
        c.x = vec![1.0, 2.0];
        c.y = vec![-1.0, 0.5];
        c.z = vec![0.25, 8.0];
        c.intensity = Some(vec![0.1, 0.9]);
        c.width = 2;
        let b = encode_kitti_bin(&c).expect("consistent");
        let back = parse_kitti_bin(&b).expect("own output");
        assert_eq!((back.x, back.intensity), (c.x, c.intensity));
        let e = parse_kitti_bin(&b[..20]).expect_err("ragged");
        assert_eq!(e.offset, 16);
    }
}
