//! Step B, second half: merging the fitted planes of one line that region growing split into
//! fragments (noisy windows break the growing front; corners cut it).
//!
//! Two candidates are merged when their image lines are within `merge_angle_deg` at mid-window,
//! each one's support centroid lies within `3·max(rms)` of the other's plane, the gap between
//! their extents along the line is at most `max_merge_gap_px`, and the plane refitted to the union is
//! as good as the worse of the two (`rms ≤ 1.25·max(rms)`). Pairs are tried best-first
//! (smallest angle) and the pass repeats until nothing merges, so the result does not depend on
//! the fragments' order in memory.
//!
//! A short candidate lying inside a longer one ([`drop_shadows`]) — both ends within
//! `2·thickness_px` of the longer line at the window's start and at its end, its extent inside
//! the longer one's — is a second, weaker plane of the same edge (a later threshold crossing, a
//! fragment whose refit did not merge): it is dropped, so an edge is measured once, by its
//! longest, best-determined line.

use crate::events::backprojection::{LineFit, fit_line};
use crate::events::detected_line::ImageLine;
use crate::events::params::LineParams;

/// One line candidate: its support (cloud points and event indices) and its fit.
#[derive(Clone, Debug)]
pub struct Candidate {
    /// Support points `[x, y, c_z·(t − t_ref)]` (inliers only).
    pub points: Vec<[f64; 3]>,
    /// Chunk index of each support point's event.
    pub events: Vec<usize>,
    /// The fit.
    pub fit: LineFit,
}

impl Candidate {
    /// A candidate from a fit of `points`, keeping only the fit's inliers.
    pub fn from_fit(points: &[[f64; 3]], events: &[usize], fit: LineFit) -> Self {
        let keep = |i: &usize| fit.inliers[*i];
        let idx: Vec<usize> = (0..points.len()).filter(keep).collect();
        let mut fit = fit;
        fit.inliers = vec![true; idx.len()];
        Candidate {
            points: idx.iter().map(|&i| points[i]).collect(),
            events: idx.iter().map(|&i| events[i]).collect(),
            fit,
        }
    }

    fn centroid(&self) -> [f64; 3] {
        let n = self.points.len() as f64;
        let mut c = [0.0; 3];
        for p in &self.points {
            for k in 0..3 {
                c[k] += p[k] / n;
            }
        }
        c
    }

    fn plane_distance(&self, q: [f64; 3]) -> f64 {
        let n = self.fit.plane.normal;
        n[0] * q[0] + n[1] * q[1] + n[2] * q[2] + self.fit.plane.offset
    }

    fn extent_along(&self, dir: [f64; 2]) -> [f64; 2] {
        let mut lo = f64::INFINITY;
        let mut hi = f64::NEG_INFINITY;
        for p in &self.points {
            let s = dir[0] * p[0] + dir[1] * p[1];
            lo = lo.min(s);
            hi = hi.max(s);
        }
        [lo, hi]
    }
}

/// Merges fragments of the same line (see the module docs).
pub fn merge_fragments(
    mut cands: Vec<Candidate>,
    t_ref_ns: i64,
    t_start_ns: i64,
    t_end_ns: i64,
    time_scale_px_per_s: f64,
    params: &LineParams,
) -> Vec<Candidate> {
    let cos_merge = params.merge_angle_deg.to_radians().cos();
    loop {
        let cents: Vec<[f64; 3]> = cands.iter().map(Candidate::centroid).collect();
        let mut pairs: Vec<(f64, usize, usize)> = Vec::new();
        for i in 0..cands.len() {
            for j in i + 1..cands.len() {
                let (a, b) = (&cands[i].fit.start.coeffs, &cands[j].fit.start.coeffs);
                let dot = a[0] * b[0] + a[1] * b[1];
                if dot.abs() < cos_merge {
                    continue;
                }
                let tol = 3.0 * cands[i].fit.plane.rms.max(cands[j].fit.plane.rms).max(0.3);
                if cands[i].plane_distance(cents[j]).abs() > tol
                    || cands[j].plane_distance(cents[i]).abs() > tol
                {
                    continue;
                }
                let dir = cands[i].fit.start.direction();
                let (ei, ej) = (cands[i].extent_along(dir), cands[j].extent_along(dir));
                let gap = (ej[0] - ei[1]).max(ei[0] - ej[1]);
                if gap > params.max_merge_gap_px.max(params.max_gap_px) {
                    continue;
                }
                pairs.push((1.0 - dot.abs(), i, j));
            }
        }
        pairs.sort_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)).then(x.2.cmp(&y.2)));
        let mut merged_any = false;
        let mut used = vec![false; cands.len()];
        let mut replacement: Vec<Option<Candidate>> = vec![None; cands.len()];
        for &(_, i, j) in &pairs {
            if used[i] || used[j] {
                continue;
            }
            let mut pts = cands[i].points.clone();
            pts.extend_from_slice(&cands[j].points);
            let mut evs = cands[i].events.clone();
            evs.extend_from_slice(&cands[j].events);
            let Some(f) = fit_line(
                &pts,
                t_ref_ns,
                t_start_ns,
                t_end_ns,
                time_scale_px_per_s,
                params,
            ) else {
                continue;
            };
            let worse = cands[i].fit.plane.rms.max(cands[j].fit.plane.rms);
            if f.plane.rms > 1.25 * worse.max(0.2) {
                continue;
            }
            used[i] = true;
            used[j] = true;
            replacement[i] = Some(Candidate::from_fit(&pts, &evs, f));
            merged_any = true;
        }
        if !merged_any {
            return cands;
        }
        cands = cands
            .into_iter()
            .enumerate()
            .filter_map(|(k, c)| match (used[k], replacement[k].take()) {
                (true, Some(r)) => Some(r),
                (true, None) => None,
                (false, _) => Some(c),
            })
            .collect();
    }
}

/// Drops candidates that are shadows of a longer one (see the module docs). Candidates are
/// compared longest first (ties by order), so the result does not depend on memory order
/// beyond ties.
pub fn drop_shadows(cands: Vec<Candidate>, params: &LineParams) -> Vec<Candidate> {
    let tol = 2.0 * params.thickness_px;
    let cos_merge = params.merge_angle_deg.to_radians().cos();
    let mut order: Vec<usize> = (0..cands.len()).collect();
    let len = |c: &Candidate| c.fit.start.length().max(c.fit.end.length());
    order.sort_by(|&i, &j| len(&cands[j]).total_cmp(&len(&cands[i])).then(i.cmp(&j)));
    let inside = |short: &ImageLine, long: &ImageLine| {
        let (a, b) = (short.coeffs, long.coeffs);
        if (a[0] * b[0] + a[1] * b[1]).abs() < cos_merge {
            return false;
        }
        let dir = long.direction();
        let s = |p: [f64; 2]| dir[0] * p[0] + dir[1] * p[1];
        let (l0, l1) = (s(long.endpoints[0]), s(long.endpoints[1]));
        let (lo, hi) = (l0.min(l1) - tol, l0.max(l1) + tol);
        short
            .endpoints
            .iter()
            .all(|&p| (b[0] * p[0] + b[1] * p[1] + b[2]).abs() <= tol && s(p) >= lo && s(p) <= hi)
    };
    let mut keep = vec![true; cands.len()];
    for (n, &i) in order.iter().enumerate() {
        for &j in &order[n + 1..] {
            if keep[j]
                && keep[i]
                && inside(&cands[j].fit.start, &cands[i].fit.start)
                && inside(&cands[j].fit.end, &cands[i].fit.end)
            {
                keep[j] = false;
            }
        }
    }
    cands
        .into_iter()
        .zip(keep)
        .filter_map(|(c, k)| k.then_some(c))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A candidate on the moving line `x = x0 + 100·t` over rows `rows` (20 ms, c_z 1000).
    fn cand(x0: f64, rows: std::ops::Range<u32>) -> Candidate {
        let p = LineParams::for_sensor(640, 480);
        let mut pts = Vec::new();
        for (k, row) in rows.enumerate() {
            for j in 0..2 {
                let t = (k % 7) as f64 * 0.0025 + j as f64 * 0.001;
                let jitter = ((k * 5 + j) % 3) as f64 * 0.2 - 0.2;
                pts.push([x0 + 100.0 * t + jitter, row as f64, 1000.0 * (t - 0.01)]);
            }
        }
        let ev: Vec<usize> = (0..pts.len()).collect();
        let f = fit_line(&pts, 10_000_000, 0, 20_000_000, 1000.0, &p).expect("line fit");
        Candidate::from_fit(&pts, &ev, f)
    }

    #[test]
    fn a_short_line_inside_a_longer_one_is_dropped_a_parallel_one_is_kept() {
        let p = LineParams::for_sensor(640, 480);
        let long = cand(100.0, 50..350);
        let shadow = cand(101.0, 120..180);
        let parallel = cand(112.0, 120..180);
        let out = drop_shadows(vec![shadow, long, parallel], &p);
        assert_eq!(out.len(), 2);
        let xs: Vec<f64> = out.iter().map(|c| c.fit.start.midpoint()[0]).collect();
        assert!(
            (xs[0] - 100.0).abs() < 1.0 && (xs[1] - 112.0).abs() < 1.0,
            "{xs:?}"
        );
        assert!(out[0].fit.start.length() > 250.0);
    }
}
