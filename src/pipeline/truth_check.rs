//! For simulated rigs: is the estimate's error noise, or a bias the solver cannot see?
//!
//! The joint graph is solved once more with every calibration variable held at the
//! simulator's truth and only the per-view target poses free, over the same observations
//! (same outliers rejected). If the cost at the truth is well below the estimate's, the
//! solver stopped short of the optimum; if it is well above, the measurements themselves
//! pull the optimum away from the truth (a bias in detection, matching or modelling), and no
//! solver setting can fix it. Either way the user of a simulated rig learns which it is.

use std::collections::BTreeMap;

use nalgebra::DVector;

use super::PipelineError;
use super::rig_graph::{GraphSolution, RigGraph};
use crate::report::calib_file::CalibFile;
use crate::solve::SolverOptions;

/// Costs of the same observations at the estimate and at the truth.
#[derive(Clone, Debug)]
pub struct TruthCheck {
    /// Final cost of the joint solve.
    pub cost_at_estimate: f64,
    /// Cost with every calibration variable at the truth, target poses refit.
    pub cost_at_truth: f64,
    /// Line residual RMS at the truth, px (kept lines).
    pub line_rms_at_truth_px: f64,
}

impl TruthCheck {
    /// One line for the summary.
    pub fn describe(&self) -> String {
        // relative change of the cost from the estimate to the truth (the costs can be
        // negative with mutual-information terms, so not their ratio)
        let rel = (self.cost_at_truth - self.cost_at_estimate)
            / self.cost_at_estimate.abs().max(f64::MIN_POSITIVE);
        let verdict = if rel < -0.01 {
            "the solver stopped short of the optimum"
        } else if rel > 0.2 {
            "the measurements pull the optimum away from the truth (a bias, not noise)"
        } else {
            "the estimate's error is what the measurement noise allows"
        };
        format!(
            "truth check: cost {:.6e} at the estimate, {:.6e} at the truth with target poses \
             refit ({:+.1} %, line RMS {:.3} px at the truth): {verdict}",
            self.cost_at_estimate,
            self.cost_at_truth,
            rel * 100.0,
            self.line_rms_at_truth_px
        )
    }
}

/// Solves `graph`'s observations (those kept by `solution`) with the calibration at `truth`;
/// `None` when the truth lacks a sensor of the graph or its parameters.
pub fn truth_check(
    graph: &RigGraph,
    solution: &GraphSolution,
    truth: &CalibFile,
    options: &SolverOptions,
) -> Result<Option<TruthCheck>, PipelineError> {
    let mut g = graph.clone();
    let t_ref = |name: &str| truth.extrinsic(name).and_then(|e| e.pose());
    for c in &mut g.cameras {
        let Some(tc) = truth.camera(&c.name) else {
            return Ok(None);
        };
        let mut params = DVector::zeros(c.params.len());
        for (i, n) in c.kind.param_names().iter().enumerate() {
            params[i] = match tc.intrinsics.get(n).or_else(|| tc.distortion.get(n)) {
                Some(v) => v,
                None => return Ok(None),
            };
        }
        c.params = params;
        c.fixed = (0..c.params.len()).collect();
        if c.t_rig_cam.is_some() {
            let Some(t) = t_ref(&c.name) else {
                return Ok(None);
            };
            c.t_rig_cam = Some(t);
        }
        c.extrinsic_fixed = true;
    }
    for l in &mut g.lidars {
        if l.t_rig_lidar.is_some() {
            let Some(t) = t_ref(&l.name) else {
                return Ok(None);
            };
            l.t_rig_lidar = Some(t);
        }
        l.extrinsic_fixed = true;
    }
    let (skip_l, skip_p) = g.rejected_masks(solution);
    let at_truth = g.solve_kept(&skip_l, &skip_p, options)?;
    let kept: Vec<f64> = at_truth
        .line_rms_px
        .iter()
        .filter(|r| r.is_finite())
        .map(|r| r * r)
        .collect();
    Ok(Some(TruthCheck {
        cost_at_estimate: solution.summary.final_cost,
        cost_at_truth: at_truth.summary.final_cost,
        line_rms_at_truth_px: (kept.iter().sum::<f64>() / kept.len().max(1) as f64).sqrt(),
    }))
}

/// Per view of one camera: the error of its target pose `T_cam_target` against the
/// simulator's truth at the view instant, up to the target's symmetries, as
/// `(view, rotation deg, translation m)`. Empty when the truth does not know the camera.
pub fn view_pose_errors(
    truth: &crate::sim::truth::Truth,
    camera: &str,
    poses: &BTreeMap<u32, crate::geometry::SE3>,
    instants_ns: &BTreeMap<u32, i64>,
    symmetries: &[crate::geometry::SE3],
) -> Vec<(u32, f64, f64)> {
    use crate::geometry::SE3;
    let Some(cam) = truth.sensor(camera) else {
        return Vec::new();
    };
    let t_cam_ref = SE3::from_isometry(&cam.t_ref_sensor.inverse());
    poses
        .iter()
        .filter_map(|(v, est)| {
            let t = *instants_ns.get(v)? as f64 * 1e-9;
            let tru = t_cam_ref.compose(&SE3::from_isometry(&truth.t_ref_target(t)));
            symmetries
                .iter()
                .map(|s| {
                    let d = tru.inverse().compose(&est.compose(s));
                    (d.rotation().angle().to_degrees(), d.translation().norm())
                })
                .min_by(|a, b| (a.0 + 57.3 * a.1).total_cmp(&(b.0 + 57.3 * b.1)))
                .map(|(r, m)| (*v, r, m))
        })
        .collect()
}
