//! Mutual information between a lidar and each camera it is paired with, from the captures
//! that use `mutual_information`: the data (the event-count map of the capture's events and
//! the lidar's points with their `intensity_field`), the refinement step after the SDP
//! initialisation, and the weight of the term in the joint solve.
//!
//! # Data
//! A `mutual_information` capture is a static rig: every scan whose points all fall in the
//! capture's span is merged (the same surfaces seen again, with fresh noise), its points kept
//! where the camera can see them at the initial `T_cam_lidar` ([`MutualInformation::
//! restricted_to_view`]), then thinned by a fixed stride to at most
//! [`MiOptions::max_points`] (deterministic). The map is the count of events per pixel over
//! the span, scaled to `[0, 1]` by the 99th percentile of the pixels that fired (laser spots
//! and edges fire, the rest is background). Points outside the map count as "no events"
//! (`outside_value = 0`) so every pose is scored on the same points.
//!
//! # Weight
//! MI is not a least-squares residual, so its scale against `½ Σ ‖r/σ‖²` has to be chosen.
//! With the empirical joint histogram, `N · MI = Σᵢ log p(ιᵢ | κᵢ) / p(ιᵢ)`: the
//! log-likelihood gain of predicting each of `N` lidar intensities from the map — the same
//! unit (nats of log-likelihood) as the σ-weighted squares, which are the negative Gaussian
//! log-likelihood. `N` must count independent returns only: merged scans of a static rig hit
//! the same spots again, so `N` is the number of returns one sweep puts into the camera's
//! view (not the merged count). The term is `−N · MI`, on the finest (1 px) map.
//!
//! What this does not do: MI's intrinsics are the camera's own adjustment's, held fixed.

use std::collections::BTreeMap;
use std::path::PathBuf;

use nalgebra::Vector3;

use super::inputs::{self, Inputs};
use super::rig_graph::RigGraph;
use super::{PipelineError, span_ns};
use crate::config::{CaptureUse, RigFile};
use crate::geometry::SE3;
use crate::geometry::camera::Camera;
use crate::graph::factors::mutual_information::{
    MiScene, MutualInformation, normalise_intensities,
};
use crate::init::mi_refine::{MiRefineOptions, refine_mi};
use crate::plan::Plan;
use crate::sources::image_file::GrayImage;

/// Options of the mutual-information stage.
#[derive(Clone, Debug)]
pub struct MiOptions {
    /// Points per camera × lidar at most (after the view crop); a fixed stride thins them.
    /// Default 40 000.
    pub max_points: usize,
    /// Blur of the map in the joint solve, pixels (the refinement's finest level). Default 1.
    pub blur_px: f64,
    /// The refinement is kept only when it moves `T_cam_lidar` by less than this rotation,
    /// degrees (beyond, MI has climbed into another basin than the SDP's). Default 2.
    pub max_rotation_deg: f64,
    /// The same for the translation, metres. Default 0.05.
    pub max_translation_m: f64,
}

impl Default for MiOptions {
    fn default() -> Self {
        MiOptions {
            max_points: 40_000,
            blur_px: 1.0,
            max_rotation_deg: 2.0,
            max_translation_m: 0.05,
        }
    }
}

/// The MI data of one camera × lidar in one capture.
#[derive(Clone, Debug)]
pub struct MiView {
    /// Capture name.
    pub capture: String,
    /// Camera name.
    pub camera: String,
    /// Lidar name.
    pub lidar: String,
    /// The objective (unblurred map), points cropped to the camera's view.
    pub objective: MutualInformation,
    /// Scans merged.
    pub scans: usize,
    /// Events counted.
    pub events: usize,
    /// Lidar returns per sweep in the camera's view (the independent samples).
    pub points_per_sweep: usize,
}

impl MiView {
    /// The objective on the map blurred by `blur_px`.
    pub fn blurred(&self, blur_px: f64) -> MutualInformation {
        let mut o = self.objective.clone();
        for s in &mut o.scenes {
            s.map = s.map.gaussian_blur(blur_px);
        }
        o
    }

    /// The weight of `−w · MI` in the joint solve (see the module documentation).
    pub fn weight(&self) -> f64 {
        self.points_per_sweep as f64
    }
}

/// What the MI refinement did for one camera × lidar.
#[derive(Clone, Debug)]
pub struct MiStep {
    /// Camera name.
    pub camera: String,
    /// Lidar name.
    pub lidar: String,
    /// MI at the SDP's `T_cam_lidar` and after the refinement (finest map), nats.
    pub mi_start: f64,
    /// MI after the refinement.
    pub mi_end: f64,
    /// The refinement's move, degrees and metres.
    pub moved: (f64, f64),
    /// Whether the refined pose was kept (else why not).
    pub kept: Result<(), String>,
}

impl MiStep {
    /// One line for the summary.
    pub fn describe(&self) -> String {
        format!(
            "mutual information {}–{}: MI {:.4} → {:.4} nat, T_cam_lidar moved {:.3}°, \
             {:.1} mm{}",
            self.camera,
            self.lidar,
            self.mi_start,
            self.mi_end,
            self.moved.0,
            self.moved.1 * 1e3,
            match &self.kept {
                Ok(()) => String::new(),
                Err(why) => format!(" — not kept: {why}"),
            }
        )
    }
}

/// Rotation (degrees) and translation (metres) between two poses.
pub fn pose_change(a: &SE3, b: &SE3) -> (f64, f64) {
    let d = a.inverse().compose(b);
    (d.rotation().angle().to_degrees(), d.translation().norm())
}

/// `T_cam_lidar` from the rig's `T_ref_sensor` (a sensor missing from `t_ref` is `None`).
pub fn t_cam_lidar(t_ref: &BTreeMap<String, SE3>, camera: &str, lidar: &str) -> Option<SE3> {
    Some(t_ref.get(camera)?.inverse().compose(t_ref.get(lidar)?))
}

/// The MI data of every `mutual_information` factor group of the plan whose camera and lidar
/// are placed in `t_ref`; `cameras` holds each camera's model after its own adjustment.
/// Groups that cannot be built are skipped with the reason pushed to `problems`.
pub fn mi_views(
    plan: &Plan,
    rig: &RigFile,
    inputs: &Inputs,
    cameras: &BTreeMap<String, Camera>,
    t_ref: &BTreeMap<String, SE3>,
    options: &MiOptions,
    problems: &mut Vec<String>,
) -> Result<Vec<MiView>, PipelineError> {
    let mut out = Vec::new();
    // per (capture, camera): the count map; per (capture, lidar): the merged scans
    let mut maps: BTreeMap<(String, String), (GrayImage, usize)> = BTreeMap::new();
    let mut clouds: BTreeMap<(String, String), Option<MergedScans>> = BTreeMap::new();
    for g in plan
        .factors
        .iter()
        .filter(|g| g.kind == "mutual_information")
    {
        let Some(cam) = g.camera.as_deref() else {
            continue;
        };
        let (Some(camera), Some(t)) = (cameras.get(cam), t_cam_lidar(t_ref, cam, &g.sensor)) else {
            continue;
        };
        let Some(capture) = plan.captures.iter().find(|c| c.name == g.capture) else {
            continue;
        };
        if !capture.uses.contains(&CaptureUse::MutualInformation) {
            continue;
        }
        let span = span_ns(capture.span_s);
        let key = (capture.name.clone(), cam.to_string());
        if !maps.contains_key(&key) {
            let Some(input) = inputs.get(cam) else {
                continue;
            };
            let Some(res) = plan
                .cameras
                .iter()
                .find(|c| c.name == cam)
                .map(|c| c.resolution)
            else {
                continue;
            };
            let mut stream = inputs::open_events(input)?;
            let chunks = inputs::read_event_spans(stream.as_mut(), &[span])?;
            let (w, h) = (res[0] as usize, res[1] as usize);
            let mut counts = vec![0u32; w * h];
            let mut n = 0;
            for c in &chunks {
                for (&x, &y) in c.x.iter().zip(&c.y) {
                    if (x as usize) < w && (y as usize) < h {
                        counts[y as usize * w + x as usize] += 1;
                        n += 1;
                    }
                }
            }
            maps.insert(key.clone(), (count_map(&counts, w, h), n));
        }
        let lkey = (capture.name.clone(), g.sensor.clone());
        if !clouds.contains_key(&lkey) {
            let merged = match (
                inputs.get(&g.sensor),
                rig.lidar.iter().find(|l| l.name.as_str() == g.sensor),
            ) {
                (Some(input), Some(l)) => {
                    let files = inputs::lidar_scans(input)?;
                    merge_scans(
                        &files,
                        span,
                        l.intensity_field(),
                        l.min_range_m(),
                        l.max_range_m(),
                    )?
                }
                _ => None,
            };
            if merged.is_none() {
                problems.push(format!(
                    "mutual information `{}`–`{cam}`: no scan of lidar `{}` lies wholly in \
                     capture `{}` with the intensity field",
                    g.sensor, g.sensor, capture.name
                ));
            }
            clouds.insert(lkey.clone(), merged);
        }
        let Some(merged) = clouds[&lkey].as_ref() else {
            continue;
        };
        let (map, events) = maps[&key].clone();
        let full = MutualInformation::new(
            *camera,
            vec![MiScene {
                points: merged.points.clone(),
                intensities: merged.intensities.clone(),
                map,
            }],
        )
        .map_err(|e| PipelineError::Solve(e.to_string()))?;
        let mut objective = full.restricted_to_view(&t, 0.1);
        objective.outside_value = Some(0.0);
        let in_view = objective.scenes[0].points.len();
        let stride = in_view.div_ceil(options.max_points.max(1)).max(1);
        for s in &mut objective.scenes {
            s.points = s.points.iter().step_by(stride).copied().collect();
            s.intensities = s.intensities.iter().step_by(stride).copied().collect();
        }
        out.push(MiView {
            capture: capture.name.clone(),
            camera: cam.to_string(),
            lidar: g.sensor.clone(),
            objective,
            scans: merged.scans,
            events,
            points_per_sweep: in_view / merged.scans.max(1),
        });
    }
    Ok(out)
}

/// Refines `T_cam_lidar` of every view by maximising MI (coarse to fine, from `t_ref`), and
/// moves the camera (or the lidar, when the camera is `reference`, the sensor whose frame
/// `t_ref` is in) to the refined pose when MI rose and the move is within the options'
/// bounds.
pub fn refine_views(
    views: &[MiView],
    t_ref: &mut BTreeMap<String, SE3>,
    reference: &str,
    options: &MiOptions,
) -> Vec<MiStep> {
    let mut steps = Vec::new();
    for v in views {
        let Some(start) = t_cam_lidar(t_ref, &v.camera, &v.lidar) else {
            continue;
        };
        let finest = v.blurred(options.blur_px);
        let mi_start = finest.evaluate(&start, false).map(|e| e.mi);
        let refine = MiRefineOptions {
            blur_px: vec![8.0, 4.0, 2.0, options.blur_px],
            ..MiRefineOptions::default()
        };
        let r = refine_mi(&v.objective, &start, &refine);
        let (r, mi_start) = match (r, mi_start) {
            (Ok(r), Ok(m)) => (r, m),
            (Err(e), _) | (_, Err(e)) => {
                steps.push(MiStep {
                    camera: v.camera.clone(),
                    lidar: v.lidar.clone(),
                    mi_start: f64::NAN,
                    mi_end: f64::NAN,
                    moved: (0.0, 0.0),
                    kept: Err(e.to_string()),
                });
                continue;
            }
        };
        let moved = pose_change(&start, &r.t_cam_lidar);
        let kept = if r.mi <= mi_start {
            Err("MI did not rise".to_string())
        } else if moved.0 > options.max_rotation_deg || moved.1 > options.max_translation_m {
            Err(format!(
                "the move is beyond {}° / {} mm (another basin than the SDP's)",
                options.max_rotation_deg,
                options.max_translation_m * 1e3
            ))
        } else {
            Ok(())
        };
        if kept.is_ok() {
            if v.camera != reference {
                if let Some(&t_ref_lidar) = t_ref.get(&v.lidar) {
                    t_ref.insert(
                        v.camera.clone(),
                        t_ref_lidar.compose(&r.t_cam_lidar.inverse()),
                    );
                }
            } else if let Some(&t_ref_cam) = t_ref.get(&v.camera) {
                t_ref.insert(v.lidar.clone(), t_ref_cam.compose(&r.t_cam_lidar));
            }
        }
        steps.push(MiStep {
            camera: v.camera.clone(),
            lidar: v.lidar.clone(),
            mi_start,
            mi_end: r.mi,
            moved,
            kept,
        });
    }
    steps
}

/// The summary lines of the MI stage: each refinement step, then per MI term of the solved
/// joint `graph`, MI at the SDP's and the final `T_cam_lidar` and the joint solve's move from
/// the SDP's pose.
pub fn joint_summary(
    graph: &RigGraph,
    steps: &[MiStep],
    t_sdp: &BTreeMap<String, SE3>,
) -> Vec<String> {
    let mut out: Vec<String> = steps
        .iter()
        .map(|s| format!("refinement: {}", s.describe()))
        .collect();
    let t_ref = |name: &str| -> Option<SE3> {
        if let Some(c) = graph.cameras.iter().find(|c| c.name == name) {
            return Some(c.t_rig_cam.unwrap_or(SE3::IDENTITY));
        }
        let l = graph.lidars.iter().find(|l| l.name == name)?;
        Some(l.t_rig_lidar.unwrap_or(SE3::IDENTITY))
    };
    for t in &graph.mi {
        let (Some(c), Some(l)) = (t_ref(&t.camera), t_ref(&t.lidar)) else {
            continue;
        };
        let end = c.inverse().compose(&l);
        let mi = |p: &SE3| t.objective.evaluate(p, false).map_or(f64::NAN, |e| e.mi);
        let Some(sdp) = t_cam_lidar(t_sdp, &t.camera, &t.lidar) else {
            continue;
        };
        let (r, m) = pose_change(&sdp, &end);
        out.push(format!(
            "joint solve {}–{}: MI {:.4} nat at the SDP's T_cam_lidar, {:.4} at the end \
             (weight {:.0}); moved {r:.3}°, {:.1} mm from the SDP's",
            t.camera,
            t.lidar,
            mi(&sdp),
            mi(&end),
            t.weight,
            m * 1e3
        ));
    }
    out
}

/// Merged points of the scans of one static capture.
struct MergedScans {
    points: Vec<Vector3<f64>>,
    intensities: Vec<f64>,
    scans: usize,
}

/// The time span of a scan: its points' times, else its stamp.
fn scan_span(pc: &crate::sources::pointcloud::PointCloud) -> Option<(i64, i64)> {
    match &pc.t_ns {
        Some(t) if !t.is_empty() => Some((*t.iter().min()?, *t.iter().max()?)),
        _ => pc.stamp_ns.map(|s| (s, s)),
    }
}

/// The scans lying wholly in `span` merged, with `field` normalised to `[0, 1]`; `None` when
/// there is no such scan or the field is missing. Scans are in time order, so the first one
/// of the span is found by bisection.
fn merge_scans(
    files: &[PathBuf],
    span: (i64, i64),
    field: &str,
    min_range_m: f64,
    max_range_m: f64,
) -> Result<Option<MergedScans>, PipelineError> {
    // first scan that does not end before the span starts
    let (mut lo, mut hi) = (0usize, files.len());
    while lo < hi {
        let mid = (lo + hi) / 2;
        let pc = inputs::read_scan(&files[mid])?;
        match scan_span(&pc) {
            Some((_, end)) if end < span.0 => lo = mid + 1,
            _ => hi = mid,
        }
    }
    let mut points = Vec::new();
    let mut raw = Vec::new();
    let mut scans = 0;
    for f in &files[lo..] {
        let pc = inputs::read_scan(f)?;
        let Some((start, end)) = scan_span(&pc) else {
            continue;
        };
        if start >= span.1 {
            break;
        }
        if start < span.0 || end >= span.1 {
            continue;
        }
        let values = match field {
            "reflectivity" => pc.reflectivity.as_ref(),
            "intensity" => pc.intensity.as_ref(),
            _ => None,
        };
        let Some(values) = values else {
            return Ok(None);
        };
        scans += 1;
        for (i, &v) in values.iter().enumerate().take(pc.len()) {
            let p = Vector3::new(pc.x[i], pc.y[i], pc.z[i]);
            let r = p.norm();
            if r.is_finite() && r >= min_range_m && r <= max_range_m {
                points.push(p);
                raw.push(v as f64);
            }
        }
    }
    if scans == 0 {
        return Ok(None);
    }
    Ok(Some(MergedScans {
        points,
        intensities: normalise_intensities(&raw),
        scans,
    }))
}

/// Event counts scaled to `[0, 1]` by their 99th percentile over the pixels that fired (also
/// the maps of the simulated static scenes in `testing::mi_static_scenes`).
pub(crate) fn count_map(counts: &[u32], w: usize, h: usize) -> GrayImage {
    let mut fired: Vec<u32> = counts.iter().copied().filter(|&c| c > 0).collect();
    let top = if fired.is_empty() {
        1.0
    } else {
        let k = ((fired.len() - 1) as f64 * 0.99).round() as usize;
        (*fired.select_nth_unstable(k).1).max(1) as f64
    };
    let mut map = GrayImage::new(w, h);
    for (m, &c) in map.data.iter_mut().zip(counts) {
        *m = (c as f64 / top).min(1.0) as f32;
    }
    map
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn count_map_saturates_at_the_99th_percentile_of_fired_pixels() {
        let mut counts = vec![0u32; 200];
        for (i, c) in counts.iter_mut().enumerate().take(100) {
            *c = i as u32 + 1; // 1..=100
        }
        let m = count_map(&counts, 20, 10);
        // the 99th percentile of 1..=100 is 99: 99 and 100 saturate, 0 stays 0
        assert_eq!(m.data[98], 1.0);
        assert_eq!(m.data[99], 1.0);
        assert!((m.data[48] - 49.0 / 99.0).abs() < 1e-6);
        assert_eq!(m.data[150], 0.0);
    }

    #[test]
    fn pose_change_is_rotation_angle_and_translation_distance() {
        let a = SE3::from_xyz_rpy_deg([0.1, 0.2, 0.3], [10.0, 0.0, 0.0]);
        let b = a.compose(&SE3::from_xyz_rpy_deg(
            [0.003, -0.004, 0.0],
            [0.0, 0.5, 0.0],
        ));
        let (r, t) = pose_change(&a, &b);
        assert!((r - 0.5).abs() < 1e-9 && (t - 0.005).abs() < 1e-12);
    }
}
