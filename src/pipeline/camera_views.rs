//! The camera side of each view: the events around the view instant become lines
//! (`events::detect_lines`), the lines are matched to the target's model lines
//! (`init::line_matching`), and each matched line contributes its supporting events, moved to
//! the view instant along the line's motion, as the observation of its model line.
//!
//! Windows of all views are read in one sequential pass over the recording (forward seeks);
//! detection runs in parallel over views. Matching searches from scratch only where it must
//! (the views without a prior whose index is a multiple of [`ANCHOR_STRIDE`], and views
//! with no matched neighbour in
//! time): the search costs up to a second per view that cannot match, local association
//! around a neighbour's pose milliseconds. Everything is deterministic.

use nalgebra::{Matrix3, Vector2};
use rayon::prelude::*;

use super::PipelineError;
use super::inputs::{SensorInput, open_events, read_event_spans, read_event_spans_by_runs};
use crate::events::hysteresis::RunSelection;
use crate::events::window::Window;
use crate::events::{LineParams, detect_lines};
use crate::geometry::SE3;
use crate::geometry::camera::{Camera, CameraModel};
use crate::init::line_matching::{MatchOptions, ObservedLine, TargetMatch, match_near, match_view};
use crate::init::target_model::TargetModel;
use crate::sources::EventChunk;

/// Association distance when a view is matched again near the pose its track predicts,
/// pixels.
pub const REMATCH_SEARCH_PX: f64 = 120.0;

/// The views without a prior from another camera whose index is a multiple of
/// `ANCHOR_STRIDE` are matched from scratch; the others start from the pose of a matched view
/// near in time.
pub const ANCHOR_STRIDE: usize = 5;

/// A view starts from another view's pose only when their instants are at most this far
/// apart, ns (in a calibration sweep the target moves up to ~50 px per 100 ms; the local
/// association searches 120 px, [`REMATCH_SEARCH_PX`]).
pub const MAX_PRIOR_GAP_NS: i64 = 250_000_000;

/// Association distance when a view is matched near the pose of a view next to it in time,
/// pixels (tried before [`REMATCH_SEARCH_PX`]: a narrower search picks fewer wrong lines).
pub const NEIGHBOUR_SEARCH_PX: f64 = 40.0;

/// Observation points taken from each matched line (binned along it).
pub const POINTS_PER_LINE: usize = 24;

/// One camera at one view.
#[derive(Clone, Debug)]
pub struct CameraView {
    /// View number.
    pub view: u32,
    /// The view instant, ns.
    pub t_ns: i64,
    /// Events in the window.
    pub events: usize,
    /// Lines detected.
    pub detected: usize,
    /// The match, when the target was found.
    pub matched: Option<TargetMatch>,
    /// Why the target was not found.
    pub failure: Option<String>,
    /// Per matched line: model line index and its observed (distorted) pixels at `t_ns`.
    pub lines: Vec<(usize, Vec<Vector2<f64>>)>,
    /// The detections as the matcher saw them (undistorted endpoints at `t_ns`).
    pub observed: Vec<ObservedLine>,
    /// Per detection id: its observed (distorted) pixels at `t_ns` (empty when too short).
    pub raw_points: Vec<Vec<Vector2<f64>>>,
}

impl CameraView {
    /// A view with `events` events and nothing detected or matched yet.
    pub fn new(view: u32, t_ns: i64, events: usize) -> Self {
        CameraView {
            view,
            t_ns,
            events,
            detected: 0,
            matched: None,
            failure: None,
            lines: Vec::new(),
            observed: Vec::new(),
            raw_points: Vec::new(),
        }
    }

    /// Takes `m` as this view's match (its lines from the detections' pixels).
    pub(crate) fn accept(&mut self, m: TargetMatch) {
        self.lines = m
            .pairs
            .iter()
            .filter(|(id, _)| self.raw_points[*id].len() >= 2)
            .map(|&(id, j)| (j, self.raw_points[id].clone()))
            .collect();
        self.matched = Some(m);
        self.failure = None;
    }

    /// Matches this view again, near `prior` only (`init::match_near`); `false`, with the
    /// match and lines cleared, when the detections do not fit the target there.
    pub fn rematch_near(&mut self, prior: &SE3, guess: &Camera, model: &TargetModel) -> bool {
        let k = pinhole_matrix(guess);
        // the prior is a prediction from views up to a second away: search wider than for a
        // prior from the previous window (the track test afterwards rejects a wrong match)
        let opts = MatchOptions {
            prior_search_px: REMATCH_SEARCH_PX,
            ..MatchOptions::default()
        };
        match match_near(&self.observed, model, &k, prior, &opts) {
            Some(m) => {
                self.accept(m);
                true
            }
            None => {
                self.matched = None;
                self.lines.clear();
                false
            }
        }
    }
}

/// The event windows of one camera's views: `instants` are `(view, t_ns)` sorted by time,
/// `window_ns` the window centred on each instant; `runs` the sensor's resolution and which
/// events of each pixel's runs of same-polarity events to keep (`line_detection.run_middles`
/// or `drop_late_runs`, see [`crate::events::hysteresis`]), `None` to keep every event. One
/// sequential pass over the recording.
pub fn read_view_windows(
    input: &SensorInput,
    instants: &[(u32, i64)],
    window_ns: i64,
    runs: Option<([u32; 2], RunSelection)>,
) -> Result<Vec<EventChunk>, PipelineError> {
    let mut stream = open_events(input)?;
    let spans: Vec<(i64, i64)> = instants
        .iter()
        .map(|&(_, t)| (t - window_ns / 2, t + window_ns / 2))
        .collect();
    Ok(match runs {
        Some((resolution, selection)) => {
            read_event_spans_by_runs(stream.as_mut(), &spans, resolution, selection)?
        }
        None => read_event_spans(stream.as_mut(), &spans)?,
    })
}

/// Detects and matches one camera's views in their event windows (`chunks`, from
/// [`read_view_windows`], one per instant). `instants` are `(view, t_ns)` sorted by time;
/// `window_ns` the event window centred on each instant; `guess` the camera at its
/// intrinsics guess (used to undistort lines for matching); `priors` a guess of
/// `T_cam_target` per view (from another camera of the rig through the extrinsic guesses)
/// for local matching first.
#[allow(clippy::too_many_arguments)]
pub fn camera_views(
    chunks: &[EventChunk],
    instants: &[(u32, i64)],
    window_ns: i64,
    params: &LineParams,
    guess: &Camera,
    model: &TargetModel,
    priors: &std::collections::BTreeMap<u32, SE3>,
    progress: &(dyn Fn(u64) + Sync),
) -> Vec<CameraView> {
    let k = pinhole_matrix(guess);
    // a prior from another camera through the rig file's extrinsic guesses is off by the
    // guesses' error (a degree is ~30 px): local association tries NEIGHBOUR_SEARCH_PX, then
    // as wide as around a track prediction (REMATCH_SEARCH_PX)
    let opts = MatchOptions {
        prior_search_px: REMATCH_SEARCH_PX,
        ..MatchOptions::default()
    };
    // detection, in parallel over views: each view with its detections as the matcher sees them
    let detected: Vec<(CameraView, bool)> = chunks
        .par_iter()
        .zip(instants.par_iter())
        .map(|(chunk, &(view, t))| {
            let w = Window {
                range: 0..chunk.len(),
                t_start_ns: t - window_ns / 2,
                t_end_ns: t + window_ns / 2,
            };
            let mut cv = CameraView::new(view, t, chunk.len());
            let lines = match detect_lines(chunk, &w, view as usize, params) {
                Ok(l) => l,
                Err(e) => {
                    cv.failure = Some(format!("line detection: {e}"));
                    progress(1);
                    return (cv, false);
                }
            };
            cv.detected = lines.lines.len();
            let mut raw_points = Vec::with_capacity(lines.lines.len());
            let mut observed = Vec::with_capacity(lines.lines.len());
            for (i, l) in lines.lines.iter().enumerate() {
                let pts: Vec<Vector2<f64>> = l
                    .points_at(t, POINTS_PER_LINE)
                    .into_iter()
                    .map(|p| Vector2::new(p[0], p[1]))
                    .collect();
                if pts.len() < 2 {
                    raw_points.push(Vec::new());
                    continue;
                }
                let und = |p: &Vector2<f64>| guess.undistort_pixel(p).unwrap_or(*p);
                observed.push(ObservedLine {
                    id: i,
                    a: und(&pts[0]),
                    b: und(&pts[pts.len() - 1]),
                    support: l.support_count(),
                    track: l.track_id,
                });
                raw_points.push(pts);
            }
            cv.observed = observed;
            cv.raw_points = raw_points;
            (cv, true)
        })
        .collect();
    // matching: first, in parallel, the views with a prior from another camera by local
    // association around it, and the others whose index is a multiple of ANCHOR_STRIDE by the
    // search from scratch; then, in time order, each view still unmatched (but an anchor's) from the pose
    // of the nearest view in time matched so far (the previous one, or the next one of the
    // first pass) by local association only, which costs milliseconds where the search from
    // scratch costs up to a second; last, in parallel, from scratch, the views with no matched
    // view within MAX_PRIOR_GAP_NS.
    let anchor: Vec<bool> = detected
        .iter()
        .enumerate()
        .map(|(i, (cv, _))| !priors.contains_key(&cv.view) && i % ANCHOR_STRIDE == 0)
        .collect();
    let match_one = |cv: &mut CameraView, prior: Option<&SE3>| {
        match match_view(&cv.observed, model, &k, prior, &opts) {
            Ok(m) => cv.accept(m),
            Err(e) => cv.failure = Some(e.to_string()),
        }
        progress(1);
    };
    // local association around each prior in turn, first within NEIGHBOUR_SEARCH_PX, then
    // within REMATCH_SEARCH_PX
    let match_local = |cv: &mut CameraView, priors: &[SE3], from: &str| -> bool {
        for prior in priors {
            for search in [NEIGHBOUR_SEARCH_PX, REMATCH_SEARCH_PX] {
                let opts = MatchOptions {
                    prior_search_px: search,
                    ..opts.clone()
                };
                if let Some(m) = match_near(&cv.observed, model, &k, prior, &opts) {
                    cv.accept(m);
                    return true;
                }
            }
        }
        cv.failure = Some(format!(
            "the detections do not fit the target near the pose {from}"
        ));
        false
    };
    let mut out: Vec<(CameraView, bool)> = detected;
    out.par_iter_mut()
        .zip(anchor.par_iter())
        .filter(|((_, ok), _)| *ok)
        .for_each(|((cv, _), &anchor)| match priors.get(&cv.view) {
            // a view that does not fit near the other camera's pose is done in the next pass
            Some(prior)
                if match_local(cv, std::slice::from_ref(prior), "from the other camera") =>
            {
                progress(1)
            }
            Some(_) => {}
            None if anchor => match_one(cv, None),
            None => {}
        });
    let first_pass: Vec<bool> = out.iter().map(|(cv, _)| cv.matched.is_some()).collect();
    let n = out.len();
    let mut next_first = vec![None; n + 1];
    for i in (0..n).rev() {
        next_first[i] = if first_pass[i] && out[i].0.matched.is_some() {
            Some(i)
        } else {
            next_first[i + 1]
        };
    }
    let mut previous: Option<usize> = None;
    let mut from_scratch = vec![false; n];
    for i in 0..n {
        if out[i].0.matched.is_some() {
            previous = Some(i);
            continue;
        }
        if anchor[i] || !out[i].1 {
            continue;
        }
        let t = out[i].0.t_ns;
        // the previous matched view and the next one of the first pass, nearer first
        let mut near: Vec<(i64, SE3)> = [previous, next_first[i]]
            .into_iter()
            .flatten()
            .map(|j| ((out[j].0.t_ns - t).abs(), view_pose(&out[j].0)))
            .filter(|&(gap, _)| gap <= MAX_PRIOR_GAP_NS)
            .filter_map(|(gap, pose)| Some((gap, pose?)))
            .collect();
        near.sort_by_key(|&(gap, _)| gap);
        if near.is_empty() {
            from_scratch[i] = true;
            continue;
        }
        let poses: Vec<SE3> = near.into_iter().map(|(_, pose)| pose).collect();
        if match_local(
            &mut out[i].0,
            &poses,
            "of the matched views nearest in time",
        ) {
            previous = Some(i);
        }
        progress(1);
    }
    out.par_iter_mut()
        .zip(from_scratch.par_iter())
        .filter(|(_, scratch)| **scratch)
        .for_each(|((cv, _), _)| match_one(cv, None));
    out.into_iter().map(|(cv, _)| cv).collect()
}

/// The image direction most of a camera's detections run along: the undirected angle whose
/// `±max_deg` holds the most detected line length. Lines of one direction leave the
/// intrinsics unobservable (and the matcher, which needs two directions, finds nothing), so
/// a camera whose detections are nearly all of one direction is told so. Measured by length
/// so that a few short stray detections (noise, a corner of the room) do not hide it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DominantDirection {
    /// The direction, degrees in `[0, 180)` from the image's +u axis towards +v: the middle
    /// of the range of the lines within the band (every one of them is within `max_deg`).
    pub angle_deg: f64,
    /// The share of all detected line length within `±max_deg` of it, in `[0, 1]`.
    pub share: f64,
    /// Detections within the band.
    pub lines: usize,
    /// All detections (of non-zero length).
    pub of: usize,
}

/// The [`DominantDirection`] of the detections of `views`; `None` with fewer than two.
pub fn dominant_direction(views: &[CameraView], max_deg: f64) -> Option<DominantDirection> {
    use std::f64::consts::PI;
    let mut dirs: Vec<(f64, f64)> = views
        .iter()
        .flat_map(|v| &v.observed)
        .filter_map(|o| {
            let d = o.b - o.a;
            let len = d.norm();
            (len > 1e-9 && len.is_finite()).then(|| (d.y.atan2(d.x).rem_euclid(PI), len))
        })
        .collect();
    let n = dirs.len();
    if n < 2 {
        return None;
    }
    dirs.sort_by(|a, b| a.0.total_cmp(&b.0));
    let total: f64 = dirs.iter().map(|d| d.1).sum();
    let width = 2.0 * max_deg.to_radians();
    // the angle at `k` of the list repeated once, half a turn on, for bands across 0°
    let at = |k: usize| dirs[k % n].0 + if k >= n { PI } else { 0.0 };
    // bands starting at each line: [θ_i, θ_i + width]; two pointers over the repeated list
    let (mut best, mut best_i, mut best_j) = (f64::NEG_INFINITY, 0, 0);
    let (mut j, mut inside) = (0usize, 0.0);
    for i in 0..n {
        if j < i {
            j = i;
            inside = 0.0;
        }
        while j < i + n && at(j) <= at(i) + width {
            inside += dirs[j % n].1;
            j += 1;
        }
        if inside > best {
            (best, best_i, best_j) = (inside, i, j);
        }
        inside -= dirs[i].1;
    }
    Some(DominantDirection {
        angle_deg: (0.5 * (at(best_i) + at(best_j - 1)))
            .rem_euclid(PI)
            .to_degrees(),
        share: best / total,
        lines: best_j - best_i,
        of: n,
    })
}

/// `K` of a camera's pinhole part.
pub fn pinhole_matrix(camera: &Camera) -> Matrix3<f64> {
    let p = camera.params();
    Matrix3::new(p[0], 0.0, p[2], 0.0, p[1], p[3], 0.0, 0.0, 1.0)
}

/// The pose of a view from its match, if any.
pub fn view_pose(v: &CameraView) -> Option<SE3> {
    v.matched.as_ref().map(|m| m.t_cam_target)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn view(segments: &[([f64; 2], [f64; 2])]) -> CameraView {
        let mut v = CameraView::new(0, 0, 0);
        v.observed = segments
            .iter()
            .enumerate()
            .map(|(id, (a, b))| ObservedLine {
                id,
                a: Vector2::new(a[0], a[1]),
                b: Vector2::new(b[0], b[1]),
                support: 100,
                track: None,
            })
            .collect();
        v
    }

    #[test]
    fn the_dominant_direction_weighs_lines_by_length() {
        // stripes at about 30°, drawn either way round, in two views
        let a = view(&[([0.0, 0.0], [100.0, 57.7]), ([300.0, 200.0], [100.0, 85.5])]);
        let b = view(&[([10.0, 400.0], [210.0, 516.0])]);
        let d = dominant_direction(&[a.clone(), b.clone()], 3.0).expect("three lines");
        assert_eq!((d.lines, d.of), (3, 3));
        assert!((d.share - 1.0).abs() < 1e-12, "{d:?}");
        // the lines run at 29.79°, 29.98° and 30.11°
        assert!((d.angle_deg - 29.95).abs() < 0.01, "{d:?}");
        // a short crossing line lowers the share by its length only
        let c = view(&[([0.0, 0.0], [0.0, 20.0])]);
        let d = dominant_direction(&[a.clone(), b.clone(), c], 3.0).expect("four lines");
        assert_eq!((d.lines, d.of), (3, 4));
        let stripes = 115.453 + 230.457 + 231.206;
        assert!((d.share - stripes / (stripes + 20.0)).abs() < 1e-3, "{d:?}");
        // an equally long crossing family: half
        let e = view(&[([0.0, 0.0], [-115.6, 200.2])]);
        let d = dominant_direction(&[b, e], 3.0).expect("two lines");
        assert!((d.share - 0.5).abs() < 0.01 && d.lines == 1, "{d:?}");
        assert!(
            dominant_direction(&[view(&[])], 3.0).is_none(),
            "nothing detected"
        );
    }

    #[test]
    fn a_band_across_zero_degrees_is_one_direction() {
        // near-horizontal lines at +1° and 179° (= −1°): one band of ±3° across 0°
        let v = view(&[
            ([0.0, 0.0], [100.0, 1.745]),
            ([0.0, 10.0], [100.0, 8.255]),
            ([0.0, 20.0], [-100.0, 21.745]),
        ]);
        let d = dominant_direction(&[v], 3.0).expect("three lines");
        assert_eq!(d.lines, 3, "{d:?}");
        // the lines run at 179°, 179° and 181° (1°): their middle is 180° = 0°
        assert!(d.angle_deg < 1e-6 || d.angle_deg > 180.0 - 1e-6, "{d:?}");
    }
}
