//! The calibration target (`[target]`): known line geometry the cameras see and, for solid
//! targets, planes the lidars see. One struct mirrors the file; which keys a kind needs is
//! checked by validation, and [`Target::shape`] gives the typed view.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::span::Spanned;

/// Lines whose directions all lie within this angle (degrees, either sense) count as one
/// direction: a camera that sees only them cannot separate fx, fy, cx, cy and the distortion
/// from the target's pose, so a target made of them is refused and a camera whose detections
/// are all of them is told so.
pub const ONE_DIRECTION_DEG: f64 = 3.0;

/// What kind of target.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Deserialize, Serialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum TargetKind {
    /// A box: needs `size_m`. Its 12 edges are lines, its faces are planes.
    Box,
    /// A checkerboard: needs `inner_corners` and `square_m`; the lines of its square grid.
    Checkerboard,
    /// Planar lines (≥ 4, all in one plane): needs `lines`.
    PlanarLines,
    /// Non-planar lines (≥ 6, not all in one plane): needs `lines`.
    Lines,
}

impl TargetKind {
    /// The name in the rig file.
    pub fn key(self) -> &'static str {
        match self {
            TargetKind::Box => "box",
            TargetKind::Checkerboard => "checkerboard",
            TargetKind::PlanarLines => "planar_lines",
            TargetKind::Lines => "lines",
        }
    }

    /// Whether the target has planes a lidar can see (box faces, the board).
    pub fn has_planes(self) -> bool {
        matches!(self, TargetKind::Box | TargetKind::Checkerboard)
    }
}

/// `[target]`. Keys beyond `kind` depend on it: `size_m` (box), `inner_corners` +
/// `square_m` (checkerboard), `lines` (planar_lines, lines).
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Target {
    /// `box`, `checkerboard`, `planar_lines` or `lines`.
    pub kind: Spanned<TargetKind>,
    /// Box edge lengths `[x, y, z]`, metres (> 0).
    pub size_m: Option<Spanned<[f64; 3]>>,
    /// Checkerboard inner corners `[columns, rows]` (≥ 2 each).
    pub inner_corners: Option<Spanned<[u32; 2]>>,
    /// Checkerboard square side, metres (> 0).
    pub square_m: Option<Spanned<f64>>,
    /// Line set: each line as its two 3-D endpoints `[[x, y, z], [x, y, z]]` in metres, in
    /// the target's own frame.
    pub lines: Option<Vec<Spanned<[[f64; 3]; 2]>>>,
}

/// The typed view of a validated [`Target`].
#[derive(Debug, Clone, PartialEq)]
pub enum TargetShape {
    /// Box edge lengths, metres.
    Box {
        /// `[x, y, z]`
        size_m: [f64; 3],
    },
    /// Checkerboard.
    Checkerboard {
        /// `[columns, rows]` of inner corners.
        inner_corners: [u32; 2],
        /// Square side, metres.
        square_m: f64,
    },
    /// Lines with endpoints in metres; `planar` for the `planar_lines` kind.
    Lines {
        /// Whether all lines lie in one plane.
        planar: bool,
        /// The endpoints.
        lines: Vec<[[f64; 3]; 2]>,
    },
}

impl Target {
    /// The typed shape, when the keys the kind needs are present (always after validation).
    pub fn shape(&self) -> Option<TargetShape> {
        match *self.kind {
            TargetKind::Box => self
                .size_m
                .as_ref()
                .map(|s| TargetShape::Box { size_m: **s }),
            TargetKind::Checkerboard => match (&self.inner_corners, &self.square_m) {
                (Some(c), Some(s)) => Some(TargetShape::Checkerboard {
                    inner_corners: **c,
                    square_m: **s,
                }),
                _ => None,
            },
            TargetKind::PlanarLines | TargetKind::Lines => {
                self.lines.as_ref().map(|l| TargetShape::Lines {
                    planar: *self.kind == TargetKind::PlanarLines,
                    lines: l.iter().map(|l| **l).collect(),
                })
            }
        }
    }
}
