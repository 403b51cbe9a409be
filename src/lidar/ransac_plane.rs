//! Seeded, deterministic RANSAC for one plane among a set of points.
//!
//! Each iteration draws three distinct points (SplitMix64 from [`RansacOptions::seed`]), takes
//! their plane and counts the points within [`RansacOptions::distance_threshold_m`]. The
//! number of iterations adapts to the best inlier ratio `w` seen so far: RANSAC stops after
//! `N = log(1 − confidence) / log(1 − w³)` draws (at most [`RansacOptions::max_iterations`]).
//! The winner is refitted by least squares on its inliers, the inliers recomputed against the
//! refitted plane, and refitted once more.
//!
//! Region growing uses it to clean each grown region (points of a neighbouring surface that
//! slipped in near an edge are dropped); it also stands alone for a cloud that is known to
//! hold one dominant plane.

use crate::rng::SplitMix64;
use nalgebra::Vector3;

use super::plane::{Plane, PlaneFit, fit_plane};

/// Options of [`ransac_plane`].
#[derive(Clone, Debug, PartialEq)]
pub struct RansacOptions {
    /// Inlier distance to the plane, metres. Default 0.03 (≈ 2–3 σ of a 1–1.5 cm range noise).
    pub distance_threshold_m: f64,
    /// Most draws. Default 500.
    pub max_iterations: usize,
    /// Probability that at least one all-inlier draw was made, for the adaptive stop.
    /// Default 0.999.
    pub confidence: f64,
    /// Seed of the generator; the same seed gives the same result. Default `0x5eed`.
    pub seed: u64,
}

impl Default for RansacOptions {
    fn default() -> Self {
        RansacOptions {
            distance_threshold_m: 0.03,
            max_iterations: 500,
            confidence: 0.999,
            seed: 0x5eed,
        }
    }
}

/// The plane RANSAC found.
#[derive(Clone, Debug, PartialEq)]
pub struct RansacPlane {
    /// Least-squares fit to the inliers.
    pub fit: PlaneFit,
    /// Inliers (indices into the point list), ascending.
    pub inliers: Vec<u32>,
}

fn inliers_of(points: &[Vector3<f64>], indices: &[u32], plane: &Plane, tol: f64) -> Vec<u32> {
    indices
        .iter()
        .copied()
        .filter(|&i| plane.signed_distance(&points[i as usize]).abs() <= tol)
        .collect()
}

/// Finds the plane with the most inliers among `points[i]`, `i ∈ indices` (see the module
/// documentation). `None` when fewer than 3 points are given, no draw gives a plane, or
/// the threshold is not a positive distance.
pub fn ransac_plane(
    points: &[Vector3<f64>],
    indices: &[u32],
    options: &RansacOptions,
) -> Option<RansacPlane> {
    let tol = options.distance_threshold_m;
    if indices.len() < 3 || !(tol.is_finite() && tol > 0.0) {
        return None;
    }
    if indices.iter().any(|&i| i as usize >= points.len()) {
        return None;
    }
    let mut rng = SplitMix64(options.seed);
    let mut best: Option<(usize, Plane)> = None;
    let mut needed = options.max_iterations;
    let mut iteration = 0;
    while iteration < needed.min(options.max_iterations) {
        iteration += 1;
        let a = rng.below(indices.len());
        let b = rng.below(indices.len());
        let c = rng.below(indices.len());
        if a == b || b == c || a == c {
            continue;
        }
        let (pa, pb, pc) = (
            points[indices[a] as usize],
            points[indices[b] as usize],
            points[indices[c] as usize],
        );
        let Some(plane) = Plane::from_normal_point(&(pb - pa).cross(&(pc - pa)), &pa) else {
            continue;
        };
        let count = indices
            .iter()
            .filter(|&&i| plane.signed_distance(&points[i as usize]).abs() <= tol)
            .count();
        if best.as_ref().is_none_or(|(n, _)| count > *n) {
            best = Some((count, plane));
            let w = count as f64 / indices.len() as f64;
            let p_fail = 1.0 - w.powi(3);
            if p_fail <= f64::EPSILON {
                needed = iteration;
            } else {
                let n = ((1.0 - options.confidence).ln() / p_fail.ln()).ceil();
                if n.is_finite() && n >= 0.0 {
                    needed = (n as usize).max(1);
                }
            }
        }
    }
    let (_, plane) = best?;
    let inliers = inliers_of(points, indices, &plane, tol);
    let fit = fit_plane(points, &inliers)?;
    let inliers = inliers_of(points, indices, &fit.plane, tol);
    let fit = fit_plane(points, &inliers)?;
    Some(RansacPlane { fit, inliers })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ransac_finds_the_plane_among_outliers_deterministically() {
        let mut pts = vec![];
        // 200 points on z = 2 (normal towards the origin: (0, 0, -1), d = 2) …
        for k in 0..200 {
            pts.push(Vector3::new(
                (k % 20) as f64 * 0.05,
                (k / 20) as f64 * 0.05,
                2.0 + if (k % 20 + k / 20) % 2 == 0 {
                    0.004
                } else {
                    -0.004
                },
            ));
        }
        // … and 100 scattered outliers.
        let mut rng = SplitMix64(7);
        for _ in 0..100 {
            let f = |r: &mut SplitMix64| (r.next_u64() >> 11) as f64 / (1u64 << 53) as f64;
            pts.push(Vector3::new(f(&mut rng), f(&mut rng), 2.2 + f(&mut rng)));
        }
        let idx: Vec<u32> = (0..pts.len() as u32).collect();
        let opts = RansacOptions::default();
        let r = ransac_plane(&pts, &idx, &opts).unwrap();
        assert_eq!(r.inliers, (0..200).collect::<Vec<u32>>());
        assert!((r.fit.plane.normal - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-9);
        assert!((r.fit.plane.d - 2.0).abs() < 1e-9);
        assert_eq!(ransac_plane(&pts, &idx, &opts), Some(r));
        assert!(ransac_plane(&pts, &idx[..2], &opts).is_none());
    }
}
