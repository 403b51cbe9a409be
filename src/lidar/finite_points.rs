//! The finite points of a cloud as `Vector3`s, with the map back to cloud indices.
//!
//! Lidars mark missing returns with NaN coordinates; every extractor works on the finite points
//! only and reports indices into this list. [`FinitePoints::cloud_index`] maps them back.

use nalgebra::Vector3;

use crate::sources::pointcloud::PointCloud;

/// The finite points of a [`PointCloud`], in cloud order.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FinitePoints {
    /// Coordinates, metres, in the sensor frame.
    pub points: Vec<Vector3<f64>>,
    /// `cloud_index[i]` is the index in the cloud of `points[i]`.
    pub cloud_index: Vec<u32>,
}

/// Collects the points whose x, y and z are all finite. Clouds of more than `u32::MAX` points
/// are truncated to the first `u32::MAX` (no lidar scan comes near).
pub fn finite_points(cloud: &PointCloud) -> FinitePoints {
    let n = cloud.x.len().min(cloud.y.len()).min(cloud.z.len());
    let n = n.min(u32::MAX as usize);
    let mut out = FinitePoints {
        points: Vec::with_capacity(n),
        cloud_index: Vec::with_capacity(n),
    };
    for i in 0..n {
        let p = Vector3::new(cloud.x[i], cloud.y[i], cloud.z[i]);
        if p.iter().all(|v| v.is_finite()) {
            out.points.push(p);
            out.cloud_index.push(i as u32);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nan_points_are_dropped_and_indices_kept() {
        let mut cloud = PointCloud::with_capacity(3);
        cloud.x = vec![1.0, f64::NAN, 3.0];
        cloud.y = vec![0.0, 0.0, f64::INFINITY];
        cloud.z = vec![0.0, 0.0, 0.0];
        cloud.width = 3;
        let f = finite_points(&cloud);
        assert_eq!(f.points, vec![Vector3::new(1.0, 0.0, 0.0)]);
        assert_eq!(f.cloud_index, vec![0]);
    }
}
