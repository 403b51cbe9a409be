//! Event-sensor noise that does not come from the scene: background activity and hot pixels.
//!
//! - Background activity: every pixel fires spontaneously as a Poisson process of rate
//!   `background_rate_hz` (events per pixel per second), polarity ON or OFF with equal
//!   probability. In a block of duration `T` the total count is Poisson(`rate · W · H · T`),
//!   each event at a uniform pixel and time.
//! - Hot pixels: a fixed random subset (fraction `hot_pixel_fraction`, chosen once per camera)
//!   fires at `hot_pixel_rate_hz` each, always with the polarity drawn for that pixel.
//!
//! Noise events bypass the pixel's contrast memory and refractory period (they model leakage
//! and junction noise, not brightness changes).

use rand::Rng;
use rand::seq::index::sample;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Poisson};

/// An event before output.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct SimEvent {
    /// Time, nanoseconds from the recording start.
    pub t_ns: i64,
    /// Column.
    pub x: u16,
    /// Row.
    pub y: u16,
    /// `true` = ON.
    pub polarity: bool,
}

/// A hot pixel and its fixed polarity.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct HotPixel {
    /// Column.
    pub x: u16,
    /// Row.
    pub y: u16,
    /// Polarity it fires with.
    pub polarity: bool,
}

/// Chooses `round(fraction · W · H)` distinct hot pixels.
pub fn choose_hot_pixels(
    rng: &mut ChaCha8Rng,
    resolution: [u32; 2],
    fraction: f64,
) -> Vec<HotPixel> {
    let n_px = resolution[0] as usize * resolution[1] as usize;
    let n = ((fraction.clamp(0.0, 1.0) * n_px as f64).round() as usize).min(n_px);
    let mut idx = sample(rng, n_px, n).into_vec();
    idx.sort_unstable();
    idx.into_iter()
        .map(|i| HotPixel {
            x: (i % resolution[0] as usize) as u16,
            y: (i / resolution[0] as usize) as u16,
            polarity: rng.random(),
        })
        .collect()
}

/// Seconds to integer nanoseconds (rounded half away from zero, as `f64::round`).
pub fn to_ns(t_s: f64) -> i64 {
    round_to_i64(t_s * 1e9)
}

/// `x.round() as i64`, without the libm call the baseline x86-64 target makes for `round`
/// (it has no rounding instruction before SSE4.1; this is on the per-event path). Exact:
/// below 2^52 `x - trunc(x)` is computed without rounding error; larger magnitudes are
/// already integers; NaN gives 0 and ±∞ saturate, as the `as` cast does.
#[inline]
pub fn round_to_i64(x: f64) -> i64 {
    if x.is_nan() || x.abs() >= 4_503_599_627_370_496.0 {
        return x as i64; // |x| ≥ 2^52 (an integer), ±∞ or NaN
    }
    let i = x as i64;
    let frac = x - i as f64;
    // Branch-free: the fraction's sign is random on the event path.
    i + (frac >= 0.5) as i64 - (frac <= -0.5) as i64
}

/// `x.floor() as i64` without the libm call (see [`round_to_i64`]); exact, saturating.
#[inline]
pub fn floor_to_i64(x: f64) -> i64 {
    if x.is_nan() || x.abs() >= 4_503_599_627_370_496.0 {
        return x as i64;
    }
    let i = x as i64;
    i - ((i as f64) > x) as i64
}

/// `x.ceil() as i64` without the libm call (see [`round_to_i64`]); exact, saturating.
#[inline]
pub fn ceil_to_i64(x: f64) -> i64 {
    if x.is_nan() || x.abs() >= 4_503_599_627_370_496.0 {
        return x as i64;
    }
    let i = x as i64;
    i + ((i as f64) < x) as i64
}

fn poisson(rng: &mut ChaCha8Rng, mean: f64) -> u64 {
    if mean <= 0.0 || !mean.is_finite() {
        return 0;
    }
    match Poisson::new(mean) {
        Ok(p) => p.sample(rng) as u64,
        Err(_) => 0,
    }
}

/// Appends the background-activity events of `[t0_s, t1_s)`.
pub fn background_activity(
    rng: &mut ChaCha8Rng,
    resolution: [u32; 2],
    rate_hz: f64,
    t0_s: f64,
    t1_s: f64,
    out: &mut Vec<SimEvent>,
) -> u64 {
    let [w, h] = resolution;
    let n = poisson(rng, rate_hz * w as f64 * h as f64 * (t1_s - t0_s));
    for _ in 0..n {
        out.push(SimEvent {
            t_ns: to_ns(rng.random_range(t0_s..t1_s)),
            x: rng.random_range(0..w) as u16,
            y: rng.random_range(0..h) as u16,
            polarity: rng.random(),
        });
    }
    n
}

/// Appends the hot-pixel events of `[t0_s, t1_s)`.
pub fn hot_pixel_events(
    rng: &mut ChaCha8Rng,
    hot: &[HotPixel],
    rate_hz: f64,
    t0_s: f64,
    t1_s: f64,
    out: &mut Vec<SimEvent>,
) -> u64 {
    let mut total = 0;
    for p in hot {
        let n = poisson(rng, rate_hz * (t1_s - t0_s));
        for _ in 0..n {
            out.push(SimEvent {
                t_ns: to_ns(rng.random_range(t0_s..t1_s)),
                x: p.x,
                y: p.y,
                polarity: p.polarity,
            });
        }
        total += n;
    }
    total
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    /// The fast roundings agree with `f64::round`/`f64::ceil` then `as i64` everywhere: at
    /// halves, near integers, at the 2^52 boundary, on huge, infinite and NaN inputs, and on
    /// random values over many magnitudes.
    #[test]
    fn fast_roundings_equal_the_library_ones() {
        let mut xs = vec![
            0.0,
            -0.0,
            0.5,
            -0.5,
            1.5,
            -1.5,
            2.5,
            -2.5,
            0.49999999999999994,
            -0.49999999999999994,
            1.0 - f64::EPSILON,
            -1.0 + f64::EPSILON,
            4_503_599_627_370_495.5,
            -4_503_599_627_370_495.5,
            4_503_599_627_370_496.0,
            9.3e18,
            -9.3e18,
            1e300,
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::NAN,
            f64::MIN_POSITIVE,
            -f64::MIN_POSITIVE,
        ];
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for _ in 0..200_000 {
            let mag = 10f64.powf(rng.random_range(-3.0..16.0));
            let x: f64 = rng.random_range(-1.0..1.0) * mag;
            xs.push(x);
            xs.push(x.round() + 0.5);
            xs.push(x.floor());
        }
        for &x in &xs {
            assert_eq!(round_to_i64(x), x.round() as i64, "round({x:e})");
            assert_eq!(ceil_to_i64(x), x.ceil() as i64, "ceil({x:e})");
            assert_eq!(floor_to_i64(x), x.floor() as i64, "floor({x:e})");
        }
    }
}
