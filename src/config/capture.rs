//! Captures (`[[capture]]`): time segments of the recording and what each is used for.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::span::Spanned;

/// What a capture is used for.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Deserialize, Serialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum CaptureUse {
    /// Target lines seen by the cameras (line reprojection); needs a `[target]`.
    Lines,
    /// Target planes seen by the lidars (point-to-plane); needs a box or checkerboard target.
    Planes,
    /// Target edges seen by the lidars (point-to-line); needs a box or checkerboard target.
    Edges,
    /// Lidar intensity against accumulated events (mutual information); the rig should stand
    /// still during the span.
    MutualInformation,
}

impl CaptureUse {
    /// The name in the rig file.
    pub fn key(self) -> &'static str {
        match self {
            CaptureUse::Lines => "lines",
            CaptureUse::Planes => "planes",
            CaptureUse::Edges => "edges",
            CaptureUse::MutualInformation => "mutual_information",
        }
    }
}

/// One capture: a time span of the recording and its uses.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Capture {
    /// Unique capture name.
    pub name: Spanned<String>,
    /// `[start, end]`, seconds from the start of the recording (0 ≤ start < end). Captures
    /// must not overlap.
    pub span_s: Spanned<[f64; 2]>,
    /// What the capture is for: any of `lines`, `planes`, `edges`, `mutual_information`.
    #[serde(rename = "use")]
    pub uses: Spanned<Vec<Spanned<CaptureUse>>>,
    /// Sensors that take part; default: every sensor.
    pub sensors: Option<Vec<Spanned<String>>>,
}
