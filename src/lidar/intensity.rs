//! Per-point return strength, normalised for mutual information.
//!
//! Mutual information compares histograms, so what matters is that the values spread over the
//! histogram's range and that a few specular returns (retro-reflectors, licence plates) do not
//! squeeze everything else into one bin. The values are therefore mapped linearly from the
//! `[lower_quantile, upper_quantile]` range of the finite values onto `[0, 1]` and clamped.
//! Calibrated reflectivity (Ouster) is preferred over raw intensity when both are present:
//! it does not fall off with range.

use super::LidarError;
use crate::sources::pointcloud::PointCloud;

/// Which cloud field the values came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum IntensityField {
    /// `reflectivity`.
    Reflectivity,
    /// `intensity`.
    Intensity,
}

impl IntensityField {
    fn name(self) -> &'static str {
        match self {
            IntensityField::Reflectivity => "reflectivity",
            IntensityField::Intensity => "intensity",
        }
    }
}

/// Normalised per-point intensity.
#[derive(Clone, Debug, PartialEq)]
pub struct NormalisedIntensity {
    /// One value per cloud point in `[0, 1]`; NaN where the source value was not finite
    /// (such points carry no information and are left out of histograms).
    pub values: Vec<f32>,
    /// The source field.
    pub field: IntensityField,
    /// The source values mapped to 0 and 1.
    pub range: [f32; 2],
}

/// Normalises the cloud's reflectivity (or intensity) as described in the module
/// documentation. Quantiles are in `[0, 1]` with `lower < upper`; 0.01 and 0.99 suit most
/// scans.
pub fn normalised_intensity(
    cloud: &PointCloud,
    lower_quantile: f64,
    upper_quantile: f64,
) -> Result<NormalisedIntensity, LidarError> {
    let valid = (0.0..1.0).contains(&lower_quantile)
        && lower_quantile < upper_quantile
        && upper_quantile <= 1.0;
    if !valid {
        return Err(LidarError::InvalidOption {
            name: "quantiles",
            value: upper_quantile,
            expected: "0 ≤ lower < upper ≤ 1",
        });
    }
    let (field, src) = match (&cloud.reflectivity, &cloud.intensity) {
        (Some(r), _) => (IntensityField::Reflectivity, r),
        (None, Some(i)) => (IntensityField::Intensity, i),
        (None, None) => {
            return Err(LidarError::NoIntensity {
                fields: cloud.field_names().join(", "),
            });
        }
    };
    let mut finite: Vec<f32> = src.iter().copied().filter(|v| v.is_finite()).collect();
    if finite.is_empty() {
        return Err(LidarError::NoIntensity {
            fields: format!("{} (no finite values)", field.name()),
        });
    }
    let quantile = |v: &mut Vec<f32>, q: f64| -> f32 {
        let k = ((v.len() - 1) as f64 * q).round() as usize;
        *v.select_nth_unstable_by(k, f32::total_cmp).1
    };
    let lo = quantile(&mut finite, lower_quantile);
    let mut hi = quantile(&mut finite, upper_quantile);
    if hi <= lo {
        // a spike: most values equal. Fall back to the full range before giving up.
        hi = finite.iter().copied().fold(f32::MIN, f32::max);
        if hi <= lo {
            return Err(LidarError::ConstantIntensity {
                field: field.name(),
                value: lo,
                count: finite.len(),
            });
        }
    }
    let scale = 1.0 / (hi - lo);
    let values = src
        .iter()
        .map(|&v| {
            if v.is_finite() {
                ((v - lo) * scale).clamp(0.0, 1.0)
            } else {
                f32::NAN
            }
        })
        .collect();
    Ok(NormalisedIntensity {
        values,
        field,
        range: [lo, hi],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cloud(intensity: Vec<f32>) -> PointCloud {
        let n = intensity.len();
        PointCloud {
            x: vec![0.0; n],
            y: vec![0.0; n],
            z: vec![0.0; n],
            intensity: Some(intensity),
            width: n as u32,
            height: 1,
            ..Default::default()
        }
    }

    #[test]
    fn outliers_are_clipped_and_nan_kept_as_nan() {
        let mut v: Vec<f32> = (0..=100).map(|i| i as f32).collect();
        v.push(10_000.0); // one retro-reflector
        v.push(f32::NAN);
        let n = normalised_intensity(&cloud(v), 0.0, 0.99).unwrap();
        assert_eq!(n.field, IntensityField::Intensity);
        assert_eq!(n.range, [0.0, 100.0]);
        assert_eq!(n.values[50], 0.5);
        assert_eq!(n.values[101], 1.0);
        assert!(n.values[102].is_nan());
    }

    #[test]
    fn reflectivity_is_preferred_and_bad_inputs_are_errors() {
        let mut c = cloud(vec![1.0, 2.0, 3.0]);
        c.reflectivity = Some(vec![10.0, 30.0, 20.0]);
        let n = normalised_intensity(&c, 0.0, 1.0).unwrap();
        assert_eq!(n.field, IntensityField::Reflectivity);
        assert_eq!(n.values, vec![0.0, 1.0, 0.5]);
        assert!(matches!(
            normalised_intensity(&cloud(vec![4.0; 5]), 0.01, 0.99),
            Err(LidarError::ConstantIntensity { .. })
        ));
        c.reflectivity = None;
        c.intensity = None;
        assert!(matches!(
            normalised_intensity(&c, 0.01, 0.99),
            Err(LidarError::NoIntensity { .. })
        ));
        assert!(normalised_intensity(&cloud(vec![1.0, 2.0]), 0.9, 0.1).is_err());
    }
}
