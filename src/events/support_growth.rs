//! Guided support growth: every event of the window close to a candidate's moving line joins
//! its support, along the line for as long as the support stays contiguous; then the line is
//! refitted.
//!
//! Region growing (step B) needs well-defined local normals, so a slow, low-contrast edge — a
//! steep, sparse spatio-temporal plane — often yields only a fragment of its length; and the
//! angle of a short fragment is poorly determined (σ_θ ∝ L^(−3/2)). Once a fragment's moving
//! line `a·x + b·y + c₀ + c₁·z = 0` is known, the rest of the edge is easy to find without
//! normals: the events whose spatial residual to that line at their own time is within a
//! tolerance. Walking outwards along the line in steps of [`STEP_PX`] and stopping at the
//! first gap longer than `max_gap_px` keeps the grown line on one physical edge; a step is only
//! taken when it holds [`CONTRAST`] times the events of the quieter of two parallel side
//! bands (background activity is uniform, an edge is not), so lines never grow through
//! noise. The robust refit ([`fit_line`]) trims what does not belong. A candidate that grows by
//! no step is left as it is. Events are read from the k-NN grid's
//! per-pixel, time-sorted lists ([`GridKnn::pixel`]), so each visited pixel costs one binary
//! search.

use crate::events::backprojection::fit_line;
use crate::events::grid_knn::GridKnn;
use crate::events::line_merging::Candidate;
use crate::events::params::LineParams;

/// Length of one outward step along the line (px).
pub const STEP_PX: f64 = 32.0;

/// A growth step needs this many times the events of the quieter side band.
const CONTRAST: usize = 4;

/// A growth step needs at least this many events.
const MIN_STEP_EVENTS: usize = 8;

/// Offset of the side bands from the line, in tolerances (far enough that the edge's own
/// events do not fall into them).
const SIDE_BANDS: f64 = 3.0;

/// Longest growth beyond the fragment, per end (px); bounds the work per line.
const MAX_GROWTH_PX: f64 = 2048.0;

/// The window a candidate lives in: its cloud, the cloud's grid and the time span.
pub struct GrowthContext<'a> {
    /// Cloud points `[x, y, c_z·(t − t_ref)]` (integer pixels).
    pub points: &'a [[f32; 3]],
    /// The cloud's grid (must have integer pixels, see [`GridKnn::pixel`]).
    pub grid: &'a GridKnn,
    /// Chunk index of each cloud point.
    pub event_of: &'a dyn Fn(u32) -> usize,
    /// `z` range of the window (cloud units).
    pub z_range: [f64; 2],
    /// Sensor size (px).
    pub size: [u32; 2],
    /// `t_ref`, window start and end (ns), `c_z` (px/s): as for [`fit_line`].
    pub t_ref_ns: i64,
    /// Window start (ns).
    pub t_start_ns: i64,
    /// Window end (ns).
    pub t_end_ns: i64,
    /// `c_z` (px/s).
    pub time_scale_px_per_s: f64,
}

/// The candidate with its support replaced by all window events within the tolerance
/// `min(thickness_px, inlier_sigmas · max(rms, 0.3))` of its moving line, over the contiguous
/// stretch containing the fragment, refitted. `None` when the grid has no per-pixel lists or
/// the refit fails (keep the candidate as it is).
pub fn grow_support(
    cand: &Candidate,
    ctx: &GrowthContext<'_>,
    params: &LineParams,
) -> Option<Candidate> {
    let pl = &cand.fit.plane;
    let [nx, ny, nz] = pl.normal;
    let h = nx.hypot(ny);
    if h < 1e-6 || cand.points.is_empty() {
        return None;
    }
    // Image line frame: u along the normal (a, b), s along (−b, a); the line at z sits at
    // u(z) = −(c₁·z + c₀), with a = nx/h, c₁ = nz/h, c₀ = offset/h.
    let (a, b, c1, c0) = (nx / h, ny / h, nz / h, pl.offset / h);
    let tol = params
        .thickness_px
        .min(params.inlier_sigmas * pl.rms.max(0.3));
    let u_at = |z: f64| -(c1 * z + c0);
    let (u_a, u_b) = (u_at(ctx.z_range[0]), u_at(ctx.z_range[1]));
    let u_band0 = [u_a.min(u_b) - tol, u_a.max(u_b) + tol];
    let along = |p: &[f64; 3]| -b * p[0] + a * p[1];
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for p in &cand.points {
        let s = along(p);
        lo = lo.min(s);
        hi = hi.max(s);
    }
    // Events with s in [s0, s1) within tol of the line shifted by `shift` along its normal,
    // at their own time: (s, item).
    let scan = |s0: f64, s1: f64, shift: f64, out: &mut Vec<(f64, u32)>| -> Option<()> {
        let u_band = [u_band0[0] + shift, u_band0[1] + shift];
        let c0 = c0 - shift;
        let corners = [
            (s0, u_band[0]),
            (s0, u_band[1]),
            (s1, u_band[0]),
            (s1, u_band[1]),
        ];
        let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for (s, u) in corners {
            let (x, y) = (a * u - b * s, b * u + a * s);
            x0 = x0.min(x);
            x1 = x1.max(x);
            y0 = y0.min(y);
            y1 = y1.max(y);
        }
        let xs = (x0.floor().max(0.0) as i64)..=(x1.ceil().min(ctx.size[0] as f64 - 1.0) as i64);
        let ys = (y0.floor().max(0.0) as i64)..=(y1.ceil().min(ctx.size[1] as f64 - 1.0) as i64);
        for y in ys {
            for x in xs.clone() {
                let (xf, yf) = (x as f64, y as f64);
                let (s, u) = (-b * xf + a * yf, a * xf + b * yf);
                if s < s0 || s >= s1 || u < u_band[0] || u > u_band[1] {
                    continue;
                }
                let (items, zs) = ctx.grid.pixel(x, y)?;
                if items.is_empty() {
                    continue;
                }
                // |u + c₀ + c₁·z| ≤ tol ⇔ z in [zl, zh] (or every z when the line is still).
                let (zl, zh) = if c1.abs() > 1e-12 {
                    let (p, q) = ((-tol - u - c0) / c1, (tol - u - c0) / c1);
                    (p.min(q), p.max(q))
                } else if (u + c0).abs() <= tol {
                    (f64::NEG_INFINITY, f64::INFINITY)
                } else {
                    continue;
                };
                let i0 = zs.partition_point(|&z| (z as f64) < zl);
                let i1 = zs.partition_point(|&z| (z as f64) <= zh);
                for &it in &items[i0..i1.max(i0)] {
                    out.push((s, it));
                }
            }
        }
        Some(())
    };
    let mut found: Vec<(f64, u32)> = Vec::new();
    scan(lo, hi + 1e-9, 0.0, &mut found)?;
    let fragment = found.len();
    // Grow each end while the support stays contiguous.
    let gap = params.max_gap_px;
    let mut chunk: Vec<(f64, u32)> = Vec::new();
    for dir in [1.0f64, -1.0] {
        let mut edge = if dir > 0.0 { hi } else { lo };
        let start = edge;
        while (edge - start).abs() < MAX_GROWTH_PX {
            chunk.clear();
            let (s0, s1) = if dir > 0.0 {
                (edge + 1e-9, edge + STEP_PX)
            } else {
                (edge - STEP_PX, edge - 1e-9)
            };
            scan(s0, s1, 0.0, &mut chunk)?;
            // The step must stand out from the background: at least CONTRAST times the
            // events of the quieter of two parallel bands beside it (noise is uniform; an
            // edge is not), and MIN_STEP_EVENTS.
            let (mut left, mut right) = (Vec::new(), Vec::new());
            scan(s0, s1, -SIDE_BANDS * tol, &mut left)?;
            scan(s0, s1, SIDE_BANDS * tol, &mut right)?;
            let control = left.len().min(right.len());
            if chunk.len() < MIN_STEP_EVENTS.max(CONTRAST * control) {
                break;
            }
            chunk.sort_by(|p, q| (dir * p.0).total_cmp(&(dir * q.0)).then(p.1.cmp(&q.1)));
            let mut reached = edge;
            for &(s, it) in &chunk {
                if (s - reached).abs() > gap {
                    break;
                }
                reached = s;
                found.push((s, it));
            }
            // Stop unless the accepted run came within a gap of the step's far end.
            if (reached - edge).abs() < STEP_PX - gap {
                break;
            }
            edge = reached;
        }
    }
    if found.len() == fragment {
        return None;
    }
    found.sort_unstable_by_key(|p| p.1);
    found.dedup_by(|p, q| p.1 == q.1);
    if found.len() < params.min_support {
        return None;
    }
    let pts: Vec<[f64; 3]> = found
        .iter()
        .map(|&(_, it)| {
            let p = ctx.points[it as usize];
            [p[0] as f64, p[1] as f64, p[2] as f64]
        })
        .collect();
    let evs: Vec<usize> = found.iter().map(|&(_, it)| (ctx.event_of)(it)).collect();
    let f = fit_line(
        &pts,
        ctx.t_ref_ns,
        ctx.t_start_ns,
        ctx.t_end_ns,
        ctx.time_scale_px_per_s,
        params,
    )?;
    Some(Candidate::from_fit(&pts, &evs, f))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A vertical edge `x = 100 + 200·t` (t in s, 20 ms window) over rows 40..360, one event
    /// per pixel crossing, plus uniform background; returns the cloud (c_z = 1000 px/s).
    fn edge_cloud(with_edge_rows: std::ops::Range<u16>) -> (Vec<[f32; 3]>, Vec<u32>) {
        let mut pts = Vec::new();
        for row in with_edge_rows {
            for step in 0..4u16 {
                let x = 100 + step;
                // Time the edge reaches column x (plus a deterministic sub-ms jitter).
                let t = (x as f64 - 100.0 + 0.5) / 200.0 + ((row * 7 % 13) as f64 - 6.0) * 1e-5;
                pts.push([x as f32, row as f32, (1000.0 * (t - 0.01)) as f32]);
            }
        }
        let mut s = 7u64;
        for _ in 0..3000 {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let x = (s >> 33) % 400;
            let y = (s >> 13) % 400;
            let t = ((s >> 45) % 20_000) as f64 * 1e-6;
            pts.push([x as f32, y as f32, (1000.0 * (t - 0.01)) as f32]);
        }
        let idx = (0..pts.len() as u32).collect();
        (pts, idx)
    }

    fn grow(pts: &[[f32; 3]], fragment: &[u32]) -> Option<Candidate> {
        let params = LineParams::for_sensor(400, 400);
        let grid = GridKnn::new(pts).expect("finite cloud");
        let event_of = |i: u32| i as usize;
        let ctx = GrowthContext {
            points: pts,
            grid: &grid,
            event_of: &event_of,
            z_range: [-10.0, 10.0],
            size: [400, 400],
            t_ref_ns: 10_000_000,
            t_start_ns: 0,
            t_end_ns: 20_000_000,
            time_scale_px_per_s: 1000.0,
        };
        let p: Vec<[f64; 3]> = fragment
            .iter()
            .map(|&i| pts[i as usize].map(|v| v as f64))
            .collect();
        let e: Vec<usize> = fragment.iter().map(|&i| i as usize).collect();
        let f = fit_line(&p, 10_000_000, 0, 20_000_000, 1000.0, &params).expect("fragment fit");
        let cand = Candidate::from_fit(&p, &e, f);
        grow_support(&cand, &ctx, &params)
    }

    #[test]
    fn a_fragment_grows_to_the_whole_edge_and_not_into_noise() {
        let (pts, idx) = edge_cloud(40..360);
        // The fragment: edge events of rows 180..220 (4 per row, first in the cloud).
        let fragment: Vec<u32> = idx[(180 - 40) * 4..(220 - 40) * 4].to_vec();
        let g = grow(&pts, &fragment).expect("the fragment grows");
        let len = g.fit.start.length();
        assert!((len - 319.0).abs() < 8.0, "grown length {len}");
        let edge_events = g.events.iter().filter(|&&e| e < 320 * 4).count();
        assert!(edge_events >= 1200, "{edge_events} edge events");
        assert!(
            g.events.len() - edge_events < 60,
            "{} events",
            g.events.len()
        );
        // x = 100 + 200 t: the line stays vertical.
        assert!(
            g.fit.start.coeffs[1].abs() < 2e-3,
            "{:?}",
            g.fit.start.coeffs
        );
        // The whole edge is the fragment: nothing to grow into.
        let (pts, idx) = edge_cloud(180..220);
        assert!(grow(&pts, &idx[..160]).is_none());
    }
}
