//! Step B: exact k nearest neighbours within a radius for event clouds, on a pixel grid.
//!
//! Events sit on integer pixels, so a cloud `(x, y, c_z·t)` is a stack of short columns, one
//! per pixel. Bucketing the points by cell (1 px by default) and sorting each cell by `z`
//! gives a search that a general k-d tree cannot match here: cells are visited in order of
//! their smallest possible distance to the query, within a cell points are scanned outwards in
//! `z` from the query's `z`, and both loops stop as soon as nothing closer than the current
//! k-th neighbour can follow. No allocation per query; each query touches a handful of cells.
//!
//! The result is exact and deterministic: the `k` points with the smallest squared distance,
//! ties broken by the smaller index, whatever the visiting order. The cell size grows for
//! clouds spread over a huge area, so the grid never has more than `max(4n, 2²⁰)` cells.
//!
//! Event clouds get a faster path: when every `x` and `y` is an integer and the cell is 1 px,
//! all points of a cell share their `(x, y)`, so the squared distance from a query to any of
//! them is exactly `dx² + dy² + dz²` with `(dx, dy)` the cell offset. Cells are then visited in
//! order of that exact `dx² + dy²` (not of a gap bound, which visits about twice as many cells)
//! and a cell's points are read from its contiguous `z` list alone, never from the point array.
//! The sums are the same `f32` operations in the same order as the general path, so both paths
//! return bit-identical results.
//!
//! Per query, the `k` best so far are kept sorted as integer keys (the bits of `(d², index)`,
//! exact for finite `d² ≥ 0`), so the insertion costs integer compares and no `memmove`; and
//! [`GridKnn::nearest_or_outlier`] can stop a query as soon as it is known to be a radius
//! outlier ([`OutlierStop`]), sparing the isolated noise events, which would otherwise visit
//! every cell within the radius, most of their search. On one dense 50 ms EVK4 window
//! (581 125 events, `examples/line_stages.rs`, machine load ≈ 14) that took the queries from
//! 447 to 339 ms of thread CPU time and the whole window from 914 to 789 ms, same neighbours.

/// A cloud bucketed by `(x, y)` cell, each cell sorted by `z`.
pub struct GridKnn {
    origin: [f32; 2],
    cell: f32,
    cols: usize,
    rows: usize,
    /// `start[c]..start[c + 1]` are cell `c`'s entries in `items` / `zs`.
    start: Vec<u32>,
    /// Point indices, by cell, then by `z`, then by index.
    items: Vec<u32>,
    /// `z` of `items`.
    zs: Vec<f32>,
    /// Every `x`, `y` is an integer and the cell is 1: the exact-offset path applies.
    integer_pixels: bool,
}

/// Stop a query early once it is known to be a radius outlier (see
/// [`GridKnn::nearest_or_outlier`]).
#[derive(Clone, Copy, Debug)]
pub struct OutlierStop {
    /// Squared radius of the outlier test.
    pub r2: f32,
    /// The query is an outlier when fewer than this many neighbours lie within `r2`.
    pub min_neighbours: usize,
}

/// Largest cell offset visited, per axis, beyond which a cell is never searched (radius
/// permitting): bounds the offset table.
const MAX_REACH: i64 = 64;

impl GridKnn {
    /// Buckets `points`. `None` for an empty cloud or non-finite coordinates.
    pub fn new(points: &[[f32; 3]]) -> Option<Self> {
        let n = points.len();
        if n == 0 || n >= u32::MAX as usize {
            return None;
        }
        let (mut lo, mut hi) = ([f32::INFINITY; 2], [f32::NEG_INFINITY; 2]);
        for p in points {
            if !(p[0].is_finite() && p[1].is_finite() && p[2].is_finite()) {
                return None;
            }
            for a in 0..2 {
                lo[a] = lo[a].min(p[a]);
                hi[a] = hi[a].max(p[a]);
            }
        }
        let max_cells = (4 * n).max(1 << 20) as f64;
        let area = ((hi[0] - lo[0]) as f64 + 1.0) * ((hi[1] - lo[1]) as f64 + 1.0);
        let cell = (area / max_cells).sqrt().max(1.0) as f32;
        let integer_pixels = cell == 1.0
            && points
                .iter()
                .all(|p| p[0] == p[0].trunc() && p[1] == p[1].trunc());
        let cols = ((hi[0] - lo[0]) / cell) as usize + 1;
        let rows = ((hi[1] - lo[1]) / cell) as usize + 1;
        let mut g = GridKnn {
            origin: lo,
            cell,
            cols,
            rows,
            start: vec![0; cols * rows + 1],
            items: Vec::with_capacity(n),
            zs: Vec::with_capacity(n),
            integer_pixels,
        };
        let cells: Vec<u32> = points.iter().map(|p| g.cell_of(p) as u32).collect();
        for &c in &cells {
            g.start[c as usize + 1] += 1;
        }
        for c in 0..cols * rows {
            g.start[c + 1] += g.start[c];
        }
        let mut fill = g.start.clone();
        g.items.resize(n, 0);
        for (i, &c) in cells.iter().enumerate() {
            g.items[fill[c as usize] as usize] = i as u32;
            fill[c as usize] += 1;
        }
        for c in 0..cols * rows {
            let r = g.start[c] as usize..g.start[c + 1] as usize;
            if r.len() > 1 {
                g.items[r].sort_unstable_by(|&a, &b| {
                    points[a as usize][2]
                        .total_cmp(&points[b as usize][2])
                        .then(a.cmp(&b))
                });
            }
        }
        g.zs = g.items.iter().map(|&i| points[i as usize][2]).collect();
        Some(g)
    }

    fn cell_xy(&self, p: &[f32; 3]) -> (usize, usize) {
        let cx = (((p[0] - self.origin[0]) / self.cell) as usize).min(self.cols - 1);
        let cy = (((p[1] - self.origin[1]) / self.cell) as usize).min(self.rows - 1);
        (cx, cy)
    }

    fn cell_of(&self, p: &[f32; 3]) -> usize {
        let (cx, cy) = self.cell_xy(p);
        cy * self.cols + cx
    }

    /// Cell offsets `(dx, dy)` reachable within `radius`, with the smallest squared distance
    /// from any point of the centre cell to any point of that cell, sorted by it (then by
    /// offset, for determinism). On integer pixels (see the module docs) that distance is the
    /// exact `dx² + dy²`.
    pub fn offsets(&self, radius: f64) -> Vec<(f32, i32, i32)> {
        let reach = ((radius / self.cell as f64).ceil() as i64 + 1).min(MAX_REACH);
        let mut v = Vec::new();
        for dy in -reach..=reach {
            for dx in -reach..=reach {
                let gap = |d: i64| {
                    if self.integer_pixels {
                        d.abs() as f64
                    } else {
                        (d.abs() - 1).max(0) as f64 * self.cell as f64
                    }
                };
                let lb = gap(dx).powi(2) + gap(dy).powi(2);
                if lb <= radius * radius {
                    v.push((lb as f32, dx as i32, dy as i32));
                }
            }
        }
        v.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
        v
    }

    /// The (at most) `k` nearest neighbours of point `i` (itself excluded) within squared
    /// radius `r2`, as `(squared distance, index)` sorted ascending (ties by index), into
    /// `out` (cleared first). `offsets` comes from [`GridKnn::offsets`] for the same radius.
    pub fn nearest(
        &self,
        points: &[[f32; 3]],
        i: usize,
        k: usize,
        r2: f32,
        offsets: &[(f32, i32, i32)],
        out: &mut Vec<(f32, u32)>,
    ) {
        out.clear();
        if k == 0 {
            return;
        }
        if self.integer_pixels {
            self.nearest_on_pixels(points[i], i, k, r2, offsets, None, out);
            return;
        }
        let q = points[i];
        let (cx, cy) = self.cell_xy(&q);
        let worst = |out: &Vec<(f32, u32)>| {
            if out.len() == k { out[k - 1].0 } else { r2 }
        };
        for &(lb, dx, dy) in offsets {
            if lb > worst(out) {
                break;
            }
            let (x, y) = (cx as i64 + dx as i64, cy as i64 + dy as i64);
            if x < 0 || y < 0 || x >= self.cols as i64 || y >= self.rows as i64 {
                continue;
            }
            let c = y as usize * self.cols + x as usize;
            let (a, b) = (self.start[c] as usize, self.start[c + 1] as usize);
            if a == b {
                continue;
            }
            let zs = &self.zs[a..b];
            let pos = zs.partition_point(|&z| z < q[2]);
            // Outwards in z from the query: below (lo) and above (hi).
            let (mut lo, mut hi) = (pos, pos);
            loop {
                let dz_lo = if lo > 0 {
                    q[2] - zs[lo - 1]
                } else {
                    f32::INFINITY
                };
                let dz_hi = if hi < zs.len() {
                    zs[hi] - q[2]
                } else {
                    f32::INFINITY
                };
                let (dz, j) = if dz_lo <= dz_hi {
                    if lo == 0 {
                        break;
                    }
                    lo -= 1;
                    (dz_lo, lo)
                } else {
                    hi += 1;
                    (dz_hi, hi - 1)
                };
                if lb + dz * dz > worst(out) {
                    break;
                }
                let item = self.items[a + j];
                if item as usize == i {
                    continue;
                }
                let p = points[item as usize];
                let d = [p[0] - q[0], p[1] - q[1], p[2] - q[2]];
                let d2 = d[0] * d[0] + d[1] * d[1] + d[2] * d[2];
                if d2 > r2 {
                    continue;
                }
                let key = (d2, item);
                if out.len() == k {
                    let last = out[k - 1];
                    if (key.0, key.1) >= (last.0, last.1) {
                        continue;
                    }
                    out.pop();
                }
                let at = out.partition_point(|e| (e.0, e.1) < (key.0, key.1));
                out.insert(at, key);
            }
        }
    }
}

impl GridKnn {
    /// The points of pixel `(x, y)` (indices and their `z`, sorted by `z`), empty outside the
    /// cloud's bounding box; `None` unless every point is on an integer pixel and the cell is
    /// 1 px (then a cell is exactly one pixel).
    pub fn pixel(&self, x: i64, y: i64) -> Option<(&[u32], &[f32])> {
        if !self.integer_pixels {
            return None;
        }
        let (cx, cy) = (x - self.origin[0] as i64, y - self.origin[1] as i64);
        if cx < 0 || cy < 0 || cx >= self.cols as i64 || cy >= self.rows as i64 {
            return Some((&[], &[]));
        }
        let c = cy as usize * self.cols + cx as usize;
        let r = self.start[c] as usize..self.start[c + 1] as usize;
        Some((&self.items[r.clone()], &self.zs[r]))
    }

    /// [`GridKnn::nearest`], but on integer pixels (see [`GridKnn::pixel`]) the search ends as
    /// soon as every cell that can hold a point within `stop.r2` has been read and fewer than
    /// `stop.min_neighbours` were found there: the query is a radius outlier, `out` holds what
    /// was found so far (sorted, but not the complete k nearest), and the return value is
    /// `true`. Otherwise `out` is exactly what
    /// [`GridKnn::nearest`] gives and the return value is `false`.
    #[allow(clippy::too_many_arguments)]
    pub fn nearest_or_outlier(
        &self,
        points: &[[f32; 3]],
        i: usize,
        k: usize,
        r2: f32,
        offsets: &[(f32, i32, i32)],
        stop: Option<OutlierStop>,
        out: &mut Vec<(f32, u32)>,
    ) -> bool {
        if !self.integer_pixels || k == 0 {
            self.nearest(points, i, k, r2, offsets, out);
            return false;
        }
        out.clear();
        self.nearest_on_pixels(points[i], i, k, r2, offsets, stop, out)
    }

    /// [`GridKnn::nearest`] on integer pixels: `offsets` carry the exact `dx² + dy²` of every
    /// point of their cell, so a point's squared distance is `lb + dz²`, the same `f32` sum
    /// `(dx² + dy²) + dz²` as the general path computes from the coordinates. `true` when
    /// `stop` ended it (see [`GridKnn::nearest_or_outlier`]).
    #[allow(clippy::too_many_arguments)]
    #[inline]
    fn nearest_on_pixels(
        &self,
        q: [f32; 3],
        i: usize,
        k: usize,
        r2: f32,
        offsets: &[(f32, i32, i32)],
        stop: Option<OutlierStop>,
        out: &mut Vec<(f32, u32)>,
    ) -> bool {
        let (cx, cy) = self.cell_xy(&q);
        let (cx, cy) = (cx as i64, cy as i64);
        let (cols, rows) = (self.cols as i64, self.rows as i64);
        // An offset in use has dx² + dy² = lb ≤ r2, so queries at least √r2 cells from the
        // border need no bounds check per cell.
        let reach = (r2.max(0.0).sqrt().ceil() as i64).min(MAX_REACH) + 1;
        let interior = cx >= reach && cy >= reach && cx + reach < cols && cy + reach < rows;
        let centre = cy * cols + cx;
        let start = &self.start;
        let cells = offsets.iter().filter_map(move |&(lb, dx, dy)| {
            let c = if interior {
                (centre + dy as i64 * cols + dx as i64) as usize
            } else {
                let (x, y) = (cx + dx as i64, cy + dy as i64);
                if x < 0 || y < 0 || x >= cols || y >= rows {
                    return None;
                }
                (y * cols + x) as usize
            };
            Some((lb, start[c] as usize, start[c + 1] as usize))
        });
        self.scan_pixel_cells(cells, q[2], i, k, r2, stop, out)
    }

    /// The search of [`GridKnn::nearest_on_pixels`] over cells `(lb, a, b)` given in
    /// ascending `lb`; `true` when `stop` ended it (see [`GridKnn::nearest_or_outlier`]).
    #[allow(clippy::too_many_arguments)]
    #[inline]
    fn scan_pixel_cells(
        &self,
        cells: impl Iterator<Item = (f32, usize, usize)>,
        qz: f32,
        i: usize,
        k: usize,
        r2: f32,
        stop: Option<OutlierStop>,
        out: &mut Vec<(f32, u32)>,
    ) -> bool {
        let mut worst = r2;
        // Until a cell beyond the outlier radius is reached, the outlier test is open.
        let mut test = stop;
        // Distances are finite and ≥ +0, so the bits of (d², index) as one u64 order exactly
        // like the tuple: integer compares, and the new entry shifts in from the end.
        let key = |e: (f32, u32)| (e.0.to_bits() as u64) << 32 | e.1 as u64;
        let offer = |d2: f32, item: u32, out: &mut Vec<(f32, u32)>, worst: &mut f32| {
            let kn = key((d2, item));
            if out.len() == k {
                if kn >= key(out[k - 1]) {
                    return;
                }
                out[k - 1] = (d2, item);
            } else {
                out.push((d2, item));
            }
            let mut j = out.len() - 1;
            while j > 0 && key(out[j - 1]) > kn {
                out.swap(j - 1, j);
                j -= 1;
            }
            if out.len() == k {
                *worst = out[k - 1].0;
            }
        };
        for (lb, a, b) in cells {
            if lb > worst {
                break;
            }
            if let Some(s) = test
                && lb > s.r2
            {
                // Every point within s.r2 has been offered (d² = lb + dz² ≥ lb).
                let m = s.min_neighbours;
                if m > 0 && !(out.len() >= m && out[m - 1].0 <= s.r2) {
                    return true;
                }
                test = None;
            }
            if a == b {
                continue;
            }
            if b == a + 1 {
                // One event on this pixel (the common case): no search.
                let dz = self.zs[a] - qz;
                let d2 = lb + dz * dz;
                let item = self.items[a];
                if d2 <= worst && item as usize != i {
                    offer(d2, item, out, &mut worst);
                }
                continue;
            }
            let zs = &self.zs[a..b];
            let pos = zs.partition_point(|&z| z < qz);
            let (mut lo, mut hi) = (pos, pos);
            loop {
                let dz_lo = if lo > 0 {
                    qz - zs[lo - 1]
                } else {
                    f32::INFINITY
                };
                let dz_hi = if hi < zs.len() {
                    zs[hi] - qz
                } else {
                    f32::INFINITY
                };
                let (dz, j) = if dz_lo <= dz_hi {
                    if lo == 0 {
                        break;
                    }
                    lo -= 1;
                    (dz_lo, lo)
                } else {
                    hi += 1;
                    (dz_hi, hi - 1)
                };
                let d2 = lb + dz * dz;
                if d2 > worst {
                    break;
                }
                let item = self.items[a + j];
                if item as usize == i {
                    continue;
                }
                offer(d2, item, out, &mut worst);
            }
        }
        false
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Brute force: the k smallest (d², index) within r², self excluded.
    fn brute(points: &[[f32; 3]], i: usize, k: usize, r2: f32) -> Vec<(f32, u32)> {
        let q = points[i];
        let mut v: Vec<(f32, u32)> = points
            .iter()
            .enumerate()
            .filter(|(j, _)| *j != i)
            .map(|(j, p)| {
                let d = [p[0] - q[0], p[1] - q[1], p[2] - q[2]];
                (d[0] * d[0] + d[1] * d[1] + d[2] * d[2], j as u32)
            })
            .filter(|e| e.0 <= r2)
            .collect();
        v.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        v.truncate(k);
        v
    }

    #[test]
    fn matches_brute_force_on_events_and_on_off_grid_points() {
        let mut s = 12345u64;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 40) as f32 / (1u64 << 24) as f32
        };
        // Integer pixels with duplicates (events), and arbitrary reals (negative too).
        let events: Vec<[f32; 3]> = (0..3000)
            .map(|_| {
                [
                    (rnd() * 40.0).floor(),
                    (rnd() * 30.0).floor(),
                    rnd() * 20.0 - 10.0,
                ]
            })
            .collect();
        let reals: Vec<[f32; 3]> = (0..2000)
            .map(|_| [rnd() * 300.0 - 150.0, rnd() * 7.0, rnd() * 3.0])
            .collect();
        let mut out = Vec::new();
        for (pts, k, r) in [(&events, 16, 5.0), (&events, 5, 1.5), (&reals, 12, 30.0)] {
            let g = GridKnn::new(pts).expect("finite cloud");
            let offs = g.offsets(r);
            for i in (0..pts.len()).step_by(7) {
                g.nearest(pts, i, k, (r * r) as f32, &offs, &mut out);
                assert_eq!(out, brute(pts, i, k, (r * r) as f32), "point {i}");
            }
        }
    }

    #[test]
    fn outlier_stop_only_ends_outlier_queries_and_changes_nothing_else() {
        let mut s = 99u64;
        let mut rnd = || {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (s >> 40) as f32 / (1u64 << 24) as f32
        };
        // A dense block of pixels with duplicates and a sparse scatter (outliers).
        let mut pts: Vec<[f32; 3]> = (0..3000)
            .map(|_| [(rnd() * 30.0).floor(), (rnd() * 20.0).floor(), rnd() * 20.0])
            .collect();
        pts.extend((0..300).map(|_| {
            [
                (rnd() * 300.0).floor(),
                (rnd() * 200.0).floor(),
                rnd() * 20.0,
            ]
        }));
        let g = GridKnn::new(&pts).expect("finite cloud");
        let (k, r2) = (16, 25.0);
        let offs = g.offsets(5.0);
        let stop = OutlierStop {
            r2: 9.0,
            min_neighbours: 3,
        };
        let (mut want, mut got) = (Vec::new(), Vec::new());
        let (mut outliers, mut stopped_n) = (0, 0);
        for i in 0..pts.len() {
            let bf = brute(&pts, i, k, r2);
            g.nearest(&pts, i, k, r2, &offs, &mut want);
            assert_eq!(want, bf, "point {i}");
            assert!(!g.nearest_or_outlier(&pts, i, k, r2, &offs, None, &mut got));
            assert_eq!(got, want, "point {i}");
            let is_outlier = !(want.len() >= 3 && want[2].0 <= 9.0);
            let stopped = g.nearest_or_outlier(&pts, i, k, r2, &offs, Some(stop), &mut got);
            outliers += is_outlier as usize;
            stopped_n += stopped as usize;
            if stopped {
                assert!(is_outlier, "point {i}");
                // Everything within the outlier radius was found, and it is too little.
                let close: Vec<_> = want.iter().filter(|e| e.0 <= 9.0).copied().collect();
                assert!(close.len() < 3, "point {i}");
                assert_eq!(&got[..close.len()], &close[..], "point {i}");
            } else {
                assert_eq!(got, want, "point {i}");
            }
        }
        assert!(
            outliers > 100 && stopped_n > 100,
            "{outliers} outliers, {stopped_n} stopped"
        );
    }

    #[test]
    fn one_pixel_stack_is_searched_in_bounded_steps() {
        let pts: Vec<[f32; 3]> = (0..100_000).map(|i| [3.0, 4.0, i as f32 * 1e-4]).collect();
        let g = GridKnn::new(&pts).expect("finite cloud");
        let offs = g.offsets(5.0);
        let mut out = Vec::new();
        g.nearest(&pts, 50_000, 4, 25.0, &offs, &mut out);
        assert_eq!(out, brute(&pts, 50_000, 4, 25.0));
        assert!(GridKnn::new(&[[f32::NAN, 0.0, 0.0]]).is_none());
        let (items, zs) = g.pixel(3, 4).expect("integer pixels");
        assert_eq!((items.len(), zs[0], items[0]), (100_000, 0.0, 0));
        assert!(g.pixel(2, 4).expect("integer pixels").0.is_empty());
        let reals = GridKnn::new(&[[0.5, 0.0, 0.0], [3.0, 1.0, 0.0]]).expect("finite cloud");
        assert!(reals.pixel(0, 0).is_none());
    }
}
