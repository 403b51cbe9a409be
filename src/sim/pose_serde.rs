//! Serde form of a rigid transform `T_a_b`: translation in metres and a unit quaternion in
//! `[w, x, y, z]` order (Hamilton convention, `p_a = R p_b + t`).

use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// The serialised record.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseRecord {
    /// Translation `t`, metres.
    pub translation_m: [f64; 3],
    /// Rotation as a unit quaternion `[w, x, y, z]`.
    pub rotation_wxyz: [f64; 4],
}

impl From<&Isometry3<f64>> for PoseRecord {
    fn from(t: &Isometry3<f64>) -> Self {
        let q = t.rotation.quaternion();
        let v = t.translation.vector;
        PoseRecord {
            translation_m: [v.x, v.y, v.z],
            rotation_wxyz: [q.w, q.i, q.j, q.k],
        }
    }
}

impl PoseRecord {
    /// The transform; a quaternion that is not unit is normalised (it must not be zero).
    pub fn to_isometry(&self) -> Option<Isometry3<f64>> {
        let [w, x, y, z] = self.rotation_wxyz;
        let q = Quaternion::new(w, x, y, z);
        let n = q.norm();
        if !(n.is_finite() && n > 1e-12) || self.translation_m.iter().any(|v| !v.is_finite()) {
            return None;
        }
        let [tx, ty, tz] = self.translation_m;
        // A quaternion that is unit to rounding is kept as written, so files round-trip
        // bit-exactly; others are normalised.
        let q = if (n - 1.0).abs() < 1e-12 { q } else { q / n };
        Some(Isometry3::from_parts(
            Translation3::new(tx, ty, tz),
            UnitQuaternion::new_unchecked(q),
        ))
    }
}

/// `#[serde(with = "pose_serde")]` support: serialise.
pub fn serialize<S: Serializer>(t: &Isometry3<f64>, s: S) -> Result<S::Ok, S::Error> {
    PoseRecord::from(t).serialize(s)
}

/// `#[serde(with = "pose_serde")]` support: deserialise (rejects a zero or non-finite pose).
pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<Isometry3<f64>, D::Error> {
    let r = PoseRecord::deserialize(d)?;
    r.to_isometry().ok_or_else(|| {
        serde::de::Error::custom(
            "expected a finite translation_m and a non-zero rotation_wxyz quaternion",
        )
    })
}
