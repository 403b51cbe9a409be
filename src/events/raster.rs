//! A dense single-channel `f32` image: accumulated events for overlays, and the input of the
//! 2-D line detector (grayscale frames or event-count images).

/// Row-major `width × height` image of `f32`.
#[derive(Clone, Debug, PartialEq)]
pub struct Raster {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// `height` rows of `width` values.
    pub data: Vec<f32>,
}

impl Raster {
    /// A zero image.
    pub fn zeros(width: usize, height: usize) -> Self {
        Raster {
            width,
            height,
            data: vec![0.0; width * height],
        }
    }

    /// From 8-bit grayscale bytes (row-major), or `None` when the length is not
    /// `width × height`.
    pub fn from_gray8(width: usize, height: usize, bytes: &[u8]) -> Option<Self> {
        (bytes.len() == width.checked_mul(height)?).then(|| Raster {
            width,
            height,
            data: bytes.iter().map(|&b| b as f32).collect(),
        })
    }

    /// Event counts per pixel of the events `(x, y)` (out-of-image events are ignored).
    pub fn accumulate(width: usize, height: usize, x: &[u16], y: &[u16]) -> Self {
        let mut r = Raster::zeros(width, height);
        for (&xi, &yi) in x.iter().zip(y) {
            if (xi as usize) < width && (yi as usize) < height {
                r.data[yi as usize * width + xi as usize] += 1.0;
            }
        }
        r
    }

    /// Value at `(x, y)`; the caller guarantees bounds.
    #[inline]
    pub fn at(&self, x: usize, y: usize) -> f32 {
        self.data[y * self.width + x]
    }

    /// Largest value (0 for an empty image).
    pub fn max(&self) -> f32 {
        self.data.iter().copied().fold(0.0, f32::max)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn accumulation_counts_and_ignores_outside_events() {
        let r = Raster::accumulate(4, 3, &[0, 0, 3, 9], &[0, 0, 2, 0]);
        assert_eq!(r.at(0, 0), 2.0);
        assert_eq!(r.at(3, 2), 1.0);
        assert_eq!(r.data.iter().sum::<f32>(), 3.0);
        assert!(Raster::from_gray8(2, 2, &[1, 2, 3]).is_none());
    }
}
