//! Step A: the spatio-temporal cloud `(x, y, c_z·(t − t_ref))` of one window.
//!
//! Coordinates are `f32` for the neighbour search (enough: sub-millipixel at 32 k px) and relative to
//! a reference time near the window's middle, so `c_z·t` stays small.

/// Points of one window and the chunk index each came from, in a spatially coherent order
/// (16×16-pixel tiles, then event order).
pub struct SpacetimeCloud {
    /// `[x, y, c_z·(t − t_ref)]`, pixels.
    pub points: Vec<[f32; 3]>,
    /// Index of each point's event in the chunk.
    pub event_index: Vec<u32>,
    /// Reference time (ns).
    pub t_ref_ns: i64,
    /// `c_z` (px/s).
    pub time_scale_px_per_s: f64,
}

impl SpacetimeCloud {
    /// Builds the cloud from the events `indices` of the chunk fields.
    pub fn new(
        x: &[u16],
        y: &[u16],
        t_ns: &[i64],
        indices: impl Iterator<Item = usize>,
        t_ref_ns: i64,
        time_scale_px_per_s: f64,
    ) -> Self {
        let s = time_scale_px_per_s * 1e-9;
        let event_index: Vec<u32> = indices.map(|i| i as u32).collect();
        // Spatially coherent order (16×16-pixel tiles, then event order): consecutive k-NN
        // queries then visit the same grid cells (see events::grid_knn), which is faster than
        // time order. A stable counting sort by tile keeps the event order inside a tile.
        let tile = |e: u32| (x[e as usize] as usize >> 4, y[e as usize] as usize >> 4);
        let (mut tx, mut ty) = (0, 0);
        for &e in &event_index {
            let (a, b) = tile(e);
            tx = tx.max(a + 1);
            ty = ty.max(b + 1);
        }
        let order: Vec<u32> = if tx * ty <= (2 * event_index.len()).max(1 << 16) {
            let mut start = vec![0u32; tx * ty + 1];
            for &e in &event_index {
                let (a, b) = tile(e);
                start[b * tx + a + 1] += 1;
            }
            for c in 0..tx * ty {
                start[c + 1] += start[c];
            }
            let mut order = vec![0u32; event_index.len()];
            for &e in &event_index {
                let (a, b) = tile(e);
                let slot = &mut start[b * tx + a];
                order[*slot as usize] = e;
                *slot += 1;
            }
            order
        } else {
            // Sparse events over a huge area: a comparison sort, same order.
            let mut order = event_index.clone();
            order.sort_by_key(|&e| {
                let (a, b) = tile(e);
                (b, a)
            });
            order
        };
        let points: Vec<[f32; 3]> = order
            .iter()
            .map(|&e| {
                let i = e as usize;
                [
                    x[i] as f32,
                    y[i] as f32,
                    ((t_ns[i] - t_ref_ns) as f64 * s) as f32,
                ]
            })
            .collect();
        let event_index = order;
        SpacetimeCloud {
            points,
            event_index,
            t_ref_ns,
            time_scale_px_per_s,
        }
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.points.len()
    }

    /// Whether the cloud is empty.
    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_is_scaled_about_the_reference() {
        let c = SpacetimeCloud::new(
            &[1, 2],
            &[3, 4],
            &[1_000_000_000, 1_010_000_000],
            0..2,
            1_000_000_000,
            1000.0,
        );
        assert_eq!(c.points[0], [1.0, 3.0, 0.0]);
        assert!((c.points[1][2] - 10.0).abs() < 1e-5);
        assert_eq!(c.event_index, vec![0, 1]);
    }

    #[test]
    fn points_are_ordered_by_tile_then_event() {
        // Tiles (x>>4, y>>4): e0 (1,0), e1 (0,0), e2 (0,1), e3 (0,0), e4 (1,0).
        let x = [20u16, 3, 5, 15, 31];
        let y = [2u16, 7, 16, 0, 15];
        let t = [0i64, 1, 2, 3, 4];
        let c = SpacetimeCloud::new(&x, &y, &t, 0..5, 0, 1.0);
        assert_eq!(c.event_index, vec![1, 3, 0, 4, 2]);
        for (p, &e) in c.points.iter().zip(&c.event_index) {
            assert_eq!([p[0], p[1]], [x[e as usize] as f32, y[e as usize] as f32]);
        }
    }
}
