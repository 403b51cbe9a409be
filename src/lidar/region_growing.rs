//! Plane segmentation by region growing on the normal graph, each region cleaned by RANSAC.
//!
//! Seeds are taken flattest first (ascending surface variation, ties by index, so the result
//! does not depend on thread scheduling). A region grows breadth-first over the k-NN graph of
//! [`Normals`]: a neighbour joins when its normal is within
//! [`RegionGrowingOptions::max_angle_rad`] of the region's plane normal **and** it lies within
//! [`RegionGrowingOptions::max_distance_m`] of that plane. The region's plane is refitted
//! (least squares over its points so far) each time the region doubles in size, so that the
//! seed's noisy normal is soon replaced by a well-determined one; the distance test keeps two
//! parallel surfaces (a target in front of a wall) apart and the angle test stops at the
//! edges of a box, where the normals turn by 90°.
//!
//! A second pass lets regions absorb adjacent points that the normal test turned away but that
//! lie close to the region's plane (see `absorb_unlabelled`). Each finished region of at least [`RegionGrowingOptions::min_points`] points is cleaned by
//! [`ransac_plane`] with the same distance threshold (points of a neighbouring surface near a
//! shared edge are dropped) and refitted; smaller regions are discarded.

use std::collections::VecDeque;

use nalgebra::{Matrix3, Vector3};

use super::LidarError;
use super::normals::{NormalOptions, Normals, estimate_normals};
use super::plane::{PlaneFit, fit_from_moments};
use super::ransac_plane::{RansacOptions, ransac_plane};

/// Options of [`grow_planes`].
#[derive(Clone, Debug, PartialEq)]
pub struct RegionGrowingOptions {
    /// Largest angle between a point's normal and the region's normal, radians.
    /// Default 25°: k-NN normals under 1–2 cm range noise scatter by up to ~10°; the distance
    /// test does the fine separation, the angle test stops growth at edges (where it is 90°).
    pub max_angle_rad: f64,
    /// Largest distance of a joining point to the region's plane, metres. Default 0.04
    /// (≈ 3σ for σ = 1–1.5 cm); also the RANSAC clean-up threshold.
    pub max_distance_m: f64,
    /// Smallest region kept, points. Default 30.
    pub min_points: usize,
    /// Seeds are only taken from points with a surface variation `λ₀/(λ₀+λ₁+λ₂)` below this.
    /// Default 0.3, which only rules out near-isotropic scatter (1/3): where the range noise
    /// is comparable to the neighbour spacing (a dense face close to the sensor) even a flat
    /// surface's variation reaches 0.2–0.25, so a tighter limit would leave it unseeded.
    pub max_seed_curvature: f64,
    /// Seed of the RANSAC clean-up. Default `0x5eed`.
    pub seed: u64,
}

impl Default for RegionGrowingOptions {
    fn default() -> Self {
        RegionGrowingOptions {
            max_angle_rad: 25f64.to_radians(),
            max_distance_m: 0.04,
            min_points: 30,
            max_seed_curvature: 0.3,
            seed: 0x5eed,
        }
    }
}

/// One planar segment.
#[derive(Clone, Debug, PartialEq)]
pub struct PlaneSegment {
    /// Its points (indices into the point list), ascending.
    pub indices: Vec<u32>,
    /// Least-squares plane of those points (normal towards the sensor).
    pub fit: PlaneFit,
}

const UNLABELLED: u32 = u32::MAX;

/// Grows planar regions over the normal graph (see the module documentation). Segments are
/// returned largest first (ties by their smallest point index).
pub fn grow_planes(
    points: &[Vector3<f64>],
    normals: &Normals,
    options: &RegionGrowingOptions,
) -> Result<Vec<PlaneSegment>, LidarError> {
    if normals.len() != points.len() {
        return Err(LidarError::FieldLength {
            field: "normals",
            expected: points.len(),
            found: normals.len(),
        });
    }
    if !(options.max_distance_m.is_finite() && options.max_distance_m > 0.0) {
        return Err(LidarError::InvalidOption {
            name: "max_distance_m",
            value: options.max_distance_m,
            expected: "a positive distance in metres",
        });
    }
    let cos_max = options.max_angle_rad.cos();
    let mut order: Vec<u32> = (0..points.len() as u32)
        .filter(|&i| {
            normals.normal[i as usize].is_some()
                && normals.curvature[i as usize] <= options.max_seed_curvature
        })
        .collect();
    order.sort_by(|&a, &b| {
        normals.curvature[a as usize]
            .total_cmp(&normals.curvature[b as usize])
            .then(a.cmp(&b))
    });

    let mut label = vec![UNLABELLED; points.len()];
    let mut regions: Vec<Vec<u32>> = vec![];
    let mut queue = VecDeque::new();
    for &seed in &order {
        if label[seed as usize] != UNLABELLED {
            continue;
        }
        let region_id = regions.len() as u32;
        let Some(n0) = normals.normal[seed as usize] else {
            continue;
        };
        let origin = points[seed as usize];
        let mut normal = n0;
        let mut offset_point = origin;
        // running moments about the seed point (numerically safe: points are near it)
        let mut sum = Vector3::zeros();
        let mut sum_sq = Matrix3::zeros();
        let mut members = vec![seed];
        let mut next_refit = 8usize;
        label[seed as usize] = region_id;
        queue.clear();
        queue.push_back(seed);
        while let Some(i) = queue.pop_front() {
            for &j in normals.neighbours_of(i as usize) {
                let ju = j as usize;
                if label[ju] != UNLABELLED {
                    continue;
                }
                let Some(nj) = normals.normal[ju] else {
                    continue;
                };
                if nj.dot(&normal).abs() < cos_max {
                    continue;
                }
                if normal.dot(&(points[ju] - offset_point)).abs() > options.max_distance_m {
                    continue;
                }
                label[ju] = region_id;
                members.push(j);
                let q = points[ju] - origin;
                sum += q;
                sum_sq += q * q.transpose();
                queue.push_back(j);
                if members.len() >= next_refit {
                    next_refit *= 2;
                    let m = members.len() as f64;
                    let mean = sum / m;
                    let cov = sum_sq / m - mean * mean.transpose();
                    if let Some(fit) = fit_from_moments(origin + mean, &cov, members.len()) {
                        normal = fit.plane.normal;
                        offset_point = fit.centroid;
                    }
                }
            }
        }
        regions.push(members);
    }

    absorb_unlabelled(points, normals, options, &mut label, &mut regions);

    let ransac = RansacOptions {
        distance_threshold_m: options.max_distance_m,
        seed: options.seed,
        ..Default::default()
    };
    let mut segments: Vec<PlaneSegment> = regions
        .into_iter()
        .filter(|r| r.len() >= options.min_points.max(3))
        .filter_map(|mut r| {
            r.sort_unstable();
            let cleaned = ransac_plane(points, &r, &ransac)?;
            (cleaned.inliers.len() >= options.min_points.max(3)).then_some(PlaneSegment {
                indices: cleaned.inliers,
                fit: cleaned.fit,
            })
        })
        .collect();
    segments.sort_by(|a, b| {
        b.indices
            .len()
            .cmp(&a.indices.len())
            .then(a.indices[0].cmp(&b.indices[0]))
    });
    Ok(segments)
}

/// Second pass: points the normal test turned away (ill-conditioned normals on faces seen by
/// few rings, per-laser range offsets on real scans, points next to holes) join an adjacent
/// region of at least `min_points` points when they lie within `0.75 · max_distance_m` of its
/// least-squares plane. Regions absorb in order, largest first (ties by region number); points
/// of regions too small to keep are free to be absorbed.
fn absorb_unlabelled(
    points: &[Vector3<f64>],
    normals: &Normals,
    options: &RegionGrowingOptions,
    label: &mut [u32],
    regions: &mut [Vec<u32>],
) {
    let min = options.min_points.max(3);
    for r in regions.iter_mut() {
        if r.len() < min {
            for &i in r.iter() {
                label[i as usize] = UNLABELLED;
            }
            r.clear();
        }
    }
    let mut order: Vec<usize> = (0..regions.len())
        .filter(|&r| !regions[r].is_empty())
        .collect();
    order.sort_by(|&a, &b| regions[b].len().cmp(&regions[a].len()).then(a.cmp(&b)));
    let tol = 0.75 * options.max_distance_m;
    let mut queue = VecDeque::new();
    for r in order {
        let mut sorted = regions[r].clone();
        sorted.sort_unstable();
        let Some(fit) = super::plane::fit_plane(points, &sorted) else {
            continue;
        };
        queue.clear();
        queue.extend(regions[r].iter().copied());
        while let Some(i) = queue.pop_front() {
            for &j in normals.neighbours_of(i as usize) {
                let ju = j as usize;
                if label[ju] == UNLABELLED && fit.plane.signed_distance(&points[ju]).abs() <= tol {
                    label[ju] = r as u32;
                    regions[r].push(j);
                    queue.push_back(j);
                }
            }
        }
    }
}

/// Normals then region growing, with default normal options except the given ones: the
/// one-call plane segmentation of a scan.
pub fn segment_planes(
    points: &[Vector3<f64>],
    normal_options: &NormalOptions,
    growing: &RegionGrowingOptions,
) -> Result<(Normals, Vec<PlaneSegment>), LidarError> {
    let normals = estimate_normals(points, normal_options)?;
    let segments = grow_planes(points, &normals, growing)?;
    Ok((normals, segments))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_and_degenerate_inputs_give_no_segments() {
        let (normals, segments) =
            segment_planes(&[], &NormalOptions::default(), &Default::default()).unwrap();
        assert!(normals.is_empty() && segments.is_empty());
        // collinear points: no normals, no planes, no panic
        let line: Vec<Vector3<f64>> = (0..100)
            .map(|k| Vector3::new(k as f64 * 0.01, 1.0, 0.0))
            .collect();
        let (normals, segments) =
            segment_planes(&line, &NormalOptions::default(), &Default::default()).unwrap();
        assert!(normals.normal.iter().all(|n| n.is_none()));
        assert!(segments.is_empty());
        let other = estimate_normals(&line[..10], &NormalOptions::default()).unwrap();
        assert!(matches!(
            grow_planes(&line, &other, &Default::default()),
            Err(LidarError::FieldLength { .. })
        ));
    }

    /// Two perpendicular walls meeting at an edge, and a parallel plane 0.2 m in front of one.
    #[test]
    fn perpendicular_and_parallel_planes_are_separated() {
        let mut pts = vec![];
        for a in 0..40 {
            for b in 0..30 {
                let (u, v) = (a as f64 * 0.025, b as f64 * 0.025);
                pts.push(Vector3::new(3.0, u, v)); // wall A: x = 3, y ∈ [0, 1)
                pts.push(Vector3::new(3.0 - u - 0.025, 0.0 - 0.0001 * u, v)); // wall B: y = 0
            }
        }
        let n_walls = pts.len();
        for a in 0..16 {
            for b in 0..16 {
                pts.push(Vector3::new(
                    2.8,
                    0.3 + a as f64 * 0.025,
                    0.2 + b as f64 * 0.025,
                ));
            }
        }
        let (normals, segments) =
            segment_planes(&pts, &NormalOptions::default(), &Default::default()).unwrap();
        assert_eq!(normals.len(), pts.len());
        assert_eq!(
            segments.len(),
            3,
            "{:?}",
            segments.iter().map(|s| s.indices.len()).collect::<Vec<_>>()
        );
        // the front plate is its own segment, with all its points
        let plate = segments
            .iter()
            .find(|s| (s.fit.plane.d - 2.8).abs() < 1e-6)
            .expect("the plate at x = 2.8 is found");
        assert_eq!(plate.indices.len(), 256);
        assert!(plate.indices.iter().all(|&i| i as usize >= n_walls));
        for s in &segments {
            assert!(s.fit.rms() < 1e-3);
        }
    }
}
