//! The factor graph of a rig: one builder for every solve the pipeline runs — one camera
//! alone (its own frame is the rig frame), a stereo pair, or everything jointly.
//!
//! Variables: `Intrinsics(camera)` (fixed parameters held constant coordinate-wise),
//! `Extrinsic(sensor) = T_rig_sensor` for every sensor that is not the rig frame, and
//! `TargetPose(view) = T_rig_target(view)` (eliminated by the Schur complement). Factors:
//! line reprojection (px) for each matched line of each camera at each view, point-to-plane
//! (m) for each lidar point on a target face. After a robust solve, factors whose residual is
//! far beyond the robust spread of their kind are rejected and the problem is solved again.

use std::collections::BTreeMap;

use nalgebra::{DVector, Vector2, Vector3};

use super::PipelineError;
use crate::geometry::SE3;
use crate::geometry::camera::CameraModelKind;
use crate::graph::factors::lidar_target_chain::LidarToTarget;
use crate::graph::factors::line_reprojection::LineReprojectionFactor;
use crate::graph::factors::mutual_information::MutualInformation;
use crate::graph::factors::point_to_plane::PointToPlaneFactor;
use crate::graph::{Factor, Key, Loss, NoiseModel, Problem};
use crate::solve::{SolverOptions, Summary};

/// A camera in the graph.
#[derive(Clone, Debug)]
pub struct GraphCamera {
    /// Sensor name.
    pub name: String,
    /// Model.
    pub kind: CameraModelKind,
    /// Intrinsics (Kalibr order).
    pub params: DVector<f64>,
    /// Indices of parameters held constant.
    pub fixed: Vec<usize>,
    /// `T_rig_cam`; `None` when this camera is the rig frame.
    pub t_rig_cam: Option<SE3>,
    /// Hold the extrinsic constant (gauge fixing when no sensor is the rig frame).
    pub extrinsic_fixed: bool,
}

/// A lidar in the graph.
#[derive(Clone, Debug)]
pub struct GraphLidar {
    /// Sensor name.
    pub name: String,
    /// `T_rig_lidar`; `None` when this lidar is the rig frame.
    pub t_rig_lidar: Option<SE3>,
    /// Hold the extrinsic constant.
    pub extrinsic_fixed: bool,
}

/// A matched line: camera, view, model line (target frame) and its observed pixels.
#[derive(Clone, Debug)]
pub struct LineObs {
    /// Index into the graph's cameras.
    pub camera: usize,
    /// View number.
    pub view: u32,
    /// Model line, target frame, metres.
    pub model: [Vector3<f64>; 2],
    /// Observed (distorted) pixels at the view instant.
    pub points: Vec<Vector2<f64>>,
    /// This line's point noise, px, when estimated from its own fit (see
    /// [`RigGraph::solve`]); `None`: the graph's `sigma_px`.
    pub sigma_px: Option<f64>,
}

/// A lidar point on a target face.
#[derive(Clone, Debug)]
pub struct PlaneObs {
    /// Index into the graph's lidars.
    pub lidar: usize,
    /// View number.
    pub view: u32,
    /// The point, lidar frame.
    pub point: Vector3<f64>,
    /// Face normal, target frame.
    pub normal: Vector3<f64>,
    /// Face offset: `nᵀx + d = 0`.
    pub d: f64,
}

/// A mutual-information term `−weight · MI` between a camera and a lidar of the graph
/// ([`super::mi_views`], [`super::mi_cost`]).
#[derive(Clone, Debug)]
pub struct MiTerm {
    /// Camera name.
    pub camera: String,
    /// Lidar name.
    pub lidar: String,
    /// The objective over `T_cam_lidar`.
    pub objective: MutualInformation,
    /// Its weight (see [`super::mi_views`]).
    pub weight: f64,
}

/// Everything a solve needs.
#[derive(Clone, Debug)]
pub struct RigGraph {
    /// Cameras.
    pub cameras: Vec<GraphCamera>,
    /// Lidars.
    pub lidars: Vec<GraphLidar>,
    /// `T_rig_target` per view.
    pub target_poses: BTreeMap<u32, SE3>,
    /// Line observations.
    pub lines: Vec<LineObs>,
    /// Plane observations.
    pub planes: Vec<PlaneObs>,
    /// Line point noise, px. Default 0.5.
    pub sigma_px: f64,
    /// Lidar range noise, m. Default 0.01.
    pub sigma_m: f64,
    /// Robust loss kind and scale (in σ).
    pub loss: (crate::config::LossKind, f64),
    /// Every model line of the target (target frame): a line observation whose model line
    /// has another model line within [`AMBIGUOUS_PX`] of it in the image is left out (see
    /// [`RigGraph::ambiguous_lines`]). Empty: no such test.
    pub model_lines: Vec<[Vector3<f64>; 2]>,
    /// Mutual-information terms (none by default).
    pub mi: Vec<MiTerm>,
}

/// Two model lines whose images are parallel within 2° and this close (pixels) over their
/// common extent cannot be told apart by a detection: the events of both merge into one line
/// or the detection may belong to either.
pub const AMBIGUOUS_PX: f64 = 8.0;

impl Default for RigGraph {
    fn default() -> Self {
        RigGraph {
            cameras: Vec::new(),
            lidars: Vec::new(),
            target_poses: BTreeMap::new(),
            lines: Vec::new(),
            planes: Vec::new(),
            sigma_px: 0.5,
            sigma_m: 0.01,
            loss: (crate::config::LossKind::Huber, 1.0),
            model_lines: Vec::new(),
            mi: Vec::new(),
        }
    }
}

/// What a solve produced.
pub struct GraphSolution {
    /// The solved problem (values, for covariance).
    pub problem: Problem,
    /// The solver's summary of the last solve.
    pub summary: Summary,
    /// Line observations rejected as outliers (indices into `RigGraph::lines`).
    pub rejected_lines: Vec<usize>,
    /// Plane observations rejected as outliers.
    pub rejected_planes: Vec<usize>,
    /// Per line observation: RMS distance, px (rejected ones included).
    pub line_rms_px: Vec<f64>,
    /// Per plane observation: |residual|, m.
    pub plane_abs_m: Vec<f64>,
    /// Per line observation: the point noise it was weighted with, px.
    pub line_sigma_px: Vec<f64>,
}

/// A built problem with, per line and plane observation, its residual block (if added).
pub type BuiltProblem = (Problem, Vec<Option<usize>>, Vec<Option<usize>>);

const POSE_NAMES: [&str; 6] = ["x", "y", "z", "rx", "ry", "rz"];

impl RigGraph {
    fn loss(&self) -> Result<Loss, PipelineError> {
        use crate::config::LossKind;
        let (kind, scale) = self.loss;
        let l = match kind {
            LossKind::Huber => Loss::huber(scale),
            LossKind::Cauchy => Loss::cauchy(scale),
            LossKind::Trivial => Ok(Loss::Trivial),
        };
        l.map_err(|e| PipelineError::Solve(format!("robust loss: {e}")))
    }

    /// Builds the problem of the observations not in `skip_lines` / `skip_planes`, with only
    /// the views that keep enough factors to fix their pose: a view whose lines turn out
    /// undefined at the start (and are left out) is left out entirely, so no pose is ever
    /// in the problem without the factors that determine it.
    fn problem(
        &self,
        skip_lines: &[bool],
        skip_planes: &[bool],
    ) -> Result<BuiltProblem, PipelineError> {
        let mut skip_l = skip_lines.to_vec();
        let mut skip_p = skip_planes.to_vec();
        loop {
            let built = self.build(&skip_l, &skip_p)?;
            let (p, lb, pb) = &built;
            // views with a pose in the problem whose added factors do not meet `usable`
            let mut added: BTreeMap<u32, (usize, usize)> = BTreeMap::new();
            for (o, b) in self.lines.iter().zip(lb) {
                if b.is_some() {
                    added.entry(o.view).or_default().0 += 1;
                }
            }
            for (o, b) in self.planes.iter().zip(pb) {
                if b.is_some() {
                    added.entry(o.view).or_default().1 += 1;
                }
            }
            let short: Vec<u32> = self
                .target_poses
                .keys()
                .filter(|v| p.values().get::<SE3>(&Key::TargetPose(**v)).is_ok())
                .filter(|v| !added.get(v).is_some_and(|&(l, pl)| supports_pose(l, pl)))
                .copied()
                .collect();
            if short.is_empty() {
                return Ok(built);
            }
            for (i, o) in self.lines.iter().enumerate() {
                skip_l[i] |= short.contains(&o.view);
            }
            for (i, o) in self.planes.iter().enumerate() {
                skip_p[i] |= short.contains(&o.view);
            }
        }
    }

    /// One build of [`RigGraph::problem`] (views chosen by their observation counts).
    fn build(
        &self,
        skip_lines: &[bool],
        skip_planes: &[bool],
    ) -> Result<BuiltProblem, PipelineError> {
        let err = |e: &dyn std::fmt::Display| PipelineError::Solve(e.to_string());
        // a view enters only with enough observations to fix its pose (`supports_pose`)
        let mut per_view: BTreeMap<u32, (usize, usize)> = BTreeMap::new();
        for (i, o) in self.lines.iter().enumerate() {
            if !skip_lines[i] && o.points.len() >= 2 {
                per_view.entry(o.view).or_default().0 += 1;
            }
        }
        for (i, o) in self.planes.iter().enumerate() {
            if !skip_planes[i] {
                per_view.entry(o.view).or_default().1 += 1;
            }
        }
        let usable = |v: &u32| per_view.get(v).is_some_and(|&(l, pl)| supports_pose(l, pl));
        let mut p = Problem::new();
        for c in &self.cameras {
            let key = Key::intrinsics(&c.name);
            p.insert(key.clone(), c.params.clone());
            p.set_coordinate_names(&key, c.kind.param_names())
                .map_err(|e| err(&e))?;
            if c.fixed.len() >= c.params.len() {
                p.set_constant(&key).map_err(|e| err(&e))?;
            } else if !c.fixed.is_empty() {
                p.set_constant_coordinates(&key, &c.fixed)
                    .map_err(|e| err(&e))?;
            }
            if let Some(t) = c.t_rig_cam {
                let k = Key::extrinsic(&c.name);
                p.insert(k.clone(), t);
                p.set_coordinate_names(&k, &POSE_NAMES)
                    .map_err(|e| err(&e))?;
                if c.extrinsic_fixed {
                    p.set_constant(&k).map_err(|e| err(&e))?;
                }
            }
        }
        for l in &self.lidars {
            if let Some(t) = l.t_rig_lidar {
                let k = Key::extrinsic(&l.name);
                p.insert(k.clone(), t);
                p.set_coordinate_names(&k, &POSE_NAMES)
                    .map_err(|e| err(&e))?;
                if l.extrinsic_fixed {
                    p.set_constant(&k).map_err(|e| err(&e))?;
                }
            }
        }
        for (&v, t) in &self.target_poses {
            if !usable(&v) {
                continue;
            }
            let k = Key::TargetPose(v);
            p.insert(k.clone(), *t);
            p.set_eliminated(&k).map_err(|e| err(&e))?;
        }
        let loss = self.loss()?;
        let px = NoiseModel::isotropic(self.sigma_px).map_err(|e| err(&e))?;
        let m = NoiseModel::isotropic(self.sigma_m).map_err(|e| err(&e))?;
        let mut line_block = vec![None; self.lines.len()];
        for (i, o) in self.lines.iter().enumerate() {
            if skip_lines[i] || !self.target_poses.contains_key(&o.view) || !usable(&o.view) {
                continue;
            }
            let c = &self.cameras[o.camera];
            let f = LineReprojectionFactor::new(
                c.kind,
                Key::intrinsics(&c.name),
                c.t_rig_cam.is_some().then(|| Key::extrinsic(&c.name)),
                Key::TargetPose(o.view),
                o.model,
                o.points.clone(),
            )
            .map_err(|e| err(&e))?;
            // a line whose residual is undefined at the start (its model line behind the
            // camera, a foot that does not converge) would stop the whole solve: leave it out
            let mut r = vec![0.0; f.residual_dim()];
            if f.evaluate(p.values(), &mut r, None).is_err() || r.iter().any(|x| !x.is_finite()) {
                continue;
            }
            let noise = match o.sigma_px {
                Some(s) => NoiseModel::isotropic(s).map_err(|e| err(&e))?,
                None => px.clone(),
            };
            line_block[i] = Some(
                p.add_factor(Box::new(f), noise, loss)
                    .map_err(|e| err(&e))?,
            );
        }
        let mut plane_block = vec![None; self.planes.len()];
        for (i, o) in self.planes.iter().enumerate() {
            if skip_planes[i] || !self.target_poses.contains_key(&o.view) || !usable(&o.view) {
                continue;
            }
            let l = &self.lidars[o.lidar];
            let chain = LidarToTarget::via_reference(
                l.t_rig_lidar.is_some().then_some(l.name.as_str()),
                o.view,
            );
            let Some(f) = PointToPlaneFactor::new(o.point, o.normal, o.d, chain) else {
                continue;
            };
            plane_block[i] = Some(
                p.add_factor(Box::new(f), m.clone(), loss)
                    .map_err(|e| err(&e))?,
            );
        }
        for t in &self.mi {
            let cam = self.cameras.iter().find(|c| c.name == t.camera);
            let lidar = self.lidars.iter().find(|l| l.name == t.lidar);
            let (Some(c), Some(l)) = (cam, lidar) else {
                continue;
            };
            let ck = c.t_rig_cam.is_some().then(|| Key::extrinsic(&c.name));
            let lk = l.t_rig_lidar.is_some().then(|| Key::extrinsic(&l.name));
            if ck.is_none() && lk.is_none() {
                continue;
            }
            p.add_cost_term(Box::new(super::mi_cost::RigMutualInformationCost::new(
                ck,
                lk,
                t.objective.clone(),
                t.weight,
            )))
            .map_err(|e| err(&e))?;
        }
        Ok((p, line_block, plane_block))
    }

    /// Solves robustly, rejects outliers (residual RMS beyond `max(3 · 1.4826 · MAD, 2σ)` of
    /// the kind's median) and lines whose model line is ambiguous in the image
    /// ([`RigGraph::ambiguous_lines`]), then weights each line by its own fit and solves again.
    ///
    /// Why per-line weights: a detected line's points share its error, and some lines are far
    /// worse than the rest (a fragment bent at a corner, the events of two edges mixed; on the
    /// demo the median line RMS is ≈ 0.05 px and the worst kept ones ≈ 1 px): one σ for all
    /// lets them pull as much as the good ones. Each line gets `σᵢ = max(σ₀, RMSᵢ)` with `σ₀`
    /// the RMS over all kept lines. Not `RMSᵢ` alone: a line's scatter about its fit is not
    /// its error (its offset and angle, common to all its points, are), so a tight line earns
    /// no more weight than the typical one — weighting by the scatter alone (σ₀ = the median,
    /// tried) made the estimate more confident than the data allow (cost at the simulator's
    /// truth 23 above the optimum with 28 parameters, f 3.7σ off). The covariance of the
    /// result is the cluster-robust sandwich (`pipeline::cluster_covariance`), valid for any
    /// weights.
    pub fn solve(&self, options: &SolverOptions) -> Result<GraphSolution, PipelineError> {
        let first = self.solve_kept(
            &vec![false; self.lines.len()],
            &vec![false; self.planes.len()],
            options,
        )?;
        let as_option = |v: &[f64]| -> Vec<Option<f64>> {
            v.iter().map(|x| x.is_finite().then_some(*x)).collect()
        };
        let mut bad_l = outliers(&as_option(&first.line_rms_px), self.sigma_px);
        let bad_p = outliers(&as_option(&first.plane_abs_m), self.sigma_m);
        let mut next = self.clone();
        next.update_from(&first.problem);
        for (b, a) in bad_l.iter_mut().zip(next.ambiguous_lines()) {
            *b |= a;
        }
        let kept_rms: Vec<f64> = first
            .line_rms_px
            .iter()
            .zip(&bad_l)
            .filter(|(r, b)| r.is_finite() && !**b)
            .map(|(r, _)| *r)
            .collect();
        let rms_all =
            (kept_rms.iter().map(|r| r * r).sum::<f64>() / kept_rms.len().max(1) as f64).sqrt();
        let Some(floor) = (!kept_rms.is_empty() && rms_all > 0.0).then_some(rms_all) else {
            return if bad_l.iter().chain(&bad_p).any(|&b| b) {
                next.solve_kept(&bad_l, &bad_p, options)
            } else {
                Ok(first)
            };
        };
        for (o, r) in next.lines.iter_mut().zip(&first.line_rms_px) {
            o.sigma_px = Some(if r.is_finite() { r.max(floor) } else { floor });
        }
        next.solve_kept(&bad_l, &bad_p, options)
    }

    /// Per line observation: whether another model line's image lies within
    /// [`AMBIGUOUS_PX`] of its model line's image at the current values (nearly parallel,
    /// overlapping). On a box seen with a face edge-on — its top face at the cameras'
    /// height — the face's near and far edges project a few pixels apart: the detection is
    /// the events of both, or of the visible one matched to the hidden one, and either way
    /// it pulls the estimate by pixels (measured on the demo: such lines sit 2–3.6 px off
    /// the true edges while the median line is within 0.02 px).
    pub fn ambiguous_lines(&self) -> Vec<bool> {
        use crate::geometry::camera::CameraModel;
        let mut out = vec![false; self.lines.len()];
        if self.model_lines.len() < 2 {
            return out;
        }
        for (i, o) in self.lines.iter().enumerate() {
            let c = &self.cameras[o.camera];
            let (Ok(cam), Some(t_rig_target)) = (
                c.kind.build(c.params.as_slice()),
                self.target_poses.get(&o.view),
            ) else {
                continue;
            };
            let t_cam_target = c
                .t_rig_cam
                .unwrap_or(SE3::IDENTITY)
                .inverse()
                .compose(t_rig_target);
            let k = cam.pinhole();
            let pix = |p: &Vector3<f64>| -> Option<Vector2<f64>> {
                let q = t_cam_target.act(p);
                (q.z > 1e-6).then(|| k.to_pixel(&Vector2::new(q.x / q.z, q.y / q.z)))
            };
            let (Some(a), Some(b)) = (pix(&o.model[0]), pix(&o.model[1])) else {
                continue;
            };
            out[i] = self.model_lines.iter().any(|m| {
                if *m == o.model || [m[1], m[0]] == o.model {
                    return false;
                }
                match (pix(&m[0]), pix(&m[1])) {
                    (Some(p), Some(q)) => images_coincide(&a, &b, &p, &q, AMBIGUOUS_PX),
                    _ => false,
                }
            });
        }
        out
    }

    /// Takes `solution`'s values and its lines' weights into this graph.
    pub fn adopt(&mut self, solution: &GraphSolution) {
        self.update_from(&solution.problem);
        for (o, s) in self.lines.iter_mut().zip(&solution.line_sigma_px) {
            o.sigma_px = Some(*s);
        }
    }

    /// One robust solve of the observations not in `skip_lines` / `skip_planes` (which are
    /// reported as rejected), without outlier rejection.
    pub fn solve_kept(
        &self,
        skip_lines: &[bool],
        skip_planes: &[bool],
        options: &SolverOptions,
    ) -> Result<GraphSolution, PipelineError> {
        let (mut problem, lb, pb) = self.problem(skip_lines, skip_planes)?;
        let summary = crate::solve::solve(&mut problem, options)
            .map_err(|e| PipelineError::Solve(e.to_string()))?;
        let (lr, pr) = residuals(&problem, &lb, &pb);
        Ok(GraphSolution {
            problem,
            summary,
            rejected_lines: indices(skip_lines),
            rejected_planes: indices(skip_planes),
            line_rms_px: lr.into_iter().map(|r| r.unwrap_or(f64::NAN)).collect(),
            plane_abs_m: pr.into_iter().map(|r| r.unwrap_or(f64::NAN)).collect(),
            line_sigma_px: self
                .lines
                .iter()
                .map(|o| o.sigma_px.unwrap_or(self.sigma_px))
                .collect(),
        })
    }

    /// The problem of `solution`'s kept observations rebuilt at this graph's values (call
    /// [`RigGraph::update_from`] with the solution first): the covariance is computed on it,
    /// so a view whose factors all became undefined at the solution (a model line behind the
    /// camera) is left out instead of making the information matrix singular.
    /// Returns the problem with, per line and plane observation, its residual block (if in).
    pub fn problem_at(&self, solution: &GraphSolution) -> Result<BuiltProblem, PipelineError> {
        let (skip_l, skip_p) = self.rejected_masks(solution);
        self.problem(&skip_l, &skip_p)
    }

    /// `solution`'s rejected observations as masks over this graph's lines and planes.
    pub fn rejected_masks(&self, solution: &GraphSolution) -> (Vec<bool>, Vec<bool>) {
        let mut skip_l = vec![false; self.lines.len()];
        for &i in &solution.rejected_lines {
            skip_l[i] = true;
        }
        let mut skip_p = vec![false; self.planes.len()];
        for &i in &solution.rejected_planes {
            skip_p[i] = true;
        }
        (skip_l, skip_p)
    }

    /// Copies the solved values of every variable back into this graph.
    pub fn update_from(&mut self, problem: &Problem) {
        let v = problem.values();
        for c in &mut self.cameras {
            if let Ok(p) = v.get::<DVector<f64>>(&Key::intrinsics(&c.name)) {
                c.params = p.clone();
            }
            if c.t_rig_cam.is_some()
                && let Ok(t) = v.get::<SE3>(&Key::extrinsic(&c.name))
            {
                c.t_rig_cam = Some(*t);
            }
        }
        for l in &mut self.lidars {
            if l.t_rig_lidar.is_some()
                && let Ok(t) = v.get::<SE3>(&Key::extrinsic(&l.name))
            {
                l.t_rig_lidar = Some(*t);
            }
        }
        for (view, t) in self.target_poses.iter_mut() {
            if let Ok(s) = v.get::<SE3>(&Key::TargetPose(*view)) {
                *t = *s;
            }
        }
    }
}

/// Whether `lines` matched lines and `plane_points` lidar points can fix a view's pose: 4
/// lines, or 3 lines and lidar points (points on the one or two faces a lidar sees do not fix
/// all six degrees of freedom alone).
fn supports_pose(lines: usize, plane_points: usize) -> bool {
    lines >= 4 || (lines >= 3 && plane_points >= 10)
}

fn indices(b: &[bool]) -> Vec<usize> {
    b.iter()
        .enumerate()
        .filter_map(|(i, &x)| x.then_some(i))
        .collect()
}

/// Per observation, the RMS of its raw residual (px or m), `None` when it was not in the
/// problem or could not be evaluated.
fn residuals(
    p: &Problem,
    lb: &[Option<usize>],
    pb: &[Option<usize>],
) -> (Vec<Option<f64>>, Vec<Option<f64>>) {
    let eval = |b: Option<usize>| -> Option<f64> {
        let block = &p.blocks()[b?];
        let mut r = vec![0.0; block.factor.residual_dim()];
        block.factor.evaluate(p.values(), &mut r, None).ok()?;
        let n = r.len().max(1) as f64;
        Some((r.iter().map(|x| x * x).sum::<f64>() / n).sqrt())
    };
    (
        lb.iter().map(|&b| eval(b)).collect(),
        pb.iter().map(|&b| eval(b)).collect(),
    )
}

/// Whether image segments `ab` and `pq` are parallel within 2°, overlap along `ab`, and `pq`
/// lies within `tol` pixels of the line through `ab` over their common extent.
fn images_coincide(
    a: &Vector2<f64>,
    b: &Vector2<f64>,
    p: &Vector2<f64>,
    q: &Vector2<f64>,
    tol: f64,
) -> bool {
    let (d, e) = (b - a, q - p);
    let (ld, le) = (d.norm(), e.norm());
    if ld < 1e-9 || le < 1e-9 {
        return false;
    }
    let u = d / ld;
    if (u.x * e.y - u.y * e.x).abs() / le > 2.0_f64.to_radians().sin() {
        return false;
    }
    // the common extent of both along `ab`
    let (sp, sq) = (u.dot(&(p - a)), u.dot(&(q - a)));
    let (lo, hi) = (sp.min(sq).max(0.0), sp.max(sq).min(ld));
    if hi <= lo {
        return false;
    }
    // distance of `pq` to the line `ab` at both ends of the common extent
    let at = |s: f64| {
        let w = (s - sp) / (sq - sp);
        let x = p + w * (q - p);
        (u.x * (x - a).y - u.y * (x - a).x).abs()
    };
    at(lo) < tol && at(hi) < tol
}

/// Flags values beyond `median + max(3 · 1.4826 · MAD, 2 σ)`; `None`s are never flagged.
fn outliers(values: &[Option<f64>], sigma: f64) -> Vec<bool> {
    let mut v: Vec<f64> = values
        .iter()
        .flatten()
        .copied()
        .filter(|x| x.is_finite())
        .collect();
    if v.len() < 8 {
        return vec![false; values.len()];
    }
    v.sort_by(f64::total_cmp);
    let med = v[v.len() / 2];
    let mut dev: Vec<f64> = v.iter().map(|x| (x - med).abs()).collect();
    dev.sort_by(f64::total_cmp);
    let mad = dev[dev.len() / 2];
    let limit = med + (3.0 * 1.4826 * mad).max(2.0 * sigma);
    values
        .iter()
        .map(|x| x.is_some_and(|x| !x.is_finite() || x > limit))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coinciding_images_are_close_parallel_and_overlapping() {
        let v = |x: f64, y: f64| Vector2::new(x, y);
        let (a, b) = (v(0.0, 0.0), v(100.0, 0.0));
        // 3 px away, parallel, overlapping: ambiguous
        assert!(images_coincide(&a, &b, &v(20.0, 3.0), &v(150.0, 3.0), 8.0));
        // 12 px away: not
        assert!(!images_coincide(
            &a,
            &b,
            &v(20.0, 12.0),
            &v(150.0, 12.0),
            8.0
        ));
        // close but beyond the segment's end: not
        assert!(!images_coincide(
            &a,
            &b,
            &v(110.0, 1.0),
            &v(200.0, 1.0),
            8.0
        ));
        // crossing at 10°: not
        let t = 10.0_f64.to_radians();
        assert!(!images_coincide(
            &a,
            &b,
            &v(50.0, 0.0),
            &v(50.0 + 50.0 * t.cos(), 50.0 * t.sin()),
            8.0
        ));
    }

    #[test]
    fn outliers_are_flagged_beyond_the_robust_spread_only() {
        let mut v: Vec<Option<f64>> = (0..20).map(|i| Some(0.4 + 0.01 * i as f64)).collect();
        v.push(Some(5.0));
        v.push(None);
        let o = outliers(&v, 0.5);
        assert_eq!(indices(&o), vec![20]);
        // too few to judge: nothing is flagged
        assert!(!outliers(&[Some(1.0), Some(100.0)], 0.5).iter().any(|&b| b));
    }
}
