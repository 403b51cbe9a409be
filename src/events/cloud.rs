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
        let mut points = Vec::new();
        let mut event_index = Vec::new();
        for i in indices {
            points.push([
                x[i] as f32,
                y[i] as f32,
                ((t_ns[i] - t_ref_ns) as f64 * s) as f32,
            ]);
            event_index.push(i as u32);
        }
        // Spatially coherent order (16×16-pixel tiles, then time): consecutive k-NN queries then
        // visit the same grid cells (see events::grid_knn), which is faster than time order.
        let mut order: Vec<u32> = (0..points.len() as u32).collect();
        let key = |i: u32| {
            let e = event_index[i as usize] as usize;
            ((y[e] as u64 >> 4) << 48) | ((x[e] as u64 >> 4) << 32) | e as u64
        };
        order.sort_unstable_by_key(|&i| key(i));
        let points = order.iter().map(|&i| points[i as usize]).collect();
        let event_index = order.iter().map(|&i| event_index[i as usize]).collect();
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
}
