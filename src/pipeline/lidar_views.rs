//! The lidar side of the target: for every scan of a `planes`/`edges` capture, the target's
//! faces (lidar::target_faces on region-grown planes) and the instant the lidar swept them.
//!
//! A spinning lidar crosses a target 2–3 m away in a few milliseconds of its 100 ms
//! revolution, so each scan that sees the target gives one *view instant* — the median time of
//! the target's points — at which the cameras' lines are sampled too. Lidar and cameras then
//! observe the same target pose (see `pipeline::views`), and the rig's motion during the
//! sweep across the target averages out to first order.
//!
//! Scans are cropped to the cameras' field of view (through the extrinsic guesses, with a
//! margin) when guesses exist: plane segmentation costs ~1 s per 100 000 points, and only the
//! part the cameras see can pair with their target poses.

use nalgebra::Vector3;
use rayon::prelude::*;

use super::PipelineError;
use super::inputs::read_scan;
use crate::lidar::plane::Plane;
use crate::lidar::target_faces::{TargetFaceOptions, TargetShape, find_target_faces};
use crate::lidar::{NormalOptions, RegionGrowingOptions, segment_planes};

/// One face of the target in one scan.
#[derive(Clone, Debug)]
pub struct LidarFace {
    /// Target-frame axis of the face's normal (0 = x, 1 = y, 2 = z).
    pub normal_axis: usize,
    /// The face's plane, lidar frame (normal towards the lidar).
    pub plane: Plane,
    /// The face's points, lidar frame, metres.
    pub points: Vec<Vector3<f64>>,
}

/// The target as one scan saw it.
#[derive(Clone, Debug)]
pub struct LidarTargetView {
    /// Index of the scan in its folder.
    pub scan: usize,
    /// Median time of the target's points, ns.
    pub t_ns: i64,
    /// Spread (max − min) of the target points' times, ns.
    pub duration_ns: i64,
    /// The faces found.
    pub faces: Vec<LidarFace>,
}

/// A crop of the scan: keep points whose direction is within the cone of one of the cameras.
#[derive(Clone, Debug)]
pub struct ViewCone {
    /// Camera centre in the lidar frame.
    pub origin: Vector3<f64>,
    /// Optical axis (unit) in the lidar frame.
    pub axis: Vector3<f64>,
    /// Cosine of the cone's half angle.
    pub cos_half_angle: f64,
}

/// Options of [`lidar_target_views`].
#[derive(Clone, Debug)]
pub struct LidarViewOptions {
    /// Points nearer than this are dropped, metres.
    pub min_range_m: f64,
    /// Points farther than this are dropped, metres.
    pub max_range_m: f64,
    /// Crop cones (empty: no crop).
    pub cones: Vec<ViewCone>,
    /// Largest spread of the target points' times for a usable view, ns (rolling-shutter
    /// limit). Default 20 ms.
    pub max_duration_ns: i64,
}

/// Finds the target in every scan of `files` whose target points fall inside `[t0, t1)` (ns).
/// Scans run in parallel; the output is in scan order.
pub fn lidar_target_views(
    files: &[std::path::PathBuf],
    span_ns: (i64, i64),
    shape: &TargetShape,
    opts: &LidarViewOptions,
) -> Result<Vec<LidarTargetView>, PipelineError> {
    let results: Vec<Result<Option<LidarTargetView>, PipelineError>> = files
        .par_iter()
        .enumerate()
        .map(|(scan, path)| {
            let cloud = read_scan(path)?;
            let Some(times) = cloud.t_ns.as_ref() else {
                return Err(PipelineError::Input(format!(
                    "{}: the scan has no per-point time field (t, time, timestamp…); `solve` \
                     needs it to place the scan on the recording's clock",
                    path.display()
                )));
            };
            // cheap reject: scans entirely outside the span
            let (tmin, tmax) = times
                .iter()
                .fold((i64::MAX, i64::MIN), |(a, b), &t| (a.min(t), b.max(t)));
            if tmax < span_ns.0 || tmin >= span_ns.1 {
                return Ok(None);
            }
            let mut pts = Vec::new();
            let mut pt_times = Vec::new();
            for (i, &t) in times.iter().enumerate().take(cloud.len()) {
                let p = Vector3::new(cloud.x[i], cloud.y[i], cloud.z[i]);
                let r = p.norm();
                if !(r.is_finite() && r >= opts.min_range_m && r <= opts.max_range_m) {
                    continue;
                }
                if !opts.cones.is_empty()
                    && !opts.cones.iter().any(|c| {
                        let v = p - c.origin;
                        v.dot(&c.axis) >= c.cos_half_angle * v.norm()
                    })
                {
                    continue;
                }
                pts.push(p);
                pt_times.push(t);
            }
            let (_, segments) = segment_planes(
                &pts,
                &NormalOptions::default(),
                &RegionGrowingOptions::default(),
            )
            .map_err(|e| PipelineError::Input(format!("{}: {e}", path.display())))?;
            let faces = find_target_faces(&pts, &segments, shape, &TargetFaceOptions::default());
            if faces.is_empty() {
                return Ok(None);
            }
            let mut t: Vec<i64> = faces
                .iter()
                .flat_map(|f| f.indices.iter().map(|&i| pt_times[i as usize]))
                .collect();
            t.sort_unstable();
            let (first, last) = (t[0], t[t.len() - 1]);
            let median = t[t.len() / 2];
            if median < span_ns.0 || median >= span_ns.1 || last - first > opts.max_duration_ns {
                return Ok(None);
            }
            Ok(Some(LidarTargetView {
                scan,
                t_ns: median,
                duration_ns: last - first,
                faces: faces
                    .iter()
                    .map(|f| LidarFace {
                        normal_axis: f.normal_axis,
                        plane: f.plane,
                        points: f.indices.iter().map(|&i| pts[i as usize]).collect(),
                    })
                    .collect(),
            }))
        })
        .collect();
    let mut out = Vec::new();
    for r in results {
        if let Some(v) = r? {
            out.push(v);
        }
    }
    Ok(out)
}
