//! A detected line's supporting events as measurements at one instant.
//!
//! The solver wants point measurements of a line at one time (the time of the pose it refers
//! to), not events spread over a window while the edge moves. Each support event `(x, y, t_e)`
//! is transported along the line's normal motion given by its spatio-temporal plane: the line
//! `a·x + b·y + c(t) = 0` moves along its normal `(a, b)`, so the event moves by
//! `−(c(t) − c(t_e))·(a, b)`. Its signed distance to the line is unchanged by the transport,
//! which keeps what makes a raw (distorted) edge curved: fitting a lens model to these points
//! sees the curvature. Points are in raw pixels; undistort them with the camera model (see
//! [`DetectedLine::undistorted_at`]) when intrinsics are known.

use crate::events::detected_line::DetectedLine;

impl DetectedLine {
    /// The supporting events (raw pixels) transported to time `t_ns` along the line's normal
    /// motion, in support (time) order. Empty when the plane has no image line (an edge that
    /// does not move in the image plane cannot have a horizontal plane; see
    /// [`crate::events::detected_line::SpacetimePlane::line_at`]).
    pub fn support_at(&self, t_ns: i64) -> Vec<[f64; 2]> {
        let Some([a, b, c_t]) = self.plane.line_at(t_ns) else {
            return Vec::new();
        };
        self.support
            .iter()
            .filter_map(|e| {
                let [_, _, c_e] = self.plane.line_at(e.t_ns)?;
                let shift = c_t - c_e;
                Some([e.x as f64 - shift * a, e.y as f64 - shift * b])
            })
            .collect()
    }

    /// At most `max_points` points summarising [`DetectedLine::support_at`]: the support's
    /// extent along the line is cut into `max_points` equal bins and each non-empty bin gives
    /// one point, at the median of its events' coordinate along the line and the median of
    /// their signed distance to the line. Medians make a bin robust to a stray event and
    /// average the pixel quantisation (σ ≈ 0.29 px per event). Ordered along the line
    /// direction `(−b, a)`; deterministic (no sampling). Empty when `max_points` is 0 or there
    /// is no support.
    pub fn points_at(&self, t_ns: i64, max_points: usize) -> Vec<[f64; 2]> {
        let Some([a, b, c]) = self.plane.line_at(t_ns) else {
            return Vec::new();
        };
        let pts = self.support_at(t_ns);
        if max_points == 0 || pts.is_empty() {
            return Vec::new();
        }
        // (along, across) per point; the foot of the origin is −c·(a, b).
        let coords: Vec<[f64; 2]> = pts
            .iter()
            .map(|p| [-b * p[0] + a * p[1], a * p[0] + b * p[1] + c])
            .collect();
        let (lo, hi) = coords
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), q| {
                (lo.min(q[0]), hi.max(q[0]))
            });
        let bins = max_points.min(pts.len());
        let width = (hi - lo) / bins as f64;
        let mut binned: Vec<Vec<[f64; 2]>> = vec![Vec::new(); bins];
        for q in &coords {
            let k = if width > 0.0 {
                (((q[0] - lo) / width) as usize).min(bins - 1)
            } else {
                0
            };
            binned[k].push(*q);
        }
        let median = |v: &mut Vec<f64>| {
            v.sort_unstable_by(f64::total_cmp);
            let n = v.len();
            if n % 2 == 1 {
                v[n / 2]
            } else {
                (v[n / 2 - 1] + v[n / 2]) / 2.0
            }
        };
        binned
            .into_iter()
            .filter(|bin| !bin.is_empty())
            .map(|bin| {
                let s = median(&mut bin.iter().map(|q| q[0]).collect());
                let r = median(&mut bin.iter().map(|q| q[1]).collect());
                // Point at along = s, signed distance r: foot(−c·n) + s·dir + r·n.
                let d = r - c;
                [-b * s + a * d, a * s + b * d]
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use crate::events::LineParams;
    use crate::events::backprojection::fit_line;
    use crate::events::detected_line::{DetectedLine, SupportEvent};
    use crate::geometry::camera::{Camera, CameraModel};
    use nalgebra::Vector2;

    /// Events of the ideal-pixel line `x·cos θ + y·sin θ = ρ0 + v·t` over `t ∈ [0, 10 ms]`,
    /// mapped through `to_raw` and rounded to pixels, fitted into a [`DetectedLine`].
    fn moving_line(
        theta_deg: f64,
        rho0: f64,
        v: f64,
        half_len: f64,
        to_raw: impl Fn([f64; 2]) -> [f64; 2],
    ) -> DetectedLine {
        let (a, b) = (theta_deg.to_radians().cos(), theta_deg.to_radians().sin());
        let (t0, t1) = (0i64, 10_000_000i64);
        let cz = 300.0;
        let mut support = Vec::new();
        let mut pts = Vec::new();
        let n = 1200;
        for i in 0..n {
            let t_ns = t1 * i / n;
            let s = -half_len + 2.0 * half_len * ((i * 37) % n) as f64 / n as f64;
            let r = rho0 + v * t_ns as f64 * 1e-9;
            let raw = to_raw([a * r - b * s, b * r + a * s]);
            let (x, y) = (raw[0].round(), raw[1].round());
            support.push(SupportEvent {
                x: x as u16,
                y: y as u16,
                t_ns,
            });
            pts.push([x, y, cz * (t_ns - 5_000_000) as f64 * 1e-9]);
        }
        let params = LineParams::for_sensor(1280, 720);
        let fit = fit_line(&pts, 5_000_000, t0, t1, cz, &params).expect("a clean line fits");
        DetectedLine {
            index: 0,
            track_id: None,
            t_start_ns: t0,
            t_end_ns: t1,
            start: fit.start,
            end: fit.end,
            plane: fit.plane,
            support,
        }
    }

    fn rms_to(line: [f64; 3], pts: &[[f64; 2]]) -> f64 {
        let s: f64 = pts
            .iter()
            .map(|p| (line[0] * p[0] + line[1] * p[1] + line[2]).powi(2))
            .sum();
        (s / pts.len() as f64).sqrt()
    }

    #[test]
    fn support_is_transported_onto_the_line_at_the_requested_time() {
        // 400 px/s for 10 ms: the raw support spreads over 4 px across the line.
        let (th, rho0, v) = (35.0f64, 500.0, 400.0);
        let l = moving_line(th, rho0, v, 150.0, |p| p);
        let (a, b) = (th.to_radians().cos(), th.to_radians().sin());
        for t_ns in [0, 2_500_000, 10_000_000] {
            let truth = [a, b, -(rho0 + v * t_ns as f64 * 1e-9)];
            let moved = l.support_at(t_ns);
            assert_eq!(moved.len(), l.support.len());
            // Pixel rounding alone: RMS ≈ 0.29·|cos|+… ≤ 0.41 px.
            let rms = rms_to(truth, &moved);
            assert!(rms < 0.42, "t {t_ns}: rms {rms}");
            let raw: Vec<[f64; 2]> = l.support.iter().map(|e| [e.x as f64, e.y as f64]).collect();
            assert!(rms_to(truth, &raw) > 1.0, "untransported events are spread");
        }
    }

    #[test]
    fn points_at_are_few_even_deterministic_and_on_the_line() {
        let (th, rho0, v) = (-20.0f64, 400.0, -300.0);
        let l = moving_line(th, rho0, v, 200.0, |p| [p[0] + 300.0, p[1] + 600.0]);
        let (a, b) = (th.to_radians().cos(), th.to_radians().sin());
        let t_ns = 7_000_000;
        // The true line shifted by (300, 600).
        let truth = [a, b, -(rho0 + v * 7e-3) - 300.0 * a - 600.0 * b];
        let p = l.points_at(t_ns, 16);
        assert_eq!(p, l.points_at(t_ns, 16));
        assert_eq!(p.len(), 16);
        for q in &p {
            let d = truth[0] * q[0] + truth[1] * q[1] + truth[2];
            assert!(d.abs() < 0.35, "bin point {q:?} is {d} px off the line");
        }
        // Evenly spread along the line: consecutive points about 400/16 = 25 px apart.
        for w in p.windows(2) {
            let gap = (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]);
            assert!((gap - 25.0).abs() < 4.0, "gap {gap}");
        }
        assert!(l.points_at(t_ns, 0).is_empty());
        // Never more points than events, however many are asked for.
        let all = l.points_at(t_ns, 5000).len();
        assert!(all <= l.support.len() && all > l.support.len() / 2, "{all}");
    }

    #[test]
    fn undistorting_a_curved_raw_edge_gives_the_straight_line() {
        let cam = Camera::from_kalibr(
            "pinhole-radtan",
            &[600.0, 600.0, 640.0, 360.0, -0.30, 0.08, 0.001, -0.0005, 0.0],
        )
        .expect("valid radtan parameters");
        let distort = |p: [f64; 2]| {
            let d = cam.distort_pixel(&Vector2::new(p[0], p[1]));
            [d.x, d.y]
        };
        // An edge far from the centre, where the distortion bends it by several pixels.
        let (th, rho0, v) = (10.0f64, 1000.0, 200.0);
        let l = moving_line(th, rho0, v, 250.0, distort);
        let params = LineParams::for_sensor(1280, 720);
        let (a, b) = (th.to_radians().cos(), th.to_radians().sin());
        let t_ns = 5_000_000;
        let truth = [a, b, -(rho0 + v * 5e-3)];
        let u = l.undistorted_at(&cam, t_ns, &params).expect("undistorts");
        let ang = (u.coeffs[0] * truth[1] - u.coeffs[1] * truth[0])
            .abs()
            .asin()
            .to_degrees();
        let off = [u.endpoints[0], u.midpoint(), u.endpoints[1]]
            .iter()
            .map(|p| (truth[0] * p[0] + truth[1] * p[1] + truth[2]).abs())
            .fold(0.0, f64::max);
        assert!(ang < 0.05 && off < 0.1, "angle {ang}°, offset {off} px");
        assert!(u.length() > 450.0, "length {}", u.length());
        // The raw support at that time is curved: the best raw line misses by more.
        let raw = l.support_at(t_ns);
        let raw_rms = rms_to(l.plane.line_at(t_ns).expect("moving line"), &raw);
        assert!(raw_rms > 1.0, "raw rms {raw_rms}");
    }
}
