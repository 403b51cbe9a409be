//! The pairwise sequence a joint solve is compared with: each camera's own bundle adjustment
//! (intrinsics and per-view poses), the stereo poses from those per-view poses (the camera
//! consensus of `rig_init`), the lidar from the certified SDP, then one lidar–camera
//! Levenberg–Marquardt per camera with that camera held fixed (its intrinsics and its own
//! per-view target poses as the start; the poses stay free so the lidar's planes and the
//! camera's lines meet). It reuses the joint solve's stages and graph builder, so the two
//! differ only in what is solved together.

use std::collections::BTreeMap;

use super::lidar_views::LidarTargetView;
use super::rig_graph::{GraphCamera, GraphLidar, LineObs, RigGraph};
use super::{CameraStage, PipelineError, PipelineOptions, Progress, rig_init, solver_options};
use crate::config::RigFile;
use crate::geometry::SE3;
use crate::init::target_model::TargetModel;
use crate::lidar::target_faces::TargetShape as LidarShape;
use crate::plan::Plan;

/// What the pairwise sequence estimated.
#[derive(Clone, Debug, Default)]
pub struct Sequential {
    /// Per `(camera, lidar)`: `T_cam_lidar` after the pairwise lidar–camera solve.
    pub t_cam_lidar: BTreeMap<(String, String), SE3>,
}

/// What [`pairwise`] needs from the pipeline's stages.
pub struct SequentialInputs<'a> {
    /// The plan.
    pub plan: &'a Plan,
    /// Every camera's own adjustment.
    pub stages: &'a [CameraStage],
    /// `T_ref_sensor` after the consensus and the SDP.
    pub t_ref_init: &'a BTreeMap<String, SE3>,
    /// The target model.
    pub model: &'a TargetModel,
    /// Lidar target views per `(lidar, capture)`.
    pub lidar_views: &'a BTreeMap<(usize, usize), Vec<LidarTargetView>>,
    /// Per view: `(lidar, capture, lidar view)`.
    pub view_lidar: &'a BTreeMap<u32, (usize, usize, usize)>,
    /// The lidar-side target shape.
    pub shape: Option<&'a LidarShape>,
    /// Pipeline options (noise, points per face).
    pub options: &'a PipelineOptions,
    /// The rig file (loss, solver options).
    pub rig: &'a RigFile,
}

/// The lidar–camera solves of the sequence, one per camera × lidar pair placed by the SDP.
pub fn pairwise(
    inputs: &SequentialInputs<'_>,
    progress: &dyn Progress,
) -> Result<Sequential, PipelineError> {
    let mut out = Sequential::default();
    for lidar in &inputs.plan.lidars {
        for s in inputs
            .stages
            .iter()
            .filter(|s| lidar.cameras.contains(&s.name))
        {
            let (Some(t_ref_cam), Some(t_ref_lidar)) = (
                inputs.t_ref_init.get(&s.name),
                inputs.t_ref_init.get(&lidar.name),
            ) else {
                continue;
            };
            progress.stage(&format!("pairwise {}–{}", s.name, lidar.name), None);
            let t = pair_solve(
                inputs,
                s,
                &lidar.name,
                t_ref_cam.inverse().compose(t_ref_lidar),
            )?;
            progress.finish(&format!("pairwise {}–{}: solved", s.name, lidar.name));
            out.t_cam_lidar
                .insert((s.name.clone(), lidar.name.clone()), t);
        }
    }
    Ok(out)
}

/// One lidar–camera solve in the camera's frame: camera intrinsics held, `T_cam_lidar` and the
/// camera's per-view target poses free, the camera's lines and the lidar's target planes.
fn pair_solve(
    inputs: &SequentialInputs<'_>,
    stage: &CameraStage,
    lidar: &str,
    t_cam_lidar: SE3,
) -> Result<SE3, PipelineError> {
    let o = inputs.options;
    let mut graph = RigGraph {
        cameras: vec![GraphCamera {
            name: stage.name.clone(),
            kind: stage.kind,
            params: stage.params.clone(),
            fixed: (0..stage.params.len()).collect(),
            t_rig_cam: None,
            extrinsic_fixed: false,
        }],
        lidars: vec![GraphLidar {
            name: lidar.to_string(),
            t_rig_lidar: Some(t_cam_lidar),
            extrinsic_fixed: false,
        }],
        target_poses: stage.poses.clone(),
        sigma_px: o.sigma_px,
        sigma_m: o.sigma_m,
        loss: (inputs.rig.solve.loss_kind(), inputs.rig.solve.loss_scale()),
        model_lines: inputs.model.lines.clone(),
        ..RigGraph::default()
    };
    for (view, j, pts) in &stage.lines {
        graph.lines.push(LineObs {
            camera: 0,
            view: *view,
            model: inputs.model.lines[*j],
            points: pts.clone(),
            sigma_px: None,
        });
    }
    rig_init::add_plane_observations(
        &mut graph,
        inputs.plan,
        inputs.lidar_views,
        inputs.view_lidar,
        inputs.shape,
        o.points_per_face,
    );
    let solution = graph.solve(&solver_options(inputs.rig))?;
    graph.adopt(&solution);
    Ok(graph.lidars[0].t_rig_lidar.unwrap_or(t_cam_lidar))
}
