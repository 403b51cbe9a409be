//! Step D (back-projection): from the support of one spatio-temporal plane to the image line at
//! the window's start and end time, with endpoints, support count and covariance.
//!
//! The plane `n·(x, y, z) + d = 0`, `z = c_z·(t − t_ref)`, cut at time `t` is the image line
//! `n_x·x + n_y·y + (n_z·z(t) + d) = 0`. Using the plane fit of *all* support events rather than
//! a raster of them keeps the line sub-pixel: each event is an integer pixel, its quantisation
//! error (σ ≈ 0.29 px) averages out over hundreds of events.
//!
//! # Covariance
//! With in-plane coordinates `(u_i, w_i)` of the inliers (see [`PlaneFrame`]) and residual
//! variance `σ̂² = Σ r_i² / (N − 3)`, the plane's covariance in the perturbation
//! `(α, β, δ)` — normal `n + α e_u + β e_w`, offset `δ` along `n` — is `σ̂² (JᵀJ)⁻¹` with rows
//! `J_i = [u_i, w_i, 1]`. It is propagated (central differences) to the line's `[θ, s]`
//! (normal angle, offset at the segment midpoint) at the start and the end time.

use crate::events::detected_line::{DetectedLine, ImageLine, SpacetimePlane};
use crate::events::params::LineParams;
use crate::events::plane_frame::PlaneFrame;

/// A plane fitted to support points and its lines at the window's start and end.
#[derive(Clone, Debug)]
pub struct LineFit {
    /// The plane.
    pub plane: SpacetimePlane,
    /// Line at the start time.
    pub start: ImageLine,
    /// Line at the end time.
    pub end: ImageLine,
    /// Which input points were kept as inliers.
    pub inliers: Vec<bool>,
}

/// Fits the plane of `points` (`[x, y, c_z·(t − t_ref)]`) and cuts it at `t_start_ns` and
/// `t_end_ns`. `None` when the fit is degenerate, the plane holds no image line, or fewer than
/// `params.min_support` inliers remain.
pub fn fit_line(
    points: &[[f64; 3]],
    t_ref_ns: i64,
    t_start_ns: i64,
    t_end_ns: i64,
    params: &LineParams,
) -> Option<LineFit> {
    let (frame, inliers) = PlaneFrame::fit_robust(points, params.inlier_sigmas, 0.35, 4)?;
    let pts: Vec<[f64; 3]> = points
        .iter()
        .zip(&inliers)
        .filter(|(_, m)| **m)
        .map(|(p, _)| *p)
        .collect();
    if pts.len() < params.min_support.max(4) {
        return None;
    }
    // Canonical sign: the image normal (a, b) has a > 0, or a == 0 and b > 0.
    let mut frame = frame;
    if frame.normal[0] < 0.0 || (frame.normal[0] == 0.0 && frame.normal[1] < 0.0) {
        frame = PlaneFrame::new(
            [-frame.normal[0], -frame.normal[1], -frame.normal[2]],
            frame.origin,
        )?;
    }
    let n = frame.normal;
    let c = frame.origin;
    let sum_r2: f64 = pts.iter().map(|&q| frame.distance(q).powi(2)).sum();
    let dof = (pts.len() - 3) as f64;
    let sigma2 = (sum_r2 / dof).max(1e-12);
    let plane = SpacetimePlane {
        normal: n,
        offset: -(n[0] * c[0] + n[1] * c[1] + n[2] * c[2]),
        t_ref_ns,
        time_scale_px_per_s: params.time_scale_px_per_s,
        rms: (sum_r2 / pts.len() as f64).sqrt(),
    };

    // Plane covariance in (α, β, δ).
    let mut jtj = nalgebra::Matrix3::<f64>::zeros();
    for &q in &pts {
        let [u, w] = frame.project(q);
        let j = nalgebra::Vector3::new(u, w, 1.0);
        jtj += j * j.transpose();
    }
    let cov3 = jtj.try_inverse()? * sigma2;

    // Endpoints: extent along the line of the earlier / later half of the support.
    let mut zs: Vec<f64> = pts.iter().map(|q| q[2]).collect();
    let mid = zs.len() / 2;
    zs.select_nth_unstable_by(mid, f64::total_cmp);
    let z_mid = zs[mid];
    let dir = [-n[1], n[0]];
    let s = n[0].hypot(n[1]);
    let along = |q: &[f64; 3]| (dir[0] * q[0] + dir[1] * q[1]) / s;
    let extent = |early: bool| -> Option<[f64; 2]> {
        let mut v: Vec<f64> = pts
            .iter()
            .filter(|q| if early { q[2] <= z_mid } else { q[2] >= z_mid })
            .map(along)
            .collect();
        if v.len() < 2 {
            return None;
        }
        v.sort_unstable_by(f64::total_cmp);
        let trim = v.len() / 200;
        Some([v[trim], v[v.len() - 1 - trim]])
    };
    let start = image_line(&plane, &frame, &cov3, t_start_ns, extent(true)?)?;
    let end = image_line(&plane, &frame, &cov3, t_end_ns, extent(false)?)?;
    Some(LineFit {
        plane,
        start,
        end,
        inliers,
    })
}

/// Line coefficients of the plane `(normal, point)` at cloud height `z`, normalised.
fn line_coeffs(normal: [f64; 3], point: [f64; 3], z: f64) -> Option<[f64; 3]> {
    let d = -(normal[0] * point[0] + normal[1] * point[1] + normal[2] * point[2]);
    let s = normal[0].hypot(normal[1]);
    if s < 1e-9 {
        return None;
    }
    Some([normal[0] / s, normal[1] / s, (normal[2] * z + d) / s])
}

fn image_line(
    plane: &SpacetimePlane,
    frame: &PlaneFrame,
    cov3: &nalgebra::Matrix3<f64>,
    t_ns: i64,
    extent: [f64; 2],
) -> Option<ImageLine> {
    let coeffs = plane.line_at(t_ns)?;
    let [a, b, c] = coeffs;
    let foot = [-c * a, -c * b];
    let dir = [-b, a];
    let p = |s: f64| [foot[0] + s * dir[0], foot[1] + s * dir[1]];
    let endpoints = [p(extent[0]), p(extent[1])];
    let m = [
        (endpoints[0][0] + endpoints[1][0]) / 2.0,
        (endpoints[0][1] + endpoints[1][1]) / 2.0,
    ];
    let z = plane.time_scale_px_per_s * (t_ns - plane.t_ref_ns) as f64 * 1e-9;
    let theta0 = b.atan2(a);
    // [θ, s] of the perturbed plane.
    let eval = |x: [f64; 3]| -> Option<[f64; 2]> {
        let nn = [
            frame.normal[0] + x[0] * frame.e_u[0] + x[1] * frame.e_w[0],
            frame.normal[1] + x[0] * frame.e_u[1] + x[1] * frame.e_w[1],
            frame.normal[2] + x[0] * frame.e_u[2] + x[1] * frame.e_w[2],
        ];
        let o = [
            frame.origin[0] + x[2] * frame.normal[0],
            frame.origin[1] + x[2] * frame.normal[1],
            frame.origin[2] + x[2] * frame.normal[2],
        ];
        let l = line_coeffs(nn, o, z)?;
        let mut dt = l[1].atan2(l[0]) - theta0;
        dt = (dt + std::f64::consts::PI).rem_euclid(2.0 * std::f64::consts::PI)
            - std::f64::consts::PI;
        Some([dt, l[0] * m[0] + l[1] * m[1] + l[2]])
    };
    let h = 1e-6;
    let mut jac = nalgebra::Matrix2x3::<f64>::zeros();
    for k in 0..3 {
        let mut xp = [0.0; 3];
        let mut xm = [0.0; 3];
        xp[k] = h;
        xm[k] = -h;
        let (fp, fm) = (eval(xp)?, eval(xm)?);
        jac[(0, k)] = (fp[0] - fm[0]) / (2.0 * h);
        jac[(1, k)] = (fp[1] - fm[1]) / (2.0 * h);
    }
    let cov2 = jac * cov3 * jac.transpose();
    Some(ImageLine {
        coeffs,
        endpoints,
        covariance: [[cov2[(0, 0)], cov2[(0, 1)]], [cov2[(1, 0)], cov2[(1, 1)]]],
    })
}

impl DetectedLine {
    /// The lines at start and end after mapping every support event through `undistort`
    /// (raw pixel → undistorted pixel, e.g. a camera model's undistortion followed by `K`),
    /// refitting the plane in undistorted coordinates. `None` when too few events map or the
    /// refit fails. A raw line is a line only after undistortion: use this when intrinsics are
    /// known.
    pub fn undistorted(
        &self,
        params: &LineParams,
        undistort: impl Fn([f64; 2]) -> Option<[f64; 2]>,
    ) -> Option<(ImageLine, ImageLine)> {
        let s = self.plane.time_scale_px_per_s * 1e-9;
        let pts: Vec<[f64; 3]> = self
            .support
            .iter()
            .filter_map(|e| {
                let [x, y] = undistort([e.x as f64, e.y as f64])?;
                Some([x, y, (e.t_ns - self.plane.t_ref_ns) as f64 * s])
            })
            .collect();
        let mut p = params.clone();
        p.time_scale_px_per_s = self.plane.time_scale_px_per_s;
        let fit = fit_line(
            &pts,
            self.plane.t_ref_ns,
            self.t_start_ns,
            self.t_end_ns,
            &p,
        )?;
        Some((fit.start, fit.end))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_sampled_moving_line_is_recovered_with_a_consistent_covariance() {
        // Line x·cos θ + y·sin θ = ρ0 + v·t, θ = 30°, v = 200 px/s, 10 ms window.
        let p = LineParams::for_sensor(640, 480);
        let (th, rho0, v) = (30f64.to_radians(), 200.0, 200.0);
        let (a, b) = (th.cos(), th.sin());
        let mut pts = vec![];
        let mut k = 0u64;
        for i in 0..400 {
            let t = i as f64 * 25e-6; // 0..10 ms
            let s = (i % 80) as f64 - 40.0;
            // Deterministic pseudo-noise of ±0.3 px across the line.
            k = k
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let e = ((k >> 33) as f64 / (1u64 << 31) as f64 - 0.5) * 0.6;
            let r = rho0 + v * t + e;
            pts.push([a * r - b * s, b * r + a * s, p.time_scale_px_per_s * t]);
        }
        let fit = fit_line(&pts, 0, 0, 10_000_000, &p).unwrap();
        let want = |t: f64| [a, b, -(rho0 + v * t)];
        for (l, t) in [(fit.start, 0.0), (fit.end, 0.01)] {
            let w = want(t);
            let m = l.midpoint();
            let off = w[0] * m[0] + w[1] * m[1] + w[2];
            assert!(off.abs() < 0.1, "offset {off}");
            assert!((l.coeffs[0] * w[1] - l.coeffs[1] * w[0]).abs() < 1e-3);
            // The error is within 4 σ of the reported covariance.
            assert!(off.abs() < 4.0 * l.covariance[1][1].sqrt() + 1e-3);
            assert!(l.covariance[0][0] > 0.0 && l.covariance[1][1] > 0.0);
            assert!((l.length() - 79.0).abs() < 2.0, "length {}", l.length());
        }
        let speed = fit.plane.normal_speed_px_per_s();
        // σ of the speed here is ≈ 3 px/s (0.17 px noise, 400 events over 10 ms).
        assert!((speed - v).abs() < 10.0, "speed {speed}");
    }
}
