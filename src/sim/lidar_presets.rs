//! Beam layouts of common spinning lidars.
//!
//! Sources (design values, not per-unit calibration):
//! - Ouster OS1 (gen 2 and later): 45° vertical field of view (±22.5°) with uniform beam
//!   spacing in the default "uniform" beam configuration; 512, 1024 or 2048 columns per
//!   revolution at 10 Hz (512/1024 also at 20 Hz). Ouster's per-beam azimuth offsets and the
//!   beam-origin offset (~15 mm) are not modelled: all beams of a column fire from the sensor
//!   origin in the column's azimuth.
//! - Velodyne VLP-16: 16 lasers at −15° … +15° in 2° steps, fired in laser-id order
//!   (elevations −15, 1, −13, 3, …, −1, 15) every 2.304 µs within a 55.296 µs firing cycle;
//!   0.2° azimuth resolution at 10 Hz (1800 firings per revolution).

/// A spinning multi-beam lidar's geometry and timing.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LidarPreset {
    /// Model name, e.g. `"ouster-os1-64"`.
    pub name: String,
    /// Elevation of each beam (ring index = position), radians, positive up.
    pub elevations_rad: Vec<f64>,
    /// Firing delay of each beam after its column's timestamp, seconds.
    pub beam_delays_s: Vec<f64>,
    /// Columns (azimuth steps) per revolution.
    pub columns_per_rev: u32,
    /// Revolutions per second, Hz.
    pub rate_hz: f64,
    /// Closest range that returns a point, metres.
    pub min_range_m: f64,
    /// Farthest range that returns a point, metres.
    pub max_range_m: f64,
}

impl LidarPreset {
    /// Ouster OS1 with `beams` uniformly spaced over ±22.5° (ring 0 is the top beam, as in
    /// Ouster's `beam_altitude_angles`), `columns` per revolution (512, 1024 or 2048), 10 Hz.
    pub fn ouster_os1(beams: usize, columns: u32) -> Self {
        let half = 22.5_f64.to_radians();
        let elevations_rad = (0..beams)
            .map(|i| half - 2.0 * half * i as f64 / (beams.max(2) - 1) as f64)
            .collect();
        LidarPreset {
            name: format!("ouster-os1-{beams}"),
            elevations_rad,
            beam_delays_s: vec![0.0; beams],
            columns_per_rev: columns,
            rate_hz: 10.0,
            min_range_m: 0.3,
            max_range_m: 120.0,
        }
    }

    /// Ouster OS1-64, 1024 columns, 10 Hz.
    pub fn ouster_os1_64() -> Self {
        Self::ouster_os1(64, 1024)
    }

    /// Ouster OS1-128, 1024 columns, 10 Hz.
    pub fn ouster_os1_128() -> Self {
        Self::ouster_os1(128, 1024)
    }

    /// Velodyne VLP-16 at 10 Hz: 1800 firings per revolution (0.2°).
    pub fn velodyne_vlp16() -> Self {
        let elevations_deg = [-15, 1, -13, 3, -11, 5, -9, 7, -7, 9, -5, 11, -3, 13, -1, 15];
        LidarPreset {
            name: "velodyne-vlp16".to_string(),
            elevations_rad: elevations_deg
                .iter()
                .map(|d| (*d as f64).to_radians())
                .collect(),
            beam_delays_s: (0..16).map(|i| i as f64 * 2.304e-6).collect(),
            columns_per_rev: 1800,
            rate_hz: 10.0,
            min_range_m: 0.5,
            max_range_m: 100.0,
        }
    }

    /// The preset named `name` (`ouster-os1-64`, `ouster-os1-128`, `velodyne-vlp16`).
    pub fn by_name(name: &str) -> Option<Self> {
        match name {
            "ouster-os1-64" => Some(Self::ouster_os1_64()),
            "ouster-os1-128" => Some(Self::ouster_os1_128()),
            "velodyne-vlp16" => Some(Self::velodyne_vlp16()),
            _ => None,
        }
    }

    /// Number of beams (rings).
    pub fn beams(&self) -> usize {
        self.elevations_rad.len()
    }

    /// Duration of one revolution, seconds.
    pub fn sweep_s(&self) -> f64 {
        1.0 / self.rate_hz
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn os1_is_uniform_over_45_degrees() {
        for p in [LidarPreset::ouster_os1_64(), LidarPreset::ouster_os1_128()] {
            let e = &p.elevations_rad;
            assert!((e[0].to_degrees() - 22.5).abs() < 1e-12);
            assert!((e[e.len() - 1].to_degrees() + 22.5).abs() < 1e-12);
            let step = 45.0 / (e.len() - 1) as f64;
            for w in e.windows(2) {
                assert!(((w[0] - w[1]).to_degrees() - step).abs() < 1e-9);
            }
        }
    }

    #[test]
    fn vlp16_spans_minus15_to_15_in_2_degree_steps() {
        let mut e: Vec<f64> = LidarPreset::velodyne_vlp16()
            .elevations_rad
            .iter()
            .map(|r| r.to_degrees())
            .collect();
        e.sort_by(f64::total_cmp);
        for (i, d) in e.iter().enumerate() {
            assert!((d - (-15.0 + 2.0 * i as f64)).abs() < 1e-9);
        }
        assert_eq!(LidarPreset::velodyne_vlp16().columns_per_rev, 1800); // 0.2° at 10 Hz
    }
}
