//! `rigcal diff A B`: how far two calibrations of the same rig are apart, per sensor, in
//! physical units and in σ.
//!
//! For an extrinsic, the difference is `ΔT = T_a⁻¹ · T_b = exp(ξ)`, `ξ = [ρ; φ]` in the
//! sensor's frame (the same right perturbation the σ describe); each component of `ξ` is
//! divided by `√(σ_a² + σ_b²)`. Intrinsics and distortion: `Δ = b − a` per parameter, over the
//! combined σ likewise. When neither file has a σ for a value, its σ-distance is absent.

use serde::Serialize;

use super::CalibFile;
use super::named_values::NamedValues;

/// One compared number.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Delta {
    /// Parameter (`fx`, `k1`, `rot_x_deg`, `x_mm` …).
    pub name: String,
    /// Value in A.
    pub a: f64,
    /// Value in B.
    pub b: f64,
    /// `b − a`, in the unit of the name.
    pub delta: f64,
    /// `|b − a| / √(σ_a² + σ_b²)`, when a σ is known.
    pub sigmas: Option<f64>,
}

/// The differences of one sensor.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SensorDiff {
    /// Sensor name.
    pub sensor: String,
    /// Rotation angle between the two extrinsics, degrees.
    pub rotation_deg: f64,
    /// Distance between the two extrinsic translations, millimetres.
    pub translation_mm: f64,
    /// Per-component differences (extrinsic in the sensor frame, then intrinsics, distortion).
    pub deltas: Vec<Delta>,
}

/// The whole comparison.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct DiffReport {
    /// Sensors in both files.
    pub sensors: Vec<SensorDiff>,
    /// Sensors only in A.
    pub only_in_a: Vec<String>,
    /// Sensors only in B.
    pub only_in_b: Vec<String>,
    /// Cameras whose model differs (their intrinsics are not compared).
    pub model_changed: Vec<String>,
}

/// Why two files cannot be compared.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DiffError {
    /// Extrinsics relative to different sensors cannot be compared directly.
    #[error(
        "the calibrations use different reference sensors (`{a}` and `{b}`); extrinsics are \
         only comparable relative to the same reference"
    )]
    DifferentReference {
        /// Reference of A.
        a: String,
        /// Reference of B.
        b: String,
    },
    /// An extrinsic is not a valid pose.
    #[error("sensor `{0}`: invalid extrinsic")]
    InvalidPose(String),
}

impl DiffReport {
    /// The largest σ-distance of any compared number, if any has a σ.
    pub fn max_sigmas(&self) -> Option<f64> {
        self.sensors
            .iter()
            .flat_map(|s| s.deltas.iter().filter_map(|d| d.sigmas))
            .fold(None, |m, x| Some(m.map_or(x, |m: f64| m.max(x))))
    }

    /// A human-readable table.
    pub fn to_text(&self) -> String {
        use std::fmt::Write;
        let mut out = String::new();
        for s in &self.sensors {
            let _ = writeln!(
                out,
                "{}: rotation {:.4}°, translation {:.3} mm",
                s.sensor, s.rotation_deg, s.translation_mm
            );
            let _ = writeln!(
                out,
                "  {:<12} {:>16} {:>16} {:>14} {:>8}",
                "parameter", "A", "B", "B - A", "sigmas"
            );
            for d in &s.deltas {
                let sig = d.sigmas.map_or("-".to_string(), |x| format!("{x:.2}"));
                let _ = writeln!(
                    out,
                    "  {:<12} {:>16.6} {:>16.6} {:>14.6} {:>8}",
                    d.name, d.a, d.b, d.delta, sig
                );
            }
        }
        for name in &self.only_in_a {
            let _ = writeln!(out, "{name}: only in A");
        }
        for name in &self.only_in_b {
            let _ = writeln!(out, "{name}: only in B");
        }
        for name in &self.model_changed {
            let _ = writeln!(out, "{name}: camera model differs; intrinsics not compared");
        }
        match self.max_sigmas() {
            Some(m) => {
                let _ = writeln!(out, "largest difference: {m:.2} sigma");
            }
            None => {
                let _ = writeln!(out, "no sigma in either file: differences in units only");
            }
        }
        out
    }
}

fn combined(a: Option<f64>, b: Option<f64>) -> Option<f64> {
    let s = (a.unwrap_or(0.0).powi(2) + b.unwrap_or(0.0).powi(2)).sqrt();
    (a.is_some() || b.is_some())
        .then_some(s)
        .filter(|s| *s > 0.0)
}

fn table_deltas(
    out: &mut Vec<Delta>,
    a: &NamedValues,
    b: &NamedValues,
    sa: Option<&NamedValues>,
    sb: Option<&NamedValues>,
) {
    for (name, va) in &a.0 {
        let Some(vb) = b.get(name) else { continue };
        let sigma = combined(sa.and_then(|s| s.get(name)), sb.and_then(|s| s.get(name)));
        out.push(Delta {
            name: name.clone(),
            a: *va,
            b: vb,
            delta: vb - va,
            sigmas: sigma.map(|s| (vb - va).abs() / s),
        });
    }
}

/// Compares two calibrations of the same rig.
pub fn diff(a: &CalibFile, b: &CalibFile) -> Result<DiffReport, DiffError> {
    if a.reference != b.reference {
        return Err(DiffError::DifferentReference {
            a: a.reference.clone(),
            b: b.reference.clone(),
        });
    }
    let names = |c: &CalibFile| -> Vec<String> {
        c.cameras
            .iter()
            .map(|x| x.name.clone())
            .chain(c.lidars.iter().map(|x| x.name.clone()))
            .collect()
    };
    let (na, nb) = (names(a), names(b));
    let mut report = DiffReport {
        sensors: Vec::new(),
        only_in_a: na.iter().filter(|n| !nb.contains(n)).cloned().collect(),
        only_in_b: nb.iter().filter(|n| !na.contains(n)).cloned().collect(),
        model_changed: Vec::new(),
    };
    for name in na.iter().filter(|n| nb.contains(n)) {
        let (ea, eb) = (
            a.extrinsic(name).expect("name listed from a"),
            b.extrinsic(name).expect("name listed from b"),
        );
        let pa = ea
            .pose()
            .ok_or_else(|| DiffError::InvalidPose(name.clone()))?;
        let pb = eb
            .pose()
            .ok_or_else(|| DiffError::InvalidPose(name.clone()))?;
        let xi = pa.inverse().compose(&pb).log();
        let (sa, sb) = (ea.sigma(), eb.sigma());
        let mut deltas = Vec::new();
        let labels = [
            "x_mm",
            "y_mm",
            "z_mm",
            "rot_x_deg",
            "rot_y_deg",
            "rot_z_deg",
        ];
        for (i, label) in labels.iter().enumerate() {
            let scale = if i < 3 {
                1e3
            } else {
                180.0 / std::f64::consts::PI
            };
            let sigma = combined(sa.map(|s| s[i]), sb.map(|s| s[i]));
            deltas.push(Delta {
                name: label.to_string(),
                a: 0.0,
                b: xi[i] * scale,
                delta: xi[i] * scale,
                sigmas: sigma.map(|s| xi[i].abs() / s),
            });
        }
        if let (Some(ca), Some(cb)) = (a.camera(name), b.camera(name)) {
            if ca.model != cb.model {
                report.model_changed.push(name.clone());
            } else {
                table_deltas(
                    &mut deltas,
                    &ca.intrinsics,
                    &cb.intrinsics,
                    ca.intrinsics_sigma.as_ref(),
                    cb.intrinsics_sigma.as_ref(),
                );
                table_deltas(
                    &mut deltas,
                    &ca.distortion,
                    &cb.distortion,
                    ca.distortion_sigma.as_ref(),
                    cb.distortion_sigma.as_ref(),
                );
            }
        }
        report.sensors.push(SensorDiff {
            sensor: name.clone(),
            rotation_deg: pa
                .rotation()
                .inverse()
                .compose(pb.rotation())
                .angle()
                .to_degrees(),
            translation_mm: (pb.translation() - pa.translation()).norm() * 1e3,
            deltas,
        });
    }
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::SE3;
    use crate::report::Extrinsic;
    use crate::report::calib_file::tests::sample;

    #[test]
    fn identical_files_differ_by_nothing() {
        let a = sample();
        let report = diff(&a, &a).unwrap();
        assert_eq!(report.sensors.len(), 3);
        assert!(report.max_sigmas().unwrap() < 1e-9);
        assert!(
            report
                .sensors
                .iter()
                .all(|s| s.rotation_deg < 1e-9 && s.translation_mm < 1e-9)
        );
    }

    #[test]
    fn a_moved_camera_is_measured_in_units_and_sigma() {
        let a = sample();
        let mut b = sample();
        let moved = a
            .extrinsic("evk4_right")
            .unwrap()
            .pose()
            .unwrap()
            .compose(&SE3::from_xyz_rpy_deg([0.001, 0.0, 0.0], [0.0, 0.0, 0.1]));
        let sigma = a.extrinsic("evk4_right").unwrap().sigma();
        b.cameras[1].extrinsic = Extrinsic::from_pose(&moved, sigma);
        b.cameras[1].intrinsics.0[0].1 += 0.5; // fx
        let report = diff(&a, &b).unwrap();
        let right = report
            .sensors
            .iter()
            .find(|s| s.sensor == "evk4_right")
            .unwrap();
        assert!(
            (right.translation_mm - 1.0).abs() < 1e-6,
            "{}",
            right.translation_mm
        );
        assert!((right.rotation_deg - 0.1).abs() < 1e-9);
        let fx = right.deltas.iter().find(|d| d.name == "fx").unwrap();
        assert!((fx.delta - 0.5).abs() < 1e-9);
        // fx σ is 0.2123 in both files: 0.5 / (0.2123·√2) = 1.665σ.
        assert!((fx.sigmas.unwrap() - 0.5 / (0.2123f64 * 2f64.sqrt())).abs() < 0.01);
        // Rotation about z by 0.1° with σ_z 0.00573° in both: ≈ 12.3σ, the largest.
        let max = report.max_sigmas().unwrap();
        assert!((max - 0.1 / (0.00573 * 2f64.sqrt())).abs() < 0.1, "{max}");
        let text = report.to_text();
        assert!(
            text.contains("evk4_right: rotation 0.1000°, translation 1.000 mm"),
            "{text}"
        );
    }

    #[test]
    fn different_references_are_refused_and_missing_sensors_listed() {
        let a = sample();
        let mut b = sample();
        b.lidars.clear();
        let report = diff(&a, &b).unwrap();
        assert_eq!(report.only_in_a, vec!["os1".to_string()]);
        b.reference = "evk4_right".into();
        assert!(matches!(
            diff(&a, &b),
            Err(DiffError::DifferentReference { .. })
        ));
    }
}
