//! Step A: hot-pixel suppression. A pixel that fires far more often than the active pixels of
//! its window carries no edge information (a defective or flickering pixel) and would dominate
//! every k-NN neighbourhood around it.

/// Per-window pixel counts and the hot-pixel decision.
pub struct PixelCounts {
    width: u32,
    counts: Vec<u32>,
    /// Pixels that fired at least once.
    pub active: usize,
}

impl PixelCounts {
    /// Counts events per pixel. `x`, `y` must already be bounds-checked against the sensor.
    pub fn new(width: u32, height: u32, x: &[u16], y: &[u16]) -> Self {
        let mut counts = vec![0u32; width as usize * height as usize];
        let mut active = 0;
        for (&xi, &yi) in x.iter().zip(y) {
            let c = &mut counts[yi as usize * width as usize + xi as usize];
            if *c == 0 {
                active += 1;
            }
            *c = c.saturating_add(1);
        }
        PixelCounts {
            width,
            counts,
            active,
        }
    }

    /// The count above which a pixel is hot: `max(min_events, factor · mean active count)`.
    pub fn hot_threshold(&self, factor: f64, min_events: u32) -> u32 {
        if self.active == 0 {
            return u32::MAX;
        }
        let total: u64 = self.counts.iter().map(|&c| c as u64).sum();
        let mean = total as f64 / self.active as f64;
        ((factor * mean).ceil() as u32).max(min_events)
    }

    /// Number of pixels that fired at least once and at most `max_events` times.
    pub fn pixels_with_counts_up_to(&self, max_events: u32) -> usize {
        self.counts
            .iter()
            .filter(|&&c| c > 0 && c <= max_events)
            .count()
    }

    /// Events at pixel `(x, y)`.
    pub fn count(&self, x: u16, y: u16) -> u32 {
        self.counts[y as usize * self.width as usize + x as usize]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_flooding_pixel_is_hot_and_normal_pixels_are_not() {
        let mut x = vec![];
        let mut y = vec![];
        for i in 0..100u16 {
            x.push(i % 10);
            y.push(i / 10);
        }
        for _ in 0..500 {
            x.push(3);
            y.push(4);
        }
        let c = PixelCounts::new(10, 10, &x, &y);
        let thr = c.hot_threshold(20.0, 16);
        assert_eq!(c.active, 100);
        assert!(c.count(3, 4) > thr, "{} <= {thr}", c.count(3, 4));
        assert!(c.count(0, 0) <= thr);
        // The flooding pixel is not counted among the kept ones.
        assert_eq!(c.pixels_with_counts_up_to(thr), 99);
        assert_eq!(c.pixels_with_counts_up_to(u32::MAX), 100);
    }
}
