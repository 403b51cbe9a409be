//! The calibrated rig file, `<stem>.calib.toml`: every estimate with its 1-σ uncertainty,
//! residual statistics and provenance.
//!
//! It is meant to be committed to git beside the rig file and diffed across a fleet, so it is
//! byte-deterministic: fields in a fixed order, parameters in the camera model's order, numbers
//! rounded to [`VALUE_DIGITS`]/[`SIGMA_DIGITS`] significant digits
//! ([`super::number_format`]). A file with a NaN or infinite number is never written.
//!
//! Extrinsics are `T_<reference>_<sensor>` (`p_ref = T_ref_sensor · p_sensor`), given three
//! ways: `xyz_m`, `rpy_deg` (ROS fixed-axis roll-pitch-yaw, `R = Rz(yaw)·Ry(pitch)·Rx(roll)`)
//! and `quaternion_xyzw`. When a file is read the quaternion is authoritative and the rpy must
//! agree with it (so a hand edit of one but not the other is caught). Rotation σ are of the
//! right perturbation `R·exp(φ)`: about the sensor's own axes, in degrees.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::named_values::NamedValues;
use super::number_format::{SIGMA_DIGITS, VALUE_DIGITS, round_significant};
use crate::geometry::{SE3, SO3};

/// The `format` value of every calib file.
pub const FORMAT: &str = "rigcal-calib";
/// The calib file version this build writes and reads.
pub const VERSION: u32 = 1;

/// Parameter names of a camera model's intrinsics, in order.
pub const INTRINSIC_NAMES: [&str; 4] = ["fx", "fy", "cx", "cy"];

/// Distortion coefficient names of a camera model (Kalibr names), in order, or `None` for an
/// unknown model.
pub fn distortion_names(model: &str) -> Option<&'static [&'static str]> {
    match model {
        "pinhole-radtan" => Some(&["k1", "k2", "p1", "p2", "k3"]),
        "pinhole-equi" => Some(&["k1", "k2", "k3", "k4"]),
        "pinhole-none" => Some(&[]),
        _ => None,
    }
}

/// A calibrated rig.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct CalibFile {
    /// Always `"rigcal-calib"`.
    pub format: String,
    /// Calib file format version (1).
    pub version: u32,
    /// The rig's name (from the rig file).
    pub rig: String,
    /// The sensor every extrinsic is relative to.
    pub reference: String,
    /// Where the estimates came from.
    pub provenance: Provenance,
    /// Cameras (event and frame).
    #[serde(default, rename = "camera", skip_serializing_if = "Vec::is_empty")]
    pub cameras: Vec<CameraCalib>,
    /// Lidars.
    #[serde(default, rename = "lidar", skip_serializing_if = "Vec::is_empty")]
    pub lidars: Vec<LidarCalib>,
    /// Stereo pairs of the rig (for exports that describe a pair, e.g. OpenCV's `R`, `T`).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub stereo: Vec<StereoPair>,
    /// Residual statistics per sensor and factor type.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub residuals: Vec<ResidualStats>,
    /// Observability and other warnings of the solve.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub warnings: Vec<String>,
    /// The solver's summary.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub solver: Option<SolverStats>,
}

/// Where a calibration came from.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Provenance {
    /// Version of rigcal that wrote the file.
    pub rigcal_version: String,
    /// The rig file, as given on the command line.
    pub rig_file: String,
    /// SHA-256 of the rig file's bytes, hex.
    pub rig_sha256: String,
    /// `true` when this file is the simulator's ground truth rather than an estimate.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub truth: bool,
    /// Every input recording.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub inputs: Vec<InputFile>,
    /// The time spans used, per capture.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub captures: Vec<CaptureSpan>,
}

/// One input recording.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct InputFile {
    /// Path relative to the rig file.
    pub path: String,
    /// SHA-256 of its bytes, hex.
    pub sha256: String,
    /// Size in bytes.
    pub bytes: u64,
}

/// A capture's time span.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct CaptureSpan {
    /// Capture name.
    pub name: String,
    /// `[start, end]`, seconds from the start of the recording.
    pub span_s: [f64; 2],
}

/// Event or frame camera.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum CameraKind {
    /// An event camera.
    Event,
    /// A frame (RGB or grey) camera.
    Frame,
}

/// One camera's calibration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct CameraCalib {
    /// Sensor name.
    pub name: String,
    /// Event or frame camera.
    pub kind: CameraKind,
    /// Camera model (Kalibr name): `pinhole-radtan`, `pinhole-equi`, `pinhole-none`.
    pub model: String,
    /// `[width, height]`, pixels.
    pub resolution: [u32; 2],
    /// The data topic, when the source was a bag (Kalibr's `rostopic`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub topic: Option<String>,
    /// `fx, fy, cx, cy`, pixels (OpenCV convention: pixel centres at integers).
    pub intrinsics: NamedValues,
    /// 1-σ of the intrinsics; absent when unknown (a fixed or a true value).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub intrinsics_sigma: Option<NamedValues>,
    /// Distortion coefficients in the model's order (radtan: k1 k2 p1 p2 k3).
    pub distortion: NamedValues,
    /// 1-σ of the distortion coefficients.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub distortion_sigma: Option<NamedValues>,
    /// `T_reference_camera`.
    pub extrinsic: Extrinsic,
}

/// Two cameras calibrated as a stereo pair.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct StereoPair {
    /// Left camera name.
    pub left: String,
    /// Right camera name.
    pub right: String,
}

/// One lidar's calibration.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct LidarCalib {
    /// Sensor name.
    pub name: String,
    /// The data topic, when the source was a bag.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub topic: Option<String>,
    /// `T_reference_lidar`.
    pub extrinsic: Extrinsic,
}

/// `T_reference_sensor` with its uncertainty.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Extrinsic {
    /// Translation, metres.
    pub xyz_m: [f64; 3],
    /// Roll, pitch, yaw in degrees (ROS fixed axes; informative — the quaternion rules).
    pub rpy_deg: [f64; 3],
    /// Rotation as a unit quaternion `[x, y, z, w]` with `w ≥ 0`.
    pub quaternion_xyzw: [f64; 4],
    /// 1-σ of the translation, metres.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sigma_xyz_m: Option<[f64; 3]>,
    /// 1-σ of the rotation about the sensor's x, y, z axes, degrees.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sigma_rot_deg: Option<[f64; 3]>,
}

/// Residual statistics of one factor type on one sensor.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ResidualStats {
    /// Sensor name.
    pub sensor: String,
    /// Factor type (`line reprojection`, `point-to-plane`, …).
    pub factor: String,
    /// Unit of the residuals (`px`, `m`).
    pub unit: String,
    /// Number of scalar residuals.
    pub count: u64,
    /// Root mean square.
    pub rms: f64,
    /// Median of the absolute values.
    pub median_abs: f64,
    /// Largest absolute value.
    pub max_abs: f64,
    /// Residual blocks down-weighted as outliers by the robust loss.
    pub outliers: u64,
}

/// The solver's summary.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SolverStats {
    /// Termination reason.
    pub termination: String,
    /// Iterations.
    pub iterations: u32,
    /// Cost before.
    pub initial_cost: f64,
    /// Cost after.
    pub final_cost: f64,
}

/// Why a calib file could not be read or written.
#[derive(Debug, thiserror::Error)]
pub enum CalibError {
    /// Not valid TOML or not the calib format.
    #[error("{path}:{line}:{column}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// Line, from 1.
        line: usize,
        /// Column, from 1.
        column: usize,
        /// What is wrong.
        message: String,
    },
    /// Well-formed but inconsistent.
    #[error("{path}: {message}")]
    Invalid {
        /// The file.
        path: String,
        /// What is wrong.
        message: String,
    },
    /// A value to be written is NaN or infinite.
    #[error("refusing to write a calib file with a non-finite number: {what}")]
    NonFinite {
        /// Which value.
        what: String,
    },
}

impl Extrinsic {
    /// From a pose and optional 6-vector σ `[ρ (m); φ (rad)]` of the right perturbation.
    pub fn from_pose(t_ref_sensor: &SE3, sigma: Option<[f64; 6]>) -> Self {
        let q = t_ref_sensor.rotation().quaternion();
        let s = if q.w < 0.0 { -1.0 } else { 1.0 };
        let t = t_ref_sensor.translation();
        Extrinsic {
            xyz_m: [t.x, t.y, t.z],
            rpy_deg: t_ref_sensor.rotation().to_rpy_deg(),
            quaternion_xyzw: [s * q.i, s * q.j, s * q.k, s * q.w],
            sigma_xyz_m: sigma.map(|s| [s[0], s[1], s[2]]),
            sigma_rot_deg: sigma.map(|s| [s[3].to_degrees(), s[4].to_degrees(), s[5].to_degrees()]),
        }
    }

    /// The pose, from the quaternion and translation.
    pub fn pose(&self) -> Option<SE3> {
        let [x, y, z, w] = self.quaternion_xyzw;
        let r = SO3::from_wxyz(w, x, y, z)?;
        Some(SE3::from_parts(r, nalgebra::Vector3::from(self.xyz_m)))
    }

    /// σ as `[ρ (m); φ (rad)]`, when both parts are known.
    pub fn sigma(&self) -> Option<[f64; 6]> {
        let (t, r) = (self.sigma_xyz_m?, self.sigma_rot_deg?);
        Some([
            t[0],
            t[1],
            t[2],
            r[0].to_radians(),
            r[1].to_radians(),
            r[2].to_radians(),
        ])
    }

    fn rounded(&self) -> Self {
        let v = |a: [f64; 3]| a.map(|x| round_significant(x, VALUE_DIGITS));
        Extrinsic {
            xyz_m: v(self.xyz_m),
            rpy_deg: v(self.rpy_deg),
            quaternion_xyzw: self
                .quaternion_xyzw
                .map(|x| round_significant(x, VALUE_DIGITS)),
            sigma_xyz_m: self
                .sigma_xyz_m
                .map(|a| a.map(|x| round_significant(x, SIGMA_DIGITS))),
            sigma_rot_deg: self
                .sigma_rot_deg
                .map(|a| a.map(|x| round_significant(x, SIGMA_DIGITS))),
        }
    }

    fn numbers(&self) -> Vec<(&'static str, f64)> {
        let mut out: Vec<(&'static str, f64)> = Vec::new();
        out.extend(self.xyz_m.iter().map(|&x| ("xyz_m", x)));
        out.extend(self.rpy_deg.iter().map(|&x| ("rpy_deg", x)));
        out.extend(self.quaternion_xyzw.iter().map(|&x| ("quaternion_xyzw", x)));
        out.extend(
            self.sigma_xyz_m
                .iter()
                .flatten()
                .map(|&x| ("sigma_xyz_m", x)),
        );
        out.extend(
            self.sigma_rot_deg
                .iter()
                .flatten()
                .map(|&x| ("sigma_rot_deg", x)),
        );
        out
    }
}

impl CalibFile {
    /// An empty calibration of `rig` relative to `reference`.
    pub fn new(rig: &str, reference: &str, provenance: Provenance) -> Self {
        CalibFile {
            format: FORMAT.to_string(),
            version: VERSION,
            rig: rig.to_string(),
            reference: reference.to_string(),
            provenance,
            cameras: Vec::new(),
            lidars: Vec::new(),
            stereo: Vec::new(),
            residuals: Vec::new(),
            warnings: Vec::new(),
            solver: None,
        }
    }

    /// The extrinsic of the named sensor.
    pub fn extrinsic(&self, sensor: &str) -> Option<&Extrinsic> {
        self.cameras
            .iter()
            .find(|c| c.name == sensor)
            .map(|c| &c.extrinsic)
            .or_else(|| {
                self.lidars
                    .iter()
                    .find(|l| l.name == sensor)
                    .map(|l| &l.extrinsic)
            })
    }

    /// The same calibration with every extrinsic relative to `frame`, one of its sensors:
    /// `T_frame_s = T_ref_frame⁻¹ · T_ref_s`, and `frame` as the reference. σ are dropped
    /// (they are of the old parametrisation); stereo pairs are relative already. `None` when
    /// `frame` is not one of its sensors.
    pub fn rerooted(mut self, frame: &str) -> Option<CalibFile> {
        if frame == self.reference {
            return Some(self);
        }
        let t_frame_ref = self.extrinsic(frame)?.pose()?.inverse();
        let reroot = |e: &mut Extrinsic| -> Option<()> {
            *e = Extrinsic::from_pose(&t_frame_ref.compose(&e.pose()?), None);
            Some(())
        };
        for c in &mut self.cameras {
            reroot(&mut c.extrinsic)?;
        }
        for l in &mut self.lidars {
            reroot(&mut l.extrinsic)?;
        }
        self.reference = frame.to_string();
        Some(self)
    }

    /// The camera named `name`.
    pub fn camera(&self, name: &str) -> Option<&CameraCalib> {
        self.cameras.iter().find(|c| c.name == name)
    }

    /// The file's text: a header comment, then the TOML. Numbers are rounded (see the module
    /// documentation); a non-finite number is an error and nothing is produced.
    pub fn to_toml_string(&self) -> Result<String, CalibError> {
        self.check_finite()?;
        let rounded = self.rounded();
        let body = toml::to_string(&rounded).map_err(|e| CalibError::NonFinite {
            what: e.to_string(),
        })?;
        Ok(format!(
            "# Calibrated rig written by rigcal {}: estimates with 1-sigma uncertainties.\n\
             # Regenerate with `rigcal solve`; compare with `rigcal diff`.\n{body}",
            self.provenance.rigcal_version
        ))
    }

    /// Parses and checks a calib file's text; `path` names it in errors.
    pub fn from_toml_str(text: &str, path: &str) -> Result<Self, CalibError> {
        let file: CalibFile = toml::from_str(text).map_err(|e| {
            let (line, column) = e
                .span()
                .map(|s| line_column(text, s.start))
                .unwrap_or((1, 1));
            CalibError::Parse {
                path: path.to_string(),
                line,
                column,
                message: e.message().to_string(),
            }
        })?;
        file.validate(path)?;
        Ok(file)
    }

    /// Reads and checks a calib file.
    pub fn read(path: &std::path::Path) -> Result<Self, CalibError> {
        let shown = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|e| CalibError::Invalid {
            path: shown.clone(),
            message: format!("cannot read: {e}"),
        })?;
        let text = String::from_utf8(bytes).map_err(|e| CalibError::Invalid {
            path: shown.clone(),
            message: format!("not UTF-8 (byte {})", e.utf8_error().valid_up_to()),
        })?;
        Self::from_toml_str(&text, &shown)
    }

    fn validate(&self, path: &str) -> Result<(), CalibError> {
        let invalid = |message: String| CalibError::Invalid {
            path: path.to_string(),
            message,
        };
        if self.format != FORMAT {
            return Err(invalid(format!(
                "`format` is `{}`, expected `{FORMAT}` (is this a rig file? calib files are \
                 written by `rigcal solve`)",
                self.format
            )));
        }
        if self.version != VERSION {
            return Err(invalid(format!(
                "calib file version {} is not supported by this rigcal (reads version {VERSION})",
                self.version
            )));
        }
        let mut names = std::collections::BTreeSet::new();
        for name in self
            .cameras
            .iter()
            .map(|c| &c.name)
            .chain(self.lidars.iter().map(|l| &l.name))
        {
            if !names.insert(name) {
                return Err(invalid(format!("sensor `{name}` appears twice")));
            }
        }
        for pair in &self.stereo {
            for side in [&pair.left, &pair.right] {
                if self.camera(side).is_none() {
                    return Err(invalid(format!(
                        "stereo pair {} / {}: `{side}` is not a camera of this file",
                        pair.left, pair.right
                    )));
                }
            }
        }
        if !names.contains(&self.reference) {
            return Err(invalid(format!(
                "reference `{}` is not one of the sensors ({})",
                self.reference,
                names
                    .iter()
                    .map(|s| s.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            )));
        }
        for cam in &self.cameras {
            let Some(dist) = distortion_names(&cam.model) else {
                return Err(invalid(format!(
                    "camera `{}`: unknown model `{}` (expected pinhole-radtan, pinhole-equi or \
                     pinhole-none)",
                    cam.name, cam.model
                )));
            };
            let check = |what: &str, table: &NamedValues, expected: &[&str]| {
                let got: Vec<&str> = table.names().collect();
                let mut sorted_got = got.clone();
                sorted_got.sort_unstable();
                let mut sorted_expected = expected.to_vec();
                sorted_expected.sort_unstable();
                if sorted_got != sorted_expected {
                    Err(invalid(format!(
                        "camera `{}`: {what} of a {} camera are [{}], got [{}]",
                        cam.name,
                        cam.model,
                        expected.join(", "),
                        got.join(", ")
                    )))
                } else {
                    Ok(())
                }
            };
            check("intrinsics", &cam.intrinsics, &INTRINSIC_NAMES)?;
            check("distortion coefficients", &cam.distortion, dist)?;
            if let Some(s) = &cam.intrinsics_sigma {
                check("intrinsics_sigma", s, &INTRINSIC_NAMES)?;
            }
            if let Some(s) = &cam.distortion_sigma {
                check("distortion_sigma", s, dist)?;
            }
        }
        for (name, ext) in self
            .cameras
            .iter()
            .map(|c| (&c.name, &c.extrinsic))
            .chain(self.lidars.iter().map(|l| (&l.name, &l.extrinsic)))
        {
            let q = ext.quaternion_xyzw;
            let norm = q.iter().map(|x| x * x).sum::<f64>().sqrt();
            if (norm - 1.0).abs() > 1e-6 {
                return Err(invalid(format!(
                    "sensor `{name}`: quaternion_xyzw has norm {norm}, expected 1"
                )));
            }
            let pose = ext
                .pose()
                .ok_or_else(|| invalid(format!("sensor `{name}`: invalid quaternion_xyzw")))?;
            let from_rpy = SO3::from_rpy_deg(ext.rpy_deg);
            let disagreement = pose
                .rotation()
                .inverse()
                .compose(&from_rpy)
                .angle()
                .to_degrees();
            if disagreement > 1e-5 {
                return Err(invalid(format!(
                    "sensor `{name}`: rpy_deg and quaternion_xyzw disagree by {disagreement:.6}°; \
                     edit both or neither (the quaternion is used)"
                )));
            }
        }
        self.check_finite().map_err(|e| invalid(e.to_string()))
    }

    fn check_finite(&self) -> Result<(), CalibError> {
        let bad = |what: String| Err(CalibError::NonFinite { what });
        for cam in &self.cameras {
            for (table, label) in [
                (Some(&cam.intrinsics), "intrinsics"),
                (cam.intrinsics_sigma.as_ref(), "intrinsics_sigma"),
                (Some(&cam.distortion), "distortion"),
                (cam.distortion_sigma.as_ref(), "distortion_sigma"),
            ] {
                for (n, v) in table.iter().flat_map(|t| t.0.iter()) {
                    if !v.is_finite() {
                        return bad(format!("camera `{}` {label}.{n} = {v}", cam.name));
                    }
                }
            }
            for (label, v) in cam.extrinsic.numbers() {
                if !v.is_finite() {
                    return bad(format!("camera `{}` extrinsic.{label} = {v}", cam.name));
                }
            }
        }
        for lidar in &self.lidars {
            for (label, v) in lidar.extrinsic.numbers() {
                if !v.is_finite() {
                    return bad(format!("lidar `{}` extrinsic.{label} = {v}", lidar.name));
                }
            }
        }
        for r in &self.residuals {
            for v in [r.rms, r.median_abs, r.max_abs] {
                if !v.is_finite() {
                    return bad(format!("residuals of `{}` ({}) = {v}", r.sensor, r.factor));
                }
            }
        }
        if let Some(s) = &self.solver
            && (!s.initial_cost.is_finite() || !s.final_cost.is_finite())
        {
            return bad("solver cost".to_string());
        }
        Ok(())
    }

    fn rounded(&self) -> Self {
        let mut out = self.clone();
        let value = |t: &NamedValues| t.map(|x| round_significant(x, VALUE_DIGITS));
        let sigma = |t: &NamedValues| t.map(|x| round_significant(x, SIGMA_DIGITS));
        for cam in &mut out.cameras {
            cam.intrinsics.reorder(&INTRINSIC_NAMES);
            if let Some(names) = distortion_names(&cam.model) {
                cam.distortion.reorder(names);
                if let Some(s) = &mut cam.distortion_sigma {
                    s.reorder(names);
                }
            }
            if let Some(s) = &mut cam.intrinsics_sigma {
                s.reorder(&INTRINSIC_NAMES);
            }
            cam.intrinsics = value(&cam.intrinsics);
            cam.distortion = value(&cam.distortion);
            cam.intrinsics_sigma = cam.intrinsics_sigma.as_ref().map(sigma);
            cam.distortion_sigma = cam.distortion_sigma.as_ref().map(sigma);
            cam.extrinsic = cam.extrinsic.rounded();
        }
        for lidar in &mut out.lidars {
            lidar.extrinsic = lidar.extrinsic.rounded();
        }
        for r in &mut out.residuals {
            r.rms = round_significant(r.rms, SIGMA_DIGITS);
            r.median_abs = round_significant(r.median_abs, SIGMA_DIGITS);
            r.max_abs = round_significant(r.max_abs, SIGMA_DIGITS);
        }
        if let Some(s) = &mut out.solver {
            s.initial_cost = round_significant(s.initial_cost, VALUE_DIGITS);
            s.final_cost = round_significant(s.final_cost, VALUE_DIGITS);
        }
        for c in &mut out.provenance.captures {
            c.span_s = c.span_s.map(|x| round_significant(x, VALUE_DIGITS));
        }
        out
    }
}

/// 1-based line and column of byte `offset` in `text`.
pub fn line_column(text: &str, offset: usize) -> (usize, usize) {
    let mut offset = offset.min(text.len());
    while !text.is_char_boundary(offset) {
        offset -= 1;
    }
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let column = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, column)
}

/// The JSON Schema of the calib file.
pub fn json_schema() -> serde_json::Value {
    serde_json::to_value(schemars::schema_for!(CalibFile))
        .expect("a JSON Schema is always representable as JSON")
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    pub(crate) use crate::testing::sample_calib::sample;

    #[test]
    fn round_trips_through_text_and_is_byte_stable() {
        let calib = sample();
        let text = calib.to_toml_string().unwrap();
        let back = CalibFile::from_toml_str(&text, "x.calib.toml").unwrap();
        assert_eq!(
            back.to_toml_string().unwrap(),
            text,
            "re-writing changes bytes"
        );
        let fx = back
            .camera("evk4_left")
            .unwrap()
            .intrinsics
            .get("fx")
            .unwrap();
        assert_eq!(fx, 1650.213457);
        assert!(text.contains("fx = 1650.213457\n"), "{text}");
        let pose = back.extrinsic("evk4_right").unwrap().pose().unwrap();
        let truth = SE3::from_xyz_rpy_deg([0.12, 0.001, -0.002], [0.3, -0.2, 0.5]);
        assert!(pose.inverse().compose(&truth).log().norm() < 1e-9);
    }

    #[test]
    fn rerooting_keeps_every_relative_pose_and_names_the_new_reference() {
        let calib = sample();
        let pose = |c: &CalibFile, n: &str| c.extrinsic(n).unwrap().pose().unwrap();
        let rel = |c: &CalibFile, a: &str, b: &str| pose(c, a).inverse().compose(&pose(c, b));
        let re = calib
            .clone()
            .rerooted("evk4_right")
            .expect("a sensor of the file");
        assert_eq!(re.reference, "evk4_right");
        assert!(
            pose(&re, "evk4_right").log().norm() < 1e-12,
            "the frame is the identity"
        );
        for (a, b) in [
            ("evk4_left", "evk4_right"),
            ("evk4_left", "os1"),
            ("os1", "evk4_right"),
        ] {
            let d = rel(&calib, a, b).inverse().compose(&rel(&re, a, b));
            assert!(
                d.log().norm() < 1e-12,
                "T_{a}_{b} changed by {}",
                d.log().norm()
            );
        }
        // T_right_left = T_ref_right⁻¹ · T_ref_left
        let want = pose(&calib, "evk4_right")
            .inverse()
            .compose(&pose(&calib, "evk4_left"));
        assert!(want.inverse().compose(&pose(&re, "evk4_left")).log().norm() < 1e-12);
        assert!(
            re.extrinsic("evk4_left").unwrap().sigma().is_none(),
            "σ are dropped"
        );
        assert_eq!(
            calib.clone().rerooted(&calib.reference),
            Some(calib.clone())
        );
        assert!(calib.rerooted("no-such-sensor").is_none());
    }

    #[test]
    fn parameters_are_written_in_model_order() {
        let mut calib = sample();
        calib.cameras[0].distortion.0.reverse();
        let text = calib.to_toml_string().unwrap();
        let k1 = text.find("k1 = -0.1012345679").unwrap();
        let k3 = text.find("k3 = 0").unwrap();
        assert!(k1 < k3);
    }

    #[test]
    fn non_finite_values_are_never_written() {
        let mut calib = sample();
        calib.cameras[1].intrinsics.0[0].1 = f64::NAN;
        let err = calib.to_toml_string().unwrap_err();
        assert!(err.to_string().contains("evk4_right"), "{err}");
        assert!(err.to_string().contains("fx"), "{err}");
    }

    #[test]
    fn inconsistent_files_are_rejected_with_the_reason() {
        let text = sample().to_toml_string().unwrap();
        let edited = text.replacen("rpy_deg = [0.3,", "rpy_deg = [0.4,", 1);
        assert_ne!(edited, text);
        let err = CalibFile::from_toml_str(&edited, "a.calib.toml").unwrap_err();
        assert!(err.to_string().contains("disagree"), "{err}");
        let err =
            CalibFile::from_toml_str(&text.replace("fy = ", "fz = "), "a.calib.toml").unwrap_err();
        assert!(err.to_string().contains("[fx, fy, cx, cy]"), "{err}");
        let err = CalibFile::from_toml_str(&text.replace("format = ", "formt = "), "a.calib.toml")
            .unwrap_err();
        assert!(matches!(err, CalibError::Parse { line: 3, .. }), "{err}");
        let err = CalibFile::from_toml_str(
            &text.replace("reference = \"evk4_left\"", "reference = \"x\""),
            "a",
        )
        .unwrap_err();
        assert!(err.to_string().contains("reference `x`"), "{err}");
    }
}
