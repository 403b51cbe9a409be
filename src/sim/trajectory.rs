//! Smooth rigid-body trajectories `T_world_x(t)` for the rig and for a moving target.
//!
//! A trajectory is a sequence of contiguous segments. A segment is either static (a fixed pose,
//! used for mutual-information captures) or an oscillation about a base pose: a sum of
//! sinusoids in translation and in rotation vector, with incommensurate frequencies so that
//! translation along and rotation about every axis is excited — what calibration needs to
//! observe focal lengths, principal point, distortion and depth. Each oscillation is multiplied
//! by a `sin²` ramp at both ends of its segment, so pose and velocity are continuous (C¹)
//! across segment boundaries: the oscillation starts and ends at rest at its base pose.
//!
//! `T_world_x(t) = T_world_base · (exp(w(τ) δφ(τ)), w(τ) δρ(τ))`, with `τ = t − t_start`,
//! `δρ_k(τ) = Σ aᵢ sin(2π fᵢ τ + φᵢ)` and likewise for `δφ`.
//!
//! Time is `f64` seconds from the recording start inside the simulator.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// One sinusoid `amplitude · sin(2π · frequency_hz · τ + phase_rad)`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Harmonic {
    /// Amplitude (metres for translation, radians for rotation).
    pub amplitude: f64,
    /// Frequency, Hz.
    pub frequency_hz: f64,
    /// Phase, radians.
    pub phase_rad: f64,
}

impl Harmonic {
    fn eval(&self, tau: f64) -> f64 {
        self.amplitude * (std::f64::consts::TAU * self.frequency_hz * tau + self.phase_rad).sin()
    }
}

/// How the pose moves within a segment.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum Motion {
    /// At rest at the segment's base pose.
    Static,
    /// Oscillation about the base pose (offsets expressed in the base frame).
    Oscillation {
        /// Sinusoids per translation axis (x, y, z), metres.
        translation: [Vec<Harmonic>; 3],
        /// Sinusoids per rotation-vector axis (x, y, z), radians.
        rotation: [Vec<Harmonic>; 3],
        /// Length of the `sin²` ramps at both ends, seconds (default 1 s).
        ramp_s: f64,
    },
}

/// One time segment of a trajectory.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Segment {
    /// Start time, seconds.
    pub start_s: f64,
    /// End time, seconds (> `start_s`).
    pub end_s: f64,
    /// `T_world_base`.
    #[serde(with = "super::pose_serde")]
    pub base: Isometry3<f64>,
    /// Motion about the base.
    pub motion: Motion,
}

/// A piecewise trajectory `T_world_x(t)`; before the first segment and after the last the pose
/// is held at the nearest segment's value. Serialised as its list of segments (validated
/// when read back).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "Vec<Segment>", into = "Vec<Segment>")]
pub struct Trajectory {
    segments: Vec<Segment>,
}

/// Why a trajectory could not be built.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum TrajectoryError {
    /// No segment at all.
    #[error("a trajectory needs at least one segment")]
    Empty,
    /// A segment is empty, reversed, or does not start where the previous one ended.
    #[error(
        "segment {index} spans [{start_s}, {end_s}] s; expected a non-empty span starting at the previous end ({expected_start_s} s)"
    )]
    BadSpan {
        /// Segment index.
        index: usize,
        /// Its start, seconds.
        start_s: f64,
        /// Its end, seconds.
        end_s: f64,
        /// Where it should have started.
        expected_start_s: f64,
    },
}

impl TryFrom<Vec<Segment>> for Trajectory {
    type Error = TrajectoryError;
    fn try_from(segments: Vec<Segment>) -> Result<Self, TrajectoryError> {
        Trajectory::new(segments)
    }
}

impl From<Trajectory> for Vec<Segment> {
    fn from(t: Trajectory) -> Self {
        t.segments
    }
}

impl Trajectory {
    /// The same motion about `base`: `T(t) = base · self(t)` (every segment's base
    /// pre-multiplied), e.g. a sweep made about a target's rest pose.
    pub fn about(mut self, base: Isometry3<f64>) -> Self {
        for s in &mut self.segments {
            s.base = base * s.base;
        }
        self
    }

    /// A trajectory from contiguous segments.
    pub fn new(segments: Vec<Segment>) -> Result<Self, TrajectoryError> {
        if segments.is_empty() {
            return Err(TrajectoryError::Empty);
        }
        let mut expected = segments[0].start_s;
        for (i, s) in segments.iter().enumerate() {
            let ok = s.end_s > s.start_s
                && s.start_s.is_finite()
                && s.end_s.is_finite()
                && (i == 0 || (s.start_s - expected).abs() < 1e-12);
            if !ok {
                return Err(TrajectoryError::BadSpan {
                    index: i,
                    start_s: s.start_s,
                    end_s: s.end_s,
                    expected_start_s: expected,
                });
            }
            expected = s.end_s;
        }
        Ok(Trajectory { segments })
    }

    /// A pose that never moves.
    pub fn fixed(pose: Isometry3<f64>) -> Self {
        Trajectory {
            segments: vec![Segment {
                start_s: 0.0,
                end_s: f64::MAX,
                base: pose,
                motion: Motion::Static,
            }],
        }
    }

    /// The segments, in time order.
    pub fn segments(&self) -> &[Segment] {
        &self.segments
    }

    /// `T_world_x(t)`.
    pub fn pose(&self, t_s: f64) -> Isometry3<f64> {
        let i = self
            .segments
            .partition_point(|s| s.end_s <= t_s)
            .min(self.segments.len() - 1);
        let s = &self.segments[i];
        let tau = (t_s - s.start_s).clamp(0.0, s.end_s - s.start_s);
        match &s.motion {
            Motion::Static => s.base,
            Motion::Oscillation {
                translation,
                rotation,
                ramp_s,
            } => {
                let w = ramp_weight(tau, s.end_s - s.start_s, *ramp_s);
                let sum = |hs: &Vec<Harmonic>| hs.iter().map(|h| h.eval(tau)).sum::<f64>();
                let rho = Vector3::new(
                    sum(&translation[0]),
                    sum(&translation[1]),
                    sum(&translation[2]),
                );
                let phi = Vector3::new(sum(&rotation[0]), sum(&rotation[1]), sum(&rotation[2]));
                let offset = Isometry3::from_parts(
                    Translation3::from(rho * w),
                    UnitQuaternion::from_scaled_axis(phi * w),
                );
                s.base * offset
            }
        }
    }

    /// Whether the pose is constant over `[t0_s, t1_s]` (inside one static segment).
    pub fn is_static_over(&self, t0_s: f64, t1_s: f64) -> bool {
        self.segments
            .iter()
            .all(|s| s.end_s <= t0_s || s.start_s >= t1_s || matches!(s.motion, Motion::Static))
    }

    /// A calibration capture: `[0, static_s)` at rest at `base`, `[static_s, static_s +
    /// sweep_s)` sweeping about `base` (±`lateral_m` sideways, ±`depth_m` in depth, about
    /// ±0.2 rad in every rotation axis), then `static_s` at rest again.
    ///
    /// The base frame is a camera-like frame (z forward, x right, y down). Sweeps shorter
    /// than 4 s scale every amplitude by `sweep_s / 4` so short recordings keep realistic
    /// speeds.
    pub fn calibration_sweep(
        base: Isometry3<f64>,
        static_s: f64,
        sweep_s: f64,
        lateral_m: f64,
        depth_m: f64,
    ) -> Self {
        let scale = (sweep_s / 4.0).clamp(0.0, 1.0);
        let h = |a: f64, f: f64, p: f64| Harmonic {
            amplitude: a * scale,
            frequency_hz: f,
            phase_rad: p,
        };
        let oscillation = Motion::Oscillation {
            translation: [
                vec![h(lateral_m, 0.23, 0.0), h(0.3 * lateral_m, 0.61, 1.0)],
                vec![h(0.5 * lateral_m, 0.31, 0.5), h(0.2 * lateral_m, 0.83, 2.0)],
                vec![h(depth_m, 0.17, 1.3)],
            ],
            rotation: [
                vec![h(0.16, 0.37, 0.3), h(0.05, 0.97, 1.1)],
                vec![h(0.20, 0.27, 2.1), h(0.05, 0.71, 0.4)],
                vec![h(0.25, 0.19, 0.9), h(0.06, 0.53, 2.7)],
            ],
            ramp_s: 1.0_f64.min(0.25 * sweep_s),
        };
        let mut segs = Vec::new();
        let mut t = 0.0;
        if static_s > 0.0 {
            segs.push(Segment {
                start_s: t,
                end_s: t + static_s,
                base,
                motion: Motion::Static,
            });
            t += static_s;
        }
        segs.push(Segment {
            start_s: t,
            end_s: t + sweep_s,
            base,
            motion: oscillation,
        });
        t += sweep_s;
        if static_s > 0.0 {
            segs.push(Segment {
                start_s: t,
                end_s: t + static_s,
                base,
                motion: Motion::Static,
            });
        }
        Trajectory { segments: segs }
    }
}

/// `sin²` ramp: 0 with zero slope at both ends of `[0, len]`, 1 in the middle.
fn ramp_weight(tau: f64, len: f64, ramp: f64) -> f64 {
    if ramp <= 0.0 {
        return 1.0;
    }
    let edge = tau.min(len - tau).max(0.0);
    if edge >= ramp {
        1.0
    } else {
        let s = (std::f64::consts::FRAC_PI_2 * edge / ramp).sin();
        s * s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sweep() -> Trajectory {
        let base = Isometry3::translation(0.0, 0.0, -3.0);
        Trajectory::calibration_sweep(base, 1.0, 8.0, 0.4, 0.5)
    }

    #[test]
    fn pose_is_continuous_and_at_rest_at_segment_boundaries() {
        let tr = sweep();
        let base = Isometry3::translation(0.0, 0.0, -3.0);
        for t in [0.0, 0.5, 1.0, 9.0, 9.5] {
            let d = tr.pose(t).inverse() * base;
            assert!(
                d.translation.vector.norm() < 1e-12 && d.rotation.angle() < 1e-12,
                "t={t}"
            );
        }
        // Velocity is ~0 just after the static→sweep boundary (C¹ ramp), not mid-sweep.
        let speed = |t: f64| {
            (tr.pose(t + 1e-4).translation.vector - tr.pose(t).translation.vector).norm() / 1e-4
        };
        assert!(
            speed(1.0) < 1e-3,
            "speed {} m/s at the ramp start",
            speed(1.0)
        );
        assert!(speed(5.0) > 0.05, "speed {} m/s mid-sweep", speed(5.0));
        // Inside the sweep it moves.
        let d = tr.pose(5.0).inverse() * base;
        assert!(d.translation.vector.norm() > 0.01 || d.rotation.angle() > 0.01);
        assert!(tr.is_static_over(0.0, 0.9) && !tr.is_static_over(0.5, 1.5));
    }

    #[test]
    fn sweep_rotates_about_every_axis() {
        let tr = sweep();
        let base = tr.pose(0.0);
        let mut max = [0.0_f64; 3];
        for k in 0..800 {
            let t = 1.0 + k as f64 * 0.01;
            let r = (base.inverse() * tr.pose(t)).rotation.scaled_axis();
            for a in 0..3 {
                max[a] = max[a].max(r[a].abs());
            }
        }
        assert!(max.iter().all(|m| *m > 0.1), "{max:?}");
    }

    #[test]
    fn rejects_gaps() {
        let s = |a, b| Segment {
            start_s: a,
            end_s: b,
            base: Isometry3::identity(),
            motion: Motion::Static,
        };
        assert!(Trajectory::new(vec![s(0.0, 1.0), s(1.5, 2.0)]).is_err());
        assert!(Trajectory::new(vec![]).is_err());
        assert!(Trajectory::new(vec![s(0.0, 1.0), s(1.0, 2.0)]).is_ok());
    }
}
