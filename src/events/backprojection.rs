//! Step D (back-projection): from the support of one spatio-temporal plane to the image line at
//! the window's start and end time, with endpoints, support count and covariance.
//!
//! The plane `n·(x, y, z) + d = 0`, `z = c_z·(t − t_ref)`, cut at time `t` is the image line
//! `n_x·x + n_y·y + (n_z·z(t) + d) = 0`. Using the plane fit of *all* support events rather than
//! a raster of them keeps the line sub-pixel: each event is an integer pixel, its quantisation
//! error (σ ≈ 0.29 px) averages out over hundreds of events.
//!
//! # Covariance
//! The moving line `x·cos θ + y·sin θ + c₀ + c₁·z = 0` is fitted by least squares of the
//! spatial residual; with residual variance `σ̂² = Σ r_i² / (N − 3)` the covariance of
//! `(θ, c₀, c₁)` is `σ̂² (JᵀJ)⁻¹`, rows `J_i = [s_i, 1, z_i]` (`s_i` the event's coordinate
//! along the line). It is propagated to the line's `[θ, s]` (normal angle, offset at the
//! segment midpoint) at the start and the end time. Events are treated as independent; the
//! pixel quantisation makes them slightly correlated, so read σ as a lower bound.

use crate::events::detected_line::{DetectedLine, ImageLine, SpacetimePlane};
use crate::events::params::LineParams;
use crate::geometry::camera::CameraModel;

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
    /// Length of the support at one instant (pixels): `√12 · std` of the inliers' coordinate
    /// along the line after removing its linear trend in time — an edge sliding along itself
    /// keeps its length, while the track of a moving point (a corner, a blob) that merely
    /// sweeps a line over the window has almost none.
    pub instant_length_px: f64,
}

/// The moving line `a·x + b·y + c₀ + c₁·z = 0` (`a² + b² = 1`, `z = c_z·(t − t_ref)`).
#[derive(Clone, Copy, Debug)]
struct MovingLine {
    a: f64,
    b: f64,
    c0: f64,
    c1: f64,
}

impl MovingLine {
    fn residual(&self, q: &[f64; 3]) -> f64 {
        self.a * q[0] + self.b * q[1] + self.c0 + self.c1 * q[2]
    }
}

/// Least squares of the spatial residual over the masked points, in closed form: regress `x`
/// and `y` on `[1, z]`, then `(a, b)` is the smallest eigenvector of the 2×2 scatter of the
/// regression residuals. `None` when the points are not spread along a line (the two
/// eigenvalues within a factor 4) or too few.
fn fit_moving_line(points: &[[f64; 3]], mask: &[bool]) -> Option<MovingLine> {
    let sel = || points.iter().zip(mask).filter(|(_, m)| **m).map(|(p, _)| p);
    let n = sel().count() as f64;
    if n < 4.0 {
        return None;
    }
    let mut mean = [0.0; 3];
    for p in sel() {
        for k in 0..3 {
            mean[k] += p[k] / n;
        }
    }
    let (mut sxz, mut syz, mut szz) = (0.0, 0.0, 0.0);
    for p in sel() {
        let dz = p[2] - mean[2];
        sxz += (p[0] - mean[0]) * dz;
        syz += (p[1] - mean[1]) * dz;
        szz += dz * dz;
    }
    let (bx, by) = if szz > 1e-12 * n {
        (sxz / szz, syz / szz)
    } else {
        (0.0, 0.0)
    };
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for p in sel() {
        let dz = p[2] - mean[2];
        let rx = p[0] - mean[0] - bx * dz;
        let ry = p[1] - mean[1] - by * dz;
        sxx += rx * rx;
        sxy += rx * ry;
        syy += ry * ry;
    }
    let half_tr = (sxx + syy) / 2.0;
    let disc = (((sxx - syy) / 2.0).powi(2) + sxy * sxy).sqrt();
    let (l_min, l_max) = (half_tr - disc, half_tr + disc);
    if l_max <= 0.0 || l_min * 4.0 > l_max {
        return None;
    }
    let v1 = [sxy, l_min - sxx];
    let v2 = [l_min - syy, sxy];
    let v = if v1[0].hypot(v1[1]) >= v2[0].hypot(v2[1]) {
        v1
    } else {
        v2
    };
    let nv = v[0].hypot(v[1]);
    if nv <= 0.0 || nv.is_nan() {
        return None;
    }
    let (mut a, mut b) = (v[0] / nv, v[1] / nv);
    // Canonical sign: a > 0, or a == 0 and b > 0.
    if a < 0.0 || (a == 0.0 && b < 0.0) {
        a = -a;
        b = -b;
    }
    let c1 = -(a * bx + b * by);
    let c0 = -(a * mean[0] + b * mean[1]) - c1 * mean[2];
    Some(MovingLine { a, b, c0, c1 })
}

/// A robust fit of the moving line: the plane, the covariance of `(θ, c₀, c₁)` and the
/// inliers.
struct RobustFit {
    ml: MovingLine,
    plane: SpacetimePlane,
    cov3: nalgebra::Matrix3<f64>,
    /// The inlier points.
    pts: Vec<[f64; 3]>,
    inliers: Vec<bool>,
}

impl RobustFit {
    /// Coordinate of `q` along the line direction `(−b, a)`. Transport along the line's normal
    /// motion leaves it unchanged, so it is the same at every time.
    fn along(&self, q: &[f64; 3]) -> f64 {
        -self.ml.b * q[0] + self.ml.a * q[1]
    }

    /// See [`LineFit::instant_length_px`]: `√12 ·` the residual std of the along-line
    /// coordinate regressed on `z` (the length of a uniform support).
    fn instant_length(&self) -> f64 {
        let n = self.pts.len() as f64;
        if n < 2.0 {
            return 0.0;
        }
        let (mut ma, mut mz) = (0.0, 0.0);
        for q in &self.pts {
            ma += self.along(q);
            mz += q[2];
        }
        ma /= n;
        mz /= n;
        let (mut saa, mut saz, mut szz) = (0.0, 0.0, 0.0);
        for q in &self.pts {
            let (a, z) = (self.along(q) - ma, q[2] - mz);
            saa += a * a;
            saz += a * z;
            szz += z * z;
        }
        let trend = if szz > 0.0 { saz * saz / szz } else { 0.0 };
        (12.0 * ((saa - trend) / n).max(0.0)).sqrt()
    }

    /// `[min, max]` of [`RobustFit::along`] over the points `sel` keeps, trimmed by 0.5 % at
    /// each end; `None` when fewer than 2.
    fn extent(&self, sel: impl Fn(&[f64; 3]) -> bool) -> Option<[f64; 2]> {
        let mut v: Vec<f64> = self
            .pts
            .iter()
            .filter(|q| sel(q))
            .map(|q| self.along(q))
            .collect();
        if v.len() < 2 {
            return None;
        }
        v.sort_unstable_by(f64::total_cmp);
        let trim = v.len() / 200;
        Some([v[trim], v[v.len() - 1 - trim]])
    }
}

/// The moving-line fit with outlier rejection (see [`fit_line`]).
fn robust_fit(
    points: &[[f64; 3]],
    t_ref_ns: i64,
    time_scale_px_per_s: f64,
    params: &LineParams,
) -> Option<RobustFit> {
    let mut inliers = vec![true; points.len()];
    let mut ml = fit_moving_line(points, &inliers)?;
    let mut dist: Vec<f64> = Vec::with_capacity(points.len());
    let mut sorted: Vec<f64> = Vec::with_capacity(points.len());
    for _ in 0..4 {
        dist.clear();
        dist.extend(points.iter().map(|q| ml.residual(q).abs()));
        sorted.clear();
        sorted.extend_from_slice(&dist);
        let mid = sorted.len() / 2;
        sorted.select_nth_unstable_by(mid, f64::total_cmp);
        let limit = params.inlier_sigmas * (1.4826 * sorted[mid]).max(0.3);
        let mut changed = false;
        for (m, &d) in inliers.iter_mut().zip(&dist) {
            let keep = d <= limit;
            changed |= keep != *m;
            *m = keep;
        }
        if !changed {
            break;
        }
        ml = fit_moving_line(points, &inliers)?;
    }
    let pts: Vec<[f64; 3]> = points
        .iter()
        .zip(&inliers)
        .filter(|(_, m)| **m)
        .map(|(p, _)| *p)
        .collect();
    if pts.len() < params.min_support.max(4) {
        return None;
    }
    let sum_r2: f64 = pts.iter().map(|q| ml.residual(q).powi(2)).sum();
    let sigma2 = (sum_r2 / (pts.len() - 3) as f64).max(1e-12);
    let norm = (1.0 + ml.c1 * ml.c1).sqrt();
    let plane = SpacetimePlane {
        normal: [ml.a / norm, ml.b / norm, ml.c1 / norm],
        offset: ml.c0 / norm,
        t_ref_ns,
        time_scale_px_per_s,
        rms: (sum_r2 / pts.len() as f64).sqrt(),
    };

    // Covariance of (θ, c₀, c₁): rows J_i = [∂r/∂θ, 1, z_i] with ∂r/∂θ = −a·y… = along_i.
    let along = |q: &[f64; 3]| -ml.b * q[0] + ml.a * q[1];
    let mut jtj = nalgebra::Matrix3::<f64>::zeros();
    for q in &pts {
        let j = nalgebra::Vector3::new(along(q), 1.0, q[2]);
        jtj += j * j.transpose();
    }
    let cov3 = jtj.try_inverse()? * sigma2;
    Some(RobustFit {
        ml,
        plane,
        cov3,
        pts,
        inliers,
    })
}

/// Fits the moving line of `points` (`[x, y, c_z·(t − t_ref)]`) and cuts it at `t_start_ns` and
/// `t_end_ns`. `None` when the fit is degenerate or fewer than `params.min_support` inliers
/// remain.
///
/// The residual is the *spatial* distance `a·x + b·y + c₀ + c₁·z` of each event to the line at
/// the event's own time: the noise of an event is in its pixel (quantisation, jitter), not in
/// its microsecond timestamp, so this is the maximum-likelihood fit and — unlike a total least
/// squares plane in the cloud — does not depend on `c_z`. Outliers beyond
/// `inlier_sigmas · max(σ̂, 0.3 px)` (σ̂ = 1.4826·MAD) are rejected over up to 4 rounds.
pub fn fit_line(
    points: &[[f64; 3]],
    t_ref_ns: i64,
    t_start_ns: i64,
    t_end_ns: i64,
    time_scale_px_per_s: f64,
    params: &LineParams,
) -> Option<LineFit> {
    let fit = robust_fit(points, t_ref_ns, time_scale_px_per_s, params)?;
    // Endpoints: extent along the line of the earlier / later half of the support.
    let mut zs: Vec<f64> = fit.pts.iter().map(|q| q[2]).collect();
    let mid = zs.len() / 2;
    zs.select_nth_unstable_by(mid, f64::total_cmp);
    let z_mid = zs[mid];
    let start = image_line(
        &fit.plane,
        &fit.cov3,
        t_start_ns,
        fit.extent(|q| q[2] <= z_mid)?,
    )?;
    let end = image_line(
        &fit.plane,
        &fit.cov3,
        t_end_ns,
        fit.extent(|q| q[2] >= z_mid)?,
    )?;
    let instant_length_px = fit.instant_length();
    Some(LineFit {
        plane: fit.plane,
        start,
        end,
        inliers: fit.inliers,
        instant_length_px,
    })
}

/// Fits the moving line of `points` like [`fit_line`] and cuts it at one time `t_ns`, with
/// endpoints spanning the whole support (trimmed by 0.5 % at each end).
pub fn fit_line_at(
    points: &[[f64; 3]],
    t_ref_ns: i64,
    t_ns: i64,
    time_scale_px_per_s: f64,
    params: &LineParams,
) -> Option<ImageLine> {
    let fit = robust_fit(points, t_ref_ns, time_scale_px_per_s, params)?;
    image_line(&fit.plane, &fit.cov3, t_ns, fit.extent(|_| true)?)
}

/// The plane's line at `t_ns` with endpoints at `extent` (along `(−b, a)`) and the covariance
/// of `[θ, s]` propagated from `cov3` of `(θ, c₀, c₁)`: `∂θ/∂(θ, c₀, c₁) = [1, 0, 0]`,
/// `∂s/∂(θ, c₀, c₁) = [along(m), 1, z]` for the segment midpoint `m`.
fn image_line(
    plane: &SpacetimePlane,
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
    let s_m = dir[0] * m[0] + dir[1] * m[1];
    let jac = nalgebra::Matrix2x3::new(1.0, 0.0, 0.0, s_m, 1.0, z);
    let cov2 = jac * cov3 * jac.transpose();
    Some(ImageLine {
        coeffs,
        endpoints,
        covariance: [[cov2[(0, 0)], cov2[(0, 1)]], [cov2[(1, 0)], cov2[(1, 1)]]],
    })
}

impl DetectedLine {
    /// The support events mapped through `undistort` (raw pixel → undistorted pixel), as cloud
    /// points `[x, y, c_z·(t − t_ref)]` of this line's plane; events that do not map are left
    /// out.
    fn undistorted_cloud(&self, undistort: impl Fn([f64; 2]) -> Option<[f64; 2]>) -> Vec<[f64; 3]> {
        let s = self.plane.time_scale_px_per_s * 1e-9;
        self.support
            .iter()
            .filter_map(|e| {
                let [x, y] = undistort([e.x as f64, e.y as f64])?;
                Some([x, y, (e.t_ns - self.plane.t_ref_ns) as f64 * s])
            })
            .collect()
    }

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
        let pts = self.undistorted_cloud(undistort);
        let fit = fit_line(
            &pts,
            self.plane.t_ref_ns,
            self.t_start_ns,
            self.t_end_ns,
            self.plane.time_scale_px_per_s,
            params,
        )?;
        Some((fit.start, fit.end))
    }

    /// The undistorted line at time `t_ns` for a camera with known intrinsics: every support
    /// event goes through [`CameraModel::undistort_pixel`] (ideal pinhole pixels, same `K`),
    /// the moving line is refitted there (outlier rejection and covariance as in
    /// [`fit_line`]; `params.min_support` and `params.inlier_sigmas` apply) and cut at `t_ns`;
    /// the endpoints span the whole support. `None` when too few events undistort (outside the
    /// region where the distortion is invertible) or the refit is degenerate.
    ///
    /// ```
    /// # use rigcal::events::DetectedLine;
    /// # use rigcal::events::LineParams;
    /// # use rigcal::geometry::camera::Camera;
    /// # fn f(line: &DetectedLine, params: &LineParams) -> Result<(), Box<dyn std::error::Error>> {
    /// let cam = Camera::from_kalibr(
    ///     "pinhole-radtan",
    ///     &[1650.0, 1650.0, 640.0, 360.0, -0.1, 0.02, 0.0, 0.0, 0.0],
    /// )?;
    /// let mid = (line.t_start_ns + line.t_end_ns) / 2;
    /// if let Some(l) = line.undistorted_at(&cam, mid, params) {
    ///     println!("{:?} ± {:?}", l.coeffs, l.covariance);
    /// }
    /// # Ok(()) }
    /// ```
    pub fn undistorted_at<M: CameraModel>(
        &self,
        camera: &M,
        t_ns: i64,
        params: &LineParams,
    ) -> Option<ImageLine> {
        let pts = self.undistorted_cloud(|p| {
            let u = camera
                .undistort_pixel(&nalgebra::Vector2::new(p[0], p[1]))
                .ok()?;
            Some([u.x, u.y])
        });
        fit_line_at(
            &pts,
            self.plane.t_ref_ns,
            t_ns,
            self.plane.time_scale_px_per_s,
            params,
        )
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
            pts.push([a * r - b * s, b * r + a * s, 300.0 * t]);
        }
        let fit = fit_line(&pts, 0, 0, 10_000_000, 300.0, &p).unwrap();
        let want = |t: f64| [a, b, -(rho0 + v * t)];
        for (l, t) in [(fit.start, 0.0), (fit.end, 0.01)] {
            let w = want(t);
            let m = l.midpoint();
            let off = w[0] * m[0] + w[1] * m[1] + w[2];
            assert!(off.abs() < 0.1, "offset {off}");
            assert!((l.coeffs[0] * w[1] - l.coeffs[1] * w[0]).abs() < 1e-3);
            // The error is within 4 σ of the reported covariance.
            assert!(
                off.abs() < 4.0 * l.covariance[1][1].sqrt() + 1e-3,
                "offset {off} vs σ {}",
                l.covariance[1][1].sqrt()
            );
            assert!(l.covariance[0][0] > 0.0 && l.covariance[1][1] > 0.0);
            assert!((l.length() - 79.0).abs() < 2.0, "length {}", l.length());
        }
        let speed = fit.plane.normal_speed_px_per_s();
        // σ of the speed here is ≈ 3 px/s (0.17 px noise, 400 events over 10 ms).
        assert!((speed - v).abs() < 10.0, "speed {speed}");
    }
}
