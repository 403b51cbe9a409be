//! The rotations that map a target's model lines onto themselves.
//!
//! A cuboid with three different side lengths looks the same after a half turn about any of
//! its axes, and an unmarked grid after a half turn about its normal (or a flip): a camera
//! cannot tell these poses apart, so two cameras (or two views) may report target poses that
//! differ by such a symmetry. Within one camera and view that is harmless — every symmetric
//! pose explains the lines equally well — but where views are linked (a stereo pair seeing
//! the same instant, the rig's shared `T_reference_target`), the pipeline chooses for each
//! camera and view the symmetry element that agrees with the others.

use nalgebra::{Matrix3, Vector3};

use crate::geometry::{SE3, SO3};
use crate::init::target_model::TargetModel;

/// The target model's symmetries (`init::TargetModel::symmetries`) as poses, the identity
/// first (index 0 means "as matched").
pub fn model_symmetries(model: &TargetModel) -> Vec<SE3> {
    let mut out = vec![SE3::IDENTITY];
    for s in &model.symmetries {
        if (s.rotation - Matrix3::identity()).norm() < 1e-9 {
            continue;
        }
        if let Some(r) = SO3::from_matrix(&s.rotation) {
            out.push(SE3::from_parts(r, Vector3::zeros()));
        }
    }
    out
}

/// Index of the model line `S⁻¹ · line` for symmetry `s` (the line an observation of model
/// line `j` in a frame turned by `s` corresponds to), if any.
pub fn map_line(lines: &[[Vector3<f64>; 2]], s: &SE3, j: usize, tol: f64) -> Option<usize> {
    let inv = s.inverse();
    let [a, b] = lines.get(j)?;
    let (ma, mb) = (inv.act(a), inv.act(b));
    lines.iter().position(|[c, d]| {
        ((ma - c).norm() < tol && (mb - d).norm() < tol)
            || ((ma - d).norm() < tol && (mb - c).norm() < tol)
    })
}

/// Distance between two poses for consensus: rotation angle (rad) plus translation (m) over
/// `scale_m` — 1° weighs like `scale_m · π/180` metres.
pub fn pose_distance(a: &SE3, b: &SE3, scale_m: f64) -> f64 {
    let d = a.inverse().compose(b);
    d.rotation().angle() + d.translation().norm() / scale_m
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::TargetShape;

    #[test]
    fn a_box_with_distinct_sides_has_four_symmetries_identity_first() {
        let model = TargetModel::from_shape(&TargetShape::Box {
            size_m: [0.6, 0.4, 0.3],
        });
        let syms = model_symmetries(&model);
        assert_eq!(syms.len(), 4);
        assert_eq!(syms[0], SE3::IDENTITY);
    }

    #[test]
    fn mapped_lines_are_the_images_under_the_inverse_symmetry() {
        let model = TargetModel::from_shape(&TargetShape::Box {
            size_m: [0.6, 0.4, 0.3],
        });
        let lines = &model.lines;
        for s in model_symmetries(&model) {
            let mut seen = vec![false; lines.len()];
            for j in 0..lines.len() {
                let k = map_line(lines, &s, j, 1e-6).expect("a symmetry maps lines to lines");
                let back = s.act(&lines[k][0]);
                assert!((back - lines[j][0]).norm() < 1e-9 || (back - lines[j][1]).norm() < 1e-9);
                seen[k] = true;
            }
            assert!(seen.iter().all(|&b| b), "a permutation of the lines");
        }
        assert!(pose_distance(&SE3::IDENTITY, &SE3::IDENTITY, 1.0) < 1e-12);
    }
}
