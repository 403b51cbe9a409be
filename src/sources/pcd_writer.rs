//! PCD writer (`DATA binary`, PCD v0.7), the format PCL and every lidar tool read.
//!
//! Layout: `x y z` as `F 4` when every coordinate is exactly an `f32` (so a cloud read from a
//! float source round-trips bit for bit) and `F 8` otherwise; then the optional fields that are
//! present: `intensity F 4`, `reflectivity F 4`, `ring U 2`, `t I 8` (per-point time in ns,
//! which the reader takes back as ns because it is an integer field).

use std::io::Write;
use std::path::Path;

use super::error::SourceError;
use super::pointcloud::{PointCloud, all_f32_exact};

/// Writes `cloud` as a binary PCD file at `path`.
pub fn write_pcd(path: impl AsRef<Path>, cloud: &PointCloud) -> Result<(), SourceError> {
    let path = path.as_ref();
    let bytes = encode_pcd(cloud).map_err(|what| SourceError::Corrupt {
        path: path.to_path_buf(),
        offset: 0,
        what,
    })?;
    let mut f = std::fs::File::create(path).map_err(|e| SourceError::io(path, e))?;
    f.write_all(&bytes).map_err(|e| SourceError::io(path, e))
}

/// Encodes `cloud` as the bytes of a binary PCD file. Fails when the cloud's fields have
/// inconsistent lengths.
pub fn encode_pcd(cloud: &PointCloud) -> Result<Vec<u8>, String> {
    cloud.check()?;
    let n = cloud.len();
    let f32_xyz = all_f32_exact(&cloud.x) && all_f32_exact(&cloud.y) && all_f32_exact(&cloud.z);
    let (xyz_size, xyz_bytes) = if f32_xyz { (4, 4) } else { (8, 8) };
    let mut names = vec!["x", "y", "z"];
    let mut sizes = vec![xyz_size; 3];
    let mut types = vec!["F"; 3];
    if cloud.intensity.is_some() {
        names.push("intensity");
        sizes.push(4);
        types.push("F");
    }
    if cloud.reflectivity.is_some() {
        names.push("reflectivity");
        sizes.push(4);
        types.push("F");
    }
    if cloud.ring.is_some() {
        names.push("ring");
        sizes.push(2);
        types.push("U");
    }
    if cloud.t_ns.is_some() {
        names.push("t");
        sizes.push(8);
        types.push("I");
    }
    let join = |v: &[String]| v.join(" ");
    let sizes_s: Vec<String> = sizes.iter().map(|s| s.to_string()).collect();
    let types_s: Vec<String> = types.iter().map(|s| s.to_string()).collect();
    let ones: Vec<String> = names.iter().map(|_| "1".to_string()).collect();
    let (width, height) = (cloud.width, cloud.height);
    let header = format!(
        "# .PCD v0.7 - Point Cloud Data file format (written by rigcal)\nVERSION 0.7\nFIELDS {}\nSIZE {}\nTYPE {}\nCOUNT {}\nWIDTH {width}\nHEIGHT {height}\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA binary\n",
        names.join(" "),
        join(&sizes_s),
        join(&types_s),
        join(&ones),
    );
    let step: usize = sizes.iter().sum();
    let mut out = Vec::with_capacity(header.len() + n * step);
    out.extend_from_slice(header.as_bytes());
    for i in 0..n {
        for v in [cloud.x[i], cloud.y[i], cloud.z[i]] {
            if xyz_bytes == 4 {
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
            out.extend_from_slice(&v[i].to_le_bytes());
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sources::pcd::parse_pcd;

    #[test]
    fn writes_f64_when_needed_and_reads_back() {
        let mut c = PointCloud::with_capacity(2);
        c.x = vec![0.1, 1.0];
        c.y = vec![2.0, 3.0];
        c.z = vec![4.0, 5.0];
        c.width = 2;
        c.t_ns = Some(vec![-5, 1_700_000_000_123_456_789]);
        c.ring = Some(vec![0, 63]);
        let bytes = encode_pcd(&c).expect("consistent");
        assert!(String::from_utf8_lossy(&bytes[..200]).contains("SIZE 8 8 8 2 8"));
        let (_, back) = parse_pcd(&bytes).expect("own output");
        assert_eq!(back.x, c.x);
        assert_eq!(back.t_ns, c.t_ns);
        assert_eq!(back.ring, c.ring);
        assert_eq!(back.time_field.as_deref(), Some("t"));
    }
}
