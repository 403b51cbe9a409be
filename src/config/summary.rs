//! A short summary of a loaded rig (sensors, pairs, target, captures) for `rigcal check`,
//! as text and as JSON. Pure data from the rig file; no I/O.

use std::fmt;

use serde::Serialize;

use super::load::LoadedRig;
use super::source::SourceKind;
use super::target::TargetShape;

/// One sensor in the summary.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SensorSummary {
    /// Name.
    pub name: String,
    /// `event_camera`, `frame_camera` or `lidar`.
    pub kind: &'static str,
    /// Camera model (cameras only).
    pub model: Option<&'static str>,
    /// `[width, height]` (cameras only).
    pub resolution: Option<[u32; 2]>,
    /// Source kind key.
    pub source_kind: &'static str,
    /// Source in words: the path and topic, or the simulator preset.
    pub source: String,
}

/// One capture in the summary.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CaptureSummary {
    /// Name.
    pub name: String,
    /// `[start, end]`, seconds.
    pub span_s: [f64; 2],
    /// Uses.
    pub uses: Vec<&'static str>,
}

/// What `rigcal check` prints about a valid rig.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RigSummary {
    /// The rig file.
    pub file: String,
    /// Rig name.
    pub name: String,
    /// Reference sensor.
    pub reference: Option<String>,
    /// Sensors in file order.
    pub sensors: Vec<SensorSummary>,
    /// Stereo pairs `[left, right]`.
    pub stereo: Vec<[String; 2]>,
    /// Lidar–camera pairs `[lidar, camera]` in effect.
    pub lidar_camera: Vec<[String; 2]>,
    /// Whether the lidar–camera pairs are the default (every lidar with every camera).
    pub lidar_camera_default: bool,
    /// The target in words.
    pub target: Option<String>,
    /// Captures.
    pub captures: Vec<CaptureSummary>,
}

impl RigSummary {
    /// Summarises a loaded rig.
    pub fn new(loaded: &LoadedRig) -> Self {
        let rig = &loaded.rig;
        let mut sensors = Vec::new();
        let cams = rig.cameras();
        for s in rig.sensors() {
            let cam = cams.iter().find(|c| c.name().as_str() == s.name.as_str());
            let (source_kind, source) = match s.source.kind() {
                Some(SourceKind::Path { kind, path, topic }) => (
                    kind.key(),
                    match topic {
                        Some(t) => format!("{} {} {}", kind.key(), path.as_str(), t.as_str()),
                        None => format!("{} {}", kind.key(), path.as_str()),
                    },
                ),
                Some(SourceKind::Simulate(sim)) => {
                    ("simulate", format!("simulate {}", sim.preset.key()))
                }
                None => ("none", "none".to_string()),
            };
            sensors.push(SensorSummary {
                name: s.name.to_string(),
                kind: s.kind.key(),
                model: cam.map(|c| c.model().key()),
                resolution: cam.map(|c| **c.resolution()),
                source_kind,
                source,
            });
        }
        let target = rig
            .target
            .as_ref()
            .and_then(|t| t.shape())
            .map(|s| match s {
                TargetShape::Box { size_m } => {
                    format!("box {} x {} x {} m", size_m[0], size_m[1], size_m[2])
                }
                TargetShape::Checkerboard {
                    inner_corners,
                    square_m,
                } => format!(
                    "checkerboard {} x {} inner corners, {} m squares",
                    inner_corners[0], inner_corners[1], square_m
                ),
                TargetShape::Lines { planar, lines } => format!(
                    "{} {} lines",
                    lines.len(),
                    if planar { "planar" } else { "non-planar" }
                ),
            });
        RigSummary {
            file: loaded.path.display().to_string(),
            name: rig.name.to_string(),
            reference: rig.reference_name().map(str::to_string),
            sensors,
            stereo: rig
                .stereo
                .iter()
                .map(|p| [p.left.to_string(), p.right.to_string()])
                .collect(),
            lidar_camera: rig
                .lidar_camera_pairs()
                .into_iter()
                .map(|(l, c)| [l.to_string(), c.to_string()])
                .collect(),
            lidar_camera_default: rig.lidar_camera.is_none(),
            target,
            captures: rig
                .capture
                .iter()
                .map(|c| CaptureSummary {
                    name: c.name.to_string(),
                    span_s: *c.span_s,
                    uses: c.uses.iter().map(|u| u.key()).collect(),
                })
                .collect(),
        }
    }
}

impl fmt::Display for RigSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "rig `{}` ({})", self.name, self.file)?;
        if let Some(r) = &self.reference {
            writeln!(f, "  reference: {r}")?;
        }
        writeln!(f, "  sensors:")?;
        for s in &self.sensors {
            let cam = match (s.model, s.resolution) {
                (Some(m), Some([w, h])) => format!(" {m} {w}x{h}"),
                _ => String::new(),
            };
            writeln!(f, "    {} ({}{cam}) <- {}", s.name, s.kind, s.source)?;
        }
        if !self.stereo.is_empty() {
            writeln!(f, "  stereo pairs:")?;
            for [l, r] in &self.stereo {
                writeln!(f, "    {l} + {r}")?;
            }
        }
        if !self.lidar_camera.is_empty() {
            writeln!(
                f,
                "  lidar-camera pairs{}:",
                if self.lidar_camera_default {
                    " (default: every lidar with every camera)"
                } else {
                    ""
                }
            )?;
            for [l, c] in &self.lidar_camera {
                writeln!(f, "    {l} + {c}")?;
            }
        }
        match &self.target {
            Some(t) => writeln!(f, "  target: {t}")?,
            None => writeln!(f, "  target: none")?,
        }
        if self.captures.is_empty() {
            writeln!(f, "  captures: none (the whole recording)")?;
        } else {
            writeln!(f, "  captures:")?;
            for c in &self.captures {
                writeln!(
                    f,
                    "    {} [{} s, {} s]: {}",
                    c.name,
                    c.span_s[0],
                    c.span_s[1],
                    c.uses.join(", ")
                )?;
            }
        }
        Ok(())
    }
}
