//! Initial poses of every sensor in the reference frame, from the per-camera results.
//!
//! - Cameras: the camera with the most views is the anchor. Every other camera's pose relative
//!   to it comes from the views both saw, `T_anchor_cam = T_anchor_target · S · T_cam_target⁻¹`,
//!   with the target symmetry `S` per view chosen by consensus (the candidate agreed with by
//!   the most views, then the rotation mean and translation mean of the agreeing ones).
//! - Lidars: the target faces of the scans taken at the views, against the anchor camera's
//!   target poses, registered without a guess by the certified SDP (`init::solve_pose_sdp`);
//!   the certificate goes into the summary.
//! - The reference: when it is a lidar, `T_ref_anchor = T_anchor_lidar⁻¹`; when it is a camera,
//!   the chain through the anchor.

use std::collections::BTreeMap;

use nalgebra::{Matrix3, Vector3};

use super::CameraStage;
use super::lidar_views::LidarTargetView;
use super::rig_graph::{PlaneObs, RigGraph};
use super::symmetry::pose_distance;
use crate::geometry::{SE3, SO3};
use crate::init::{PoseTerms, solve_pose_sdp};
use crate::lidar::target_faces::TargetShape as LidarShape;
use crate::plan::Plan;

/// What [`initialise_rig`] found.
#[derive(Clone, Debug, Default)]
pub struct RigInit {
    /// `T_ref_sensor` of every sensor that could be placed: relative to the plan's reference,
    /// or to [`frame`](Self::frame) when that could not be placed.
    pub t_ref_sensor: BTreeMap<String, SE3>,
    /// The camera every pose is relative to when the plan's reference could not be placed
    /// (a lidar that never saw the target); `None` when the poses are relative to the
    /// reference. The calib file then names this camera as its reference.
    pub frame: Option<String>,
    /// `T_ref_target` per view.
    pub t_ref_target: BTreeMap<u32, SE3>,
    /// Per `(camera, view)`: index of the symmetry that maps the camera's target frame onto
    /// the shared one.
    pub symmetry: BTreeMap<(String, u32), usize>,
    /// `(camera, view)`s whose target pose disagrees with the other cameras' at the same
    /// view: a wrong match, left out of the joint solve.
    pub excluded: std::collections::BTreeSet<(String, u32)>,
    /// Per-view details for `-v`.
    pub details: Vec<String>,
    /// Per lidar: the SDP certificate in words.
    pub certificates: Vec<(String, String)>,
    /// One line for the progress output.
    pub summary: String,
}

impl RigInit {
    /// The sensor every pose is relative to: [`frame`](Self::frame) when the plan's
    /// `reference` could not be placed, else `reference` itself.
    pub fn frame_or<'a>(&'a self, reference: &'a str) -> &'a str {
        self.frame.as_deref().unwrap_or(reference)
    }
}

/// Rotation mean (chordal, projected back onto SO(3)) and translation mean.
fn mean_pose(poses: &[SE3]) -> Option<SE3> {
    if poses.is_empty() {
        return None;
    }
    let mut m = Matrix3::zeros();
    let mut t = Vector3::zeros();
    for p in poses {
        m += p.rotation().matrix();
        t += p.translation();
    }
    let svd = m.svd(true, true);
    let (u, vt) = (svd.u?, svd.v_t?);
    let mut d = Matrix3::identity();
    d[(2, 2)] = (u * vt).determinant().signum();
    let r = SO3::from_matrix(&(u * d * vt))?;
    Some(SE3::from_parts(r, t / poses.len() as f64))
}

/// `T_anchor_cam` from the common views, with the per-view symmetry choice.
/// Per-view relative poses carry the single-camera depth error (≈ 1 % of the distance), so
/// views agree when within 3° of rotation plus translation at 1° per 1.7 cm. `guess` (the rig
/// file's extrinsic guesses) joins the candidates as a seed.
fn relative_pose(
    anchor: &CameraStage,
    cam: &CameraStage,
    symmetries: &[SE3],
    guess: Option<SE3>,
) -> Option<(SE3, BTreeMap<u32, usize>, usize)> {
    let mut cands: Vec<(u32, usize, SE3)> = Vec::new();
    for (v, t_a) in &anchor.poses {
        let Some(t_c) = cam.poses.get(v) else {
            continue;
        };
        for (k, s) in symmetries.iter().enumerate() {
            cands.push((*v, k, t_a.compose(s).compose(&t_c.inverse())));
        }
    }
    let agree = |x: &SE3| -> Vec<(u32, usize, SE3)> {
        let mut best: BTreeMap<u32, (f64, usize, SE3)> = BTreeMap::new();
        for (v, k, y) in &cands {
            let d = pose_distance(x, y, 1.0);
            if d < 3f64.to_radians() && best.get(v).is_none_or(|b| d < b.0) {
                best.insert(*v, (d, *k, *y));
            }
        }
        best.into_iter().map(|(v, (_, k, y))| (v, k, y)).collect()
    };
    let (_, best) = cands
        .iter()
        .map(|(_, _, x)| *x)
        .chain(guess)
        .map(|x| agree(&x))
        .enumerate()
        .max_by(|a, b| a.1.len().cmp(&b.1.len()).then(b.0.cmp(&a.0)))?;
    let poses: Vec<SE3> = best.iter().map(|(_, _, p)| *p).collect();
    let mean = mean_pose(&poses)?;
    // once more around the mean, which is better than any single view
    let best = agree(&mean);
    let poses: Vec<SE3> = best.iter().map(|(_, _, p)| *p).collect();
    let mean = mean_pose(&poses)?;
    let syms = best.iter().map(|(v, k, _)| (*v, *k)).collect();
    Some((mean, syms, best.len()))
}

/// The target-frame faces a lidar face can be: for a box the six faces, for a board its
/// two sides.
fn candidate_planes(shape: &LidarShape) -> Vec<crate::lidar::plane::Plane> {
    let mut out = Vec::new();
    for axis in 0..3 {
        for sign in [-1.0, 1.0] {
            let mut vp = Vector3::zeros();
            vp[axis] = sign;
            if let Some(p) = shape.face_plane(axis, &vp) {
                out.push(p);
            }
        }
    }
    out
}

/// The target-frame plane of a lidar face: with a pose estimate `t_target_lidar`, the
/// candidate face its points fit best (mean |distance| under 5 cm, else none); without one,
/// the face on the lidar's size-based axis on the side facing `viewpoint`.
pub fn face_plane_for(
    face: &super::lidar_views::LidarFace,
    shape: &LidarShape,
    t_target_lidar: Option<&SE3>,
    viewpoint: &Vector3<f64>,
) -> Option<crate::lidar::plane::Plane> {
    let Some(t) = t_target_lidar else {
        return shape.face_plane(face.normal_axis, viewpoint);
    };
    let step = (face.points.len() / 50).max(1);
    let pts: Vec<Vector3<f64>> = face.points.iter().step_by(step).map(|p| t.act(p)).collect();
    candidate_planes(shape)
        .into_iter()
        .map(|pl| {
            let m = pts
                .iter()
                .map(|q| (pl.normal.dot(q) + pl.d).abs())
                .sum::<f64>()
                / pts.len().max(1) as f64;
            (m, pl)
        })
        .filter(|(m, _)| *m < 0.05)
        .min_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, pl)| pl)
}

/// Target planes of a view in the frame of a camera at `t_cam_target`, with the lidar's
/// faces: point-to-plane terms for the SDP. `t_cam_lidar`, when known, associates each lidar
/// face with the model face it fits.
fn add_view_terms(
    terms: &mut PoseTerms,
    view: &LidarTargetView,
    t_cam_target: &SE3,
    shape: &LidarShape,
    t_cam_lidar: Option<&SE3>,
    weight: f64,
    max_points: usize,
) {
    let viewpoint = t_cam_target.inverse().act(&Vector3::zeros());
    let t_target_lidar = t_cam_lidar.map(|t| t_cam_target.inverse().compose(t));
    for f in &view.faces {
        let Some(plane) = face_plane_for(f, shape, t_target_lidar.as_ref(), &viewpoint) else {
            continue;
        };
        let n_c = t_cam_target.rotation().act(&plane.normal);
        let d_c = plane.d - n_c.dot(t_cam_target.translation());
        let step = (f.points.len() / max_points.max(1)).max(1);
        for p in f.points.iter().step_by(step) {
            terms.add_point_to_plane(p, &n_c, d_c, weight);
        }
    }
}

/// Places every sensor (see the module documentation). Problems go to `incomplete` /
/// `warnings`.
#[allow(clippy::too_many_arguments)]
pub fn initialise_rig(
    plan: &Plan,
    stages: &[CameraStage],
    symmetries: &[SE3],
    lidar_views: &BTreeMap<(usize, usize), Vec<LidarTargetView>>,
    view_lidar: &BTreeMap<u32, (usize, usize, usize)>,
    shape: Option<&LidarShape>,
    incomplete: &mut Vec<String>,
    warnings: &mut Vec<String>,
) -> RigInit {
    let mut out = RigInit::default();
    let Some(anchor) = stages
        .iter()
        .max_by(|a, b| a.poses.len().cmp(&b.poses.len()).then(b.name.cmp(&a.name)))
    else {
        return out;
    };
    let guess = |name: &str| plan.guessed_pose(name);
    // cameras relative to the anchor
    let mut t_anchor: BTreeMap<String, SE3> = BTreeMap::new();
    t_anchor.insert(anchor.name.clone(), SE3::IDENTITY);
    for v in anchor.poses.keys() {
        out.symmetry.insert((anchor.name.clone(), *v), 0);
    }
    let mut parts = vec![];
    for s in stages.iter().filter(|s| s.name != anchor.name) {
        let rel_guess = guess(&anchor.name)
            .zip(guess(&s.name))
            .map(|(a, b)| a.inverse().compose(&b));
        match relative_pose(anchor, s, symmetries, rel_guess) {
            Some((t, syms, n)) if n >= 2 => {
                parts.push(format!("{}↔{} from {n} common views", anchor.name, s.name));
                for (v, t_a) in &anchor.poses {
                    let Some(t_c) = s.poses.get(v) else { continue };
                    let (k, d) = (0..symmetries.len())
                        .map(|k| {
                            let rel = t_a.compose(&symmetries[k]).compose(&t_c.inverse());
                            (k, pose_distance(&t, &rel, 1.0))
                        })
                        .min_by(|a, b| a.1.total_cmp(&b.1))
                        .expect("the identity is always a symmetry");
                    out.details.push(format!(
                        "{} view {v}: relative pose {:.2}° (1 m = 1 rad) from {}↔{}'s consensus \
                         (symmetry {k}){}",
                        s.name,
                        d.to_degrees(),
                        anchor.name,
                        s.name,
                        if syms.contains_key(v) {
                            ""
                        } else {
                            ": disagrees"
                        }
                    ));
                }
                t_anchor.insert(s.name.clone(), t);
                for (v, k) in syms {
                    out.symmetry.insert((s.name.clone(), v), k);
                }
            }
            _ => incomplete.push(format!(
                "camera `{}`: fewer than 2 views in common with `{}` agree on their relative \
                 pose, so it cannot be placed in the rig",
                s.name, anchor.name
            )),
        }
    }
    // lidars relative to the anchor, by the SDP
    for (li, l) in plan.lidars.iter().enumerate() {
        let Some(shape) = shape else { break };
        let build = |est: Option<&SE3>| {
            let mut terms = PoseTerms::new();
            let mut n_views = 0;
            for (view, &(lj, cc, i)) in view_lidar {
                if lj != li {
                    continue;
                }
                let (Some(t_a_target), Some(lv)) = (
                    anchor.poses.get(view),
                    lidar_views.get(&(lj, cc)).and_then(|v| v.get(i)),
                ) else {
                    continue;
                };
                add_view_terms(&mut terms, lv, t_a_target, shape, est, 1e4, 200);
                n_views += 1;
            }
            (terms, n_views)
        };
        // RMS point-to-plane distance of a pose (weights are 1e4 = 1/(1 cm)²)
        let rms = |terms: &PoseTerms, t: &SE3| {
            let r = nalgebra::Rotation3::from_matrix_unchecked(t.rotation().matrix());
            let n = terms.plane_terms().max(1) as f64;
            (terms.cost(&r, t.translation()).max(0.0) / n / 1e4).sqrt()
        };
        // faces are associated by their size and the side facing the camera first, or by the
        // rig file's guesses when both exist; then once more with the SDP's own estimate
        let guessed = guess(&anchor.name)
            .zip(guess(&l.name))
            .map(|(a, b)| a.inverse().compose(&b));
        let mut est = guessed;
        let mut result = None;
        for _round in 0..2 {
            let (terms, n_views) = build(est.as_ref());
            if n_views == 0 || terms.plane_terms() < 6 {
                break;
            }
            match solve_pose_sdp(&terms) {
                Ok(sdp) => {
                    let t = SE3::from_parts(SO3::from_rotation(&sdp.rotation), sdp.translation);
                    let cert = format!(
                        "{}, RMS {:.1} mm over {} points",
                        sdp.certificate,
                        rms(&terms, &t) * 1e3,
                        terms.plane_terms()
                    );
                    est = Some(t);
                    result = Some(Ok((t, cert, n_views)));
                }
                Err(e) => {
                    result = Some(Err(e));
                    break;
                }
            }
        }
        // a lidar that was searched for the target and found it in no scan has been
        // reported so already
        let mine = || lidar_views.iter().filter(|((lj, _), _)| *lj == li);
        let found_none = mine().next().is_some() && mine().all(|(_, v)| v.is_empty());
        match result {
            None if found_none => {}
            None => incomplete.push(format!(
                "lidar `{}`: no view where both it and camera `{}` saw the target",
                l.name, anchor.name
            )),
            Some(Ok((t_anchor_lidar, cert, n_views))) => {
                parts.push(format!(
                    "{}→{} SDP over {n_views} views: {cert}",
                    l.name, anchor.name
                ));
                out.certificates.push((l.name.clone(), cert));
                t_anchor.insert(l.name.clone(), t_anchor_lidar);
            }
            Some(Err(e)) => incomplete.push(format!("lidar `{}`: SDP initialisation: {e}", l.name)),
        }
    }
    // into the reference frame; when the reference could not be placed, the anchor's frame
    // is the rig frame (and the views are placed in it all the same)
    let t_ref_anchor = match t_anchor.get(&plan.reference) {
        Some(t_anchor_ref) => t_anchor_ref.inverse(),
        None => {
            warnings.push(format!(
                "the reference `{}` could not be placed; poses are relative to `{}`, the \
                 calib file's reference",
                plan.reference, anchor.name
            ));
            out.frame = Some(anchor.name.clone());
            SE3::IDENTITY
        }
    };
    for (name, t) in &t_anchor {
        out.t_ref_sensor
            .insert(name.clone(), t_ref_anchor.compose(t));
    }
    // target poses: from the anchor where it saw the view, else from another placed camera
    for (v, t) in &anchor.poses {
        out.t_ref_target.insert(*v, t_ref_anchor.compose(t));
    }
    for s in stages.iter().filter(|s| s.name != anchor.name) {
        let Some(t_ref_cam) = out.t_ref_sensor.get(&s.name).copied() else {
            continue;
        };
        for (v, t_cam_target) in &s.poses {
            if out.symmetry.contains_key(&(s.name.clone(), *v)) {
                continue; // chosen by the consensus
            }
            let placed = |k: usize| t_ref_cam.compose(t_cam_target).compose(&symmetries[k]);
            // the shared pose of this view, or of the nearest view in time (views are
            // numbered in time order and the target moves little between them)
            let near = out.t_ref_target.get(v).copied().or_else(|| {
                out.t_ref_target
                    .iter()
                    .min_by_key(|(w, _)| w.abs_diff(*v))
                    .map(|(_, t)| *t)
            });
            let Some(near) = near else {
                out.symmetry.insert((s.name.clone(), *v), 0);
                out.t_ref_target.insert(*v, placed(0));
                continue;
            };
            let (k, d) = (0..symmetries.len())
                .map(|k| (k, pose_distance(&near, &placed(k), 1.0)))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .expect("the identity is always a symmetry");
            if out.t_ref_target.contains_key(v) {
                // a view both saw that disagrees with the consensus: this camera's
                // match there is wrong, its lines stay out of the joint solve
                if d > 3f64.to_radians() {
                    out.excluded.insert((s.name.clone(), *v));
                    continue;
                }
            } else {
                out.t_ref_target.insert(*v, placed(k));
            }
            out.symmetry.insert((s.name.clone(), *v), k);
        }
    }
    let n_excluded = out.excluded.len();
    if n_excluded > 0 {
        parts.push(format!(
            "{n_excluded} camera view(s) disagree with the stereo consensus and are left out"
        ));
    }
    out.summary = if parts.is_empty() {
        format!("rig: {} placed", anchor.name)
    } else {
        format!("rig: {}", parts.join("; "))
    };
    out
}

/// Lidar points of the target faces at each view, against the face of the shared target that
/// faces the lidar (chosen with the current poses), at most `per_face` points per face.
pub fn add_plane_observations(
    graph: &mut RigGraph,
    plan: &Plan,
    lidar_views: &BTreeMap<(usize, usize), Vec<LidarTargetView>>,
    view_lidar: &BTreeMap<u32, (usize, usize, usize)>,
    shape: Option<&LidarShape>,
    per_face: usize,
) {
    let Some(shape) = shape else { return };
    for (view, &(li, cc, i)) in view_lidar {
        let Some(t_ref_target) = graph.target_poses.get(view).copied() else {
            continue;
        };
        let name = &plan.lidars[li].name;
        let Some(gl) = graph.lidars.iter().position(|l| &l.name == name) else {
            continue;
        };
        let t_ref_lidar = graph.lidars[gl].t_rig_lidar.unwrap_or(SE3::IDENTITY);
        let Some(lv) = lidar_views.get(&(li, cc)).and_then(|v| v.get(i)) else {
            continue;
        };
        let viewpoint = t_ref_target.inverse().act(t_ref_lidar.translation());
        let t_target_lidar = t_ref_target.inverse().compose(&t_ref_lidar);
        for f in &lv.faces {
            let Some(plane) = face_plane_for(f, shape, Some(&t_target_lidar), &viewpoint) else {
                continue;
            };
            let step = (f.points.len() / per_face.max(1)).max(1);
            for p in f.points.iter().step_by(step) {
                graph.planes.push(PlaneObs {
                    lidar: gl,
                    view: *view,
                    point: *p,
                    normal: plane.normal,
                    d: plane.d,
                });
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mean_pose_of_a_symmetric_spread_is_the_centre() {
        let c = SE3::from_xyz_rpy_deg([0.1, 0.2, 0.3], [10.0, -5.0, 30.0]);
        let d = |x: f64| SE3::from_xyz_rpy_deg([x, 0.0, 0.0], [x * 10.0, 0.0, 0.0]);
        let poses = [c.compose(&d(0.01)), c.compose(&d(-0.01))];
        let m = mean_pose(&poses).expect("two poses");
        assert!(pose_distance(&m, &c, 1.0) < 1e-6, "{m:?}");
        assert!(mean_pose(&[]).is_none());
    }
}
