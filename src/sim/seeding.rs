//! Deterministic random streams.
//!
//! Every random draw in the simulator comes from a ChaCha8 generator seeded from the user's
//! seed and the identity of the work item (sensor index, time block, purpose), never from
//! shared state. Work items can therefore run on any number of threads in any order and the
//! output stays bit-identical.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

/// Purposes of random streams, so two uses in one work item never share a stream.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u64)]
pub enum Purpose {
    /// Per-pixel contrast thresholds and hot-pixel selection of an event camera.
    PixelMismatch = 1,
    /// Background activity and hot-pixel firing in one time block.
    EventNoise = 2,
    /// Timestamp jitter in one time block.
    EventJitter = 3,
    /// Range noise and dropouts of one lidar sweep.
    LidarNoise = 4,
    /// Laser-spot responses in one time block.
    LaserSpots = 5,
    /// Frame-camera image noise.
    ImageNoise = 6,
    /// The reference level each event pixel holds when the recording starts.
    PixelReference = 7,
}

/// SplitMix64 finaliser: a bijective 64-bit mixer.
fn mix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The generator for `(seed, purpose, ids…)`.
pub fn stream(seed: u64, purpose: Purpose, ids: &[u64]) -> ChaCha8Rng {
    let mut h = mix(seed ^ mix(purpose as u64));
    for &id in ids {
        h = mix(h ^ mix(id.wrapping_add(0x51_7CC1_B727_220A)));
    }
    ChaCha8Rng::seed_from_u64(h)
}

#[cfg(test)]
mod tests {
    use rand::Rng;

    use super::*;

    #[test]
    fn streams_are_reproducible_and_distinct() {
        let a: u64 = stream(7, Purpose::EventNoise, &[0, 3]).random();
        let b: u64 = stream(7, Purpose::EventNoise, &[0, 3]).random();
        let c: u64 = stream(7, Purpose::EventNoise, &[0, 4]).random();
        let d: u64 = stream(7, Purpose::EventJitter, &[0, 3]).random();
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert_ne!(a, d);
    }
}
