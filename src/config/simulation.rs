//! What the simulator needs to produce a recording from the rig file alone: the top-level
//! `[simulation]` table (seed, duration, scene, rig motion, noise) and, per simulated sensor,
//! `source = { simulate = { preset = …, intrinsics = …, xyz_m = …, rpy_deg = … } }` with the
//! sensor's true calibration.
//!
//! To extend: add a preset to [`SensorPreset`] (and its nominal values in `sim`; a camera
//! preset has a resolution, a frame-camera preset also a maximum frame rate), a motion kind
//! to [`MotionKind`], or an optional key to a table here; `deny_unknown_fields` keeps old rig
//! files from silently meaning something else. Extrinsics are `T_reference_sensor` given as
//! translation `xyz_m` and roll–pitch–yaw `rpy_deg` with `R = Rz(yaw)·Ry(pitch)·Rx(roll)`.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::span::Spanned;

/// The top-level `[simulation]` table: what the simulator needs beyond the sensors.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Simulation {
    /// Seed of the random number generator; the same seed gives the same recordings, bit for
    /// bit. Default 0.
    #[serde(default)]
    pub seed: u64,
    /// Length of the simulated recording, seconds (> 0).
    pub duration_s: Spanned<f64>,
    /// Multiplier on every preset's noise (event timestamp jitter and contrast threshold
    /// spread, lidar range noise); 0 gives noise-free data. Default 1.0.
    pub noise_scale: Option<Spanned<f64>>,
    /// The room and the target in it. Defaults as documented on [`Scene`].
    #[serde(default)]
    pub scene: Scene,
    /// How the rig moves: time segments with a motion kind. Outside every segment the rig
    /// stands still. Default: no segments (static rig).
    #[serde(default)]
    pub motion: Vec<MotionSegment>,
    /// How the target moves about its own centre (in its own frame, as a board is waved in
    /// front of fixed cameras): segments as for `motion`, `amplitude_deg` tilting the target
    /// about its own axes. Outside every segment it rests at `scene.target_*`. Default: no
    /// segments (fixed target).
    #[serde(default)]
    pub target_motion: Vec<MotionSegment>,
}

impl Simulation {
    /// `noise_scale`, default 1.0.
    pub fn noise_scale(&self) -> f64 {
        self.noise_scale.as_ref().map_or(1.0, |s| **s)
    }
}

/// The simulated scene: a box-shaped room (walls, floor, ceiling) and the calibration target.
#[derive(Debug, Clone, PartialEq, Default, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Room size `[x, y, z]` along the reference sensor's axes at rest, metres, centred on it.
    /// Default `[8.0, 6.0, 3.0]`.
    pub room_size_m: Option<Spanned<[f64; 3]>>,
    /// Target position in the reference frame at rest, metres. Default `[2.5, 0.0, 0.0]`.
    pub target_xyz_m: Option<Spanned<[f64; 3]>>,
    /// Target orientation in the reference frame, roll–pitch–yaw in degrees.
    /// Default `[0.0, 0.0, 0.0]`.
    pub target_rpy_deg: Option<Spanned<[f64; 3]>>,
}

impl Scene {
    /// `room_size_m`, default `[8, 6, 3]`.
    pub fn room_size_m(&self) -> [f64; 3] {
        self.room_size_m.as_ref().map_or([8.0, 6.0, 3.0], |s| **s)
    }
    /// `target_xyz_m`, default `[2.5, 0, 0]`.
    pub fn target_xyz_m(&self) -> [f64; 3] {
        self.target_xyz_m.as_ref().map_or([2.5, 0.0, 0.0], |s| **s)
    }
    /// `target_rpy_deg`, default zero.
    pub fn target_rpy_deg(&self) -> [f64; 3] {
        self.target_rpy_deg.as_ref().map_or([0.0; 3], |s| **s)
    }
}

/// The shortest `axis` a slide may have: the simulator normalises it.
pub const SLIDE_AXIS_MIN_NORM: f64 = 1e-12;

/// How the rig moves during a time segment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize, Serialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum MotionKind {
    /// The rig stands still.
    Static,
    /// The rig sweeps: sinusoidal translation and rotation about all three axes with
    /// incommensurate frequencies, so every direction gets excited.
    Sweep,
    /// The rig slides back and forth along `axis` without turning: one sinusoid of
    /// `amplitude_m` and `period_s`, as on a rail. An event camera sees no events from
    /// edges that run along its motion, so a slide is how a degenerate recording (lines of
    /// one direction only) is simulated.
    Slide,
}

impl MotionKind {
    /// The name in the rig file.
    pub fn key(self) -> &'static str {
        match self {
            MotionKind::Static => "static",
            MotionKind::Sweep => "sweep",
            MotionKind::Slide => "slide",
        }
    }
}

/// One segment of rig motion.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct MotionSegment {
    /// `[start, end]` in seconds from the start of the recording; start < end.
    pub span_s: Spanned<[f64; 2]>,
    /// The motion kind.
    pub kind: Spanned<MotionKind>,
    /// Peak translation of a sweep or slide, metres. Default 0.3.
    pub amplitude_m: Option<Spanned<f64>>,
    /// Peak rotation of a sweep, degrees. Default 15. Not for a slide, which does not turn.
    pub amplitude_deg: Option<Spanned<f64>>,
    /// Period of the slowest sweep component, or of the slide, seconds (> 0). Default 4.
    pub period_s: Option<Spanned<f64>>,
    /// Direction of a slide, any non-zero length, in the moving frame at rest: the
    /// reference sensor's for `motion`, the target's own for `target_motion`. Required for
    /// `kind = "slide"` and only for it.
    pub axis: Option<Spanned<[f64; 3]>>,
}

impl MotionSegment {
    /// `amplitude_m`, default 0.3.
    pub fn amplitude_m(&self) -> f64 {
        self.amplitude_m.as_ref().map_or(0.3, |s| **s)
    }
    /// `amplitude_deg`, default 15.
    pub fn amplitude_deg(&self) -> f64 {
        self.amplitude_deg.as_ref().map_or(15.0, |s| **s)
    }
    /// `period_s`, default 4.
    pub fn period_s(&self) -> f64 {
        self.period_s.as_ref().map_or(4.0, |s| **s)
    }
}

/// A sensor model the simulator knows: resolution, noise and (for lidars) beam layout.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Deserialize, Serialize, JsonSchema)]
pub enum SensorPreset {
    /// Prophesee EVK4 (Sony IMX636), 1280×720 event camera.
    #[serde(rename = "evk4")]
    Evk4,
    /// iniVation DAVIS346, 346×260 event camera.
    #[serde(rename = "davis346")]
    Davis346,
    /// FLIR Blackfly S BFS-U3-16S2M (Sony IMX273, global shutter, mono): 1440×1080, up to
    /// 226 frames per second; 2×2 and 4×4 binning give 720×540 and 360×270.
    #[serde(rename = "bfs-u3-16s2m")]
    BlackflyS16S2M,
    /// FLIR Blackfly S BFS-U3-04S2M (Sony IMX287, global shutter, mono): 720×540, up to 522
    /// frames per second; 2×2 and 4×4 binning give 360×270 and 180×135.
    #[serde(rename = "bfs-u3-04s2m")]
    BlackflyS04S2M,
    /// Ouster OS1-64: 64 beams, 1024 columns, 10 Hz.
    #[serde(rename = "os1-64")]
    Os1_64,
    /// Ouster OS1-128: 128 beams, 1024 columns, 10 Hz.
    #[serde(rename = "os1-128")]
    Os1_128,
    /// Velodyne VLP-16: 16 beams, 10 Hz.
    #[serde(rename = "vlp-16")]
    Vlp16,
}

/// Default frame rate of a simulated frame camera, Hz (`simulate.rate_hz`).
pub const DEFAULT_FRAME_RATE_HZ: f64 = 10.0;

/// The binning factors a frame-camera preset accepts: the rig file's `resolution` is the
/// preset's divided by one of them (both axes alike).
pub const FRAME_BINNING: [u32; 3] = [1, 2, 4];

impl SensorPreset {
    /// Every preset, in the order of the rig file's documentation.
    pub const ALL: [SensorPreset; 7] = [
        SensorPreset::Evk4,
        SensorPreset::Davis346,
        SensorPreset::BlackflyS16S2M,
        SensorPreset::BlackflyS04S2M,
        SensorPreset::Os1_64,
        SensorPreset::Os1_128,
        SensorPreset::Vlp16,
    ];

    /// The name used in the rig file.
    pub fn key(self) -> &'static str {
        match self {
            SensorPreset::Evk4 => "evk4",
            SensorPreset::Davis346 => "davis346",
            SensorPreset::BlackflyS16S2M => "bfs-u3-16s2m",
            SensorPreset::BlackflyS04S2M => "bfs-u3-04s2m",
            SensorPreset::Os1_64 => "os1-64",
            SensorPreset::Os1_128 => "os1-128",
            SensorPreset::Vlp16 => "vlp-16",
        }
    }

    /// The full-sensor resolution `[width, height]` of a camera preset (event or frame);
    /// `None` for lidars.
    pub fn camera_resolution(self) -> Option<[u32; 2]> {
        match self {
            SensorPreset::Evk4 => Some([1280, 720]),
            SensorPreset::Davis346 => Some([346, 260]),
            SensorPreset::BlackflyS16S2M => Some([1440, 1080]),
            SensorPreset::BlackflyS04S2M => Some([720, 540]),
            _ => None,
        }
    }

    /// The highest frame rate of a frame-camera preset at full resolution, Hz; `None` for
    /// event cameras and lidars.
    pub fn max_frame_rate_hz(self) -> Option<f64> {
        match self {
            SensorPreset::BlackflyS16S2M => Some(226.0),
            SensorPreset::BlackflyS04S2M => Some(522.0),
            _ => None,
        }
    }

    /// The sensor kind this preset simulates.
    pub fn sensor_kind(self) -> super::SensorKind {
        if self.max_frame_rate_hz().is_some() {
            super::SensorKind::FrameCamera
        } else if self.is_lidar() {
            super::SensorKind::Lidar
        } else {
            super::SensorKind::EventCamera
        }
    }

    /// The keys of every preset for `kind`, in [`SensorPreset::ALL`] order.
    pub fn keys_for(kind: super::SensorKind) -> Vec<&'static str> {
        SensorPreset::ALL
            .iter()
            .filter(|p| p.sensor_kind() == kind)
            .map(|p| p.key())
            .collect()
    }

    /// The resolutions a camera of this preset may have: the full sensor for event cameras,
    /// the full sensor and its [`FRAME_BINNING`] reductions for frame cameras; empty for
    /// lidars.
    pub fn accepted_resolutions(self) -> Vec<[u32; 2]> {
        let Some([w, h]) = self.camera_resolution() else {
            return Vec::new();
        };
        if self.max_frame_rate_hz().is_none() {
            return vec![[w, h]];
        }
        FRAME_BINNING
            .iter()
            .filter(|b| w % **b == 0 && h % **b == 0)
            .map(|b| [w / b, h / b])
            .collect()
    }

    /// Whether this is a lidar preset.
    pub fn is_lidar(self) -> bool {
        self.camera_resolution().is_none()
    }
}

/// The true calibration of a simulated sensor: `source = { simulate = { … } }`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SimulatedSensor {
    /// The sensor model: `evk4`, `davis346` (event cameras), `bfs-u3-16s2m`, `bfs-u3-04s2m`
    /// (frame cameras), `os1-64`, `os1-128`, `vlp-16` (lidars).
    pub preset: Spanned<SensorPreset>,
    /// True intrinsics and distortion of a simulated camera (required for cameras, not
    /// allowed for lidars). Coefficients must belong to the camera's model.
    pub intrinsics: Option<Spanned<TrueIntrinsics>>,
    /// True translation of `T_reference_sensor`, metres. Default zero.
    pub xyz_m: Option<Spanned<[f64; 3]>>,
    /// True rotation of `T_reference_sensor`, roll–pitch–yaw in degrees. Default zero.
    pub rpy_deg: Option<Spanned<[f64; 3]>>,
    /// Frame rate of a simulated frame camera, Hz: images at `k / rate_hz` from `t = 0`
    /// (> 0, at most the preset's maximum; frame cameras only). Default 10.
    pub rate_hz: Option<Spanned<f64>>,
}

impl SimulatedSensor {
    /// `xyz_m`, default zero.
    pub fn xyz_m(&self) -> [f64; 3] {
        self.xyz_m.as_ref().map_or([0.0; 3], |s| **s)
    }
    /// `rpy_deg`, default zero.
    pub fn rpy_deg(&self) -> [f64; 3] {
        self.rpy_deg.as_ref().map_or([0.0; 3], |s| **s)
    }
    /// `rate_hz`, default [`DEFAULT_FRAME_RATE_HZ`].
    pub fn rate_hz(&self) -> f64 {
        self.rate_hz.as_ref().map_or(DEFAULT_FRAME_RATE_HZ, |s| **s)
    }
}

/// True pinhole intrinsics (pixels) and distortion coefficients of a simulated camera.
/// Distortion coefficients default to zero.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct TrueIntrinsics {
    /// Focal length along x, pixels.
    pub fx: Spanned<f64>,
    /// Focal length along y, pixels.
    pub fy: Spanned<f64>,
    /// Principal point x, pixels (OpenCV: centre of the top-left pixel is 0).
    pub cx: Spanned<f64>,
    /// Principal point y, pixels.
    pub cy: Spanned<f64>,
    /// Radial coefficient k1 (`pinhole-radtan`, `pinhole-equi`).
    pub k1: Option<Spanned<f64>>,
    /// Radial coefficient k2 (`pinhole-radtan`, `pinhole-equi`).
    pub k2: Option<Spanned<f64>>,
    /// Tangential coefficient p1 (`pinhole-radtan`).
    pub p1: Option<Spanned<f64>>,
    /// Tangential coefficient p2 (`pinhole-radtan`).
    pub p2: Option<Spanned<f64>>,
    /// Radial coefficient k3 (`pinhole-radtan`, `pinhole-equi`).
    pub k3: Option<Spanned<f64>>,
    /// Radial coefficient k4 (`pinhole-equi`).
    pub k4: Option<Spanned<f64>>,
}

impl TrueIntrinsics {
    /// The distortion coefficients present, by name.
    pub fn distortion_entries(&self) -> Vec<(&'static str, &Spanned<f64>)> {
        [
            ("k1", &self.k1),
            ("k2", &self.k2),
            ("p1", &self.p1),
            ("p2", &self.p2),
            ("k3", &self.k3),
            ("k4", &self.k4),
        ]
        .into_iter()
        .filter_map(|(n, v)| v.as_ref().map(|v| (n, v)))
        .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::super::SensorKind;
    use super::*;

    #[test]
    fn presets_round_trip_and_split_into_the_three_sensor_kinds() {
        #[derive(Deserialize)]
        struct P {
            preset: SensorPreset,
        }
        for p in SensorPreset::ALL {
            let parsed: P = toml::from_str(&format!("preset = \"{}\"", p.key())).expect("a key");
            assert_eq!(parsed.preset, p);
        }
        assert_eq!(
            SensorPreset::keys_for(SensorKind::EventCamera),
            ["evk4", "davis346"]
        );
        assert_eq!(
            SensorPreset::keys_for(SensorKind::FrameCamera),
            ["bfs-u3-16s2m", "bfs-u3-04s2m"]
        );
        assert_eq!(
            SensorPreset::keys_for(SensorKind::Lidar),
            ["os1-64", "os1-128", "vlp-16"]
        );
        // `is_lidar` stays "no camera resolution": frame cameras have one.
        for p in SensorPreset::ALL {
            assert_eq!(p.is_lidar(), p.sensor_kind() == SensorKind::Lidar, "{p:?}");
        }
    }

    #[test]
    fn frame_presets_accept_their_binned_resolutions_event_presets_only_the_sensor() {
        assert_eq!(
            SensorPreset::BlackflyS04S2M.accepted_resolutions(),
            [[720, 540], [360, 270], [180, 135]]
        );
        assert_eq!(
            SensorPreset::BlackflyS16S2M.accepted_resolutions(),
            [[1440, 1080], [720, 540], [360, 270]]
        );
        assert_eq!(SensorPreset::Evk4.accepted_resolutions(), [[1280, 720]]);
        assert!(SensorPreset::Os1_64.accepted_resolutions().is_empty());
        assert_eq!(
            SensorPreset::BlackflyS04S2M.max_frame_rate_hz(),
            Some(522.0)
        );
        assert_eq!(SensorPreset::Davis346.max_frame_rate_hz(), None);
    }
}
