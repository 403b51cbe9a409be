//! The smallest-area rectangle enclosing a planar patch of points.
//!
//! The points are projected onto the plane (centroid + two in-plane axes), their convex hull is
//! taken (Andrew's monotone chain), and the enclosing rectangle of least area has one side
//! collinear with a hull edge (Freeman & Shapira 1975), so every hull edge direction is tried.
//! Target faces are recognised by this rectangle's side lengths, and edge points are matched
//! to its sides.

use nalgebra::{Vector2, Vector3};

use super::plane::PlaneFit;

/// A rectangle in 3-D: centre, two unit in-plane axes, and half side lengths along them.
/// `half_extents[0] ≥ half_extents[1]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rectangle {
    /// Centre, metres.
    pub centre: Vector3<f64>,
    /// Unit axes: `axes[0]` along the long side, `axes[1]` along the short side.
    pub axes: [Vector3<f64>; 2],
    /// Half side lengths, metres, long first.
    pub half_extents: [f64; 2],
}

impl Rectangle {
    /// Side lengths `[long, short]`, metres.
    pub fn size(&self) -> [f64; 2] {
        [2.0 * self.half_extents[0], 2.0 * self.half_extents[1]]
    }

    /// The four sides as `(midpoint, unit direction, length)`: the two long sides (along
    /// `axes[0]`, at `∓ half_extents[1]` along `axes[1]`), then the two short ones.
    pub fn sides(&self) -> [(Vector3<f64>, Vector3<f64>, f64); 4] {
        let [a, b] = self.axes;
        let [ha, hb] = self.half_extents;
        [
            (self.centre - hb * b, a, 2.0 * ha),
            (self.centre + hb * b, a, 2.0 * ha),
            (self.centre - ha * a, b, 2.0 * hb),
            (self.centre + ha * a, b, 2.0 * hb),
        ]
    }

    /// Distance from `p` to the segment of side `side` (see [`Rectangle::sides`]).
    pub fn distance_to_side(&self, side: usize, p: &Vector3<f64>) -> f64 {
        let (m, u, len) = self.sides()[side.min(3)];
        let s = u.dot(&(p - m)).clamp(-0.5 * len, 0.5 * len);
        (p - (m + s * u)).norm()
    }

    /// The smallest-area rectangle enclosing the projections of `points[i]`, `i ∈ indices`,
    /// onto the plane of `fit`. `None` for fewer than 3 distinct projected points.
    pub fn enclosing(points: &[Vector3<f64>], indices: &[u32], fit: &PlaneFit) -> Option<Self> {
        let [e0, e1] = fit.in_plane_axes;
        let mut pts: Vec<Vector2<f64>> = indices
            .iter()
            .filter_map(|&i| points.get(i as usize))
            .map(|p| {
                let q = p - fit.centroid;
                Vector2::new(e0.dot(&q), e1.dot(&q))
            })
            .collect();
        let hull = convex_hull(&mut pts);
        if hull.len() < 3 {
            return None;
        }
        let mut best: Option<(f64, Vector2<f64>, [f64; 4])> = None;
        for k in 0..hull.len() {
            let edge = hull[(k + 1) % hull.len()] - hull[k];
            let len = edge.norm();
            if len <= 0.0 {
                continue;
            }
            let u = edge / len;
            let v = Vector2::new(-u.y, u.x);
            let (mut lo_u, mut hi_u, mut lo_v, mut hi_v) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
            for p in &hull {
                let (a, b) = (u.dot(p), v.dot(p));
                lo_u = lo_u.min(a);
                hi_u = hi_u.max(a);
                lo_v = lo_v.min(b);
                hi_v = hi_v.max(b);
            }
            let area = (hi_u - lo_u) * (hi_v - lo_v);
            if best.as_ref().is_none_or(|(a, _, _)| area < *a) {
                best = Some((area, u, [lo_u, hi_u, lo_v, hi_v]));
            }
        }
        let (_, u, [lo_u, hi_u, lo_v, hi_v]) = best?;
        let v = Vector2::new(-u.y, u.x);
        let centre2 = u * (0.5 * (lo_u + hi_u)) + v * (0.5 * (lo_v + hi_v));
        let to3 = |w: Vector2<f64>| e0 * w.x + e1 * w.y;
        let (mut ax, mut bx) = (to3(u), to3(v));
        let (mut ha, mut hb) = (0.5 * (hi_u - lo_u), 0.5 * (hi_v - lo_v));
        if hb > ha {
            std::mem::swap(&mut ax, &mut bx);
            std::mem::swap(&mut ha, &mut hb);
        }
        Some(Rectangle {
            centre: fit.centroid + to3(centre2),
            axes: [ax.normalize(), bx.normalize()],
            half_extents: [ha, hb],
        })
    }
}

fn cross(o: &Vector2<f64>, a: &Vector2<f64>, b: &Vector2<f64>) -> f64 {
    (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x)
}

/// Andrew's monotone chain; counter-clockwise, collinear points dropped. Sorts `pts`.
fn convex_hull(pts: &mut [Vector2<f64>]) -> Vec<Vector2<f64>> {
    pts.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    if pts.len() < 3 {
        return pts.to_vec();
    }
    let mut hull: Vec<Vector2<f64>> = Vec::with_capacity(2 * pts.len());
    for p in pts.iter() {
        while hull.len() >= 2 && cross(&hull[hull.len() - 2], &hull[hull.len() - 1], p) <= 0.0 {
            hull.pop();
        }
        hull.push(*p);
    }
    let lower = hull.len() + 1;
    for p in pts.iter().rev().skip(1) {
        while hull.len() >= lower && cross(&hull[hull.len() - 2], &hull[hull.len() - 1], p) <= 0.0 {
            hull.pop();
        }
        hull.push(*p);
    }
    hull.pop();
    hull
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lidar::fit_plane;

    #[test]
    fn rotated_rectangle_is_recovered_from_a_grid() {
        // a 0.6 x 0.3 rectangle in the plane x = 3, rotated 30° in that plane
        let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
        let a = Vector3::new(0.0, c, s);
        let b = Vector3::new(0.0, -s, c);
        let centre = Vector3::new(3.0, 0.2, -0.1);
        let mut pts = vec![];
        for i in 0..=30 {
            for j in 0..=15 {
                pts.push(centre + a * (i as f64 * 0.02 - 0.3) + b * (j as f64 * 0.02 - 0.15));
            }
        }
        let idx: Vec<u32> = (0..pts.len() as u32).collect();
        let fit = fit_plane(&pts, &idx).unwrap();
        let r = Rectangle::enclosing(&pts, &idx, &fit).unwrap();
        assert!((r.size()[0] - 0.6).abs() < 1e-9 && (r.size()[1] - 0.3).abs() < 1e-9);
        assert!((r.centre - centre).norm() < 1e-9);
        assert!(r.axes[0].dot(&a).abs() > 1.0 - 1e-12);
        let corner = centre + 0.3 * a + 0.15 * b;
        let d: Vec<f64> = (0..4).map(|k| r.distance_to_side(k, &corner)).collect();
        assert_eq!(d.iter().filter(|&&x| x < 1e-9).count(), 2);
    }
}
