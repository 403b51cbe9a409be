//! Step B on a thinned cloud: a dense window is segmented on every `s`-th point, and the
//! labels are then carried back to all of its points.
//!
//! Why: the k-NN search, the normals and region growing are about 85 % of a dense window's
//! time and grow linearly with its points, yet which events form which plane is decided as
//! well from a third of a 500 k-event window as from all of it — an edge sweeping a pixel fires
//! a burst of events there, and the sample keeps most pixels of every plane. What sets a line's
//! accuracy, the moving-line fit (`backprojection`) and the support growth, still reads every
//! event: labels are carried back before the fit.
//!
//! Carrying back: an event left out of the sample joins the region of the sampled event on its
//! own pixel nearest to it in `z`, when that one is labelled and within `max_dz` (the region
//! growing's thickness): the events of one edge crossing of a pixel lie within a pixel or so in
//! `z`. Events on pixels without a sampled neighbour are left to the support growth, which
//! collects the events along each fitted line anyway.
//!
//! The sample is every `s`-th point in the cloud's order (tiles, then time), so the result is
//! deterministic; `s = ⌈n / max_points⌉`.

use crate::events::grid_knn::GridKnn;
use crate::events::params::DenoiseParams;
use crate::events::segmentation::{Moments, Region};

/// Every `stride`-th point of a cloud.
pub struct ThinnedCloud {
    /// Every `stride`-th point (`stride ≥ 2`).
    pub stride: usize,
    /// The sampled points.
    pub points: Vec<[f32; 3]>,
}

impl ThinnedCloud {
    /// The sample of `points` when there are more than `max_points` of them, else `None`.
    pub fn of(points: &[[f32; 3]], max_points: usize) -> Option<Self> {
        if max_points == 0 || points.len() <= max_points {
            return None;
        }
        let stride = points.len().div_ceil(max_points);
        Some(ThinnedCloud {
            stride,
            points: points.iter().step_by(stride).copied().collect(),
        })
    }

    /// The full cloud's index of sample point `i`.
    pub fn full_index(&self, i: u32) -> u32 {
        i * self.stride as u32
    }

    /// A count threshold of the full cloud (events per neighbourhood or per region) scaled to
    /// the sample: `⌈m / stride⌉`, at least 1.
    pub fn scaled_count(&self, m: usize) -> usize {
        m.div_ceil(self.stride).max(1)
    }

    /// Radius outlier removal on the sample: same radius, neighbour count scaled.
    pub fn denoise(&self, d: &DenoiseParams) -> DenoiseParams {
        DenoiseParams {
            radius_px: d.radius_px,
            min_neighbours: self.scaled_count(d.min_neighbours),
        }
    }

    /// The sample's regions as regions of the full cloud `full`: members mapped to full
    /// indices, and every point left out of the sample added to the region of the nearest
    /// sampled point on its pixel (within `max_dz` in `z`). `grid` is the sample's grid.
    /// Members ascending, moments recomputed; regions with fewer than `min_members` points
    /// afterwards are dropped.
    pub fn carry_back(
        &self,
        regions: &[Region],
        grid: &GridKnn,
        full: &[[f32; 3]],
        max_dz: f32,
        min_members: usize,
    ) -> Vec<Region> {
        const NONE: u32 = u32::MAX;
        let mut label = vec![NONE; self.points.len()];
        for (r, region) in regions.iter().enumerate() {
            for &m in &region.members {
                label[m as usize] = r as u32;
            }
        }
        let mut members: Vec<Vec<u32>> = regions
            .iter()
            .map(|r| r.members.iter().map(|&m| self.full_index(m)).collect())
            .collect();
        for (j, p) in full.iter().enumerate() {
            if j % self.stride == 0 {
                continue;
            }
            // Only integer-pixel clouds have per-pixel lists: anything else keeps the sample.
            let Some((items, zs)) = grid.pixel(p[0] as i64, p[1] as i64) else {
                break;
            };
            if items.is_empty() {
                continue;
            }
            let at = zs.partition_point(|&z| z < p[2]);
            let nearest = [at.checked_sub(1), (at < zs.len()).then_some(at)]
                .into_iter()
                .flatten()
                .min_by(|&a, &b| (zs[a] - p[2]).abs().total_cmp(&(zs[b] - p[2]).abs()));
            if let Some(s) = nearest
                && (zs[s] - p[2]).abs() <= max_dz
                && label[items[s] as usize] != NONE
            {
                members[label[items[s] as usize] as usize].push(j as u32);
            }
        }
        members
            .into_iter()
            .filter(|m| m.len() >= min_members)
            .map(|mut m| {
                m.sort_unstable();
                let anchor = full[m[0] as usize].map(|v| v as f64);
                let mut moments = Moments::new(anchor);
                for &i in &m {
                    moments.add(full[i as usize].map(|v| v as f64));
                }
                Region {
                    members: m,
                    moments,
                }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn region(members: Vec<u32>, pts: &[[f32; 3]]) -> Region {
        let mut moments = Moments::new([0.0; 3]);
        for &m in &members {
            moments.add(pts[m as usize].map(|v| v as f64));
        }
        Region { members, moments }
    }

    #[test]
    fn small_clouds_are_not_thinned_and_the_stride_covers_the_cap() {
        let pts = vec![[0.0f32; 3]; 10];
        assert!(ThinnedCloud::of(&pts, 10).is_none());
        assert!(ThinnedCloud::of(&pts, 0).is_none());
        let t = ThinnedCloud::of(&pts, 4).expect("10 > 4 points");
        assert_eq!(t.stride, 3);
        assert_eq!(t.points.len(), 4, "indices 0, 3, 6, 9");
        assert_eq!(t.full_index(3), 9);
        assert_eq!(t.scaled_count(40), 14);
        assert_eq!(t.scaled_count(1), 1);
    }

    #[test]
    fn left_out_points_join_the_region_of_their_pixel_neighbour_in_z() {
        // Pixel (5, 5): a burst at z ≈ 0 (edge A) and one at z ≈ 10 (edge B); pixel (9, 9):
        // one point with no sampled neighbour on its pixel.
        let full: Vec<[f32; 3]> = vec![
            [5.0, 5.0, 0.0],  // 0: sampled, region 0
            [5.0, 5.0, 0.4],  // 1: → region 0
            [5.0, 5.0, 10.0], // 2: sampled, region 1
            [5.0, 5.0, 9.5],  // 3: → region 1 (nearest in z is point 2)
            [5.0, 5.0, 5.0],  // 4: sampled, unlabelled (noise)
            [5.0, 5.0, 3.0],  // 5: nearest sampled is 4 (unlabelled) → nowhere
            [9.0, 9.0, 0.0],  // 6: sampled, region 0
            [9.0, 9.0, 4.0],  // 7: nearest sampled (6) is 4 px away in z → nowhere
        ];
        let t = ThinnedCloud::of(&full, 4).expect("thinned");
        assert_eq!(t.stride, 2);
        let sample = &t.points; // full indices 0, 2, 4, 6
        let grid = GridKnn::new(sample).expect("finite");
        let regions = vec![region(vec![0, 3], sample), region(vec![1], sample)];
        let out = t.carry_back(&regions, &grid, &full, 1.5, 1);
        assert_eq!(out.len(), 2);
        assert_eq!(out[0].members, vec![0, 1, 6]);
        assert_eq!(out[1].members, vec![2, 3]);
        assert_eq!(out[0].moments.n, 3.0);
        // A region below the minimum size after carrying back is dropped.
        let out = t.carry_back(&regions, &grid, &full, 1.5, 3);
        assert_eq!(out.len(), 1);
        assert_eq!(out[0].members, vec![0, 1, 6]);
    }
}
