//! Step B: k nearest neighbours (exact, on the pixel grid of [`crate::events::grid_knn`]) and
//! PCA normals.
//!
//! For each point `q` with neighbours `N(q)` (itself included), the covariance
//! `Σ = 1/|N| Σ (p − p̄)(p − p̄)ᵀ` has eigenvalues `λ₀ ≤ λ₁ ≤ λ₂`; the eigenvector of `λ₀`
//! is the local plane normal and `λ₀ / (λ₀ + λ₁ + λ₂)` (surface variation, "curvature") says how
//! plane-like the neighbourhood is. The 3×3 eigenproblem is solved in closed form (Smith's
//! trigonometric method), which is several times faster than an iterative solver.

use rayon::prelude::*;

use crate::events::denoise::is_noise;
use crate::events::grid_knn::{GridKnn, OutlierStop};
use crate::events::params::DenoiseParams;

/// k-NN graph and local plane estimates of one cloud.
pub struct LocalPlanes {
    /// Neighbours per point (self excluded); fewer when the cloud is small.
    pub k: usize,
    /// `k` neighbour indices per point, flat; `u32::MAX` pads missing ones. A noise point's row
    /// holds only its neighbours within the denoise radius (its search stops there).
    pub neighbours: Vec<u32>,
    /// Unit normal per point (`[0, 0, 0]` when undefined: degenerate neighbourhood, or a noise
    /// point, whose normal is never needed).
    pub normals: Vec<[f32; 3]>,
    /// Surface variation `λ₀/(λ₀+λ₁+λ₂)` per point (1 when undefined or noise).
    pub curvature: Vec<f32>,
    /// Radius-outlier flag per point.
    pub noise: Vec<bool>,
    /// The grid the neighbours were searched on (reused by support growth).
    pub grid: GridKnn,
}

/// Marker for a missing neighbour.
pub const NO_NEIGHBOUR: u32 = u32::MAX;

impl LocalPlanes {
    /// Neighbours of point `i`.
    pub fn neighbours_of(&self, i: usize) -> &[u32] {
        &self.neighbours[i * self.k..(i + 1) * self.k]
    }
}

/// Computes the k-NN graph (neighbours within `radius` only), normals, curvature and noise
/// flags of `points`. Bounding the search radius prunes most of the search: beyond a few
/// pixels a neighbour says nothing about the local plane anyway. Neighbours are exact (ties by
/// the smaller index), so the result does not depend on the thread count.
///
/// Returns `None` when the cloud has fewer than 4 points or a coordinate is not finite.
pub fn local_planes(
    points: &[[f32; 3]],
    k: usize,
    radius: f64,
    denoise: Option<&DenoiseParams>,
) -> Option<LocalPlanes> {
    let r2 = (radius * radius) as f32;
    if points.len() < 4 {
        return None;
    }
    let grid = GridKnn::new(points)?;
    let offsets = grid.offsets(radius);
    let k = k.min(points.len() - 1);
    if k == 0 {
        return None;
    }
    let n = points.len();
    let mut neighbours = vec![NO_NEIGHBOUR; n * k];
    let mut normals = vec![[0f32; 3]; n];
    let mut curvature = vec![1f32; n];
    let mut noise = vec![false; n];
    let stop = denoise.map(|dp| OutlierStop {
        r2: (dp.radius_px * dp.radius_px) as f32,
        min_neighbours: dp.min_neighbours,
    });
    const BLOCK: usize = 4096;
    neighbours
        .par_chunks_mut(BLOCK * k)
        .zip(normals.par_chunks_mut(BLOCK))
        .zip(curvature.par_chunks_mut(BLOCK))
        .zip(noise.par_chunks_mut(BLOCK))
        .enumerate()
        .for_each(|(b, (((nb, nm), cv), ns))| {
            let mut d2 = Vec::with_capacity(k);
            let mut found: Vec<(f32, u32)> = Vec::with_capacity(k + 1);
            for j in 0..nm.len() {
                let i = b * BLOCK + j;
                let q = points[i];
                let outlier = grid.nearest_or_outlier(points, i, k, r2, &offsets, stop, &mut found);
                d2.clear();
                let row = &mut nb[j * k..(j + 1) * k];
                let m = found.len();
                for (slot, &(d, item)) in row.iter_mut().zip(&found) {
                    *slot = item;
                    d2.push(d);
                }
                if let Some(dp) = denoise {
                    ns[j] = outlier || is_noise(&d2, dp);
                    if ns[j] {
                        // Noise never seeds or joins a plane: its normal is never read.
                        continue;
                    }
                }
                if m < 3 {
                    continue;
                }
                // Covariance about the query point's neighbourhood mean, in f64.
                let mut s = [0f64; 3];
                let mut ss = [0f64; 6];
                let mut cnt = 1.0;
                let add = |p: [f32; 3], s: &mut [f64; 3], ss: &mut [f64; 6]| {
                    let d = [
                        (p[0] - q[0]) as f64,
                        (p[1] - q[1]) as f64,
                        (p[2] - q[2]) as f64,
                    ];
                    s[0] += d[0];
                    s[1] += d[1];
                    s[2] += d[2];
                    ss[0] += d[0] * d[0];
                    ss[1] += d[0] * d[1];
                    ss[2] += d[0] * d[2];
                    ss[3] += d[1] * d[1];
                    ss[4] += d[1] * d[2];
                    ss[5] += d[2] * d[2];
                };
                for &nbi in &row[..m] {
                    add(points[nbi as usize], &mut s, &mut ss);
                    cnt += 1.0;
                }
                let c = covariance_from_sums(s, ss, cnt);
                if let Some((n3, curv)) = smallest_eigenvector(&c) {
                    nm[j] = [n3[0] as f32, n3[1] as f32, n3[2] as f32];
                    cv[j] = curv as f32;
                }
            }
        });
    Some(LocalPlanes {
        k,
        neighbours,
        normals,
        curvature,
        noise,
        grid,
    })
}

/// Covariance from `Σd` and the upper triangle of `Σddᵀ` (xx, xy, xz, yy, yz, zz) of `n`
/// offsets `d`.
pub fn covariance_from_sums(s: [f64; 3], ss: [f64; 6], n: f64) -> [[f64; 3]; 3] {
    let m = [s[0] / n, s[1] / n, s[2] / n];
    let xx = ss[0] / n - m[0] * m[0];
    let xy = ss[1] / n - m[0] * m[1];
    let xz = ss[2] / n - m[0] * m[2];
    let yy = ss[3] / n - m[1] * m[1];
    let yz = ss[4] / n - m[1] * m[2];
    let zz = ss[5] / n - m[2] * m[2];
    [[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]
}

/// Eigenvalues `λ₀ ≤ λ₁ ≤ λ₂` of a symmetric 3×3 matrix (closed form).
pub fn symmetric_eigenvalues(a: &[[f64; 3]; 3]) -> [f64; 3] {
    let p1 = a[0][1] * a[0][1] + a[0][2] * a[0][2] + a[1][2] * a[1][2];
    let q = (a[0][0] + a[1][1] + a[2][2]) / 3.0;
    let p2 = (a[0][0] - q).powi(2) + (a[1][1] - q).powi(2) + (a[2][2] - q).powi(2) + 2.0 * p1;
    let p = (p2 / 6.0).sqrt();
    if p <= 1e-300 {
        return [q, q, q];
    }
    let b = |i: usize, j: usize| (a[i][j] - if i == j { q } else { 0.0 }) / p;
    let det = b(0, 0) * (b(1, 1) * b(2, 2) - b(1, 2) * b(2, 1))
        - b(0, 1) * (b(1, 0) * b(2, 2) - b(1, 2) * b(2, 0))
        + b(0, 2) * (b(1, 0) * b(2, 1) - b(1, 1) * b(2, 0));
    let r = (det / 2.0).clamp(-1.0, 1.0);
    let phi = r.acos() / 3.0;
    let l2 = q + 2.0 * p * phi.cos();
    let l0 = q + 2.0 * p * (phi + 2.0 * std::f64::consts::PI / 3.0).cos();
    let l1 = 3.0 * q - l0 - l2;
    [l0, l1, l2]
}

/// Unit eigenvector of the smallest eigenvalue and the surface variation `λ₀/(λ₀+λ₁+λ₂)`, or
/// `None` when the matrix is (nearly) isotropic in two directions or zero.
pub fn smallest_eigenvector(a: &[[f64; 3]; 3]) -> Option<([f64; 3], f64)> {
    let l = symmetric_eigenvalues(a);
    let trace = l[0] + l[1] + l[2];
    if trace.is_nan() || trace <= 1e-12 || l[1] - l[0] < 1e-9 * trace {
        return None;
    }
    let m = |i: usize| [a[i][0], a[i][1], a[i][2]];
    let mut rows = [m(0), m(1), m(2)];
    for (i, r) in rows.iter_mut().enumerate() {
        r[i] -= l[0];
    }
    let cross = |u: [f64; 3], v: [f64; 3]| {
        [
            u[1] * v[2] - u[2] * v[1],
            u[2] * v[0] - u[0] * v[2],
            u[0] * v[1] - u[1] * v[0],
        ]
    };
    let cands = [
        cross(rows[0], rows[1]),
        cross(rows[0], rows[2]),
        cross(rows[1], rows[2]),
    ];
    let norm2 = |v: &[f64; 3]| v[0] * v[0] + v[1] * v[1] + v[2] * v[2];
    let best = cands
        .iter()
        .copied()
        .max_by(|u, v| norm2(u).total_cmp(&norm2(v)))?;
    let nn = norm2(&best).sqrt();
    if nn.is_nan() || nn <= 0.0 {
        return None;
    }
    Some((
        [best[0] / nn, best[1] / nn, best[2] / nn],
        (l[0] / trace).max(0.0),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn eigen_closed_form_matches_nalgebra() {
        let a = [[4.0, 1.0, 0.5], [1.0, 3.0, 0.2], [0.5, 0.2, 0.1]];
        let m = nalgebra::Matrix3::from_fn(|i, j| a[i][j]);
        let e = m.symmetric_eigen();
        let mut ev: Vec<f64> = e.eigenvalues.iter().copied().collect();
        ev.sort_by(f64::total_cmp);
        let l = symmetric_eigenvalues(&a);
        for i in 0..3 {
            assert!((l[i] - ev[i]).abs() < 1e-10, "{l:?} vs {ev:?}");
        }
        let (n, _) = smallest_eigenvector(&a).unwrap();
        let an = m * nalgebra::Vector3::new(n[0], n[1], n[2]);
        assert!((an - nalgebra::Vector3::new(n[0], n[1], n[2]) * l[0]).norm() < 1e-9);
    }

    #[test]
    fn points_on_a_tilted_plane_give_its_normal() {
        // Plane x + 2z = 0 sampled on a grid.
        let mut pts = vec![];
        for i in 0..20 {
            for j in 0..20 {
                let y = i as f32;
                let z = j as f32 * 0.5;
                pts.push([-2.0 * z, y, z]);
            }
        }
        let lp = local_planes(&pts, 12, 10.0, None).unwrap();
        let want = [1.0 / 5f32.sqrt(), 0.0, 2.0 / 5f32.sqrt()];
        let n = lp.normals[210];
        let dot = (n[0] * want[0] + n[1] * want[1] + n[2] * want[2]).abs();
        assert!(dot > 0.9999, "normal {n:?}");
        assert!(lp.curvature[210] < 1e-6);
        assert!(
            lp.neighbours_of(210)
                .iter()
                .all(|&j| j != 210 && j != NO_NEIGHBOUR)
        );
    }

    #[test]
    fn all_points_on_one_pixel_give_no_normals() {
        let pts = vec![[5.0f32, 5.0, 0.0]; 50];
        let lp = local_planes(&pts, 8, 10.0, None).unwrap();
        assert!(lp.normals.iter().all(|n| *n == [0.0; 3]));
    }
}
