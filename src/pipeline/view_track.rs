//! One camera's view poses must form a smooth track in time: the rig moves smoothly past the
//! target, so the camera's pose in the target frame changes little between neighbouring
//! views. A view matched to the target with a wrong assignment still fits its own lines (each
//! view has its own pose in the camera's adjustment), but its pose jumps away from its
//! neighbours'. This module finds the largest set of views linked by plausible steps (up to
//! the target's symmetries, which relabel the same physical pose) and predicts the pose at a
//! time from the track, so the other views can be matched again near it or left out.
//!
//! Poses are compared as `T_target_cam` (the camera in the target frame): a camera turning
//! about its own centre then moves by its rotation only, while `T_cam_target` would also swing
//! the target's position by the rotation times the distance.

use std::collections::{BTreeMap, BTreeSet};

use super::symmetry::pose_distance;
use crate::geometry::SE3;

/// How far a camera may move between two views `dt_s` apart and still be on one track, in
/// the units of [`distance_up_to_symmetry`] (1 m = 1 rad): 0.2 plus 0.4 per second, at most
/// 0.6 — a hand-held or vehicle sweep turns by up to ~20°/s and moves up to ~0.4 m/s past a
/// target, while a wrong match is off by tens of degrees or metres.
pub fn max_step(dt_s: f64) -> f64 {
    (0.2 + 0.4 * dt_s.abs()).min(0.6)
}

/// `b` relabelled by the symmetry that brings it closest to `a`.
pub fn align_to(a: &SE3, b: &SE3, symmetries: &[SE3]) -> SE3 {
    symmetries
        .iter()
        .map(|s| b.compose(s))
        .min_by(|x, y| {
            pose_distance(&a.inverse(), &x.inverse(), 1.0).total_cmp(&pose_distance(
                &a.inverse(),
                &y.inverse(),
                1.0,
            ))
        })
        .unwrap_or(*b)
}

/// Distance between two `T_cam_target` poses up to the target's symmetries, compared as
/// camera poses in the target frame (1 m counts as 1 rad).
pub fn distance_up_to_symmetry(a: &SE3, b: &SE3, symmetries: &[SE3]) -> f64 {
    pose_distance(&a.inverse(), &align_to(a, b, symmetries).inverse(), 1.0)
}

/// The largest set of views connected by steps within [`max_step`] of their time gap,
/// between each view and the next `reach` views in time. `poses` are `(t_ns, T_cam_target)`
/// per view. Ties go to the set with the earliest view.
pub fn consistent_views(
    poses: &BTreeMap<u32, (i64, SE3)>,
    symmetries: &[SE3],
    reach: usize,
) -> BTreeSet<u32> {
    let mut views: Vec<(u32, i64, SE3)> = poses.iter().map(|(v, (t, p))| (*v, *t, *p)).collect();
    views.sort_by_key(|v| (v.1, v.0));
    let mut parent: Vec<usize> = (0..views.len()).collect();
    fn root(parent: &mut [usize], mut i: usize) -> usize {
        while parent[i] != i {
            parent[i] = parent[parent[i]];
            i = parent[i];
        }
        i
    }
    for i in 0..views.len() {
        for j in i + 1..(i + 1 + reach).min(views.len()) {
            let dt = (views[j].1 - views[i].1) as f64 * 1e-9;
            let d = distance_up_to_symmetry(&views[i].2, &views[j].2, symmetries);
            if d < max_step(dt) {
                let (a, b) = (root(&mut parent, i), root(&mut parent, j));
                if a != b {
                    parent[a.max(b)] = a.min(b);
                }
            }
        }
    }
    let mut sizes: BTreeMap<usize, usize> = BTreeMap::new();
    for i in 0..views.len() {
        *sizes.entry(root(&mut parent, i)).or_default() += 1;
    }
    let Some((&best, _)) = sizes.iter().max_by(|a, b| a.1.cmp(b.1).then(b.0.cmp(a.0))) else {
        return BTreeSet::new();
    };
    (0..views.len())
        .filter(|&i| root(&mut parent, i) == best)
        .map(|i| views[i].0)
        .collect()
}

/// The pose of the track at `t_ns`: interpolated between the nearest views before and after
/// it, else extrapolated at constant velocity from the two nearest on one side (at most one
/// gap ahead), else the one view's pose. `track` is `(t_ns, T_cam_target)`, any order.
pub fn predict(track: &[(i64, SE3)], t_ns: i64, symmetries: &[SE3]) -> Option<SE3> {
    let mut before: Vec<&(i64, SE3)> = track.iter().filter(|(t, _)| *t <= t_ns).collect();
    let mut after: Vec<&(i64, SE3)> = track.iter().filter(|(t, _)| *t > t_ns).collect();
    before.sort_by_key(|(t, _)| std::cmp::Reverse(*t));
    after.sort_by_key(|(t, _)| *t);
    let between = |a: &(i64, SE3), b: &(i64, SE3)| -> SE3 {
        let f = (t_ns - a.0) as f64 / (b.0 - a.0) as f64;
        let b_pose = align_to(&a.1, &b.1, symmetries);
        SE3::interpolate(&a.1.inverse(), &b_pose.inverse(), f.clamp(-1.0, 2.0)).inverse()
    };
    match (before.first(), after.first()) {
        (Some(a), _) if a.0 == t_ns => Some(a.1),
        (Some(a), Some(b)) => Some(between(a, b)),
        (Some(a), None) => Some(match before.get(1) {
            Some(a0) if a0.0 < a.0 => between(a0, a),
            _ => a.1,
        }),
        (None, Some(b)) => Some(match after.get(1) {
            Some(b1) if b1.0 > b.0 => between(b, b1),
            _ => b.1,
        }),
        (None, None) => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A camera 2 m in front of the target turning about its own centre by `deg` degrees.
    fn turned(deg: f64) -> SE3 {
        SE3::from_xyz_rpy_deg([0.0; 3], [0.0, deg, 0.0])
            .inverse()
            .compose(&SE3::from_xyz_rpy_deg([0.0, 0.0, 2.0], [0.0; 3]))
    }

    #[test]
    fn a_wrong_pose_in_a_smooth_track_is_left_out_and_symmetric_relabelling_is_not() {
        let flip = SE3::from_xyz_rpy_deg([0.0; 3], [180.0, 0.0, 0.0]);
        let syms = [SE3::IDENTITY, flip];
        let mut poses = BTreeMap::new();
        for v in 0..8u32 {
            let p = turned(2.0 * v as f64);
            // view 3 carries the same physical pose relabelled by the flip
            let p = if v == 3 { p.compose(&flip) } else { p };
            poses.insert(v, (v as i64 * 500_000_000, p));
        }
        // view 5: a wrong match, 40° away
        poses.insert(
            5,
            (
                2_500_000_000,
                SE3::from_xyz_rpy_deg([0.0, 0.3, 2.0], [40.0, 0.0, 0.0]),
            ),
        );
        let good = consistent_views(&poses, &syms, 2);
        assert_eq!(good, [0, 1, 2, 3, 4, 6, 7].into_iter().collect());
        // without the symmetry, view 3 is a jump too
        let good = consistent_views(&poses, &[SE3::IDENTITY], 2);
        assert!(!good.contains(&3) && !good.contains(&5), "{good:?}");
    }

    #[test]
    fn a_turn_about_the_camera_centre_is_a_small_step() {
        // 8° of turn moves the target 28 cm in the camera frame but the camera not at all
        let d = distance_up_to_symmetry(&turned(0.0), &turned(8.0), &[SE3::IDENTITY]);
        assert!((d - 8f64.to_radians()).abs() < 1e-9, "{d}");
        assert!(d < max_step(0.5));
    }

    #[test]
    fn the_track_predicts_between_and_beyond_its_views_across_relabelling() {
        let flip = SE3::from_xyz_rpy_deg([0.0; 3], [0.0, 0.0, 180.0]);
        let syms = [SE3::IDENTITY, flip];
        let s = 1_000_000_000;
        let track = vec![
            (0, turned(0.0)),
            (s, turned(4.0).compose(&flip)),
            (2 * s, turned(8.0)),
        ];
        let close = |p: Option<SE3>, deg: f64| {
            let p = p.expect("a prediction");
            distance_up_to_symmetry(&turned(deg), &p, &syms) < 1e-9
        };
        assert!(close(predict(&track, s / 2, &syms), 2.0));
        assert!(close(predict(&track, 5 * s / 2, &syms), 10.0));
        assert!(close(predict(&track, -s / 2, &syms), -2.0));
        assert!(close(predict(&track, s, &syms), 4.0));
        assert!(predict(&[], 0, &syms).is_none());
    }
}
