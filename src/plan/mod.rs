//! What a rig needs estimated, from which captures, and in which order — decided from the rig
//! file alone, before any data is decoded.
//!
//! [`Plan::new`] turns a validated rig file into the list of variables (intrinsics of every
//! camera, the extrinsic `T_reference_sensor` of every other sensor, one target pose per
//! view), the factor groups each capture's `use` asks for, and the initialisation steps in the
//! order DESIGN.md fixes: cameras from lines → stereo → lidar (certified SDP) → mutual
//! information → one joint Levenberg–Marquardt over everything. What cannot be estimated (a
//! camera no capture gives lines to, a lidar without a target or MI capture) is listed in
//! [`Plan::problems`] with the reason, so `rigcal plan` and `rigcal solve` say it before any work.
//!
//! `rigcal plan RIG.toml [--json]` prints this; `pipeline` executes it.

mod calib_guess;

pub use calib_guess::{GuessFromError, MAX_CALIB_FILE_BYTES};

use serde::Serialize;

use crate::config::{CaptureUse, LoadedRig, SensorKind, TargetShape};
use crate::geometry::camera::CameraModelKind;

/// One camera to calibrate.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CameraPlan {
    /// Sensor name.
    pub name: String,
    /// `event_camera` or `frame_camera`.
    pub kind: SensorKind,
    /// Camera model (serialised as its Kalibr name).
    #[serde(serialize_with = "kalibr_name")]
    pub model: CameraModelKind,
    /// `[width, height]`, pixels.
    pub resolution: [u32; 2],
    /// Every intrinsic parameter name of the model, in storage order.
    pub parameters: Vec<&'static str>,
    /// The guess per parameter, from the rig file or its `guess_from` calib file (`None`:
    /// estimated from the data first).
    pub guess: Vec<Option<f64>>,
    /// Parameters held at their guess (`fixed = […]`).
    pub fixed: Vec<String>,
    /// Guess of `T_reference_camera` as `(xyz_m, rpy_deg)`, if given.
    pub extrinsic_guess: Option<([f64; 3], [f64; 3])>,
    /// Whether this camera is the reference (its extrinsic is the identity).
    pub is_reference: bool,
    /// Captures that give this camera lines.
    pub line_captures: Vec<String>,
}

impl CameraPlan {
    /// Number of estimated intrinsic coordinates (all minus the fixed ones).
    pub fn estimated_intrinsics(&self) -> usize {
        self.parameters.len() - self.fixed.len()
    }
}

/// One lidar to calibrate.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LidarPlan {
    /// Sensor name.
    pub name: String,
    /// Whether this lidar is the reference.
    pub is_reference: bool,
    /// Guess of `T_reference_lidar` as `(xyz_m, rpy_deg)`, if given.
    pub extrinsic_guess: Option<([f64; 3], [f64; 3])>,
    /// Cameras it is paired with.
    pub cameras: Vec<String>,
}

/// One time segment and what it is used for.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct CapturePlan {
    /// Capture name.
    pub name: String,
    /// `[start, end]`, seconds from the recording start.
    pub span_s: [f64; 2],
    /// What the capture is used for.
    pub uses: Vec<CaptureUse>,
    /// Sensors that take part (all sensors unless the capture lists some).
    pub sensors: Vec<String>,
}

/// A group of factors of one kind for one sensor (or pair) from one capture.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FactorGroup {
    /// Factor kind: `line_reprojection`, `point_to_plane`, `point_to_line`, `mutual_information`.
    pub kind: &'static str,
    /// The sensor whose measurements these are.
    pub sensor: String,
    /// The camera a mutual-information group compares the lidar with.
    pub camera: Option<String>,
    /// The capture.
    pub capture: String,
    /// Residual unit.
    pub unit: &'static str,
}

/// A variable (or a family of them).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct VariablePlan {
    /// Key as printed by `graph::Key` (`evk4_left/intrinsics`, `view/*/target_pose`).
    pub key: String,
    /// Estimated coordinates of one such variable.
    pub dim: usize,
    /// What it is, for people.
    pub what: String,
}

/// One initialisation step, in execution order.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct InitStep {
    /// Short name (`camera_lines`, `stereo`, `lidar_sdp`, `mutual_information`, `joint`).
    pub step: &'static str,
    /// The sensors it concerns.
    pub sensors: Vec<String>,
    /// What it does.
    pub what: String,
}

/// Everything `rigcal solve` will do for a rig (see the module documentation).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Plan {
    /// Rig name.
    pub rig: String,
    /// Reference sensor.
    pub reference: String,
    /// The calib file the guesses come from (`guess_from`, as written in the rig file), when
    /// [`Plan::load`] applied one.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub guess_from: Option<String>,
    /// The target, in words.
    pub target: Option<String>,
    /// Whether the target's model lines are coplanar.
    pub target_planar: Option<bool>,
    /// Cameras.
    pub cameras: Vec<CameraPlan>,
    /// Lidars.
    pub lidars: Vec<LidarPlan>,
    /// Stereo pairs `(left, right)`.
    pub stereo: Vec<(String, String)>,
    /// Captures.
    pub captures: Vec<CapturePlan>,
    /// Variables.
    pub variables: Vec<VariablePlan>,
    /// Factor groups.
    pub factors: Vec<FactorGroup>,
    /// Initialisation steps, in order.
    pub steps: Vec<InitStep>,
    /// What cannot be estimated, and why.
    pub problems: Vec<String>,
}

fn extrinsic_of(
    xyz: Option<&crate::config::Spanned<[f64; 3]>>,
    rpy: Option<&crate::config::Spanned<[f64; 3]>>,
) -> Option<([f64; 3], [f64; 3])> {
    if xyz.is_none() && rpy.is_none() {
        return None;
    }
    Some((xyz.map_or([0.0; 3], |v| **v), rpy.map_or([0.0; 3], |v| **v)))
}

impl Plan {
    /// The plan of a validated rig file, with the guesses written in it (`guess_from` is
    /// applied by [`Plan::load`], which `rigcal plan` and `rigcal solve` use). Never fails:
    /// what cannot be estimated goes into [`Plan::problems`].
    pub fn new(loaded: &LoadedRig) -> Plan {
        let rig = &loaded.rig;
        let reference = rig.reference_name().unwrap_or_default().to_string();
        let all_sensors: Vec<String> = rig.sensors().iter().map(|s| s.name.to_string()).collect();
        let captures: Vec<CapturePlan> = rig
            .capture
            .iter()
            .map(|c| CapturePlan {
                name: c.name.to_string(),
                span_s: *c.span_s,
                uses: c.uses.iter().map(|u| **u).collect(),
                sensors: match &c.sensors {
                    Some(s) => s.iter().map(|s| s.to_string()).collect(),
                    None => all_sensors.clone(),
                },
            })
            .collect();
        let uses = |sensor: &str, u: CaptureUse| -> Vec<String> {
            captures
                .iter()
                .filter(|c| c.uses.contains(&u) && c.sensors.iter().any(|s| s == sensor))
                .map(|c| c.name.clone())
                .collect()
        };
        let shape = rig.target.as_ref().and_then(|t| t.shape());
        let mut problems = Vec::new();

        let mut cameras = Vec::new();
        for c in rig.cameras() {
            let name = c.name().to_string();
            let model = match CameraModelKind::from_kalibr_name(c.model().key()) {
                Ok(m) => m,
                Err(e) => {
                    problems.push(format!("camera `{name}`: {e}"));
                    continue;
                }
            };
            let parameters: Vec<&'static str> = model.param_names().to_vec();
            let entries = c.guess().map(|g| g.intrinsic_entries()).unwrap_or_default();
            let guess = parameters
                .iter()
                .map(|p| entries.iter().find(|(n, _)| n == p).map(|(_, v)| ***v))
                .collect();
            let line_captures = uses(&name, CaptureUse::Lines);
            if line_captures.is_empty() {
                problems.push(format!(
                    "camera `{name}`: no capture uses `lines` for it, so its intrinsics cannot be \
                     estimated"
                ));
            }
            if shape.is_none() {
                problems.push(format!(
                    "camera `{name}`: the rig has no [target], so there are no model lines to \
                     calibrate against"
                ));
            }
            cameras.push(CameraPlan {
                is_reference: name == reference,
                extrinsic_guess: c
                    .guess()
                    .and_then(|g| extrinsic_of(g.xyz_m.as_ref(), g.rpy_deg.as_ref())),
                kind: match c.kind() {
                    crate::config::CameraKind::Event => SensorKind::EventCamera,
                    crate::config::CameraKind::Frame => SensorKind::FrameCamera,
                },
                name,
                model,
                resolution: **c.resolution(),
                parameters,
                guess,
                fixed: c.fixed().iter().map(|f| f.to_string()).collect(),
                line_captures,
            });
        }

        let pairs = rig.lidar_camera_pairs();
        let lidars: Vec<LidarPlan> = rig
            .lidar
            .iter()
            .map(|l| LidarPlan {
                name: l.name.to_string(),
                is_reference: l.name.as_str() == reference,
                extrinsic_guess: l
                    .guess
                    .as_ref()
                    .and_then(|g| extrinsic_of(g.xyz_m.as_ref(), g.rpy_deg.as_ref())),
                cameras: pairs
                    .iter()
                    .filter(|(li, _)| *li == l.name.as_str())
                    .map(|(_, c)| c.to_string())
                    .collect(),
            })
            .collect();

        let mut factors = Vec::new();
        for c in &captures {
            for u in &c.uses {
                match u {
                    CaptureUse::Lines => {
                        for cam in cameras.iter().filter(|k| c.sensors.contains(&k.name)) {
                            factors.push(FactorGroup {
                                kind: "line_reprojection",
                                sensor: cam.name.clone(),
                                camera: None,
                                capture: c.name.clone(),
                                unit: "px",
                            });
                        }
                    }
                    CaptureUse::Planes | CaptureUse::Edges => {
                        let (kind, unit) = if *u == CaptureUse::Planes {
                            ("point_to_plane", "m")
                        } else {
                            ("point_to_line", "m")
                        };
                        for l in lidars.iter().filter(|l| c.sensors.contains(&l.name)) {
                            factors.push(FactorGroup {
                                kind,
                                sensor: l.name.clone(),
                                camera: None,
                                capture: c.name.clone(),
                                unit,
                            });
                        }
                    }
                    CaptureUse::MutualInformation => {
                        for l in lidars.iter().filter(|l| c.sensors.contains(&l.name)) {
                            for cam in l.cameras.iter().filter(|k| c.sensors.contains(k)) {
                                factors.push(FactorGroup {
                                    kind: "mutual_information",
                                    sensor: l.name.clone(),
                                    camera: Some(cam.clone()),
                                    capture: c.name.clone(),
                                    unit: "nat",
                                });
                            }
                        }
                    }
                }
            }
        }
        for l in &lidars {
            let has = |kind: &str| factors.iter().any(|f| f.kind == kind && f.sensor == l.name);
            let target_based = has("point_to_plane") || has("point_to_line");
            if !target_based && !has("mutual_information") {
                problems.push(format!(
                    "lidar `{}`: no capture uses `planes`, `edges` or `mutual_information` for \
                     it, so its pose relative to the cameras cannot be estimated",
                    l.name
                ));
            }
            if target_based && !shape.as_ref().is_some_and(has_faces) {
                problems.push(format!(
                    "lidar `{}`: `planes`/`edges` need a solid target (box or checkerboard)",
                    l.name
                ));
            }
        }

        let mut variables = Vec::new();
        for c in &cameras {
            variables.push(VariablePlan {
                key: format!("{}/intrinsics", c.name),
                dim: c.estimated_intrinsics(),
                what: format!(
                    "{} intrinsics and distortion ({}{})",
                    c.model.kalibr_name(),
                    c.parameters.join(" "),
                    if c.fixed.is_empty() {
                        String::new()
                    } else {
                        format!("; fixed: {}", c.fixed.join(" "))
                    }
                ),
            });
        }
        for name in cameras
            .iter()
            .filter(|c| !c.is_reference)
            .map(|c| &c.name)
            .chain(lidars.iter().filter(|l| !l.is_reference).map(|l| &l.name))
        {
            variables.push(VariablePlan {
                key: format!("{name}/extrinsic"),
                dim: 6,
                what: format!("T_{reference}_{name} (SE3)"),
            });
        }
        if !cameras.is_empty() {
            variables.push(VariablePlan {
                key: "view/*/target_pose".into(),
                dim: 6,
                what: format!(
                    "T_{reference}_target at each view (one per sampled instant of the `lines` \
                     captures; eliminated by the Schur complement)"
                ),
            });
        }

        let mut steps = Vec::new();
        let cam_names: Vec<String> = cameras.iter().map(|c| c.name.clone()).collect();
        if !cameras.is_empty() {
            steps.push(InitStep {
                step: "camera_lines",
                sensors: cam_names.clone(),
                what: "detect lines in event windows (or images), match them to the target's \
                       model lines, initialise K and the view poses (guess, homography/IAC or \
                       DLT), bundle-adjust each camera"
                    .into(),
            });
        }
        for (l, r) in rig
            .stereo
            .iter()
            .map(|p| (p.left.to_string(), p.right.to_string()))
        {
            steps.push(InitStep {
                step: "stereo",
                sensors: vec![l.clone(), r.clone()],
                what: format!("T_{l}_{r} from the views both cameras see at the same instant"),
            });
        }
        for l in &lidars {
            if factors
                .iter()
                .any(|f| f.sensor == l.name && f.kind.starts_with("point_to"))
            {
                steps.push(InitStep {
                    step: "lidar_sdp",
                    sensors: std::iter::once(l.name.clone())
                        .chain(l.cameras.iter().cloned())
                        .collect(),
                    what: "target faces in each sweep against the camera's target poses; \
                           certified SDP (clarabel) for the rotation, closed-form translation"
                        .into(),
                });
            }
            if factors
                .iter()
                .any(|f| f.sensor == l.name && f.kind == "mutual_information")
            {
                steps.push(InitStep {
                    step: "mutual_information",
                    sensors: std::iter::once(l.name.clone())
                        .chain(l.cameras.iter().cloned())
                        .collect(),
                    what: if rig.solve.mutual_information() {
                        "maximise mutual information of lidar intensity and the event-count map \
                         of the static capture; MI terms in the joint solve"
                            .into()
                    } else {
                        "off (opt-in: `[solve] mutual_information = true` uses the \
                         mutual-information captures)"
                            .into()
                    },
                });
            }
        }
        steps.push(InitStep {
            step: "joint",
            sensors: all_sensors,
            what: "one Levenberg–Marquardt over every variable and factor, robust loss, then \
                   covariance and observability"
                .into(),
        });

        Plan {
            rig: rig.name.to_string(),
            reference,
            guess_from: None,
            target_planar: shape.as_ref().map(is_planar),
            target: rig.target.as_ref().map(|t| t.kind.key().to_string()),
            cameras,
            lidars,
            stereo: rig
                .stereo
                .iter()
                .map(|p| (p.left.to_string(), p.right.to_string()))
                .collect(),
            captures,
            variables,
            factors,
            steps,
            problems,
        }
    }

    /// The guess of `T_reference_sensor` for `sensor` (rig file or `guess_from`): the
    /// identity for the reference, `None` when there is no guess (or no such sensor).
    pub fn guessed_pose(&self, sensor: &str) -> Option<crate::geometry::SE3> {
        if sensor == self.reference {
            return Some(crate::geometry::SE3::IDENTITY);
        }
        let (xyz, rpy) = self
            .cameras
            .iter()
            .find(|c| c.name == sensor)
            .and_then(|c| c.extrinsic_guess)
            .or_else(|| {
                self.lidars
                    .iter()
                    .find(|l| l.name == sensor)
                    .and_then(|l| l.extrinsic_guess)
            })?;
        Some(crate::geometry::SE3::from_xyz_rpy_deg(xyz, rpy))
    }

    /// The plan as text for people (what `rigcal plan` prints).
    pub fn to_text(&self) -> String {
        use std::fmt::Write;
        let mut s = String::new();
        let _ = writeln!(s, "rig `{}` (reference `{}`)", self.rig, self.reference);
        if let Some(t) = &self.target {
            let _ = writeln!(s, "target: {t}");
        }
        if let Some(g) = &self.guess_from {
            let _ = writeln!(s, "guesses from: {g}");
        }
        let _ = writeln!(s, "\nvariables:");
        for v in &self.variables {
            let _ = writeln!(s, "  {:<28} {:>2} × {}", v.key, v.dim, v.what);
        }
        let _ = writeln!(s, "\nfactors (per capture, sensor):");
        for f in &self.factors {
            let cam = f
                .camera
                .as_ref()
                .map(|c| format!(" ↔ {c}"))
                .unwrap_or_default();
            let _ = writeln!(
                s,
                "  {:<20} {:<12} {}{} [{}]",
                f.kind, f.capture, f.sensor, cam, f.unit
            );
        }
        let _ = writeln!(s, "\ninitialisation steps:");
        for (i, st) in self.steps.iter().enumerate() {
            let _ = writeln!(
                s,
                "  {}. {:<18} {}: {}",
                i + 1,
                st.step,
                st.sensors.join(", "),
                st.what
            );
        }
        if !self.problems.is_empty() {
            let _ = writeln!(s, "\ncannot be estimated:");
            for p in &self.problems {
                let _ = writeln!(s, "  - {p}");
            }
        }
        s
    }
}

fn kalibr_name<S: serde::Serializer>(m: &CameraModelKind, s: S) -> Result<S::Ok, S::Error> {
    s.serialize_str(m.kalibr_name())
}

fn is_planar(shape: &TargetShape) -> bool {
    match shape {
        TargetShape::Box { .. } => false,
        TargetShape::Checkerboard { .. } => true,
        TargetShape::Lines { planar, .. } => *planar,
    }
}

fn has_faces(shape: &TargetShape) -> bool {
    matches!(
        shape,
        TargetShape::Box { .. } | TargetShape::Checkerboard { .. }
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    fn demo() -> LoadedRig {
        let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("rigs/demo-stereo-evk4-os1.toml");
        crate::config::load(&path).expect("the demo rig is valid")
    }

    #[test]
    fn demo_plan_has_every_variable_factor_and_step_in_order() {
        let plan = Plan::new(&demo());
        assert_eq!(plan.reference, "os1");
        assert!(plan.problems.is_empty(), "{:?}", plan.problems);
        let keys: Vec<&str> = plan.variables.iter().map(|v| v.key.as_str()).collect();
        assert_eq!(
            keys,
            [
                "evk4_left/intrinsics",
                "evk4_right/intrinsics",
                "evk4_left/extrinsic",
                "evk4_right/extrinsic",
                "view/*/target_pose"
            ]
        );
        // pinhole-radtan has 9 parameters; k3 is fixed in the demo rig.
        assert_eq!(plan.variables[0].dim, 8);
        let steps: Vec<&str> = plan.steps.iter().map(|s| s.step).collect();
        assert_eq!(
            steps,
            [
                "camera_lines",
                "stereo",
                "lidar_sdp",
                "mutual_information",
                "joint"
            ]
        );
        let kinds = |k: &str| plan.factors.iter().filter(|f| f.kind == k).count();
        assert_eq!(kinds("line_reprojection"), 2);
        assert_eq!(kinds("point_to_plane"), 1);
        assert_eq!(kinds("point_to_line"), 1);
        assert_eq!(kinds("mutual_information"), 2);
        assert_eq!(plan.cameras[0].guess[0], Some(1600.0));
        assert_eq!(plan.cameras[0].guess[2], None);
        assert!(plan.to_text().contains("T_os1_evk4_right"));
    }

    #[test]
    fn a_camera_without_lines_and_a_lidar_without_features_are_named_with_the_reason() {
        let l = demo();
        let text = l
            .text
            .replace(
                "use = [\"lines\", \"planes\", \"edges\"]",
                "use = [\"lines\"]\nsensors = [\"evk4_left\"]",
            )
            .replace(
                "use = [\"mutual_information\"]",
                "use = [\"lines\"]\nsensors = [\"evk4_left\"]",
            );
        let loaded = crate::config::load_str(&l.path, &text).expect("still a valid rig");
        let plan = Plan::new(&loaded);
        assert_eq!(plan.problems.len(), 2, "{:?}", plan.problems);
        assert!(plan.problems[0].contains("evk4_right") && plan.problems[0].contains("lines"));
        assert!(plan.problems[1].contains("os1") && plan.problems[1].contains("planes"));
    }
}
