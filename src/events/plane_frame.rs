//! Step C: a spatio-temporal plane's own 2-D frame, and the robust plane fit behind it.
//!
//! For a plane with unit normal `n = (n_x, n_y, n_z)` through centroid `c`, the axes are
//! `e_u = (−n_y, n_x, 0)/‖(n_x, n_y)‖` — the image line's direction, the same at every time —
//! and `e_w = n × e_u`, the in-plane direction along which the line moves in time. A support
//! point `q` maps to `(u, w) = (e_u·(q−c), e_w·(q−c))`. In this layout the swept line is an
//! axis-aligned band: collinear pieces separate along `u`, and the window's start and end lines
//! are the band's `w` boundaries.

use crate::events::segmentation::Moments;

/// A plane with its in-plane frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlaneFrame {
    /// Unit normal.
    pub normal: [f64; 3],
    /// Centroid of the fitted points (origin of the frame).
    pub origin: [f64; 3],
    /// In-plane axis along the image line.
    pub e_u: [f64; 3],
    /// In-plane axis across it (along the motion in time).
    pub e_w: [f64; 3],
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn sub(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] - b[0], a[1] - b[1], a[2] - b[2]]
}

impl PlaneFrame {
    /// The frame of the plane `(normal, origin)`, or `None` when the plane is (nearly)
    /// perpendicular to the time axis (`‖(n_x, n_y)‖ < 1e-6`): it holds no image line.
    pub fn new(normal: [f64; 3], origin: [f64; 3]) -> Option<Self> {
        let s = normal[0].hypot(normal[1]);
        if s < 1e-6 {
            return None;
        }
        let e_u = [-normal[1] / s, normal[0] / s, 0.0];
        let e_w = [
            normal[1] * e_u[2] - normal[2] * e_u[1],
            normal[2] * e_u[0] - normal[0] * e_u[2],
            normal[0] * e_u[1] - normal[1] * e_u[0],
        ];
        Some(PlaneFrame {
            normal,
            origin,
            e_u,
            e_w,
        })
    }

    /// `(u, w)` of a point in the plane frame.
    pub fn project(&self, q: [f64; 3]) -> [f64; 2] {
        let d = sub(q, self.origin);
        [dot(d, self.e_u), dot(d, self.e_w)]
    }

    /// Signed distance of `q` to the plane.
    pub fn distance(&self, q: [f64; 3]) -> f64 {
        dot(sub(q, self.origin), self.normal)
    }

    /// Total-least-squares fit of `points`, then `rounds` of rejecting points beyond
    /// `sigmas · max(σ̂, floor)` (σ̂ = 1.4826·MAD of the distances) and refitting.
    ///
    /// Returns the frame and the inlier mask, or `None` when fewer than 3 points remain or the
    /// fit is degenerate.
    pub fn fit_robust(
        points: &[[f64; 3]],
        sigmas: f64,
        floor: f64,
        rounds: usize,
    ) -> Option<(PlaneFrame, Vec<bool>)> {
        let mut inlier = vec![true; points.len()];
        let mut frame = fit_masked(points, &inlier)?;
        let mut dist = Vec::with_capacity(points.len());
        for _ in 0..rounds {
            dist.clear();
            dist.extend(points.iter().map(|&q| frame.distance(q).abs()));
            let mut sorted: Vec<f64> = dist.clone();
            let mid = sorted.len() / 2;
            sorted.select_nth_unstable_by(mid, f64::total_cmp);
            let sigma = (1.4826 * sorted[mid]).max(floor);
            let mut changed = false;
            for (m, &d) in inlier.iter_mut().zip(&dist) {
                let keep = d <= sigmas * sigma;
                changed |= keep != *m;
                *m = keep;
            }
            if !changed {
                break;
            }
            frame = fit_masked(points, &inlier)?;
        }
        Some((frame, inlier))
    }
}

fn fit_masked(points: &[[f64; 3]], mask: &[bool]) -> Option<PlaneFrame> {
    let first = points.iter().zip(mask).find(|(_, m)| **m)?.0;
    let mut mom = Moments::new(*first);
    for (q, _) in points.iter().zip(mask).filter(|(_, m)| **m) {
        mom.add(*q);
    }
    let (n, c) = mom.plane()?;
    PlaneFrame::new(n, c)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_axes_are_orthonormal_and_in_plane() {
        let n = [0.6, 0.0, 0.8];
        let f = PlaneFrame::new(n, [1.0, 2.0, 3.0]).unwrap();
        for (a, b) in [(f.e_u, f.e_w), (f.e_u, n), (f.e_w, n)] {
            assert!(dot(a, b).abs() < 1e-12);
        }
        assert!((dot(f.e_w, f.e_w) - 1.0).abs() < 1e-12);
        assert_eq!(f.project([1.0, 2.0, 3.0]), [0.0, 0.0]);
        assert!(PlaneFrame::new([0.0, 0.0, 1.0], [0.0; 3]).is_none());
    }

    #[test]
    fn robust_fit_ignores_outliers() {
        let mut pts = vec![];
        for i in 0..30 {
            for j in 0..10 {
                pts.push([i as f64, j as f64, 0.5 * i as f64]);
            }
        }
        // 20 events 4–6 px off the plane (e.g. a neighbouring edge's events).
        for k in 0..20 {
            let x = k as f64;
            pts.push([x, 3.0, 0.5 * x + 5.0 + (k % 3) as f64]);
        }
        let (f, inl) = PlaneFrame::fit_robust(&pts, 3.0, 0.2, 5).unwrap();
        let want = [0.5 / 1.25f64.sqrt(), 0.0, -1.0 / 1.25f64.sqrt()];
        assert!(dot(f.normal, want).abs() > 1.0 - 1e-9, "{:?}", f.normal);
        assert_eq!(inl.iter().filter(|m| !**m).count(), 20);
    }
}

/// Splits points by their coordinate `along` (e.g. `u` in the plane frame) wherever two
/// consecutive sorted values are more than `max_gap` apart. Returns groups of indices into
/// `along`, each ascending, ordered by position.
pub fn split_at_gaps(along: &[f64], max_gap: f64) -> Vec<Vec<usize>> {
    let mut order: Vec<usize> = (0..along.len()).collect();
    order.sort_by(|&a, &b| along[a].total_cmp(&along[b]).then(a.cmp(&b)));
    let mut groups: Vec<Vec<usize>> = Vec::new();
    let mut cur: Vec<usize> = Vec::new();
    let mut last = f64::NEG_INFINITY;
    for i in order {
        if !cur.is_empty() && along[i] - last > max_gap {
            groups.push(std::mem::take(&mut cur));
        }
        last = along[i];
        cur.push(i);
    }
    if !cur.is_empty() {
        groups.push(cur);
    }
    for g in &mut groups {
        g.sort_unstable();
    }
    groups
}

#[cfg(test)]
mod gap_tests {
    use super::split_at_gaps;

    #[test]
    fn gaps_split_collinear_pieces() {
        let v = [0.0, 1.0, 2.0, 10.0, 11.0, 3.0];
        assert_eq!(split_at_gaps(&v, 4.0), vec![vec![0, 1, 2, 5], vec![3, 4]]);
        assert_eq!(split_at_gaps(&v, 8.0).len(), 1);
        assert!(split_at_gaps(&[], 1.0).is_empty());
    }
}
