//! The solve's results as a calibrated rig file and as the text summary `rigcal solve` prints.
//!
//! σ come from the covariance of the reduced (Schur) information matrix, scaled by the a
//! posteriori variance factor `2·cost/(m − n)` so that they reflect the residuals actually
//! seen rather than the assumed noise. Provenance holds the rig file's SHA-256 and every input
//! file's (simulated inputs are named `simulated/<file>`, so the output does not depend on
//! where the cache lives).

use std::fmt::Write;
use std::io::Read;

use nalgebra::Vector3;
use sha2::{Digest, Sha256};

use super::rig_graph::{GraphSolution, RigGraph};
use super::rig_init::RigInit;
use super::{Calibration, CameraStage, PipelineError};
use crate::config::LoadedRig;
use crate::geometry::SE3;
use crate::graph::Key;
use crate::plan::Plan;
use crate::report::calib_file::{
    CalibFile, CameraCalib, CameraKind, CaptureSpan, Extrinsic, INTRINSIC_NAMES, InputFile,
    LidarCalib, Provenance, ResidualStats, SolverStats, StereoPair,
};
use crate::report::named_values::NamedValues;
use crate::solve::{CovarianceOptions, ObservabilityOptions, covariance, observability};

/// A number with 4 significant digits, for summaries.
pub fn fmt_sig(x: f64) -> String {
    if x == 0.0 || !x.is_finite() {
        return format!("{x}");
    }
    let digits = (3 - x.abs().log10().floor() as i32).max(0) as usize;
    format!("{x:.digits$}")
}

fn sha256_file(path: &std::path::Path) -> std::io::Result<(String, u64)> {
    let mut f = std::fs::File::open(path)?;
    let mut h = Sha256::new();
    let mut buf = vec![0u8; 1 << 20];
    let mut n = 0u64;
    loop {
        let k = f.read(&mut buf)?;
        if k == 0 {
            break;
        }
        h.update(&buf[..k]);
        n += k as u64;
    }
    Ok((hex(&h.finalize()), n))
}

fn hex(b: &[u8]) -> String {
    b.iter().map(|x| format!("{x:02x}")).collect()
}

/// Inputs for provenance: files hashed; a folder as the hash of its files' hashes in name order.
/// Files are hashed in parallel (the result is in input order either way).
fn input_files(
    loaded: &LoadedRig,
    inputs: &[(String, std::path::PathBuf, bool)],
) -> Vec<InputFile> {
    use rayon::prelude::*;
    let hashed: Vec<Option<InputFile>> = inputs
        .par_iter()
        .map(|(_, path, simulated)| {
            let shown = if *simulated {
                format!(
                    "simulated/{}",
                    path.file_name()
                        .map(|f| f.to_string_lossy())
                        .unwrap_or_default()
                )
            } else {
                path.strip_prefix(&loaded.base_dir)
                    .unwrap_or(path)
                    .display()
                    .to_string()
            };
            let hashed = if path.is_dir() {
                let mut files: Vec<_> = std::fs::read_dir(path)
                    .map(|d| d.filter_map(|e| e.ok().map(|e| e.path())).collect())
                    .unwrap_or_default();
                files.sort();
                let each: Vec<Option<(String, u64)>> = files
                    .par_iter()
                    .filter(|f| f.is_file())
                    .map(|f| sha256_file(f).ok())
                    .collect();
                let mut h = Sha256::new();
                let mut total = 0;
                for (s, n) in each.into_iter().flatten() {
                    h.update(s.as_bytes());
                    total += n;
                }
                Some((hex(&h.finalize()), total))
            } else {
                sha256_file(path).ok()
            };
            hashed.map(|(sha256, bytes)| InputFile {
                path: shown,
                sha256,
                bytes,
            })
        })
        .collect();
    hashed.into_iter().flatten().collect()
}

/// Per camera, the warning of `init::weak_intrinsics` when its lines leave pinhole intrinsics
/// weakly observed in image units (e.g. only near-parallel lines: "fy and cy are weakly
/// observed"), from the marginal covariance of its intrinsics and its kept lines. The solver's
/// own observability check normalises by the diagonal and misses this kind of weakness.
///
/// With `robust` (the cluster-robust σ the calib file reports), the block is rescaled to
/// those σ, its correlations kept (`D C D`, `D = diag(σ_robust / σ)`), so that the σ a
/// warning quotes are the calib file's.
fn weak_intrinsics_warnings(
    graph: &RigGraph,
    solution: &GraphSolution,
    cov: &crate::solve::Covariance,
    robust: Option<&super::cluster_covariance::Sigmas>,
) -> Vec<String> {
    use crate::init::weak_intrinsics::{WEAK_SHIFT_PX, WeakIntrinsicsOptions, weak_intrinsics};
    let mut out = Vec::new();
    for (ci, c) in graph.cameras.iter().enumerate() {
        let key = Key::intrinsics(&c.name);
        let Some(block) = cov.block(&key) else {
            continue;
        };
        let block = match robust.and_then(|r| r.get(&key)) {
            Some(r) if r.len() == block.nrows() && block.is_square() => {
                let d: Vec<f64> = (0..r.len())
                    .map(|i| {
                        let s = block[(i, i)].max(0.0).sqrt();
                        if s > 0.0 && r[i].is_finite() {
                            r[i] / s
                        } else {
                            0.0
                        }
                    })
                    .collect();
                nalgebra::DMatrix::from_fn(r.len(), r.len(), |i, j| d[i] * block[(i, j)] * d[j])
            }
            _ => block.clone(),
        };
        let block = &block;
        let kept: Vec<&super::rig_graph::LineObs> = graph
            .lines
            .iter()
            .enumerate()
            .filter(|(i, o)| o.camera == ci && !solution.rejected_lines.contains(i))
            .map(|(_, o)| o)
            .collect();
        let weak = weak_intrinsics(
            &c.params,
            block,
            kept.iter().flat_map(|o| o.points.iter()),
            kept.iter().map(|o| &o.model),
            &WeakIntrinsicsOptions::default(),
        );
        let Some(weak) = weak else { continue };
        let focal_cause = focal_distance_cause(graph, &kept, &weak);
        // a relatively weak direction still known to a pixel or so (cx, cy of the demo:
        // σ 1 px against 0.2 px for the focal lengths) is not worth a warning
        let worst_px = weak
            .directions
            .iter()
            .map(|d| d.sigma_px)
            .fold(0.0, f64::max);
        if let Some(text) = weak.warning().filter(|_| worst_px > WEAK_SHIFT_PX) {
            out.push(format!("camera `{}`: {focal_cause}{text}", c.name));
            continue;
        }
        // all four weak alike (the relative test above sees nothing): in absolute terms
        if let Some(text) = weak.absolute_warning(WEAK_SHIFT_PX) {
            out.push(format!("camera `{}`: {text}", c.name));
        }
    }
    out
}

/// The cause of weak focal lengths on a planar target: the focal length trades with the
/// target's distance. That is Zhang's degenerate case, views that barely tilt the board:
/// every view's homography then gives the image of the absolute conic nearly the same two
/// constraints. It is recognised by either sign: the solved plane normals span less than
/// [`MIN_TILT_SPREAD_DEG`] (the text then says how little), or a weak direction is a common
/// scale of `fx` and `fy` (one sign, both weights at least [`COMMON_SCALE_WEIGHT`]), which
/// the solved normals may hide because a wrong focal length tilts the solved poses. Empty
/// when fx and fy are not weak, the target is not planar, or the lines are parallel (a
/// cause of its own).
fn focal_distance_cause(
    graph: &RigGraph,
    kept: &[&super::rig_graph::LineObs],
    weak: &crate::init::weak_intrinsics::WeakIntrinsics,
) -> String {
    let weight = |d: &crate::init::weak_intrinsics::WeakDirection, name: &str| {
        d.components
            .iter()
            .find(|(c, _)| *c == name)
            .map_or(0.0, |(_, w)| *w)
    };
    let common_scale = weak.directions.iter().any(|d| {
        let (wx, wy) = (weight(d, "fx"), weight(d, "fy"));
        wx * wy > 0.0 && wx.abs().min(wy.abs()) >= COMMON_SCALE_WEIGHT
    });
    let names = weak.weak_names();
    let focal_weak = names.contains(&"fx") || names.contains(&"fy");
    if !focal_weak || !weak.cause().is_empty() || !lines_coplanar(&graph.model_lines) {
        return String::new();
    }
    let mut views: Vec<u32> = kept.iter().map(|o| o.view).collect();
    views.sort_unstable();
    views.dedup();
    // the plane's normal in the rig frame, sign-agnostic: turning the board about its
    // normal, or matching a symmetric board the other way round, leaves the degeneracy
    let normal = model_plane_normal(&graph.model_lines);
    let normals: Vec<Vector3<f64>> = views
        .iter()
        .filter_map(|v| graph.target_poses.get(v).map(|t| *t.rotation() * normal))
        .collect();
    let mut turn = 0.0f64;
    for (i, a) in normals.iter().enumerate() {
        for b in &normals[i + 1..] {
            turn = turn.max(a.dot(b).abs().min(1.0).acos());
        }
    }
    let turn = turn.to_degrees();
    let barely_tilts = normals.len() >= 2 && turn < MIN_TILT_SPREAD_DEG;
    if !(common_scale || barely_tilts) {
        return String::new();
    }
    if barely_tilts {
        format!(
            "the focal length trades with the planar target's distance, the sign of views \
             that barely tilt the target (its plane's normal turns by at most {turn:.1}° over \
             its {} views): tilt the target or the camera by {MIN_TILT_SPREAD_DEG}° or more \
             between views; ",
            normals.len()
        )
    } else {
        format!(
            "the focal length trades with the planar target's distance (fx and fy are weak \
             together, although the plane's normal turns by {turn:.1}° over its {} views): \
             show the target tilted more, and nearer the image's corners; ",
            normals.len()
        )
    }
}

/// A weak direction whose `fx` and `fy` weights have one sign and are both at least this is
/// a common focal scale (`(1, 1)/√2` has 0.71).
const COMMON_SCALE_WEIGHT: f64 = 0.5;

/// The tilt a planar target's views should span (degrees between plane normals). When the
/// solved normals span less, the warning of a weak focal scale says how little. They are the
/// solved poses' normals, which a wrong focal length itself tilts (a slide that does not
/// turn at all gave 8.7° and 18.6° in `tests/degenerate_recordings.rs`' rigs), so the
/// figure is a hint, not the test.
const MIN_TILT_SPREAD_DEG: f64 = 20.0;

/// The eigen-decomposition of the scatter of the model lines' endpoints about their mean.
fn endpoint_scatter(lines: &[[Vector3<f64>; 2]]) -> nalgebra::SymmetricEigen<f64, nalgebra::U3> {
    let points: Vec<Vector3<f64>> = lines.iter().flatten().copied().collect();
    let mean = points.iter().sum::<Vector3<f64>>() / (points.len().max(1) as f64);
    let scatter = points.iter().fold(nalgebra::Matrix3::zeros(), |s, p| {
        s + (p - mean) * (p - mean).transpose()
    });
    scatter.symmetric_eigen()
}

/// Whether the model lines' endpoints lie in one plane (to 1e-6 of their extent); `false`
/// for fewer than two lines.
fn lines_coplanar(lines: &[[Vector3<f64>; 2]]) -> bool {
    if lines.len() < 2 {
        return false;
    }
    // eigenvalues are squared lengths: 1e-12 of the largest is a thickness of 1e-6 of the
    // extent, far above the rounding of a board in a tilted plane (~1e-8)
    let eig = endpoint_scatter(lines).eigenvalues;
    eig.max() > 0.0 && eig.min() <= 1e-12 * eig.max()
}

/// The unit normal of a planar target's model lines (target frame; either sign).
fn model_plane_normal(lines: &[[Vector3<f64>; 2]]) -> Vector3<f64> {
    let eig = endpoint_scatter(lines);
    eig.eigenvectors.column(eig.eigenvalues.imin()).into_owned()
}

fn stats(sensor: &str, factor: &str, unit: &str, values: &[f64], outliers: u64) -> ResidualStats {
    let mut abs: Vec<f64> = values
        .iter()
        .map(|v| v.abs())
        .filter(|v| v.is_finite())
        .collect();
    abs.sort_by(f64::total_cmp);
    let n = abs.len();
    ResidualStats {
        sensor: sensor.to_string(),
        factor: factor.to_string(),
        unit: unit.to_string(),
        count: n as u64,
        rms: if n == 0 {
            0.0
        } else {
            (abs.iter().map(|v| v * v).sum::<f64>() / n as f64).sqrt()
        },
        median_abs: if n == 0 { 0.0 } else { abs[n / 2] },
        max_abs: abs.last().copied().unwrap_or(0.0),
        outliers,
    }
}

/// The σ of every calibration variable and the warnings of the analysis (weakly observed
/// intrinsics, observability, why no σ could be given).
#[allow(clippy::type_complexity)]
fn parameter_sigmas(
    graph: &RigGraph,
    solution: &GraphSolution,
) -> Result<(Option<super::cluster_covariance::Sigmas>, Vec<String>), PipelineError> {
    let mut warnings = Vec::new();
    // σ of every calibration variable: cluster-robust, one cluster per line (its points share
    // the line's errors) and per lidar point (`cluster_covariance`); the usual covariance is
    // still computed for its rank check, which names unconstrained parameters
    let (rebuilt, lb, pb) = graph.problem_at(solution)?;
    let problem = &rebuilt;
    let mut keys: Vec<Key> = Vec::new();
    for c in &graph.cameras {
        keys.push(Key::intrinsics(&c.name));
        if c.t_rig_cam.is_some() && !c.extrinsic_fixed {
            keys.push(Key::extrinsic(&c.name));
        }
    }
    for l in &graph.lidars {
        if l.t_rig_lidar.is_some() {
            keys.push(Key::extrinsic(&l.name));
        }
    }
    let clusters: Vec<Vec<usize>> = lb.iter().chain(&pb).flatten().map(|&b| vec![b]).collect();
    let sigmas = match covariance(problem, &keys, &CovarianceOptions::default()) {
        Ok(cov) => match super::cluster_covariance::cluster_robust_sigma(problem, &clusters, &keys)
        {
            Ok(s) => {
                warnings.extend(weak_intrinsics_warnings(graph, solution, &cov, Some(&s)));
                Some(s)
            }
            Err(e) => {
                warnings.push(format!("no σ: {e}"));
                None
            }
        },
        Err(e) => {
            warnings.push(format!("no σ: the covariance could not be computed: {e}"));
            None
        }
    };
    match observability(problem, &ObservabilityOptions::default()) {
        Ok(o) => warnings.extend(o.warnings()),
        Err(e) => warnings.push(format!("observability could not be analysed: {e}")),
    }
    Ok((sigmas, warnings))
}

/// Builds the calib file and the text summary.
#[allow(clippy::too_many_arguments)]
pub fn build_calibration(
    loaded: &LoadedRig,
    plan: &Plan,
    graph: &RigGraph,
    solution: &GraphSolution,
    stages: &[CameraStage],
    rig_init: &RigInit,
    incomplete: Vec<String>,
    mut warnings: Vec<String>,
    truth: Option<CalibFile>,
    input_paths: &[(String, std::path::PathBuf, bool)],
) -> Result<Calibration, PipelineError> {
    // the inputs are hashed (I/O and SHA-256 of every recording) while the σ are computed
    let (hashed_inputs, analysed) = rayon::join(
        || input_files(loaded, input_paths),
        || parameter_sigmas(graph, solution),
    );
    let (sigmas, analysis_warnings) = analysed?;
    warnings.extend(analysis_warnings);
    let rig_sha256 = hex(&Sha256::digest(loaded.text.as_bytes()));
    let provenance = Provenance {
        rigcal_version: env!("CARGO_PKG_VERSION").to_string(),
        rig_file: loaded
            .path
            .file_name()
            .map(|f| f.to_string_lossy().to_string())
            .unwrap_or_default(),
        rig_sha256,
        truth: false,
        inputs: hashed_inputs,
        captures: plan
            .captures
            .iter()
            .map(|c| CaptureSpan {
                name: c.name.clone(),
                span_s: c.span_s,
            })
            .collect(),
    };
    let frame = rig_init.frame_or(&plan.reference);
    let mut calib = CalibFile::new(&plan.rig, frame, provenance);
    let sigma = |k: &Key| -> Option<Vec<f64>> {
        sigmas.as_ref()?.get(k).map(|s| s.iter().copied().collect())
    };

    for c in &graph.cameras {
        let p = c.params.as_slice();
        let names = c.kind.param_names();
        let s = sigma(&Key::intrinsics(&c.name));
        let t_ref_cam = c.t_rig_cam.unwrap_or(SE3::IDENTITY);
        let ext_sigma = if c.t_rig_cam.is_some() {
            sigma(&Key::extrinsic(&c.name)).and_then(|v| v.try_into().ok())
        } else {
            None
        };
        let kind = match loaded.rig.sensor_kind(&c.name) {
            Some(crate::config::SensorKind::FrameCamera) => CameraKind::Frame,
            _ => CameraKind::Event,
        };
        calib.cameras.push(CameraCalib {
            name: c.name.clone(),
            kind,
            model: c.kind.kalibr_name().to_string(),
            resolution: plan
                .cameras
                .iter()
                .find(|k| k.name == c.name)
                .map_or([0, 0], |k| k.resolution),
            topic: None,
            intrinsics: NamedValues::from_pairs(&INTRINSIC_NAMES, &p[..4]),
            intrinsics_sigma: s
                .as_ref()
                .map(|s| NamedValues::from_pairs(&INTRINSIC_NAMES, &s[..4])),
            distortion: NamedValues::from_pairs(&names[4..], &p[4..]),
            distortion_sigma: s
                .as_ref()
                .map(|s| NamedValues::from_pairs(&names[4..], &s[4..])),
            extrinsic: Extrinsic::from_pose(&t_ref_cam, ext_sigma),
        });
    }
    for l in &graph.lidars {
        let t = l.t_rig_lidar.unwrap_or(SE3::IDENTITY);
        let s = if l.t_rig_lidar.is_some() {
            sigma(&Key::extrinsic(&l.name)).and_then(|v| v.try_into().ok())
        } else {
            None
        };
        calib.lidars.push(LidarCalib {
            name: l.name.clone(),
            topic: None,
            extrinsic: Extrinsic::from_pose(&t, s),
        });
    }
    for (l, r) in &plan.stereo {
        if graph.cameras.iter().any(|c| &c.name == l) && graph.cameras.iter().any(|c| &c.name == r)
        {
            calib.stereo.push(StereoPair {
                left: l.clone(),
                right: r.clone(),
            });
        }
    }
    // residuals per sensor and factor
    for (ci, c) in graph.cameras.iter().enumerate() {
        let v: Vec<f64> = graph
            .lines
            .iter()
            .zip(&solution.line_rms_px)
            .enumerate()
            .filter(|(i, (o, _))| o.camera == ci && !solution.rejected_lines.contains(i))
            .map(|(_, (_, r))| *r)
            .collect();
        let rejected = solution
            .rejected_lines
            .iter()
            .filter(|&&i| graph.lines[i].camera == ci)
            .count();
        calib.residuals.push(stats(
            &c.name,
            "line reprojection (RMS per line)",
            "px",
            &v,
            rejected as u64,
        ));
    }
    for (li, l) in graph.lidars.iter().enumerate() {
        let v: Vec<f64> = graph
            .planes
            .iter()
            .zip(&solution.plane_abs_m)
            .enumerate()
            .filter(|(i, (o, _))| o.lidar == li && !solution.rejected_planes.contains(i))
            .map(|(_, (_, r))| *r)
            .collect();
        if v.is_empty() {
            continue;
        }
        let rejected = solution
            .rejected_planes
            .iter()
            .filter(|&&i| graph.planes[i].lidar == li)
            .count();
        calib
            .residuals
            .push(stats(&l.name, "point-to-plane", "m", &v, rejected as u64));
    }
    for (l, cert) in &rig_init.certificates {
        warnings.push(format!("lidar `{l}` initialisation: {cert}"));
    }
    for i in &incomplete {
        warnings.push(format!("not estimated: {i}"));
    }
    calib.warnings = warnings.clone();
    calib.solver = Some(SolverStats {
        termination: solution.summary.termination.to_string(),
        iterations: solution.summary.iterations.len() as u32,
        initial_cost: solution.summary.initial_cost,
        final_cost: solution.summary.final_cost,
    });

    let report = summary_text(&calib, stages, solution, truth.as_ref(), &incomplete);
    Ok(Calibration {
        calib,
        incomplete,
        warnings,
        report,
        truth,
        evidence: super::SolveEvidence::default(),
    })
}

fn pm(v: f64, s: Option<f64>, prec: usize) -> String {
    match s {
        Some(s) => format!("{v:.prec$} ± {s:.prec$}"),
        None => format!("{v:.prec$}"),
    }
}

/// The text summary: per sensor every parameter ± σ (and its error against the truth when
/// known), residuals, warnings, the solver's report.
fn summary_text(
    calib: &CalibFile,
    stages: &[CameraStage],
    solution: &GraphSolution,
    truth: Option<&CalibFile>,
    incomplete: &[String],
) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "rig `{}`, reference `{}`", calib.rig, calib.reference);
    for c in &calib.cameras {
        let _ = writeln!(
            s,
            "\n{} ({} {}x{})",
            c.name, c.model, c.resolution[0], c.resolution[1]
        );
        if let Some(st) = stages.iter().find(|st| st.name == c.name) {
            let _ = writeln!(
                s,
                "  views: {} of {} windows matched, own adjustment RMS {:.3} px",
                st.poses.len(),
                st.views_tried,
                st.rms_px
            );
        }
        let tc = truth.and_then(|t| t.camera(&c.name));
        let rows = c
            .intrinsics
            .0
            .iter()
            .map(|(n, v)| {
                (
                    n,
                    *v,
                    c.intrinsics_sigma.as_ref().and_then(|s| s.get(n)),
                    tc.and_then(|t| t.intrinsics.get(n)),
                    "px",
                )
            })
            .chain(c.distortion.0.iter().map(|(n, v)| {
                (
                    n,
                    *v,
                    c.distortion_sigma.as_ref().and_then(|s| s.get(n)),
                    tc.and_then(|t| t.distortion.get(n)),
                    "",
                )
            }));
        for (n, v, sg, tv, unit) in rows {
            let prec = if unit == "px" { 3 } else { 5 };
            let _ = write!(s, "  {n:<3} {:>24} {unit}", pm(v, sg, prec));
            if let Some(t) = tv {
                let e = v - t;
                let _ = write!(s, "   error {e:+.prec$}");
                if let Some(sg) = sg.filter(|x| *x > 0.0) {
                    let _ = write!(s, " ({:.1}σ)", e.abs() / sg);
                }
            }
            let _ = writeln!(s);
        }
        extrinsic_lines(
            &mut s,
            &c.name,
            &calib.reference,
            &c.extrinsic,
            truth.and_then(|t| t.extrinsic(&c.name)),
        );
    }
    for l in &calib.lidars {
        let _ = writeln!(s, "\n{} (lidar)", l.name);
        extrinsic_lines(
            &mut s,
            &l.name,
            &calib.reference,
            &l.extrinsic,
            truth.and_then(|t| t.extrinsic(&l.name)),
        );
    }
    if let (Some(t), [a, b]) = (truth, &calib.cameras[..]) {
        relative_error(&mut s, calib, t, &a.name, &b.name);
    }
    let _ = writeln!(s, "\nresiduals:");
    for r in &calib.residuals {
        let _ = writeln!(
            s,
            "  {:<12} {:<34} n={:<6} RMS {:.4} {u}  median {:.4} {u}  max {:.4} {u}  rejected {}",
            r.sensor,
            r.factor,
            r.count,
            r.rms,
            r.median_abs,
            r.max_abs,
            r.outliers,
            u = r.unit
        );
    }
    if !calib.warnings.is_empty() {
        let _ = writeln!(s, "\nwarnings:");
        for w in &calib.warnings {
            let _ = writeln!(s, "  - {w}");
        }
    }
    if !incomplete.is_empty() {
        let _ = writeln!(
            s,
            "\nINCOMPLETE: {} item(s) could not be estimated (see warnings)",
            incomplete.len()
        );
    }
    let _ = writeln!(s, "\nsolver:\n{}", solution.summary.brief_report());
    s
}

fn extrinsic_lines(
    s: &mut String,
    name: &str,
    reference: &str,
    e: &Extrinsic,
    truth: Option<&Extrinsic>,
) {
    let sx = e.sigma_xyz_m;
    let sr = e.sigma_rot_deg;
    let _ = writeln!(
        s,
        "  T_{reference}_{name}: xyz [{}, {}, {}] m  rpy [{:.4}, {:.4}, {:.4}] deg{}",
        pm(e.xyz_m[0], sx.map(|v| v[0]), 5),
        pm(e.xyz_m[1], sx.map(|v| v[1]), 5),
        pm(e.xyz_m[2], sx.map(|v| v[2]), 5),
        e.rpy_deg[0],
        e.rpy_deg[1],
        e.rpy_deg[2],
        sr.map(|r| format!(" (σ rot [{:.4}, {:.4}, {:.4}] deg)", r[0], r[1], r[2]))
            .unwrap_or_default()
    );
    if let (Some(t), Some(a), Some(b)) = (truth, e.pose(), truth.and_then(|t| t.pose())) {
        let d = b.inverse().compose(&a);
        let _ = t;
        let _ = writeln!(
            s,
            "  error vs truth: rotation {:.4} deg, translation {:.2} mm",
            d.rotation().angle().to_degrees(),
            d.translation().norm() * 1e3
        );
    }
}

fn relative_error(s: &mut String, calib: &CalibFile, truth: &CalibFile, a: &str, b: &str) {
    let rel = |c: &CalibFile| -> Option<SE3> {
        Some(
            c.extrinsic(a)?
                .pose()?
                .inverse()
                .compose(&c.extrinsic(b)?.pose()?),
        )
    };
    if let (Some(x), Some(y)) = (rel(calib), rel(truth)) {
        let d = y.inverse().compose(&x);
        let _ = writeln!(
            s,
            "\nstereo T_{a}_{b}: error vs truth rotation {:.4} deg, translation {:.2} mm",
            d.rotation().angle().to_degrees(),
            d.translation().norm() * 1e3
        );
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::{DVector, Vector2, Vector3, Vector6};

    use super::*;
    use crate::geometry::camera::{CameraModel, CameraModelKind};
    use crate::pipeline::rig_graph::{GraphCamera, LineObs};

    /// One pinhole camera (f = 1000 px, 640×480) seeing a planar target at ~1.5 m in five
    /// views, the model lines `lines` (target frame), 12 points per line with ±0.3 px of
    /// deterministic noise; solved, with the covariance of its intrinsics. `turn` scales the
    /// views' rotations (0: they differ by translation only).
    fn solved_turning(
        lines: &[[Vector3<f64>; 2]],
        turn: f64,
    ) -> (RigGraph, GraphSolution, crate::solve::Covariance) {
        let truth = [1000.0, 1000.0, 320.0, 240.0];
        let cam = CameraModelKind::PinholeNone
            .build(&truth)
            .expect("valid pinhole");
        let mut graph = RigGraph {
            cameras: vec![GraphCamera {
                name: "cam".into(),
                kind: CameraModelKind::PinholeNone,
                params: DVector::from_vec(vec![1010.0, 990.0, 325.0, 236.0]),
                fixed: Vec::new(),
                t_rig_cam: None,
                extrinsic_fixed: false,
            }],
            sigma_px: 0.3,
            loss: (crate::config::LossKind::Trivial, 1.0),
            model_lines: lines.to_vec(),
            ..RigGraph::default()
        };
        let mut k = 0u64;
        for view in 0..5u32 {
            let a = 0.15 * (view as f64 - 2.0);
            let pose = SE3::exp(&Vector6::new(
                0.1 * a,
                -0.05 * a,
                1.5 + 0.2 * a,
                0.3 * a * turn,
                (-0.25 * a + 0.05) * turn + 0.3 * (1.0 - turn),
                0.1 * a * turn,
            ));
            graph.target_poses.insert(view, pose);
            for l in lines {
                let points = (0..12)
                    .filter_map(|i| {
                        let s = i as f64 / 11.0;
                        let p = pose.act(&(l[0] + (l[1] - l[0]) * s));
                        k += 1;
                        let noise = 0.3 * (((k * 7919) % 13) as f64 / 6.0 - 1.0);
                        cam.project(&p).map(|q| q + Vector2::new(noise, -noise))
                    })
                    .collect();
                graph.lines.push(LineObs {
                    camera: 0,
                    view,
                    model: *l,
                    points,
                    sigma_px: None,
                });
            }
        }
        let solution = graph
            .solve(&crate::solve::SolverOptions::default())
            .expect("the synthetic graph solves");
        graph.adopt(&solution);
        let (problem, _, _) = graph.problem_at(&solution).expect("rebuilds");
        let cov = covariance(
            &problem,
            &[Key::intrinsics("cam")],
            &CovarianceOptions::default(),
        )
        .expect("full rank");
        (graph, solution, cov)
    }

    fn solved(lines: &[[Vector3<f64>; 2]]) -> (RigGraph, GraphSolution, crate::solve::Covariance) {
        solved_turning(lines, 1.0)
    }

    fn grid() -> Vec<[Vector3<f64>; 2]> {
        let mut lines = stripes();
        for y in [-0.2, -0.05, 0.1, 0.2] {
            lines.push([Vector3::new(-0.3, y, 0.0), Vector3::new(0.3, y, 0.0)]);
        }
        lines
    }

    /// A near-vertical model line through `(x, 0)`, turned by `tilt_deg`.
    fn vertical(x: f64, tilt_deg: f64) -> [Vector3<f64>; 2] {
        let d = 0.25 * tilt_deg.to_radians().tan();
        [
            Vector3::new(x - d, -0.25, 0.0),
            Vector3::new(x + d, 0.25, 0.0),
        ]
    }

    fn stripes() -> Vec<[Vector3<f64>; 2]> {
        (0..8)
            .map(|i| vertical(-0.28 + 0.08 * i as f64, [-0.5, 0.3, -0.2, 0.5][i % 4]))
            .collect()
    }

    #[test]
    fn near_parallel_lines_warn_that_the_intrinsics_are_weak() {
        let (graph, solution, cov) = solved(&stripes());
        let w = weak_intrinsics_warnings(&graph, &solution, &cov, None);
        assert_eq!(w.len(), 1, "{w:?}");
        assert!(
            w[0].starts_with("camera `cam`: all observed lines are near-parallel"),
            "{w:?}"
        );
        assert!(w[0].contains("σ fy") && w[0].contains("σ cy"), "{w:?}");
    }

    #[test]
    fn a_weak_intrinsics_warning_quotes_the_robust_sigma() {
        let (graph, solution, cov) = solved(&stripes());
        let sigma_fy = |w: &[String]| -> f64 {
            let at = w[0].find("σ fy = ").expect("σ fy quoted") + "σ fy = ".len();
            let rest = &w[0][at..];
            rest[..rest.find(' ').expect("a unit follows")]
                .parse()
                .expect("a number")
        };
        let plain = sigma_fy(&weak_intrinsics_warnings(&graph, &solution, &cov, None));
        let key = Key::intrinsics("cam");
        let doubled = cov.sigma(&key).expect("the camera's block") * 2.0;
        let robust: super::super::cluster_covariance::Sigmas =
            [(key, doubled)].into_iter().collect();
        let w = weak_intrinsics_warnings(&graph, &solution, &cov, Some(&robust));
        assert_eq!(w.len(), 1, "{w:?}");
        let quoted = sigma_fy(&w);
        assert!(
            (quoted / plain - 2.0).abs() < 1e-3,
            "{quoted} px against {plain} px"
        );
    }

    #[test]
    fn crossing_lines_give_no_weak_intrinsics_warning() {
        let (graph, solution, cov) = solved(&grid());
        assert!(weak_intrinsics_warnings(&graph, &solution, &cov, None).is_empty());
    }

    #[test]
    fn a_planar_target_seen_at_one_orientation_warns_of_the_focal_lengths() {
        // the same crossing grid, tilted by 17° but never turned between views
        let (graph, solution, cov) = solved_turning(&grid(), 0.0);
        let w = weak_intrinsics_warnings(&graph, &solution, &cov, None);
        assert_eq!(w.len(), 1, "{w:?}");
        assert!(
            w[0].starts_with(
                "camera `cam`: the focal length trades with the planar target's distance, the \
                 sign of views that barely tilt the target (its plane's normal turns by at most \
                 0."
            ),
            "{w:?}"
        );
        assert!(
            w[0].contains("; fx, fy and cx are weakly observed"),
            "{w:?}"
        );
        // a non-planar target at one orientation: one view fixes K, no such cause
        let mut lines = grid();
        lines.push([Vector3::new(-0.3, -0.2, 0.0), Vector3::new(-0.3, -0.2, 0.3)]);
        lines.push([Vector3::new(0.3, 0.2, 0.0), Vector3::new(0.3, 0.2, 0.3)]);
        let (graph, solution, cov) = solved_turning(&lines, 0.0);
        let w = weak_intrinsics_warnings(&graph, &solution, &cov, None);
        assert!(w.iter().all(|w| !w.contains("barely tilt")), "{w:?}");
    }

    #[test]
    fn coplanarity_of_model_lines() {
        assert!(lines_coplanar(&grid()));
        let mut lines = grid();
        lines.push([Vector3::zeros(), Vector3::new(0.0, 0.0, 0.1)]);
        assert!(!lines_coplanar(&lines));
    }
}
