//! The data behind `rigcal solve --report`: what the HTML report
//! ([`crate::report::html`]) plots beyond the calib file — per-line reprojection RMS and
//! per-point lidar residuals for the histograms, the observed line segments for the image
//! coverage, and for each camera one reprojection overlay (the event map of one view with the
//! target lines projected through the calibrated camera and the lidar's target points
//! projected through the calibrated lidar–camera extrinsic).
//!
//! It is gathered at the end of [`super::calibrate`], while the joint graph, its residuals and
//! the inputs are at hand, into [`SolveEvidence`]; [`Calibration::report_data`] joins it with
//! the calib file. The residual part is a pure function of the graph and its residuals; the
//! overlay part reads one event window per camera (a few 10 ms of events).

use std::collections::BTreeMap;

use nalgebra::{Vector2, Vector3};

use super::Calibration;
use super::inputs::{Inputs, open_events, read_event_spans};
use super::lidar_views::LidarTargetView;
use super::rig_graph::{GraphSolution, RigGraph};
use super::views::ViewInstant;
use crate::geometry::SE3;
use crate::geometry::camera::{Camera, CameraModel};
use crate::plan::Plan;
use crate::report::html::{CameraReportData, Overlay, ReportData};
use crate::sources::EventChunk;

/// Pieces a projected model line is drawn with, so that lens distortion bends it as it
/// bends the observed edge.
const LINE_PIECES: usize = 16;
/// Largest event map an overlay holds, pixels (the largest event sensors have ~1 M).
const MAX_OVERLAY_PIXELS: usize = 4096 * 4096;

/// What a solve hands to its report besides the calib file (see the module documentation).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct SolveEvidence {
    /// Per camera of the joint solve: line residuals, observed segments, overlay.
    pub cameras: Vec<CameraReportData>,
    /// Per lidar of the joint solve: `|point-to-plane residual|` of every kept point, metres.
    pub lidar_residuals_m: Vec<(String, Vec<f64>)>,
}

impl Calibration {
    /// The HTML report's data: the calib file with this solve's residuals, coverage and
    /// overlays (render with [`crate::report::html::render_html`]).
    pub fn report_data(&self) -> ReportData {
        ReportData {
            calib: self.calib.clone(),
            cameras: self.evidence.cameras.clone(),
            lidar_residuals_m: self.evidence.lidar_residuals_m.clone(),
        }
    }
}

/// Residuals of a solved graph, as [`super::rig_graph::GraphSolution`] reports them.
#[derive(Clone, Copy, Debug)]
pub struct GraphResiduals<'a> {
    /// Per line observation: RMS distance, px.
    pub line_rms_px: &'a [f64],
    /// Line observations rejected as outliers.
    pub rejected_lines: &'a [usize],
    /// Per plane observation: |residual|, m.
    pub plane_abs_m: &'a [f64],
    /// Plane observations rejected as outliers.
    pub rejected_planes: &'a [usize],
}

/// Histograms and coverage of every camera and lidar of `graph` (overlays not yet filled):
/// the kept, finite residuals only, as the calib file's statistics count them.
/// `resolution` gives a camera's `[width, height]`.
pub fn residual_evidence(
    graph: &RigGraph,
    residuals: GraphResiduals<'_>,
    resolution: &dyn Fn(&str) -> [u32; 2],
) -> SolveEvidence {
    let cameras = graph
        .cameras
        .iter()
        .enumerate()
        .map(|(ci, c)| {
            let kept = graph.lines.iter().enumerate().filter(|(i, o)| {
                o.camera == ci && !residuals.rejected_lines.contains(i) && o.points.len() >= 2
            });
            let mut line_residuals_px = Vec::new();
            let mut observed_segments = Vec::new();
            for (i, o) in kept {
                if let Some(&r) = residuals.line_rms_px.get(i)
                    && r.is_finite()
                {
                    line_residuals_px.push(r);
                }
                if let Some(s) = extent(&o.points) {
                    observed_segments.push(s);
                }
            }
            CameraReportData {
                name: c.name.clone(),
                resolution: resolution(&c.name),
                line_residuals_px,
                observed_segments,
                overlay: None,
            }
        })
        .collect();
    let lidar_residuals_m = graph
        .lidars
        .iter()
        .enumerate()
        .map(|(li, l)| {
            let r: Vec<f64> = graph
                .planes
                .iter()
                .enumerate()
                .filter(|(i, o)| o.lidar == li && !residuals.rejected_planes.contains(i))
                .filter_map(|(i, _)| residuals.plane_abs_m.get(i).copied())
                .filter(|r| r.is_finite())
                .collect();
            (l.name.clone(), r)
        })
        .collect();
    SolveEvidence {
        cameras,
        lidar_residuals_m,
    }
}

/// The segment spanned by points along a line: the two points farthest apart along the
/// direction from the first to the last.
fn extent(points: &[Vector2<f64>]) -> Option<[[f64; 2]; 2]> {
    let (first, last) = (points.first()?, points.last()?);
    let d = last - first;
    if d.norm() == 0.0 {
        return None;
    }
    let along = |p: &&Vector2<f64>| (*p - first).dot(&d);
    let lo = points.iter().min_by(|a, b| along(a).total_cmp(&along(b)))?;
    let hi = points.iter().max_by(|a, b| along(a).total_cmp(&along(b)))?;
    Some([[lo.x, lo.y], [hi.x, hi.y]])
}

/// `T_cam_rig` of camera `ci` of the graph (the identity for the rig frame).
fn t_cam_rig(graph: &RigGraph, ci: usize) -> SE3 {
    graph.cameras[ci]
        .t_rig_cam
        .map_or(SE3::IDENTITY, |t| t.inverse())
}

/// One camera's overlay at `view`: `events` accumulated into a `width × height` map, the
/// model lines observed by this camera in this view projected through the calibrated
/// camera and the target pose, and `lidar_points` (lidar frame of lidar `lidar` of the graph)
/// projected through `T_cam_lidar`. `None` when the camera's parameters do not make a camera,
/// the view has no target pose, or the size is zero or too large.
pub fn overlay_for_view(
    graph: &RigGraph,
    ci: usize,
    view: u32,
    resolution: [u32; 2],
    events: &EventChunk,
    lidar_points: Option<(usize, &[Vector3<f64>])>,
) -> Option<Overlay> {
    let [w, h] = resolution;
    let (wu, hu) = (w as usize, h as usize);
    if wu == 0 || hu == 0 || wu.checked_mul(hu)? > MAX_OVERLAY_PIXELS {
        return None;
    }
    let cam = graph.cameras.get(ci)?;
    let camera = cam.kind.build(cam.params.as_slice()).ok()?;
    let t_cam_target = t_cam_rig(graph, ci).compose(graph.target_poses.get(&view)?);
    let mut event_counts = vec![0u32; wu * hu];
    for (&x, &y) in events.x.iter().zip(&events.y) {
        let (x, y) = (x as usize, y as usize);
        if x < wu && y < hu {
            event_counts[y * wu + x] = event_counts[y * wu + x].saturating_add(1);
        }
    }
    let mut projected_lines = Vec::new();
    for o in graph
        .lines
        .iter()
        .filter(|o| o.camera == ci && o.view == view)
    {
        let [a, b] = o.model;
        projected_lines.extend(projected_pieces(&camera, &t_cam_target, &a, &b));
    }
    let lidar_points_px = match lidar_points {
        Some((li, points)) => {
            let t_rig_lidar = graph.lidars.get(li)?.t_rig_lidar.unwrap_or(SE3::IDENTITY);
            let t_cam_lidar = t_cam_rig(graph, ci).compose(&t_rig_lidar);
            points
                .iter()
                .filter_map(|p| camera.project(&t_cam_lidar.act(p)))
                .filter(|q| inside(q, w, h))
                .map(|q| [q.x, q.y])
                .collect()
        }
        None => Vec::new(),
    };
    Some(Overlay {
        event_counts,
        width: w,
        height: h,
        projected_lines,
        lidar_points_px,
    })
}

fn inside(q: &Vector2<f64>, w: u32, h: u32) -> bool {
    q.x >= -0.5 && q.y >= -0.5 && q.x < w as f64 - 0.5 && q.y < h as f64 - 0.5
}

/// The model segment `a b` (target frame) as [`LINE_PIECES`] projected pieces; pieces with
/// an end behind the camera are left out.
fn projected_pieces(
    camera: &Camera,
    t_cam_target: &SE3,
    a: &Vector3<f64>,
    b: &Vector3<f64>,
) -> Vec<[[f64; 2]; 2]> {
    let at = |s: f64| camera.project(&t_cam_target.act(&(a + (b - a) * s)));
    let mut out = Vec::with_capacity(LINE_PIECES);
    let mut prev = at(0.0);
    for k in 1..=LINE_PIECES {
        let next = at(k as f64 / LINE_PIECES as f64);
        if let (Some(p), Some(q)) = (prev, next) {
            out.push([[p.x, p.y], [q.x, q.y]]);
        }
        prev = next;
    }
    out
}

/// The report's residuals, coverage and overlays of the joint solve.
#[allow(clippy::too_many_arguments)]
pub(crate) fn solve_evidence(
    plan: &Plan,
    graph: &RigGraph,
    solution: &GraphSolution,
    inputs: &Inputs,
    instants: &[ViewInstant],
    view_lidar: &BTreeMap<u32, (usize, usize, usize)>,
    lidar_views: &BTreeMap<(usize, usize), Vec<LidarTargetView>>,
    window_ns: i64,
) -> SolveEvidence {
    let resolution = |name: &str| {
        plan.cameras
            .iter()
            .find(|c| c.name == name)
            .map_or([0, 0], |c| c.resolution)
    };
    let residuals = GraphResiduals {
        line_rms_px: &solution.line_rms_px,
        rejected_lines: &solution.rejected_lines,
        plane_abs_m: &solution.plane_abs_m,
        rejected_planes: &solution.rejected_planes,
    };
    let mut evidence = residual_evidence(graph, residuals, &resolution);
    let sources = OverlaySources {
        inputs,
        instants,
        view_lidar,
        lidar_views,
        lidar_names: plan.lidars.iter().map(|l| l.name.clone()).collect(),
        window_ns,
    };
    add_overlays(&mut evidence, graph, &solution.rejected_lines, &sources);
    evidence
}

/// Where the overlays' event maps and lidar points come from.
pub(crate) struct OverlaySources<'a> {
    /// The rig's inputs.
    pub inputs: &'a Inputs,
    /// The view instants, indexed by view number.
    pub instants: &'a [ViewInstant],
    /// Per view with a lidar view: `(lidar index, capture index, index into its views)`.
    pub view_lidar: &'a BTreeMap<u32, (usize, usize, usize)>,
    /// The lidar target views per `(lidar index, capture index)`.
    pub lidar_views: &'a BTreeMap<(usize, usize), Vec<LidarTargetView>>,
    /// Lidar names by lidar index (the rig file's order).
    pub lidar_names: Vec<String>,
    /// Event window length of a view, ns.
    pub window_ns: i64,
}

/// Fills one overlay per camera of `evidence`: at the camera's view with a lidar view and the
/// most kept lines (ties: the first view). A camera whose events cannot be read keeps no
/// overlay; the report says it is missing.
pub(crate) fn add_overlays(
    evidence: &mut SolveEvidence,
    graph: &RigGraph,
    rejected_lines: &[usize],
    sources: &OverlaySources<'_>,
) {
    for (ci, data) in evidence.cameras.iter_mut().enumerate() {
        let mut per_view: BTreeMap<u32, usize> = BTreeMap::new();
        for (i, o) in graph.lines.iter().enumerate() {
            if o.camera == ci && !rejected_lines.contains(&i) {
                *per_view.entry(o.view).or_default() += 1;
            }
        }
        let lidar_of = |view: u32| {
            let &(li, cc, i) = sources.view_lidar.get(&view)?;
            let name = sources.lidar_names.get(li)?;
            let gl = graph.lidars.iter().position(|l| &l.name == name)?;
            let v = sources.lidar_views.get(&(li, cc))?.get(i)?;
            let points: Vec<Vector3<f64>> = v
                .faces
                .iter()
                .flat_map(|f| f.points.iter().copied())
                .collect();
            Some((gl, points))
        };
        // (has lidar, lines, earlier view first)
        let Some((&view, _)) = per_view.iter().max_by_key(|&(v, n)| {
            (
                sources.view_lidar.contains_key(v),
                *n,
                std::cmp::Reverse(*v),
            )
        }) else {
            continue;
        };
        let Some(instant) = sources.instants.iter().find(|i| i.view == view) else {
            continue;
        };
        let Some(input) = sources.inputs.get(&data.name) else {
            continue;
        };
        let half = sources.window_ns / 2;
        let span = (instant.t_ns - half, instant.t_ns + half);
        let events = open_events(input)
            .ok()
            .and_then(|mut s| read_event_spans(s.as_mut(), &[span]).ok())
            .and_then(|mut c| c.pop());
        let Some(events) = events else {
            continue;
        };
        let lidar = lidar_of(view);
        data.overlay = overlay_for_view(
            graph,
            ci,
            view,
            data.resolution,
            &events,
            lidar.as_ref().map(|(li, p)| (*li, p.as_slice())),
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::camera::CameraModelKind;
    use crate::pipeline::rig_graph::{GraphCamera, GraphLidar, LineObs, PlaneObs};
    use crate::testing::well_formed_html::check_well_formed;
    use nalgebra::DVector;

    /// One pinhole camera at the rig origin looking at a 0.6 m square 2 m ahead, a lidar
    /// 0.1 m to its left, two lines in view 0 (one rejected) and three plane points.
    fn graph() -> RigGraph {
        let mut g = RigGraph::default();
        g.cameras.push(GraphCamera {
            name: "cam".into(),
            kind: CameraModelKind::PinholeNone,
            params: DVector::from_vec(vec![100.0, 100.0, 79.5, 59.5]),
            fixed: Vec::new(),
            t_rig_cam: None,
            extrinsic_fixed: false,
        });
        g.lidars.push(GraphLidar {
            name: "lid".into(),
            t_rig_lidar: Some(SE3::from_xyz_rpy_deg([-0.1, 0.0, 0.0], [0.0; 3])),
            extrinsic_fixed: false,
        });
        g.target_poses
            .insert(0, SE3::from_xyz_rpy_deg([0.0, 0.0, 2.0], [0.0; 3]));
        let line = |y: f64| LineObs {
            camera: 0,
            view: 0,
            model: [Vector3::new(-0.3, y, 0.0), Vector3::new(0.3, y, 0.0)],
            points: (0..5)
                .map(|k| Vector2::new(64.5 + 7.5 * k as f64, 59.5 + 50.0 * y))
                .collect(),
            sigma_px: None,
        };
        g.lines = vec![line(0.0), line(0.3)];
        g.planes = (0..3)
            .map(|k| PlaneObs {
                lidar: 0,
                view: 0,
                point: Vector3::new(0.1 * k as f64, 0.0, 2.0),
                normal: Vector3::z(),
                d: 0.0,
            })
            .collect();
        g
    }

    fn residuals() -> GraphResiduals<'static> {
        GraphResiduals {
            line_rms_px: &[0.25, 9.0],
            rejected_lines: &[1],
            plane_abs_m: &[0.001, f64::NAN, 0.003],
            rejected_planes: &[],
        }
    }

    #[test]
    fn residual_evidence_keeps_only_kept_finite_residuals_and_the_segments_extent() {
        let e = residual_evidence(&graph(), residuals(), &|_| [160, 120]);
        assert_eq!(e.cameras.len(), 1);
        let c = &e.cameras[0];
        assert_eq!((c.name.as_str(), c.resolution), ("cam", [160, 120]));
        assert_eq!(
            c.line_residuals_px,
            vec![0.25],
            "the rejected line is not plotted"
        );
        assert_eq!(c.observed_segments, vec![[[64.5, 59.5], [94.5, 59.5]]]);
        assert_eq!(
            e.lidar_residuals_m,
            vec![("lid".to_string(), vec![0.001, 0.003])]
        );
    }

    #[test]
    fn the_overlay_projects_the_observed_model_lines_and_the_lidar_points() {
        let g = graph();
        let mut events = EventChunk::default();
        events.push(3, 4, 0, true);
        events.push(3, 4, 1, false);
        events.push(500, 4, 2, true); // outside the sensor: dropped, no panic
        let points = [Vector3::new(0.1, 0.0, 2.0), Vector3::new(0.0, 0.0, -1.0)];
        let o = overlay_for_view(&g, 0, 0, [160, 120], &events, Some((0, &points)))
            .expect("an overlay");
        assert_eq!((o.width, o.height, o.event_counts.len()), (160, 120, 19200));
        assert_eq!(o.event_counts[4 * 160 + 3], 2);
        assert_eq!(o.event_counts.iter().sum::<u32>(), 2);
        // Both observed lines of view 0 (the overlay shows the model, rejected or not), each
        // in LINE_PIECES pieces; the first runs from u = 79.5 − 15 to 79.5 + 15 at v = 59.5.
        assert_eq!(o.projected_lines.len(), 2 * LINE_PIECES);
        let first = o.projected_lines[0][0];
        let last = o.projected_lines[LINE_PIECES - 1][1];
        assert!((first[0] - 64.5).abs() < 1e-9 && (first[1] - 59.5).abs() < 1e-9);
        assert!((last[0] - 94.5).abs() < 1e-9);
        // A lidar point at x = 0.1 in the lidar frame is at x = 0 in the camera: the centre.
        // The point behind the lidar does not project.
        assert_eq!(o.lidar_points_px.len(), 1);
        assert!((o.lidar_points_px[0][0] - 79.5).abs() < 1e-9);
        assert!(
            overlay_for_view(&g, 0, 7, [160, 120], &events, None).is_none(),
            "no pose"
        );
        assert!(overlay_for_view(&g, 0, 0, [0, 120], &events, None).is_none());
    }

    #[test]
    fn a_synthetic_calibration_renders_a_well_formed_report_with_its_plots() {
        let g = graph();
        let mut evidence = residual_evidence(&g, residuals(), &|_| [160, 120]);
        let events = EventChunk::default();
        evidence.cameras[0].overlay = overlay_for_view(&g, 0, 0, [160, 120], &events, None);
        evidence.cameras[0].name = "evk4_left".into();
        evidence.lidar_residuals_m[0].0 = "os1".into();
        let cal = Calibration {
            calib: crate::testing::sample_calib::sample(),
            incomplete: Vec::new(),
            warnings: Vec::new(),
            report: String::new(),
            truth: None,
            evidence,
        };
        let data = cal.report_data();
        assert_eq!(data.cameras, cal.evidence.cameras);
        let html = crate::report::html::render_html(&data);
        check_well_formed(&html).expect("well-formed HTML");
        assert!(html.contains("id=\"camera-evk4_left\""));
        assert!(
            html.contains("data:image/png;base64,"),
            "the overlay is embedded"
        );
        assert!(
            html.matches("<svg").count() >= 3,
            "histograms, coverage, overlay"
        );
        // The right camera has no evidence: said so, not left blank.
        assert!(html.contains("render the report with <code>rigcal solve --report</code>"));
    }
}
