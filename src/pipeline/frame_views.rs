//! The frame-camera side of each view (issue 7): the image taken at the view instant becomes
//! line segments (`init::camera_lines_from_image`, the 2-D detector), the segments are matched
//! to the target's model lines (`init::match_view`) and each matched segment contributes
//! points along it as the observation of its model line — the same [`CameraView`] an event
//! camera gives, so the rest of the pipeline (track check, per-camera adjustment, rig
//! initialisation, joint graph) does not know which kind of camera it has.
//!
//! A frame camera can only observe at its image stamps, an event camera at any instant: when
//! a rig has frame cameras, the view instants are chosen among the first frame camera's stamps
//! ([`instant_candidates`]) so that every camera shares the per-instant target pose. Another
//! frame camera takes the image within [`FRAME_SYNC_NS`] of each instant (hardware-triggered
//! cameras), or has no view there.
//!
//! Images come from a folder or glob (`sources::image_sequence`, the simulator's cache) or a
//! `sensor_msgs/msg/Image` topic (`sources::bag`, stamped by the message header). Only the
//! images at the view instants are decoded; detection and matching run in parallel over views
//! and are deterministic (results are collected in view order).

use std::collections::BTreeMap;
use std::ops::ControlFlow;

use nalgebra::Vector2;
use rayon::prelude::*;

use super::PipelineError;
use super::camera_views::{CameraView, REMATCH_SEARCH_PX, pinhole_matrix};
use super::inputs::{Inputs, SensorInput};
use crate::config::{ImageLineDetection, LoadedRig, SensorKind};
use crate::events::line_detector::SegmentParams;
use crate::geometry::SE3;
use crate::geometry::camera::{Camera, CameraModel};
use crate::init::camera_lines_from_image;
use crate::init::line_matching::{MatchOptions, ObservedLine, match_view};
use crate::init::target_model::TargetModel;
use crate::plan::Plan;
use crate::sources::SourceError;
use crate::sources::image_file::GrayImage;
use crate::sources::image_sequence::ImageSequence;

/// Largest offset between a view instant and the image a frame camera takes for it, ns
/// (1 ms: triggered cameras stamp within that; the target moves < 1 mm in it).
pub const FRAME_SYNC_NS: i64 = 1_000_000;

/// Observation points taken along each matched segment (evenly, endpoints included). A
/// checkerboard's grid line is cut into one segment per square side, so a model line gets
/// this many points from each piece.
pub const POINTS_PER_SEGMENT: usize = 8;

/// The image stamps of a frame-camera input, ns, rising.
pub fn frame_stamps(input: &SensorInput) -> Result<Vec<i64>, PipelineError> {
    match input {
        SensorInput::Images(source) => Ok(ImageSequence::open(source)?.stamps_ns()?),
        SensorInput::ImageTopic { path, topic } => {
            let mut bag = crate::sources::bag::open_bag(path)?;
            let mut out = Vec::new();
            crate::sources::bag::for_each_image(bag.as_mut(), topic, &mut |_, img| {
                out.push(img.header.stamp_ns);
                Ok(ControlFlow::Continue(()))
            })?;
            Ok(out)
        }
        SensorInput::Unsupported(why) => Err(PipelineError::Input(why.clone())),
        other => Err(PipelineError::Input(format!(
            "{other:?} is not a frame-camera source"
        ))),
    }
}

/// The instants at which views may be taken when the rig has frame cameras: the image stamps
/// of the first frame camera of the plan that has images (every `stride`-th one, its
/// `line_detection.stride`); `None` when the rig has no frame camera with images.
pub fn instant_candidates(
    loaded: &LoadedRig,
    plan: &Plan,
    inputs: &Inputs,
) -> Result<Option<Vec<i64>>, PipelineError> {
    for cam in plan
        .cameras
        .iter()
        .filter(|c| c.kind == SensorKind::FrameCamera)
    {
        let Some(input) = inputs.get(&cam.name) else {
            continue;
        };
        if matches!(input, SensorInput::Unsupported(_)) {
            continue;
        }
        let stride = frame_config(loaded, &cam.name)
            .map_or(1, |c| c.stride())
            .max(1) as usize;
        let stamps = frame_stamps(input)?;
        return Ok(Some(stamps.into_iter().step_by(stride).collect()));
    }
    Ok(None)
}

/// The `line_detection` table of frame camera `name`.
pub fn frame_config<'a>(loaded: &'a LoadedRig, name: &str) -> Option<&'a ImageLineDetection> {
    loaded
        .rig
        .frame_camera
        .iter()
        .find(|c| c.name.as_str() == name)
        .map(|c| &c.line_detection)
}

/// 8-bit grey levels of an image in `[0, 1]` (rounded, clamped).
fn to_gray8(img: &GrayImage) -> Vec<u8> {
    img.data
        .iter()
        .map(|v| (v.clamp(0.0, 1.0) * 255.0).round() as u8)
        .collect()
}

/// Per instant (same order), the 8-bit image within [`FRAME_SYNC_NS`] of it, if any:
/// `(width, height, pixels)`.
type Frame = Option<(usize, usize, Vec<u8>)>;

fn frames_at(input: &SensorInput, instants: &[(u32, i64)]) -> Result<Vec<Frame>, PipelineError> {
    let stamps = frame_stamps(input)?;
    // index of the image nearest each instant, when near enough
    let nearest: Vec<Option<usize>> = instants
        .iter()
        .map(|&(_, t)| {
            let i = stamps.partition_point(|&s| s < t);
            [i.checked_sub(1), (i < stamps.len()).then_some(i)]
                .into_iter()
                .flatten()
                .min_by_key(|&k| ((stamps[k] - t).abs(), k))
                .filter(|&k| (stamps[k] - t).abs() <= FRAME_SYNC_NS)
        })
        .collect();
    match input {
        SensorInput::Images(source) => {
            let seq = ImageSequence::open(source)?;
            nearest
                .par_iter()
                .map(|k| match k {
                    Some(k) => {
                        let img = seq.read(*k)?;
                        Ok(Some((img.width, img.height, to_gray8(&img))))
                    }
                    None => Ok(None),
                })
                .collect::<Result<Vec<_>, SourceError>>()
                .map_err(PipelineError::from)
        }
        SensorInput::ImageTopic { path, topic } => {
            let wanted: BTreeMap<usize, Vec<usize>> =
                nearest
                    .iter()
                    .enumerate()
                    .fold(BTreeMap::new(), |mut m, (slot, k)| {
                        if let Some(k) = k {
                            m.entry(*k).or_insert_with(Vec::new).push(slot);
                        }
                        m
                    });
            let mut out: Vec<Frame> = vec![None; instants.len()];
            let last = wanted.keys().next_back().copied();
            let mut bag = crate::sources::bag::open_bag(path)?;
            let bag_path = bag.path().to_path_buf();
            let mut k = 0usize;
            crate::sources::bag::for_each_image(bag.as_mut(), topic, &mut |index, img| {
                if let Some(slots) = wanted.get(&k) {
                    let g = img.to_gray().map_err(|what| SourceError::Corrupt {
                        path: bag_path.clone(),
                        offset: 0,
                        what: format!("topic `{topic}`, message {index}: {what}"),
                    })?;
                    let px = to_gray8(&g);
                    for &s in slots {
                        out[s] = Some((g.width, g.height, px.clone()));
                    }
                }
                k += 1;
                Ok(if last.is_none_or(|l| k > l) {
                    ControlFlow::Break(())
                } else {
                    ControlFlow::Continue(())
                })
            })?;
            Ok(out)
        }
        SensorInput::Unsupported(why) => Err(PipelineError::Input(why.clone())),
        other => Err(PipelineError::Input(format!(
            "{other:?} is not a frame-camera source"
        ))),
    }
}

/// `n ≥ 2` points evenly from `a` to `b`.
fn points_along(a: &Vector2<f64>, b: &Vector2<f64>, n: usize) -> Vec<Vector2<f64>> {
    (0..n)
        .map(|i| a + (b - a) * (i as f64 / (n - 1) as f64))
        .collect()
}

/// Reads, detects and matches one frame camera's views. `instants` are `(view, t_ns)` sorted
/// by time; `detection` the camera's `line_detection` options; `guess` the camera at its
/// intrinsics guess (to undistort segments for matching); `priors` a guess of `T_cam_target`
/// per view, as for [`super::camera_views::camera_views`].
pub fn frame_views(
    input: &SensorInput,
    instants: &[(u32, i64)],
    detection: &ImageLineDetection,
    guess: &Camera,
    model: &TargetModel,
    priors: &BTreeMap<u32, SE3>,
    progress: &(dyn Fn(u64) + Sync),
) -> Result<Vec<CameraView>, PipelineError> {
    let frames = frames_at(input, instants)?;
    let k = pinhole_matrix(guess);
    let opts = MatchOptions {
        prior_search_px: REMATCH_SEARCH_PX,
        ..MatchOptions::default()
    };
    let params = SegmentParams::default();
    let min_length = detection.min_length_px();
    let out = frames
        .par_iter()
        .zip(instants.par_iter())
        .map(|(frame, &(view, t))| {
            let mut cv = CameraView::new(view, t, 0);
            let Some((w, h, px)) = frame else {
                cv.failure = Some(format!(
                    "no image within {} ms of the view instant",
                    FRAME_SYNC_NS as f64 * 1e-6
                ));
                progress(1);
                return cv;
            };
            cv.events = w * h;
            let segments = match camera_lines_from_image(*w, *h, px, &params) {
                Ok(s) => s,
                Err(e) => {
                    cv.failure = Some(format!("line detection: {e}"));
                    progress(1);
                    return cv;
                }
            };
            let segments: Vec<ObservedLine> = segments
                .into_iter()
                .filter(|s| s.length() >= min_length)
                .collect();
            cv.detected = segments.len();
            let und = |p: &Vector2<f64>| guess.undistort_pixel(p).unwrap_or(*p);
            for (id, s) in segments.iter().enumerate() {
                cv.raw_points
                    .push(points_along(&s.a, &s.b, POINTS_PER_SEGMENT));
                cv.observed.push(ObservedLine {
                    id,
                    a: und(&s.a),
                    b: und(&s.b),
                    support: s.support,
                    track: None,
                });
            }
            match match_view(&cv.observed, model, &k, priors.get(&view), &opts) {
                Ok(m) => cv.accept(m),
                Err(e) => cv.failure = Some(e.to_string()),
            }
            progress(1);
            cv
        })
        .collect();
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn points_along_a_segment_include_both_endpoints() {
        let p = points_along(&Vector2::new(0.0, 0.0), &Vector2::new(7.0, 14.0), 8);
        assert_eq!(p.len(), 8);
        assert_eq!(p[0], Vector2::new(0.0, 0.0));
        assert_eq!(p[7], Vector2::new(7.0, 14.0));
        assert!((p[1] - Vector2::new(1.0, 2.0)).norm() < 1e-12);
    }
}
