//! Planes `nᵀx + d = 0` and their least-squares fit (PCA of the points).
//!
//! The fit minimises `Σ (nᵀpᵢ + d)²` over unit `n`: `n` is the eigenvector of the smallest
//! eigenvalue of the scatter matrix about the centroid `c`, and `d = −nᵀc`. The eigenvalues
//! also say how planar the points are (`λ₀ / (λ₀+λ₁+λ₂)`, the "surface variation") and how far
//! they spread in the plane (`λ₁`, `λ₂`).

use nalgebra::{Matrix3, SymmetricEigen, Vector3};

/// The plane `nᵀx + d = 0` with a unit normal `n`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Plane {
    /// Unit normal.
    pub normal: Vector3<f64>,
    /// Offset, metres: `−nᵀx` for any point `x` on the plane.
    pub d: f64,
}

impl Plane {
    /// The plane through `point` with normal `normal` (normalised here; `None` when it has
    /// zero or non-finite length).
    pub fn from_normal_point(normal: &Vector3<f64>, point: &Vector3<f64>) -> Option<Plane> {
        let norm = normal.norm();
        if !(norm.is_finite() && norm > 0.0) {
            return None;
        }
        let n = normal / norm;
        Some(Plane {
            normal: n,
            d: -n.dot(point),
        })
    }

    /// Signed distance `nᵀp + d`, metres (positive on the side the normal points to).
    pub fn signed_distance(&self, p: &Vector3<f64>) -> f64 {
        self.normal.dot(p) + self.d
    }

    /// The same plane with its normal flipped, if needed, so that `viewpoint` is on the
    /// positive side (for a lidar at the origin: the normal points towards the sensor).
    pub fn oriented_towards(self, viewpoint: &Vector3<f64>) -> Plane {
        if self.signed_distance(viewpoint) < 0.0 {
            Plane {
                normal: -self.normal,
                d: -self.d,
            }
        } else {
            self
        }
    }
}

/// A least-squares plane and the statistics of the points it was fitted to.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlaneFit {
    /// The plane (normal towards the origin, i.e. the sensor).
    pub plane: Plane,
    /// Centroid of the points, metres.
    pub centroid: Vector3<f64>,
    /// Eigenvalues of the scatter matrix divided by the count (m²), ascending:
    /// `λ₀` is the variance across the plane.
    pub eigenvalues: [f64; 3],
    /// In-plane principal directions, of `λ₂` (largest spread) then `λ₁`.
    pub in_plane_axes: [Vector3<f64>; 2],
    /// Number of points.
    pub count: usize,
}

impl PlaneFit {
    /// RMS distance of the points to the plane, metres (`√λ₀`).
    pub fn rms(&self) -> f64 {
        self.eigenvalues[0].max(0.0).sqrt()
    }

    /// Surface variation `λ₀ / (λ₀+λ₁+λ₂)`: 0 for a perfect plane, 1/3 for isotropic scatter.
    pub fn curvature(&self) -> f64 {
        let s: f64 = self.eigenvalues.iter().sum();
        if s > 0.0 {
            self.eigenvalues[0] / s
        } else {
            0.0
        }
    }
}

/// Least-squares plane through the points `points[i]` for `i` in `indices`. `None` for fewer
/// than 3 points or collinear points (the in-plane spread `λ₁` is not positive).
pub fn fit_plane(points: &[Vector3<f64>], indices: &[u32]) -> Option<PlaneFit> {
    if indices.len() < 3 {
        return None;
    }
    let mut c = Vector3::zeros();
    for &i in indices {
        c += points.get(i as usize)?;
    }
    c /= indices.len() as f64;
    let mut s = Matrix3::zeros();
    for &i in indices {
        let q = points[i as usize] - c;
        s += q * q.transpose();
    }
    s /= indices.len() as f64;
    fit_from_moments(c, &s, indices.len())
}

/// The fit from the centroid and the covariance (scatter / count).
pub(crate) fn fit_from_moments(
    centroid: Vector3<f64>,
    cov: &Matrix3<f64>,
    count: usize,
) -> Option<PlaneFit> {
    if !cov.iter().all(|v| v.is_finite()) {
        return None;
    }
    let eig = SymmetricEigen::new(*cov);
    let mut order = [0usize, 1, 2];
    order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
    let ev = [
        eig.eigenvalues[order[0]],
        eig.eigenvalues[order[1]],
        eig.eigenvalues[order[2]],
    ];
    if ev[1] <= 1e-12 * ev[2].max(1e-300) || ev[2] <= 0.0 {
        return None;
    }
    let n: Vector3<f64> = eig.eigenvectors.column(order[0]).into_owned();
    let plane = Plane::from_normal_point(&n, &centroid)?.oriented_towards(&Vector3::zeros());
    Some(PlaneFit {
        plane,
        centroid,
        eigenvalues: ev,
        in_plane_axes: [
            eig.eigenvectors.column(order[2]).into_owned(),
            eig.eigenvectors.column(order[1]).into_owned(),
        ],
        count,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fit_recovers_an_exact_plane_with_normal_towards_the_sensor() {
        let n = Vector3::new(-1.0, 0.2, 0.1).normalize();
        let d = 3.0; // plane on the far side of the origin along +x: nᵀx + 3 = 0
        let (u, v) = (n.cross(&Vector3::z()).normalize(), n.cross(&Vector3::y()));
        let pts: Vec<Vector3<f64>> = (0..50)
            .map(|k| {
                let (a, b) = ((k % 7) as f64 * 0.1, (k / 7) as f64 * 0.13);
                -d * n + a * u + b * v.normalize()
            })
            .collect();
        let idx: Vec<u32> = (0..50).collect();
        let fit = fit_plane(&pts, &idx).unwrap();
        assert!((fit.plane.normal - n).norm() < 1e-12, "{:?}", fit.plane);
        assert!((fit.plane.d - d).abs() < 1e-12);
        assert!(fit.rms() < 1e-9);
        assert!(fit.plane.signed_distance(&Vector3::zeros()) > 0.0);
    }

    #[test]
    fn collinear_points_have_no_plane() {
        let pts: Vec<Vector3<f64>> = (0..10).map(|k| Vector3::new(k as f64, 0.0, 1.0)).collect();
        let idx: Vec<u32> = (0..10).collect();
        assert!(fit_plane(&pts, &idx).is_none());
        assert!(fit_plane(&pts, &idx[..2]).is_none());
    }
}
