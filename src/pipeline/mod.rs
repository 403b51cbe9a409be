//! `rigcal solve` as a library call: the data path of DESIGN.md executed for one rig file —
//! plan → sources → extract → init → graph → solve → report — as plain function calls.
//!
//! [`calibrate`] runs, in order:
//! 1. **inputs**: every sensor's files (simulating `simulate` sources into the cache first);
//! 2. **lidar**: the target's faces in every scan of a `planes` capture, each giving a view
//!    instant (`lidar_views`);
//! 3. **views**: the instants at which all sensors observe one target pose (`views`);
//! 4. **cameras**: per camera, event windows at the instants → lines → matched to the
//!    target model → a bundle adjustment of that camera alone (`camera_views`, `rig_graph`);
//! 5. **rig**: camera-to-camera poses from the views seen together (consensus over the
//!    target's symmetries), lidar-to-camera by the certified SDP (`rig_init`);
//!
//!    then, when `[solve] mutual_information = true`, each camera × lidar's `T_cam_lidar`
//!    refined by maximising MI of lidar intensity and the event-count map (`mi_views`);
//! 6. **joint**: one robust Levenberg–Marquardt over every intrinsic, extrinsic and target
//!    pose (and the MI terms, `mi_cost`), outlier rejection, covariance and observability;
//! 7. **output**: the calibrated rig file with σ, residual statistics and provenance.
//!
//! What cannot be estimated is collected in [`Calibration::incomplete`] with the reason; the
//! rest is still solved. Progress goes through [`Progress`] so the CLI can draw bars and a
//! library user can ignore it.

pub mod camera_views;
pub mod cluster_covariance;
pub mod frame_views;
pub mod inputs;
pub mod lidar_views;
pub mod line_bias;
pub mod mi_cost;
pub mod mi_views;
pub mod output;
pub mod report_data;
pub mod rig_graph;
pub mod rig_init;
pub mod sequential;
pub mod symmetry;
pub mod truth_check;
pub mod view_track;
pub mod views;

use std::collections::BTreeMap;

use nalgebra::DVector;

use crate::config::{CaptureUse, LoadedRig, TargetShape as ConfigShape};
use crate::geometry::SE3;
use crate::geometry::camera::CameraModelKind;
use crate::init::target_model::TargetModel;
use crate::lidar::target_faces::TargetShape as LidarShape;
use crate::plan::Plan;
use crate::report::calib_file::CalibFile;
use crate::solve::SolverOptions;
use crate::sources::EventChunk;

use camera_views::CameraView;
use lidar_views::{LidarTargetView, LidarViewOptions, ViewCone};
use rig_graph::{GraphCamera, GraphLidar, LineObs, RigGraph};
use views::{ViewInstant, pick_instants};

pub use report_data::SolveEvidence;

/// Why a calibration could not run at all (partial failures go to
/// [`Calibration::incomplete`] instead).
#[derive(Debug, thiserror::Error)]
pub enum PipelineError {
    /// A recording could not be read.
    #[error(transparent)]
    Source(#[from] crate::sources::SourceError),
    /// A source is missing or of a kind `solve` cannot use.
    #[error("{0}")]
    Input(String),
    /// The simulator could not produce a simulated source.
    #[error("simulating the rig's recording: {0}")]
    Simulation(String),
    /// A solve failed.
    #[error("solve: {0}")]
    Solve(String),
    /// Nothing at all could be estimated.
    #[error("nothing could be calibrated:\n  - {}", .0.join("\n  - "))]
    NothingEstimated(Vec<String>),
    /// The result could not be written as a calib file.
    #[error(transparent)]
    Output(#[from] crate::report::calib_file::CalibError),
    /// The rig's `guess_from` calib file could not be used.
    #[error(transparent)]
    GuessFrom(#[from] crate::plan::GuessFromError),
}

/// Receives progress. Every method has a no-op default.
pub trait Progress: Sync {
    /// A stage starts; `total` work units when known.
    fn stage(&self, _name: &str, _total: Option<u64>) {}
    /// `n` units of the current stage are done.
    fn advance(&self, _n: u64) {}
    /// The current stage ended, with a one-line summary.
    fn finish(&self, _summary: &str) {}
    /// A message (a warning, a detail in verbose mode).
    fn message(&self, _text: &str) {}
}

/// Progress that goes nowhere.
pub struct NoProgress;
impl Progress for NoProgress {}

/// Options of [`calibrate`].
#[derive(Clone, Debug)]
pub struct PipelineOptions {
    /// Views per `lines` capture at most (half of them at most at the lidar's target sweeps,
    /// the rest spread evenly). Default `None`: the rig's `[solve] max_views` (60 unless set).
    pub max_views: Option<usize>,
    /// Line point noise, pixels (σ of the line-reprojection residual). Default 0.5.
    pub sigma_px: f64,
    /// Lidar range noise, metres (σ of the point-to-plane residual). Default 0.01.
    pub sigma_m: f64,
    /// Lidar points per target face and view used in the joint solve. Default 60.
    pub points_per_face: usize,
    /// Use the `mutual_information` captures (refinement after the SDP, terms in the joint
    /// solve) even when the rig's `[solve] mutual_information` is not set. Default `false`.
    pub mutual_information: bool,
    /// Options of the mutual-information stage.
    pub mi: mi_views::MiOptions,
    /// Also run the pairwise sequence for comparison ([`StageOutputs::sequential`]).
    /// Default [`SolveMode::Joint`].
    pub mode: SolveMode,
}

/// What [`calibrate_stages`] solves.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum SolveMode {
    /// The joint solve only.
    #[default]
    Joint,
    /// The joint solve, and the pairwise sequence ([`sequential`]) from the same
    /// initialisation, for comparison.
    JointAndSequential,
}

/// The outputs of the stages, for comparisons (`examples/joint_vs_sequential.rs`).
#[derive(Clone, Debug)]
pub struct StageOutputs {
    /// Every camera's own bundle adjustment.
    pub cameras: Vec<CameraStage>,
    /// `T_ref_sensor` after the camera consensus and the lidar SDP (before MI).
    pub t_ref_init: BTreeMap<String, SE3>,
    /// What the MI refinement did.
    pub mi_steps: Vec<mi_views::MiStep>,
    /// The joint graph at its solution.
    pub joint: RigGraph,
    /// The pairwise sequence, with [`SolveMode::JointAndSequential`].
    pub sequential: Option<sequential::Sequential>,
}

impl Default for PipelineOptions {
    fn default() -> Self {
        PipelineOptions {
            max_views: None,
            sigma_px: 0.5,
            sigma_m: 0.01,
            points_per_face: 60,
            mutual_information: false,
            mi: mi_views::MiOptions::default(),
            mode: SolveMode::Joint,
        }
    }
}

/// A camera whose own bundle adjustment leaves more than this line RMS (px) is not calibrated.
pub const MAX_CAMERA_RMS_PX: f64 = 1.0;

/// One camera's result of the per-camera stage.
#[derive(Clone, Debug)]
pub struct CameraStage {
    /// Sensor name.
    pub name: String,
    /// Model.
    pub kind: CameraModelKind,
    /// Intrinsics after the camera's own bundle adjustment.
    pub params: DVector<f64>,
    /// Fixed parameter indices.
    pub fixed: Vec<usize>,
    /// `T_cam_target` per view.
    pub poses: BTreeMap<u32, SE3>,
    /// Matched lines: `(view, model line, pixels)`.
    pub lines: Vec<(u32, usize, Vec<nalgebra::Vector2<f64>>)>,
    /// Views tried, views matched.
    pub views_tried: usize,
    /// RMS of its line residuals after its own adjustment, px.
    pub rms_px: f64,
}

/// A camera whose detections all run within this angle of one direction is told that lines
/// of one direction cannot calibrate it (the same angle rig validation uses for targets).
use crate::config::ONE_DIRECTION_DEG;

/// A camera's detections count as of one direction when at least this share of their length
/// runs within ±[`ONE_DIRECTION_DEG`] of one image direction.
const ONE_DIRECTION_SHARE: f64 = 0.9;

/// A finished calibration.
#[derive(Debug)]
pub struct Calibration {
    /// The calibrated rig file.
    pub calib: CalibFile,
    /// What could not be estimated, and why.
    pub incomplete: Vec<String>,
    /// Warnings (observability, certificates, rejected data).
    pub warnings: Vec<String>,
    /// The full text summary (what `rigcal solve` prints).
    pub report: String,
    /// The simulator's truth, when the rig is simulated.
    pub truth: Option<CalibFile>,
    /// Residuals, coverage and overlays for the HTML report
    /// ([`Calibration::report_data`]).
    pub evidence: SolveEvidence,
}

/// The lidar-side target shape of a config target.
fn lidar_shape(shape: &ConfigShape) -> Option<LidarShape> {
    match *shape {
        ConfigShape::Box { size_m } => Some(LidarShape::Box { size_m }),
        ConfigShape::Checkerboard {
            inner_corners,
            square_m,
        } => Some(LidarShape::Board {
            width_m: (inner_corners[0] + 1) as f64 * square_m,
            height_m: (inner_corners[1] + 1) as f64 * square_m,
        }),
        ConfigShape::Lines { .. } => None,
    }
}

/// Runs the whole calibration of a validated rig file (see the module documentation).
pub fn calibrate(
    loaded: &LoadedRig,
    options: &PipelineOptions,
    progress: &dyn Progress,
) -> Result<Calibration, PipelineError> {
    calibrate_stages(loaded, options, progress).map(|(c, _)| c)
}

/// [`calibrate`], also returning the outputs of its stages.
pub fn calibrate_stages(
    loaded: &LoadedRig,
    options: &PipelineOptions,
    progress: &dyn Progress,
) -> Result<(Calibration, StageOutputs), PipelineError> {
    let plan = Plan::load(loaded)?;
    let rig = &loaded.rig;
    let mut incomplete = plan.problems.clone();
    let mut warnings = Vec::new();

    // 1. inputs
    progress.stage("inputs", None);
    let inputs = inputs::resolve_inputs(loaded, &|m| progress.message(m))?;
    progress.finish(&format!("inputs: {} sensors", inputs.sensors.len()));

    let Some(shape) = rig.target.as_ref().and_then(|t| t.shape()) else {
        return Err(PipelineError::NothingEstimated(incomplete));
    };
    let model = TargetModel::from_shape(&shape);
    let symmetries = symmetry::model_symmetries(&model);

    // 2. lidar target views per capture
    let mut lidar_views: BTreeMap<(usize, usize), Vec<LidarTargetView>> = BTreeMap::new();
    if let Some(lshape) = lidar_shape(&shape) {
        for (li, l) in rig.lidar.iter().enumerate() {
            let lp = &plan.lidars[li];
            let Some(input) = inputs.get(&lp.name) else {
                continue;
            };
            for (ci, c) in plan.captures.iter().enumerate() {
                if !(c.uses.contains(&CaptureUse::Planes) && c.sensors.contains(&lp.name)) {
                    continue;
                }
                let files = inputs::lidar_scans(input)?;
                progress.stage(&format!("lidar {} ({})", lp.name, c.name), None);
                let opts = LidarViewOptions {
                    min_range_m: l.min_range_m(),
                    max_range_m: l.max_range_m(),
                    cones: view_cones(&plan, lp),
                    max_duration_ns: 20_000_000,
                };
                let span = span_ns(c.span_s);
                let found = lidar_views::lidar_target_views(&files, span, &lshape, &opts)?;
                progress.finish(&format!(
                    "lidar {}: target in {} of {} scans of `{}`",
                    lp.name,
                    found.len(),
                    files.len(),
                    c.name
                ));
                if found.is_empty() {
                    incomplete.push(format!(
                        "lidar `{}`: the target was not found in any scan of capture `{}`",
                        lp.name, c.name
                    ));
                }
                lidar_views.insert((li, ci), found);
            }
        }
    }

    // 3. view instants
    let max_views = options
        .max_views
        .unwrap_or(rig.solve.max_views() as usize)
        .max(1);
    let window_ns = rig
        .event_camera
        .iter()
        .map(|c| (c.line_detection.window_ms() * 1e6) as i64)
        .max()
        .unwrap_or(50_000_000);
    let mut instants: Vec<ViewInstant> = Vec::new();
    let mut view_lidar: BTreeMap<u32, (usize, usize, usize)> = BTreeMap::new();
    let frame_stamps = frame_views::instant_candidates(loaded, &plan, &inputs)?;
    for (ci, c) in plan.captures.iter().enumerate() {
        if !c.uses.contains(&CaptureUse::Lines) {
            continue;
        }
        // a frame camera observes only at its image stamps: every view is taken at one
        if let Some(stamps) = &frame_stamps {
            let span = span_ns(c.span_s);
            for (t, _) in pick_instants(span, Some(stamps), max_views, window_ns, 0) {
                let view = instants.len() as u32;
                let (capture, lidar_view) = (ci, None);
                instants.push(ViewInstant {
                    view,
                    t_ns: t,
                    capture,
                    lidar_view,
                });
            }
            continue;
        }
        let lidar_key = lidar_views
            .iter()
            .find(|((_, cc), v)| *cc == ci && !v.is_empty())
            .map(|(k, _)| *k);
        let cand: Option<Vec<i64>> =
            lidar_key.map(|k| lidar_views[&k].iter().map(|v| v.t_ns).collect());
        // at most half the views at the lidar's target sweeps (which come in bursts, when the
        // lidar happens to see the target), the rest evenly over the capture (those too close
        // to a lidar view dropped): the cameras need views of the whole sweep, both for
        // the excitation of their intrinsics and to follow the target from view to view
        let lidar_share = if cand.is_some() {
            max_views.div_ceil(2)
        } else {
            0
        };
        let mut picks = pick_instants(
            span_ns(c.span_s),
            cand.as_deref(),
            lidar_share,
            window_ns,
            window_ns / 2,
        );
        let n_even = max_views.saturating_sub(picks.len());
        let (t0, t1) = span_ns(c.span_s);
        let spacing = (t1 - t0) / n_even.max(1) as i64;
        let even = pick_instants(span_ns(c.span_s), None, n_even, window_ns, window_ns / 2);
        let apart = (spacing / 4).max(window_ns);
        let even: Vec<_> = even
            .into_iter()
            .filter(|e| picks.iter().all(|p| (p.0 - e.0).abs() >= apart))
            .collect();
        picks.extend(even);
        picks.sort_by_key(|p| p.0);
        for (t, lv) in picks {
            let view = instants.len() as u32;
            if let (Some((li, cc)), Some(i)) = (lidar_key, lv) {
                view_lidar.insert(view, (li, cc, i));
            }
            instants.push(ViewInstant {
                view,
                t_ns: t,
                capture: ci,
                lidar_view: lv,
            });
        }
    }

    // 4. cameras
    let mut stages: Vec<CameraStage> = Vec::new();
    // an event camera's windows take one sequential pass over its recording: the next
    // camera's are read while this one's lines are detected and matched
    let read =
        |cam: &crate::plan::CameraPlan| event_windows(loaded, &plan, cam, &inputs, &instants);
    let mut next_windows = plan.cameras.first().and_then(read);
    for (ci, cam) in plan.cameras.iter().enumerate() {
        // a camera after the first is matched from the first's poses moved by the rig
        // file's extrinsic guesses, when both have one: local matching is far more reliable
        // than a search from scratch when the target is half out of view
        let priors = stages
            .first()
            .and_then(|first| prior_poses(&plan, first, &cam.name))
            .unwrap_or_default();
        let windows = next_windows.take();
        let (stage, following) = rayon::join(
            || {
                camera_stage(
                    loaded, &plan, cam, &inputs, &instants, &model, &priors, windows, options,
                    progress,
                )
            },
            || plan.cameras.get(ci + 1).and_then(read),
        );
        next_windows = following;
        match stage {
            Ok(s) => stages.push(s),
            Err(why) => incomplete.push(format!("camera `{}`: {why}", cam.name)),
        }
    }
    if stages.is_empty() {
        return Err(PipelineError::NothingEstimated(incomplete));
    }
    // simulated rigs: how many of each camera's view poses are right (up to symmetry)
    let sim_truth = match &inputs.truth {
        Some(p) => Some(
            crate::sim::truth::Truth::read(p)
                .map_err(|e| PipelineError::Solve(format!("reading the simulator's truth: {e}")))?,
        ),
        None => None,
    };
    if let Some(truth) = &sim_truth {
        let at: BTreeMap<u32, i64> = instants.iter().map(|v| (v.view, v.t_ns)).collect();
        for s in &stages {
            let errs = truth_check::view_pose_errors(truth, &s.name, &s.poses, &at, &symmetries);
            for (v, r, m) in &errs {
                progress.message(&format!(
                    "{} view {v}: pose vs truth {r:.2}°, {:.1} mm",
                    s.name,
                    m * 1e3
                ));
            }
            let good = errs.iter().filter(|e| e.1 < 2.0 && e.2 < 0.05).count();
            warnings.push(format!(
                "truth check: camera `{}` has {good} of {} view poses within 2° and 5 cm of \
                 the truth after its own adjustment",
                s.name,
                errs.len()
            ));
        }
    }

    // 5. rig: cameras relative to one anchor camera, lidars by the SDP
    progress.stage("rig", None);
    let mut rig_init = rig_init::initialise_rig(
        &plan,
        &stages,
        &symmetries,
        &lidar_views,
        &view_lidar,
        lidar_shape(&shape).as_ref(),
        &mut incomplete,
        &mut warnings,
    );
    for d in &rig_init.details {
        progress.message(d);
    }
    progress.finish(&rig_init.summary);
    let t_ref_init = rig_init.t_ref_sensor.clone();

    // the rig frame: the reference's, or the anchor camera's when the reference could not be
    // placed (the calib file then names that camera as its reference)
    let frame = rig_init.frame_or(&plan.reference).to_string();

    // 5b. mutual information
    let mut mi_data = Vec::new();
    let mut mi_steps = Vec::new();
    if options.mutual_information || rig.solve.mutual_information() {
        let cams: BTreeMap<String, crate::geometry::camera::Camera> = stages
            .iter()
            .filter_map(|s| Some((s.name.clone(), s.kind.build(s.params.as_slice()).ok()?)))
            .collect();
        match mi_views::mi_views(
            &plan,
            rig,
            &inputs,
            &cams,
            &rig_init.t_ref_sensor,
            &options.mi,
            &mut incomplete,
        ) {
            Ok(v) => mi_data = v,
            Err(e) => incomplete.push(format!("mutual information: {e}")),
        }
        if !mi_data.is_empty() {
            progress.stage("mutual information", Some(mi_data.len() as u64));
            for v in &mi_data {
                progress.message(&format!(
                    "mutual information {}–{} (`{}`): {} events, {} scans, {} points ({} per \
                     sweep in view, the term's weight)",
                    v.camera,
                    v.lidar,
                    v.capture,
                    v.events,
                    v.scans,
                    v.objective
                        .scenes
                        .iter()
                        .map(|s| s.points.len())
                        .sum::<usize>(),
                    v.points_per_sweep
                ));
            }
            mi_steps =
                mi_views::refine_views(&mi_data, &mut rig_init.t_ref_sensor, &frame, &options.mi);
            for s in &mi_steps {
                progress.message(&s.describe());
            }
            progress.finish(&format!(
                "mutual information: {} of {} camera–lidar pairs refined",
                mi_steps.iter().filter(|s| s.kept.is_ok()).count(),
                mi_steps.len()
            ));
        }
    }

    // 6. joint, in the rig frame
    let frame = frame.as_str();
    progress.stage("joint solve", None);
    let mut graph = RigGraph {
        sigma_px: options.sigma_px,
        sigma_m: options.sigma_m,
        loss: (rig.solve.loss_kind(), rig.solve.loss_scale()),
        model_lines: model.lines.clone(),
        ..RigGraph::default()
    };
    let mut camera_index = BTreeMap::new();
    for s in &stages {
        let Some(t_ref_cam) = rig_init.t_ref_sensor.get(&s.name) else {
            continue;
        };
        camera_index.insert(s.name.clone(), graph.cameras.len());
        graph.cameras.push(GraphCamera {
            name: s.name.clone(),
            kind: s.kind,
            params: s.params.clone(),
            fixed: s.fixed.clone(),
            t_rig_cam: (s.name != frame).then_some(*t_ref_cam),
            extrinsic_fixed: false,
        });
    }
    for l in &plan.lidars {
        if let Some(t) = rig_init.t_ref_sensor.get(&l.name) {
            graph.lidars.push(GraphLidar {
                name: l.name.clone(),
                t_rig_lidar: (l.name != frame).then_some(*t),
                extrinsic_fixed: false,
            });
        }
    }
    // gauge: when no sensor in the graph is the reference, hold the anchor camera
    let reference_in_graph = graph.cameras.iter().any(|c| c.t_rig_cam.is_none())
        || graph.lidars.iter().any(|l| l.t_rig_lidar.is_none());
    if !reference_in_graph && let Some(c) = graph.cameras.first_mut() {
        c.extrinsic_fixed = true;
        warnings.push(format!(
            "the reference `{}` is not in the solve; `{}` is held at its initial pose",
            plan.reference, c.name
        ));
    }
    graph.target_poses = rig_init.t_ref_target.clone();
    for s in &stages {
        let Some(&ci) = camera_index.get(&s.name) else {
            continue;
        };
        for (view, j, pts) in &s.lines {
            if rig_init.excluded.contains(&(s.name.clone(), *view)) {
                continue;
            }
            let sym = rig_init
                .symmetry
                .get(&(s.name.clone(), *view))
                .copied()
                .unwrap_or(0);
            let Some(jj) = symmetry::map_line(&model.lines, &symmetries[sym], *j, 1e-6) else {
                continue;
            };
            graph.lines.push(LineObs {
                camera: ci,
                view: *view,
                model: model.lines[jj],
                points: pts.clone(),
                sigma_px: None,
            });
        }
    }
    rig_init::add_plane_observations(
        &mut graph,
        &plan,
        &lidar_views,
        &view_lidar,
        lidar_shape(&shape).as_ref(),
        options.points_per_face,
    );
    graph.mi = mi_data
        .iter()
        .map(|v| rig_graph::MiTerm {
            camera: v.camera.clone(),
            lidar: v.lidar.clone(),
            objective: v.blurred(options.mi.blur_px),
            weight: v.weight(),
        })
        .collect();
    let solver = solver_options(rig);
    let solution = graph.solve(&solver)?;
    graph.adopt(&solution);
    progress.finish(&format!(
        "joint solve: {} line and {} plane residual blocks, {} MI terms, {} → {} cost, {}",
        graph.lines.len(),
        graph.planes.len(),
        graph.mi.len(),
        output::fmt_sig(solution.summary.initial_cost),
        output::fmt_sig(solution.summary.final_cost),
        solution.summary.termination
    ));

    // simulated rigs: do the detected lines sit off the true edges (a scale bias)?
    if let Some(truth) = &sim_truth {
        let at: BTreeMap<u32, i64> = instants.iter().map(|v| (v.view, v.t_ns)).collect();
        let (skip, _) = graph.rejected_masks(&solution);
        for b in line_bias::line_bias(truth, &graph, &skip, &at, &symmetries) {
            progress.message(&b.describe());
        }
    }

    // 7. output
    let truth = match &inputs.truth_calib {
        // relative to the frame the estimates are in
        Some(p) => Some(CalibFile::read(p)?.rerooted(frame).ok_or_else(|| {
            PipelineError::Solve(format!(
                "the simulator's truth {} has no pose for `{frame}`",
                p.display()
            ))
        })?),
        None => None,
    };
    let check = match &truth {
        Some(t) => truth_check::truth_check(&graph, &solution, t, &solver)?,
        None => None,
    };
    let mut out = output::build_calibration(
        loaded,
        &plan,
        &graph,
        &solution,
        &stages,
        &rig_init,
        incomplete,
        warnings,
        truth,
        &inputs.provenance_paths(),
    )?;
    out.evidence = report_data::solve_evidence(
        &plan,
        &graph,
        &solution,
        &inputs,
        &instants,
        &view_lidar,
        &lidar_views,
        window_ns,
    );
    if let Some(c) = check {
        out.report.push_str(&format!("\n{}\n", c.describe()));
    }
    let mi_lines = mi_views::joint_summary(&graph, &mi_steps, &t_ref_init);
    if !mi_lines.is_empty() {
        for l in &mi_lines {
            progress.message(l);
        }
        out.report.push_str(&format!(
            "\nmutual information:\n  {}\n",
            mi_lines.join("\n  ")
        ));
    }
    let sequential = match options.mode {
        SolveMode::Joint => None,
        SolveMode::JointAndSequential => Some(sequential::pairwise(
            &sequential::SequentialInputs {
                plan: &plan,
                stages: &stages,
                t_ref_init: &t_ref_init,
                model: &model,
                lidar_views: &lidar_views,
                view_lidar: &view_lidar,
                shape: lidar_shape(&shape).as_ref(),
                options,
                rig,
            },
            progress,
        )?),
    };
    let outputs = StageOutputs {
        cameras: stages,
        t_ref_init,
        mi_steps,
        joint: graph,
        sequential,
    };
    Ok((out, outputs))
}

/// `T_cam_target` per view of `first`'s views moved into camera `cam` by the extrinsic
/// guesses (`None` when either guess is missing).
fn prior_poses(plan: &Plan, first: &CameraStage, cam: &str) -> Option<BTreeMap<u32, SE3>> {
    let t_cam_first = plan
        .guessed_pose(cam)?
        .inverse()
        .compose(&plan.guessed_pose(&first.name)?);
    Some(
        first
            .poses
            .iter()
            .map(|(v, t)| (*v, t_cam_first.compose(t)))
            .collect(),
    )
}

/// Views whose pose is off the camera's track in time (`view_track`) are matched again near
/// the track's pose predicted at their instant, and so are views not matched at all; the
/// track grows outwards from the largest consistent set, nearest views first, so each new
/// view is predicted from close neighbours. A view whose new match is still off the track is
/// left unmatched. Returns how many views were matched again.
fn keep_views_on_track(
    views: &mut [CameraView],
    guess: &crate::geometry::camera::Camera,
    model: &TargetModel,
    progress: &dyn Progress,
) -> usize {
    let symmetries = symmetry::model_symmetries(model);
    let poses: BTreeMap<u32, (i64, SE3)> = views
        .iter()
        .filter_map(|v| Some((v.view, (v.t_ns, camera_views::view_pose(v)?))))
        .collect();
    let on_track = view_track::consistent_views(&poses, &symmetries, 3);
    if on_track.len() < 2 {
        return 0;
    }
    let mut track: Vec<(i64, SE3)> = on_track.iter().map(|v| poses[v]).collect();
    let mut pending: Vec<usize> = (0..views.len())
        .filter(|&i| !on_track.contains(&views[i].view))
        .collect();
    let mut rematched = 0;
    while !pending.is_empty() {
        // the pending view nearest in time to the track
        let gap = |i: usize| {
            track
                .iter()
                .map(|(t, _)| (t - views[i].t_ns).abs())
                .min()
                .unwrap_or(i64::MAX)
        };
        let (at, &i) = pending
            .iter()
            .enumerate()
            .min_by_key(|(_, i)| (gap(**i), **i))
            .expect("pending is not empty");
        pending.remove(at);
        let dt_s = gap(i) as f64 * 1e-9;
        let v = &mut views[i];
        let Some(prior) = view_track::predict(&track, v.t_ns, &symmetries) else {
            continue;
        };
        let near_track = |p: &SE3| {
            view_track::distance_up_to_symmetry(&prior, p, &symmetries) < view_track::max_step(dt_s)
        };
        // its own match may be right and only its component small
        if let Some(own) = camera_views::view_pose(v).filter(|p| near_track(p)) {
            track.push((v.t_ns, own));
            continue;
        }
        let was = v.matched.is_some();
        let fits = v.rematch_near(&prior, guess, model);
        let pose = camera_views::view_pose(v).filter(|p| fits && near_track(p));
        if pose.is_none() {
            progress.message(&format!(
                "view {}: {} (track gap {dt_s:.2} s, step limit {:.2})",
                v.view,
                match camera_views::view_pose(v).filter(|_| fits) {
                    Some(p) => format!(
                        "the match near the track is {:.2} away",
                        view_track::distance_up_to_symmetry(&prior, &p, &symmetries)
                    ),
                    None => "no match near the track".to_string(),
                },
                view_track::max_step(dt_s)
            ));
        }
        if let Some(p) = pose {
            rematched += 1;
            track.push((v.t_ns, p));
            progress.message(&format!("view {}: matched again near the track", v.view));
        } else {
            v.matched = None;
            v.lines.clear();
            if was {
                v.failure = Some(
                    "its pose jumps away from the neighbouring views' and no match near \
                     the track fits"
                        .into(),
                );
                progress.message(&format!("view {}: off the track, left out", v.view));
            }
        }
    }
    rematched
}

/// Views whose line RMS (over their kept lines) exceeds `max(3 × median, 1 px)`.
fn bad_views(graph: &RigGraph, sol: &rig_graph::GraphSolution) -> Vec<u32> {
    let mut per_view: BTreeMap<u32, (f64, usize)> = BTreeMap::new();
    for (i, o) in graph.lines.iter().enumerate() {
        let r = sol.line_rms_px[i];
        if r.is_finite() && !sol.rejected_lines.contains(&i) {
            let e = per_view.entry(o.view).or_default();
            e.0 += r * r;
            e.1 += 1;
        }
    }
    let rms: Vec<(u32, f64)> = per_view
        .iter()
        .map(|(v, (s, n))| (*v, (s / *n as f64).sqrt()))
        .collect();
    if rms.len() < 4 {
        return Vec::new();
    }
    let mut sorted: Vec<f64> = rms.iter().map(|r| r.1).collect();
    sorted.sort_by(f64::total_cmp);
    let limit = (3.0 * sorted[sorted.len() / 2]).max(1.0);
    rms.into_iter()
        .filter(|(_, r)| *r > limit)
        .map(|(v, _)| v)
        .collect()
}

fn span_ns(span_s: [f64; 2]) -> (i64, i64) {
    (
        (span_s[0] * 1e9).round() as i64,
        (span_s[1] * 1e9).round() as i64,
    )
}

/// The rig's `[solve]` options as solver options.
pub fn solver_options(rig: &crate::config::RigFile) -> SolverOptions {
    SolverOptions {
        max_iterations: rig.solve.max_iterations() as usize,
        function_tolerance: rig.solve.function_tolerance(),
        gradient_tolerance: rig.solve.gradient_tolerance(),
        parameter_tolerance: rig.solve.parameter_tolerance(),
        ..SolverOptions::default()
    }
}

/// Crop cones for a lidar's scans: one per paired camera with an extrinsic guess, the
/// camera's field of view plus 10°, in the lidar frame.
fn view_cones(plan: &Plan, lidar: &crate::plan::LidarPlan) -> Vec<ViewCone> {
    let Some(t_ref_lidar) = plan.guessed_pose(&lidar.name) else {
        return Vec::new();
    };
    let mut cones = Vec::new();
    for c in plan
        .cameras
        .iter()
        .filter(|c| lidar.cameras.contains(&c.name))
    {
        let t_ref_cam = plan.guessed_pose(&c.name);
        let (Some(t_ref_cam), Some(f)) = (t_ref_cam, c.guess[0].or(c.guess[1])) else {
            return Vec::new(); // one camera without a guess: no crop at all
        };
        let t_lidar_cam = t_ref_lidar.inverse().compose(&t_ref_cam);
        let [w, h] = c.resolution.map(|v| v as f64);
        let half = (0.5 * w.hypot(h) / f).atan() + 10f64.to_radians();
        cones.push(ViewCone {
            origin: *t_lidar_cam.translation(),
            axis: t_lidar_cam.rotation().act(&nalgebra::Vector3::z()),
            cos_half_angle: half.min(std::f64::consts::FRAC_PI_2).cos(),
        });
    }
    cones
}

/// The `(view, t_ns)` of the instants of the captures `cam` takes part in, in time order.
fn camera_instants(
    plan: &Plan,
    cam: &crate::plan::CameraPlan,
    instants: &[ViewInstant],
) -> Vec<(u32, i64)> {
    instants
        .iter()
        .filter(|v| plan.captures[v.capture].sensors.contains(&cam.name))
        .map(|v| (v.view, v.t_ns))
        .collect()
}

/// An event camera's view windows ([`camera_views::read_view_windows`]); `None` for a frame
/// camera (or a camera the rig file does not list as an event camera).
fn event_windows(
    loaded: &LoadedRig,
    plan: &Plan,
    cam: &crate::plan::CameraPlan,
    inputs: &inputs::Inputs,
    instants: &[ViewInstant],
) -> Option<Result<Vec<EventChunk>, PipelineError>> {
    if frame_views::frame_config(loaded, &cam.name).is_some() {
        return None;
    }
    let ev = loaded
        .rig
        .event_camera
        .iter()
        .find(|c| c.name.as_str() == cam.name)?;
    let input = inputs.get(&cam.name)?;
    let [w, h] = cam.resolution;
    let window_ns = (ev.line_detection.window_ms() * 1e6) as i64;
    Some(camera_views::read_view_windows(
        input,
        &camera_instants(plan, cam, instants),
        window_ns,
        ev.line_detection.run_selection().map(|s| ([w, h], s)),
    ))
}

/// The camera stage of one camera (see the module documentation); `windows` its event windows
/// when it is an event camera (read ahead, [`event_windows`]); `Err` says why the camera could
/// not be calibrated.
#[allow(clippy::too_many_arguments)]
fn camera_stage(
    loaded: &LoadedRig,
    plan: &Plan,
    cam: &crate::plan::CameraPlan,
    inputs: &inputs::Inputs,
    instants: &[ViewInstant],
    model: &TargetModel,
    priors: &BTreeMap<u32, SE3>,
    windows: Option<Result<Vec<EventChunk>, PipelineError>>,
    options: &PipelineOptions,
    progress: &dyn Progress,
) -> Result<CameraStage, String> {
    let input = inputs.get(&cam.name).ok_or("no input")?;
    let [w, h] = cam.resolution;
    let mut params = DVector::zeros(cam.parameters.len());
    for (i, name) in cam.parameters.iter().enumerate() {
        params[i] = match (*name, cam.guess[i]) {
            (_, Some(v)) => v,
            ("cx", None) => (w as f64 - 1.0) / 2.0,
            ("cy", None) => (h as f64 - 1.0) / 2.0,
            _ => 0.0,
        };
    }
    match (cam.guess[0], cam.guess[1]) {
        (Some(_), Some(_)) => {}
        (Some(f), None) => params[1] = f,
        (None, Some(f)) => params[0] = f,
        (None, None) => {
            return Err(
                "no focal-length guess (`guess = { fx = …, fy = … }`): matching lines \
                        to the target needs one"
                    .into(),
            );
        }
    }
    let guess_camera = cam
        .model
        .build(params.as_slice())
        .map_err(|e| format!("the guess is not a valid camera: {e}"))?;
    let mine = camera_instants(plan, cam, instants);
    progress.stage(&format!("lines {}", cam.name), Some(mine.len() as u64));
    let advance = |n| progress.advance(n);
    let mut views: Vec<CameraView> = if let Some(fc) = frame_views::frame_config(loaded, &cam.name)
    {
        frame_views::frame_views(input, &mine, fc, &guess_camera, model, priors, &advance)
    } else {
        let ev = loaded
            .rig
            .event_camera
            .iter()
            .find(|c| c.name.as_str() == cam.name)
            .ok_or("neither an event nor a frame camera")?;
        let line_params = crate::events::LineParams::from_rig(w, h, &ev.line_detection);
        let window_ns = (ev.line_detection.window_ms() * 1e6) as i64;
        let chunks = windows
            .ok_or("its event windows were not read")?
            .map_err(|e| e.to_string())?;
        Ok(camera_views::camera_views(
            &chunks,
            &mine,
            window_ns,
            &line_params,
            &guess_camera,
            model,
            priors,
            &advance,
        ))
    }
    .map_err(|e: PipelineError| e.to_string())?;
    let rematched = keep_views_on_track(&mut views, &guess_camera, model, progress);
    let matched: Vec<&CameraView> = views
        .iter()
        .filter(|v| v.matched.is_some() && v.lines.len() >= 4)
        .collect();
    let detected: usize = views.iter().map(|v| v.detected).sum();
    progress.finish(&format!(
        "lines {}: {} lines in {} windows, target matched in {} views ({} matched again near \
         a neighbour's pose)",
        cam.name,
        detected,
        views.len(),
        matched.len(),
        rematched
    ));
    if matched.len() < 3 {
        // the first three distinct reasons (views often fail for the same one, with other
        // figures: reasons that differ only in their numbers count as one)
        let kind = |f: &str| -> String {
            f.chars()
                .filter(|c| !c.is_ascii_digit() && *c != '.')
                .collect()
        };
        let mut why: Vec<String> = Vec::new();
        for f in views.iter().filter_map(|v| v.failure.as_ref()) {
            if why.len() < 3 && !why.iter().any(|w| kind(w) == kind(f)) {
                why.push(f.clone());
            }
        }
        let parallel = camera_views::dominant_direction(&views, ONE_DIRECTION_DEG)
            .filter(|d| d.share >= ONE_DIRECTION_SHARE)
            .map_or(String::new(), |d| {
                format!(
                    "; {:.0} % of the detected line length ({} of {} lines) runs within \
                     ±{ONE_DIRECTION_DEG}° of one image direction ({}° from the image's x \
                     axis): lines of one direction leave fx, fy, cx, cy and the distortion \
                     unobservable, the target must show edges in two directions or more{}",
                    100.0 * d.share,
                    d.lines,
                    d.of,
                    (d.angle_deg.round() as i64).rem_euclid(180),
                    if cam.kind == crate::config::SensorKind::EventCamera {
                        " (an event camera sees no edge that runs along its motion: move it \
                         across both)"
                    } else {
                        ""
                    }
                )
            });
        return Err(format!(
            "the target was matched in {} of {} views, at least 3 are needed (first reasons: \
             {}){parallel}",
            matched.len(),
            views.len(),
            if why.is_empty() {
                "too few lines".to_string()
            } else {
                why.join("; ")
            }
        ));
    }
    let fixed: Vec<usize> = cam
        .fixed
        .iter()
        .filter_map(|f| cam.parameters.iter().position(|p| p == f))
        .collect();
    let mut graph = RigGraph {
        cameras: vec![GraphCamera {
            name: cam.name.clone(),
            kind: cam.model,
            params,
            fixed: fixed.clone(),
            t_rig_cam: None,
            extrinsic_fixed: false,
        }],
        sigma_px: options.sigma_px,
        sigma_m: options.sigma_m,
        loss: (loaded.rig.solve.loss_kind(), loaded.rig.solve.loss_scale()),
        model_lines: model.lines.clone(),
        ..RigGraph::default()
    };
    for v in &matched {
        if let Some(t) = camera_views::view_pose(v) {
            graph.target_poses.insert(v.view, t);
        }
        for (j, pts) in &v.lines {
            graph.lines.push(LineObs {
                camera: 0,
                view: v.view,
                model: model.lines[*j],
                points: pts.clone(),
                sigma_px: None,
            });
        }
    }
    progress.stage(&format!("adjust {}", cam.name), None);
    let mut sol = graph
        .solve(&solver_options(&loaded.rig))
        .map_err(|e| e.to_string())?;
    graph.adopt(&sol);
    // a view matched with a wrong pose shows as a view whose lines all fit badly: drop views
    // whose RMS is beyond max(3 × the median view RMS, 1 px) and solve again
    let bad_views = bad_views(&graph, &sol);
    let mut dropped_views = 0;
    if !bad_views.is_empty() {
        dropped_views = bad_views.len();
        graph.target_poses.retain(|v, _| !bad_views.contains(v));
        graph.lines.retain(|o| !bad_views.contains(&o.view));
        sol = graph
            .solve(&solver_options(&loaded.rig))
            .map_err(|e| e.to_string())?;
        graph.adopt(&sol);
    }
    let kept: Vec<f64> = sol
        .line_rms_px
        .iter()
        .enumerate()
        .filter(|(i, r)| r.is_finite() && !sol.rejected_lines.contains(i))
        .map(|(_, r)| r * r)
        .collect();
    let rms = (kept.iter().sum::<f64>() / kept.len().max(1) as f64).sqrt();
    progress.finish(&format!(
        "adjust {}: {} views ({} dropped), {} lines ({} rejected), RMS {:.3} px, {}",
        cam.name,
        graph.target_poses.len(),
        dropped_views,
        graph.lines.len(),
        sol.rejected_lines.len(),
        rms,
        sol.summary.termination
    ));
    // a camera whose own lines do not fit one pinhole-radtan camera to 1 px was matched
    // wrongly in too many views; it would pull every other sensor off in the joint solve
    if rms > MAX_CAMERA_RMS_PX {
        return Err(format!(
            "its own bundle adjustment leaves {rms:.2} px RMS over {} views (more than \
             {MAX_CAMERA_RMS_PX} px): the target was matched wrongly in too many views, so it \
             is left out of the joint solve",
            graph.target_poses.len()
        ));
    }
    let lines = graph
        .lines
        .iter()
        .enumerate()
        .filter(|(i, _)| !sol.rejected_lines.contains(i))
        .filter_map(|(_, o)| {
            let j = model.lines.iter().position(|m| *m == o.model)?;
            Some((o.view, j, o.points.clone()))
        })
        .collect();
    Ok(CameraStage {
        name: cam.name.clone(),
        kind: cam.model,
        params: graph.cameras[0].params.clone(),
        fixed,
        poses: graph.target_poses.clone(),
        lines,
        views_tried: views.len(),
        rms_px: rms,
    })
}
