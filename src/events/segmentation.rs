//! Step B: region growing on the k-NN graph and normal merging into spatio-temporal planes.
//!
//! Seeds are taken in order of increasing surface variation (the flattest neighbourhoods
//! first; ties by index, so the result is deterministic). A region keeps a running plane fit
//! of its members; a neighbour joins when its own normal is within `max_normal_angle_deg` of
//! the region's normal *and* it lies within `thickness_px` of the region's plane. Only members
//! flatter than `max_seed_curvature` extend the front, so regions stop at corners where two
//! edges' planes meet. Afterwards, touching regions whose planes agree (normals within
//! `merge_angle_deg`, each centroid within `2·thickness_px` of the other's plane) are merged:
//! this heals a plane that growing split at a noisy spot.

use crate::events::normals::{
    LocalPlanes, NO_NEIGHBOUR, covariance_from_sums, smallest_eigenvector,
};
use crate::events::params::LineParams;

/// Running first and second moments of a point set, about a fixed anchor (for precision).
#[derive(Clone, Copy, Debug)]
pub struct Moments {
    anchor: [f64; 3],
    s: [f64; 3],
    ss: [f64; 6],
    /// Number of points.
    pub n: f64,
}

impl Moments {
    /// Empty moments about `anchor`.
    pub fn new(anchor: [f64; 3]) -> Self {
        Moments {
            anchor,
            s: [0.0; 3],
            ss: [0.0; 6],
            n: 0.0,
        }
    }

    /// Adds one point.
    #[inline]
    pub fn add(&mut self, p: [f64; 3]) {
        let d = [
            p[0] - self.anchor[0],
            p[1] - self.anchor[1],
            p[2] - self.anchor[2],
        ];
        self.s[0] += d[0];
        self.s[1] += d[1];
        self.s[2] += d[2];
        self.ss[0] += d[0] * d[0];
        self.ss[1] += d[0] * d[1];
        self.ss[2] += d[0] * d[2];
        self.ss[3] += d[1] * d[1];
        self.ss[4] += d[1] * d[2];
        self.ss[5] += d[2] * d[2];
        self.n += 1.0;
    }

    /// Adds another set's moments.
    pub fn merge(&mut self, o: &Moments) {
        // Re-anchor o's sums to self.anchor.
        let a = [
            o.anchor[0] - self.anchor[0],
            o.anchor[1] - self.anchor[1],
            o.anchor[2] - self.anchor[2],
        ];
        let s = o.s;
        self.ss[0] += o.ss[0] + 2.0 * a[0] * s[0] + o.n * a[0] * a[0];
        self.ss[1] += o.ss[1] + a[0] * s[1] + a[1] * s[0] + o.n * a[0] * a[1];
        self.ss[2] += o.ss[2] + a[0] * s[2] + a[2] * s[0] + o.n * a[0] * a[2];
        self.ss[3] += o.ss[3] + 2.0 * a[1] * s[1] + o.n * a[1] * a[1];
        self.ss[4] += o.ss[4] + a[1] * s[2] + a[2] * s[1] + o.n * a[1] * a[2];
        self.ss[5] += o.ss[5] + 2.0 * a[2] * s[2] + o.n * a[2] * a[2];
        for i in 0..3 {
            self.s[i] += s[i] + o.n * a[i];
        }
        self.n += o.n;
    }

    /// Centroid.
    pub fn centroid(&self) -> [f64; 3] {
        [
            self.anchor[0] + self.s[0] / self.n,
            self.anchor[1] + self.s[1] / self.n,
            self.anchor[2] + self.s[2] / self.n,
        ]
    }

    /// Total-least-squares plane: (unit normal, centroid), or `None` when degenerate.
    pub fn plane(&self) -> Option<([f64; 3], [f64; 3])> {
        if self.n < 3.0 {
            return None;
        }
        let c = covariance_from_sums(self.s, self.ss, self.n);
        smallest_eigenvector(&c).map(|(n, _)| (n, self.centroid()))
    }
}

/// A segmented plane: member point indices (ascending) and its moments.
pub struct Region {
    /// Indices into the cloud, ascending.
    pub members: Vec<u32>,
    /// Moments of the members.
    pub moments: Moments,
}

/// The bits of `c` mapped so that unsigned integer order is `f32::total_cmp` order.
fn total_order_bits(c: f32) -> u32 {
    let b = c.to_bits();
    if b & 0x8000_0000 != 0 {
        !b
    } else {
        b | 0x8000_0000
    }
}

fn p64(p: [f32; 3]) -> [f64; 3] {
    [p[0] as f64, p[1] as f64, p[2] as f64]
}

/// Segments the cloud into planes with at least `min_members` points, ordered by their
/// smallest member index.
pub fn segment_planes(
    points: &[[f32; 3]],
    lp: &LocalPlanes,
    params: &LineParams,
    min_members: usize,
) -> Vec<Region> {
    const NONE: u32 = u32::MAX;
    let n = points.len();
    let cos_grow = params.max_normal_angle_deg.to_radians().cos() as f32;
    let thick = params.thickness_px;
    let max_seed = params.max_seed_curvature as f32;
    let valid = |i: usize| !lp.noise[i] && lp.normals[i] != [0.0; 3];

    // Seeds by (curvature, index): one u64 key each, then a plain integer sort.
    let mut keys: Vec<u64> = (0..n as u32)
        .filter(|&i| valid(i as usize) && lp.curvature[i as usize] <= max_seed)
        .map(|i| (total_order_bits(lp.curvature[i as usize]) as u64) << 32 | i as u64)
        .collect();
    keys.sort_unstable();
    let order: Vec<u32> = keys.into_iter().map(|key| key as u32).collect();

    let mut label = vec![NONE; n];
    let mut regions: Vec<(Vec<u32>, Moments)> = Vec::new();
    let mut adjacency: Vec<(u32, u32)> = Vec::new();
    let mut front: Vec<u32> = Vec::new();
    for &seed in &order {
        if label[seed as usize] != NONE {
            continue;
        }
        let rid = regions.len() as u32;
        let sp = p64(points[seed as usize]);
        let mut mom = Moments::new(sp);
        mom.add(sp);
        let sn = lp.normals[seed as usize];
        let mut normal = [sn[0] as f64, sn[1] as f64, sn[2] as f64];
        let mut centre = sp;
        let mut members = vec![seed];
        label[seed as usize] = rid;
        front.clear();
        front.push(seed);
        let mut next_refit = 8.0;
        while let Some(p) = front.pop() {
            for &q in lp.neighbours_of(p as usize) {
                if q == NO_NEIGHBOUR {
                    continue;
                }
                let qi = q as usize;
                let lq = label[qi];
                if lq != NONE {
                    if lq != rid {
                        adjacency.push((lq.min(rid), lq.max(rid)));
                    }
                    continue;
                }
                if !valid(qi) {
                    continue;
                }
                let nq = lp.normals[qi];
                let dot =
                    nq[0] * normal[0] as f32 + nq[1] * normal[1] as f32 + nq[2] * normal[2] as f32;
                if dot.abs() < cos_grow {
                    continue;
                }
                let pq = p64(points[qi]);
                let dist = (pq[0] - centre[0]) * normal[0]
                    + (pq[1] - centre[1]) * normal[1]
                    + (pq[2] - centre[2]) * normal[2];
                if dist.abs() > thick {
                    continue;
                }
                label[qi] = rid;
                members.push(q);
                mom.add(pq);
                if lp.curvature[qi] <= max_seed {
                    front.push(q);
                }
                if mom.n >= next_refit {
                    if let Some((nn, c)) = mom.plane() {
                        normal = nn;
                        centre = c;
                    }
                    next_refit = (mom.n * 1.5).ceil();
                }
            }
        }
        regions.push((members, mom));
    }

    // Normal merging of touching regions (union-find, deterministic order).
    adjacency.sort_unstable();
    adjacency.dedup();
    let planes: Vec<Option<([f64; 3], [f64; 3])>> =
        regions.iter().map(|(_, m)| m.plane()).collect();
    let mut parent: Vec<u32> = (0..regions.len() as u32).collect();
    fn find(parent: &mut [u32], mut i: u32) -> u32 {
        while parent[i as usize] != i {
            parent[i as usize] = parent[parent[i as usize] as usize];
            i = parent[i as usize];
        }
        i
    }
    let cos_merge = params.merge_angle_deg.to_radians().cos();
    for &(a, b) in &adjacency {
        let (Some((na, ca)), Some((nb, cb))) = (planes[a as usize], planes[b as usize]) else {
            continue;
        };
        let dot = na[0] * nb[0] + na[1] * nb[1] + na[2] * nb[2];
        if dot.abs() < cos_merge {
            continue;
        }
        let d_ab = (cb[0] - ca[0]) * na[0] + (cb[1] - ca[1]) * na[1] + (cb[2] - ca[2]) * na[2];
        let d_ba = (ca[0] - cb[0]) * nb[0] + (ca[1] - cb[1]) * nb[1] + (ca[2] - cb[2]) * nb[2];
        if d_ab.abs() > 2.0 * thick || d_ba.abs() > 2.0 * thick {
            continue;
        }
        let (ra, rb) = (find(&mut parent, a), find(&mut parent, b));
        if ra != rb {
            parent[ra.max(rb) as usize] = ra.min(rb);
        }
    }
    let mut merged: Vec<Option<Region>> = (0..regions.len()).map(|_| None).collect();
    for (i, (members, mom)) in regions.into_iter().enumerate() {
        let r = find(&mut parent, i as u32) as usize;
        match &mut merged[r] {
            Some(reg) => {
                reg.members.extend_from_slice(&members);
                reg.moments.merge(&mom);
            }
            slot @ None => {
                *slot = Some(Region {
                    members,
                    moments: mom,
                })
            }
        }
    }
    let mut out: Vec<Region> = merged
        .into_iter()
        .flatten()
        .filter(|r| r.members.len() >= min_members)
        .map(|mut r| {
            r.members.sort_unstable();
            r
        })
        .collect();
    out.sort_by_key(|r| r.members[0]);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn seed_keys_sort_like_total_cmp() {
        let v = [
            0.3f32,
            -0.0,
            0.0,
            f32::NAN,
            -1.0,
            1e-30,
            f32::INFINITY,
            0.1,
            -f32::NAN,
            f32::MIN_POSITIVE,
        ];
        for a in v {
            for b in v {
                assert_eq!(
                    total_order_bits(a).cmp(&total_order_bits(b)),
                    a.total_cmp(&b),
                    "{a} vs {b}"
                );
            }
        }
    }

    #[test]
    fn moments_merge_equals_adding_all_points() {
        let pts = [
            [1.0, 2.0, 3.0],
            [4.0, -1.0, 0.5],
            [2.0, 2.0, 2.0],
            [0.0, 1.0, 7.0],
        ];
        let mut all = Moments::new([0.0; 3]);
        let mut a = Moments::new([10.0, 0.0, 0.0]);
        let mut b = Moments::new([-3.0, 5.0, 1.0]);
        for (i, p) in pts.iter().enumerate() {
            all.add(*p);
            if i < 2 { a.add(*p) } else { b.add(*p) }
        }
        a.merge(&b);
        let (ca, cb) = (a.centroid(), all.centroid());
        for i in 0..3 {
            assert!((ca[i] - cb[i]).abs() < 1e-12);
        }
        let (na, _) = a.plane().unwrap();
        let (nb, _) = all.plane().unwrap();
        let dot: f64 = (0..3).map(|i| na[i] * nb[i]).sum();
        assert!(dot.abs() > 1.0 - 1e-12);
    }
}
