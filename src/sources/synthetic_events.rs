//! Synthetic event streams with the structure of real ones, for benchmarks, memory tests and
//! round-trip tests of the decoders (not a sensor simulator: that is `crate::sim`).
//!
//! [`moving_edge`] sweeps a slanted, several-pixel-thick edge across the sensor. Each
//! microsecond a band of rows fires; in each row the pixels on the edge fire together, with
//! random drop-outs, as runs of 1–24 neighbouring columns — the pattern an IMX636 emits and
//! EVT 3.0 vectorises (≈ 3 events per word, counting the row and base words). Deterministic for a given seed.

use super::events::{EventChunk, Resolution};
use crate::rng::SplitMix64;

/// Generator state of a moving-edge stream, so a long stream can be produced in chunks.
#[derive(Clone, Debug)]
pub struct MovingEdge {
    resolution: Resolution,
    rng: SplitMix64,
    t_us: i64,
    row: u16,
}

impl MovingEdge {
    /// A stream on a sensor of `resolution` (at least 16 × 1), starting at `t0_us`.
    pub fn new(resolution: Resolution, t0_us: i64, seed: u64) -> Self {
        MovingEdge {
            resolution,
            rng: SplitMix64(seed),
            t_us: t0_us,
            row: 0,
        }
    }

    /// Appends about `n` events (whole microseconds; at most 24 more than `n`) to `out`.
    pub fn fill(&mut self, n: usize, out: &mut EventChunk) {
        let Resolution { width, height } = self.resolution;
        let width = width.max(16);
        let target = out.len() + n;
        // 24 rows fire per µs: a ≈ 100 Mev/s scene, like a fast sweep on an EVK4.
        const ROWS_PER_US: u16 = 24;
        while out.len() < target {
            let sweep = (self.t_us / 2000) as u64; // the edge crosses the sensor every 2 ms
            let polarity = sweep.is_multiple_of(2);
            let phase = (self.t_us % 2000) as f64 / 2000.0;
            for _ in 0..ROWS_PER_US {
                let y = self.row;
                self.row = (self.row + 1) % height;
                let slant = (y as f64 * 0.3) as u16;
                let x0 = ((phase * (width - 16) as f64) as u16 + slant) % (width - 14).max(1);
                let r = self.rng.next_u64();
                let len = 1 + (r % 24) as u16;
                // Drop-outs: keep each pixel with probability ≈ 7/8, the first always.
                let keep = ((r >> 8) | (r >> 32) | (r >> 40)) as u32 | 1;
                let t_ns = self.t_us * 1000;
                for k in 0..len {
                    if keep & (1 << k) != 0 && x0 + k < width {
                        out.push(x0 + k, y, t_ns, polarity);
                    }
                }
                if out.len() >= target {
                    break;
                }
            }
            self.t_us += 1;
        }
    }
}

/// `n` events of a [`MovingEdge`] with seed `seed`, starting at t = 0.
pub fn moving_edge(resolution: Resolution, n: usize, seed: u64) -> EventChunk {
    let mut out = EventChunk::with_capacity(n + 24);
    MovingEdge::new(resolution, 0, seed).fill(n, &mut out);
    out
}
