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

/// A gap in the target points' times longer than this separates two passes of the lidar
/// over the target (the scan's seam crosses it), ns: points of one pass are a column period
/// (~0.1 ms) apart.
const SEAM_GAP_NS: i64 = 5_000_000;

/// Fewest points a face keeps after the seam split.
const MIN_FACE_POINTS: usize = 20;

/// `[first, last]` times of the pass (a run of sorted times without a gap over `gap_ns`) that
/// holds the most points; ties go to the earlier pass. `sorted` must not be empty.
fn dominant_pass(sorted: &[i64], gap_ns: i64) -> (i64, i64) {
    let mut best = (0usize, sorted[0], sorted[0]);
    let mut start = 0;
    for i in 1..=sorted.len() {
        if i == sorted.len() || sorted[i] - sorted[i - 1] > gap_ns {
            if i - start > best.0 {
                best = (i - start, sorted[start], sorted[i - 1]);
            }
            start = i;
        }
    }
    (best.1, best.2)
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
            // a target on the scan's seam is swept at its start and at its end, a revolution
            // apart (the rig moved in between): keep the pass with most points
            let (lo, hi) = dominant_pass(&t, SEAM_GAP_NS);
            let kept: Vec<i64> = t
                .iter()
                .copied()
                .filter(|x| (lo..=hi).contains(x))
                .collect();
            let median = kept[kept.len() / 2];
            if median < span_ns.0 || median >= span_ns.1 || hi - lo > opts.max_duration_ns {
                return Ok(None);
            }
            let faces: Vec<LidarFace> = faces
                .iter()
                .map(|f| LidarFace {
                    normal_axis: f.normal_axis,
                    plane: f.plane,
                    points: f
                        .indices
                        .iter()
                        .filter(|&&i| (lo..=hi).contains(&pt_times[i as usize]))
                        .map(|&i| pts[i as usize])
                        .collect(),
                })
                .filter(|f| f.points.len() >= MIN_FACE_POINTS)
                .collect();
            if faces.is_empty() {
                return Ok(None);
            }
            Ok(Some(LidarTargetView {
                scan,
                t_ns: median,
                duration_ns: hi - lo,
                faces,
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_pass_with_most_points_wins_across_a_seam() {
        // 3 points at the scan's start, 5 a revolution later
        let t = [
            0, 100, 200, 99_000_000, 99_000_100, 99_000_200, 99_000_300, 99_000_400,
        ];
        assert_eq!(dominant_pass(&t, SEAM_GAP_NS), (99_000_000, 99_000_400));
        assert_eq!(dominant_pass(&[7], SEAM_GAP_NS), (7, 7));
        // one pass: all of it
        assert_eq!(dominant_pass(&[1, 2, 3], SEAM_GAP_NS), (1, 3));
    }
}
