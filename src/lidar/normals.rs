//! Per-point normals from the k nearest neighbours (kiddo k-d tree) and PCA.
//!
//! For each point the `k` nearest neighbours within [`NormalOptions::max_distance_m`] are
//! found, their covariance `C = 1/k Σ (pᵢ − c)(pᵢ − c)ᵀ` is decomposed, and the eigenvector of
//! the smallest eigenvalue is the normal, oriented towards the sensor (the origin, or
//! [`NormalOptions::viewpoint`]). The surface variation `λ₀/(λ₀+λ₁+λ₂)` is kept as the
//! point's "curvature": region growing seeds from the flattest points first.
//!
//! The neighbour lists are kept ([`Normals::neighbours`]): region growing walks the same
//! graph, so the k-d tree is queried once per point in total.
//!
//! A point gets no normal (`None`) when fewer than [`NormalOptions::min_neighbours`]
//! neighbours lie within range, or when they are collinear (a single ring seen edge-on).

use std::num::NonZeroUsize;

use kiddo::{ImmutableKdTree, SquaredEuclidean};
use nalgebra::{Matrix3, Vector3};
use rayon::prelude::*;

use super::LidarError;
use super::plane::fit_from_moments;

/// Options of [`estimate_normals`].
#[derive(Clone, Debug, PartialEq)]
pub struct NormalOptions {
    /// Neighbours per point, including the point itself; at least 3, at most 256 (larger
    /// values are clamped). Default 20: with 1–2 cm range noise fewer neighbours give normals
    /// noisier than region growing's 25° threshold.
    pub neighbours: usize,
    /// Neighbours farther than this are ignored, metres. Default 0.5.
    pub max_distance_m: f64,
    /// Fewest neighbours within range for a normal. Default 6.
    pub min_neighbours: usize,
    /// Normals are flipped to point towards this point (the sensor origin). Default 0.
    pub viewpoint: Vector3<f64>,
}

impl Default for NormalOptions {
    fn default() -> Self {
        NormalOptions {
            neighbours: 20,
            max_distance_m: 0.5,
            min_neighbours: 6,
            viewpoint: Vector3::zeros(),
        }
    }
}

/// Normals, curvatures and neighbour lists of a point list.
#[derive(Clone, Debug, PartialEq)]
pub struct Normals {
    /// Unit normal of each point, towards the viewpoint; `None` where undefined.
    pub normal: Vec<Option<Vector3<f64>>>,
    /// Surface variation `λ₀/(λ₀+λ₁+λ₂)` of each neighbourhood; `f64::INFINITY` where the
    /// normal is undefined.
    pub curvature: Vec<f64>,
    /// Neighbours of each point (within range, nearest first, the point itself excluded),
    /// flattened: `neighbours[offsets[i]..offsets[i + 1]]`.
    pub neighbours: Vec<u32>,
    /// Offsets into [`Normals::neighbours`], `len() + 1` entries.
    pub offsets: Vec<u32>,
}

impl Normals {
    /// Number of points.
    pub fn len(&self) -> usize {
        self.normal.len()
    }

    /// Whether there are no points.
    pub fn is_empty(&self) -> bool {
        self.normal.is_empty()
    }

    /// Neighbours of point `i`, nearest first.
    pub fn neighbours_of(&self, i: usize) -> &[u32] {
        &self.neighbours[self.offsets[i] as usize..self.offsets[i + 1] as usize]
    }
}

/// Estimates a normal per point (see the module documentation). `points` must be finite
/// (use [`finite_points()`](super::finite_points())).
pub fn estimate_normals(
    points: &[Vector3<f64>],
    options: &NormalOptions,
) -> Result<Normals, LidarError> {
    if options.neighbours < 3 {
        return Err(LidarError::InvalidOption {
            name: "neighbours",
            value: options.neighbours as f64,
            expected: "at least 3",
        });
    }
    let k = NonZeroUsize::new(options.neighbours.min(256)).expect("checked to be at least 3");
    if !(options.max_distance_m.is_finite() && options.max_distance_m > 0.0) {
        return Err(LidarError::InvalidOption {
            name: "max_distance_m",
            value: options.max_distance_m,
            expected: "a positive distance in metres",
        });
    }
    // the flattened neighbour lists are indexed by u32 offsets
    if points.len().saturating_mul(k.get() - 1) >= u32::MAX as usize {
        return Err(LidarError::Index {
            points: points.len(),
            reason: format!(
                "{} neighbours in all exceed the u32 index range; split the cloud",
                points.len().saturating_mul(k.get() - 1)
            ),
        });
    }
    if points.is_empty() {
        return Ok(Normals {
            normal: vec![],
            curvature: vec![],
            neighbours: vec![],
            offsets: vec![0],
        });
    }
    let coords: Vec<[f64; 3]> = points.iter().map(|p| [p.x, p.y, p.z]).collect();
    let tree: ImmutableKdTree<f64, 3> =
        ImmutableKdTree::new_from_slice(&coords).map_err(|e| LidarError::Index {
            points: points.len(),
            reason: format!("{e:?}"),
        })?;
    let max_d2 = options.max_distance_m * options.max_distance_m;
    let min_n = options.min_neighbours.max(3);

    let per_point: Vec<(Option<Vector3<f64>>, f64, Vec<u32>)> = coords
        .par_iter()
        .enumerate()
        .map(|(i, q)| {
            let found = tree
                .query(q)
                .nearest_n::<SquaredEuclidean<f64>>(k)
                .execute();
            let mut nb: Vec<u32> = Vec::with_capacity(found.len());
            let mut c = Vector3::zeros();
            let mut count = 0usize;
            for r in &found {
                if r.distance <= max_d2 {
                    c += points[r.item as usize];
                    count += 1;
                    if r.item as usize != i {
                        nb.push(r.item);
                    }
                }
            }
            if count < min_n {
                return (None, f64::INFINITY, nb);
            }
            c /= count as f64;
            let mut cov = Matrix3::zeros();
            for r in &found {
                if r.distance <= max_d2 {
                    let d = points[r.item as usize] - c;
                    cov += d * d.transpose();
                }
            }
            cov /= count as f64;
            match fit_from_moments(c, &cov, count) {
                Some(fit) => {
                    let n = fit.plane.normal;
                    let n = if n.dot(&(options.viewpoint - points[i])) < 0.0 {
                        -n
                    } else {
                        n
                    };
                    (Some(n), fit.curvature(), nb)
                }
                None => (None, f64::INFINITY, nb),
            }
        })
        .collect();

    let mut normals = Normals {
        normal: Vec::with_capacity(points.len()),
        curvature: Vec::with_capacity(points.len()),
        neighbours: Vec::with_capacity(points.len() * (k.get() - 1)),
        offsets: Vec::with_capacity(points.len() + 1),
    };
    normals.offsets.push(0);
    for (n, c, nb) in per_point {
        normals.normal.push(n);
        normals.curvature.push(c);
        normals.neighbours.extend_from_slice(&nb);
        normals.offsets.push(normals.neighbours.len() as u32);
    }
    Ok(normals)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normals_of_a_tilted_grid_point_to_the_sensor() {
        let n_true = Vector3::new(-0.3, 0.1, -1.0).normalize();
        let centre = Vector3::new(0.5, 0.2, 4.0);
        let u = n_true.cross(&Vector3::x()).normalize();
        let v = n_true.cross(&u);
        let mut pts = vec![];
        for a in 0..20 {
            for b in 0..20 {
                pts.push(centre + (a as f64 * 0.03) * u + (b as f64 * 0.03) * v);
            }
        }
        let normals = estimate_normals(&pts, &NormalOptions::default()).unwrap();
        for (i, n) in normals.normal.iter().enumerate() {
            let n = n.expect("grid points all have neighbours");
            // towards the origin: n · (0 − p) > 0
            assert!(n.dot(&(-pts[i])) > 0.0);
            assert!(n.dot(&n_true).abs() > 1.0 - 1e-9, "point {i}: {n:?}");
            assert!(normals.curvature[i] < 1e-9);
            assert!(!normals.neighbours_of(i).contains(&(i as u32)));
            assert_eq!(normals.neighbours_of(i).len(), 19);
        }
    }

    #[test]
    fn isolated_points_get_no_normal() {
        let pts = vec![
            Vector3::new(0.0, 0.0, 1.0),
            Vector3::new(5.0, 0.0, 1.0),
            Vector3::new(0.0, 5.0, 1.0),
        ];
        let normals = estimate_normals(&pts, &NormalOptions::default()).unwrap();
        assert!(normals.normal.iter().all(|n| n.is_none()));
        assert!(normals.curvature.iter().all(|c| c.is_infinite()));
        let bad = NormalOptions {
            max_distance_m: -1.0,
            ..Default::default()
        };
        assert!(matches!(
            estimate_normals(&pts, &bad),
            Err(LidarError::InvalidOption { .. })
        ));
    }
}
