//! Edge points from range discontinuities along each lidar ring.
//!
//! A spinning lidar's ring is a sequence of returns ordered by azimuth. Where the range jumps
//! between two neighbouring returns, the nearer one lies on the silhouette of a foreground
//! object (a **jump edge**); the farther one is on whatever is behind and says nothing about the
//! object's boundary, so only the foreground side is kept. Rings come from the cloud's `ring`
//! field, or, when it is absent, from the elevation angle `atan2(z, √(x²+y²))`: sorted
//! elevations are split into rings at gaps larger than [`RingEdgeOptions::ring_gap_rad`].
//!
//! A jump is `|r₁ − r₂| > max(min_jump_m, relative_jump · min(r₁, r₂))` between two returns
//! whose azimuths differ by at most [`RingEdgeOptions::max_azimuth_gap_factor`] times the
//! ring's median azimuth step (returns with a missing return between them are not neighbours).
//!
//! [`target_edge_points`] keeps the jump edges that lie on a target face and near one of its
//! rectangle's sides: those are the points for point-to-line terms.

use nalgebra::Vector3;

use super::LidarError;
use super::target_faces::TargetFace;

/// Options of [`jump_edges`] and [`ring_indices`].
#[derive(Clone, Debug, PartialEq)]
pub struct RingEdgeOptions {
    /// Smallest range jump, metres. Default 0.15.
    pub min_jump_m: f64,
    /// Smallest range jump relative to the nearer range. Default 0.05.
    pub relative_jump: f64,
    /// Two returns are neighbours when their azimuths differ by at most this many median
    /// azimuth steps of the ring. Default 2.5.
    pub max_azimuth_gap_factor: f64,
    /// Elevation gap that separates two rings when rings are derived from elevation, radians.
    /// Default 0.1° (ring spacings of spinning lidars are 0.1°–2°; use less for denser ones).
    pub ring_gap_rad: f64,
    /// Most rings accepted from elevation before the cloud is declared ring-less. Default 512.
    pub max_rings: usize,
}

impl Default for RingEdgeOptions {
    fn default() -> Self {
        RingEdgeOptions {
            min_jump_m: 0.15,
            relative_jump: 0.05,
            max_azimuth_gap_factor: 2.5,
            ring_gap_rad: 0.1f64.to_radians(),
            max_rings: 512,
        }
    }
}

/// A range discontinuity along a ring.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct JumpEdge {
    /// The nearer return (on the foreground object's silhouette).
    pub foreground: u32,
    /// The farther return, its azimuth neighbour.
    pub background: u32,
    /// The ring.
    pub ring: u16,
}

/// The ring of each point: `ring` when given (it must have one value per point), else rings
/// from elevation angles numbered from the lowest.
pub fn ring_indices(
    points: &[Vector3<f64>],
    ring: Option<&[u16]>,
    options: &RingEdgeOptions,
) -> Result<Vec<u16>, LidarError> {
    if let Some(r) = ring {
        if r.len() != points.len() {
            return Err(LidarError::FieldLength {
                field: "ring",
                expected: points.len(),
                found: r.len(),
            });
        }
        return Ok(r.to_vec());
    }
    let elevation: Vec<f64> = points
        .iter()
        .map(|p| p.z.atan2((p.x * p.x + p.y * p.y).sqrt()))
        .collect();
    let mut order: Vec<u32> = (0..points.len() as u32).collect();
    order.sort_by(|&a, &b| {
        elevation[a as usize]
            .total_cmp(&elevation[b as usize])
            .then(a.cmp(&b))
    });
    let mut rings = vec![0u16; points.len()];
    let mut current = 0usize;
    for w in 0..order.len() {
        if w > 0
            && elevation[order[w] as usize] - elevation[order[w - 1] as usize]
                > options.ring_gap_rad
        {
            current += 1;
            if current >= options.max_rings.min(u16::MAX as usize) {
                return Err(LidarError::TooManyRings {
                    found: current + 1,
                    max: options.max_rings,
                });
            }
        }
        rings[order[w] as usize] = current as u16;
    }
    Ok(rings)
}

/// The jump edges of every ring (see the module documentation), ordered by ring then azimuth.
pub fn jump_edges(
    points: &[Vector3<f64>],
    rings: &[u16],
    options: &RingEdgeOptions,
) -> Vec<JumpEdge> {
    let n = points.len().min(rings.len());
    let mut by_ring: std::collections::BTreeMap<u16, Vec<(f64, u32)>> = Default::default();
    for i in 0..n {
        let p = &points[i];
        by_ring
            .entry(rings[i])
            .or_default()
            .push((p.y.atan2(p.x), i as u32));
    }
    let mut edges = vec![];
    for (ring, mut pts) in by_ring {
        if pts.len() < 3 {
            continue;
        }
        pts.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let tau = std::f64::consts::TAU;
        let steps: Vec<f64> = (0..pts.len())
            .map(|k| {
                let next = pts[(k + 1) % pts.len()].0;
                let d = next - pts[k].0;
                if k + 1 == pts.len() { d + tau } else { d }
            })
            .collect();
        let mut sorted_steps: Vec<f64> = steps.iter().copied().filter(|s| *s > 0.0).collect();
        if sorted_steps.is_empty() {
            continue;
        }
        let mid = sorted_steps.len() / 2;
        let median = *sorted_steps.select_nth_unstable_by(mid, f64::total_cmp).1;
        let max_gap = options.max_azimuth_gap_factor * median;
        for k in 0..pts.len() {
            if steps[k] > max_gap {
                continue;
            }
            let (a, b) = (pts[k].1, pts[(k + 1) % pts.len()].1);
            let (ra, rb) = (points[a as usize].norm(), points[b as usize].norm());
            let threshold = options.min_jump_m.max(options.relative_jump * ra.min(rb));
            if (ra - rb).abs() > threshold {
                let (foreground, background) = if ra < rb { (a, b) } else { (b, a) };
                edges.push(JumpEdge {
                    foreground,
                    background,
                    ring,
                });
            }
        }
    }
    edges
}

/// A jump-edge point on the boundary of a target face.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TargetEdgePoint {
    /// The point (index into the point list).
    pub index: u32,
    /// Index of the face in the list given to [`target_edge_points`].
    pub face: usize,
    /// The rectangle side it lies on (see [`Rectangle::sides`](super::Rectangle::sides)).
    pub side: usize,
    /// Its distance to that side, metres.
    pub distance_m: f64,
}

/// Keeps the foreground points of `edges` that lie on one of `faces` (within
/// `max_distance_m` of its plane and of its rectangle, or among its points) and within
/// `max_distance_m` of one of its rectangle's sides, and says which side. A point near two
/// sides (a corner) goes to the nearer one. Ordered as `edges`; each point once.
pub fn target_edge_points(
    points: &[Vector3<f64>],
    edges: &[JumpEdge],
    faces: &[TargetFace],
    max_distance_m: f64,
) -> Vec<TargetEdgePoint> {
    let mut out: Vec<TargetEdgePoint> = vec![];
    let mut seen = std::collections::BTreeSet::new();
    for e in edges {
        let Some(p) = points.get(e.foreground as usize) else {
            continue;
        };
        if !seen.insert(e.foreground) {
            continue;
        }
        let mut best: Option<TargetEdgePoint> = None;
        for (f, face) in faces.iter().enumerate() {
            let member = face.indices.binary_search(&e.foreground).is_ok();
            if !member && face.plane.signed_distance(p).abs() > max_distance_m {
                continue;
            }
            for side in 0..4 {
                let d = face.rectangle.distance_to_side(side, p);
                if d <= max_distance_m && best.as_ref().is_none_or(|b| d < b.distance_m) {
                    best = Some(TargetEdgePoint {
                        index: e.foreground,
                        face: f,
                        side,
                        distance_m: d,
                    });
                }
            }
        }
        out.extend(best);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One ring at elevation 0: a plate at 3 m over azimuths ±5°, a wall at 6 m elsewhere.
    #[test]
    fn jump_edges_keep_the_foreground_side() {
        let mut pts = vec![];
        for k in -100i32..=100 {
            let az = (k as f64 * 0.2).to_radians();
            let r = if k.abs() <= 25 { 3.0 } else { 6.0 };
            pts.push(Vector3::new(r * az.cos(), r * az.sin(), 0.0));
        }
        let rings = ring_indices(&pts, None, &RingEdgeOptions::default()).unwrap();
        assert!(rings.iter().all(|&r| r == 0));
        let edges = jump_edges(&pts, &rings, &RingEdgeOptions::default());
        let fg: Vec<u32> = edges.iter().map(|e| e.foreground).collect();
        // the plate's first and last returns: k = −25 and k = 25 (indices 75 and 125)
        assert_eq!(fg, vec![75, 125]);
        assert_eq!(edges[0].background, 74);
        assert_eq!(edges[1].background, 126);
    }

    #[test]
    fn rings_from_elevation_and_field_checks() {
        let mut pts = vec![];
        for ring in 0..4 {
            let el = (ring as f64 * 0.5 - 1.0).to_radians();
            for k in 0..10 {
                let az = (k as f64).to_radians();
                pts.push(Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin()) * 5.0);
            }
        }
        let rings = ring_indices(&pts, None, &RingEdgeOptions::default()).unwrap();
        assert_eq!(rings, (0..40).map(|i| (i / 10) as u16).collect::<Vec<_>>());
        assert!(matches!(
            ring_indices(&pts, Some(&[0, 1]), &RingEdgeOptions::default()),
            Err(LidarError::FieldLength { .. })
        ));
        let few = RingEdgeOptions {
            max_rings: 2,
            ..Default::default()
        };
        assert!(matches!(
            ring_indices(&pts, None, &few),
            Err(LidarError::TooManyRings { .. })
        ));
    }
}
