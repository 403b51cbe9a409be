//! SplitMix64: a tiny, dependency-free, deterministic generator, the same on every platform.
//!
//! For algorithms that need reproducible randomness without a full generator (RANSAC
//! sampling, synthetic streams for benchmarks) and for synthetic test scenes. The simulator
//! uses seeded ChaCha streams instead (`sim::seeding`), whose statistics matter more.

use nalgebra::{UnitQuaternion, Vector3};

/// SplitMix64 (Steele, Lea & Flood 2014) with uniform, normal and rotation draws.
#[derive(Clone, Debug)]
pub struct SplitMix64(pub u64);

impl SplitMix64 {
    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `0..n` (`n > 0`), by rejection so that it is unbiased.
    pub fn below(&mut self, n: usize) -> usize {
        let n = n as u64;
        let zone = u64::MAX - u64::MAX % n;
        loop {
            let v = self.next_u64();
            if v < zone {
                return (v % n) as usize;
            }
        }
    }

    /// Uniform in `[lo, hi)`.
    pub fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * ((self.next_u64() >> 11) as f64 / (1u64 << 53) as f64)
    }

    /// Standard normal (Box–Muller).
    pub fn normal(&mut self) -> f64 {
        let u1 = self.uniform(f64::EPSILON, 1.0);
        let u2 = self.uniform(0.0, 1.0);
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }

    /// A rotation about a uniformly random axis by an angle uniform in `[0, max_angle)`.
    pub fn rotation(&mut self, max_angle: f64) -> UnitQuaternion<f64> {
        let axis = Vector3::new(self.normal(), self.normal(), self.normal()).normalize();
        UnitQuaternion::from_scaled_axis(axis * self.uniform(0.0, max_angle))
    }
}
