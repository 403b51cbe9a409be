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

/// The proper rotations among the 24 signed axis permutations that map every model line
/// (as an unordered pair of endpoints) onto a model line, within `tol` metres. Always holds
/// the identity first.
pub fn line_symmetries(lines: &[[Vector3<f64>; 2]], tol: f64) -> Vec<SE3> {
    let mut out = vec![SE3::IDENTITY];
    for perm in [
        [0, 1, 2],
        [0, 2, 1],
        [1, 0, 2],
        [1, 2, 0],
        [2, 0, 1],
        [2, 1, 0],
    ] {
        for signs in 0..8u32 {
            let mut m = Matrix3::<f64>::zeros();
            for (row, &col) in perm.iter().enumerate() {
                m[(row, col)] = if signs & (1 << row) != 0 { -1.0 } else { 1.0 };
            }
            if (m.determinant() - 1.0).abs() > 1e-9 || m == Matrix3::identity() {
                continue;
            }
            let maps = lines.iter().all(|[a, b]| {
                let (ma, mb) = (m * a, m * b);
                lines.iter().any(|[c, d]| {
                    ((ma - c).norm() < tol && (mb - d).norm() < tol)
                        || ((ma - d).norm() < tol && (mb - c).norm() < tol)
                })
            });
            if maps && let Some(r) = SO3::from_matrix(&m) {
                out.push(SE3::from_parts(r, Vector3::zeros()));
            }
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

    fn box_edges(size: [f64; 3]) -> Vec<[Vector3<f64>; 2]> {
        crate::lidar::target_faces::TargetShape::Box { size_m: size }
            .edges()
            .into_iter()
            .map(|(a, b)| [a, b])
            .collect()
    }

    #[test]
    fn a_box_with_distinct_sides_has_four_symmetries_a_cube_twenty_four() {
        assert_eq!(line_symmetries(&box_edges([0.6, 0.4, 0.3]), 1e-6).len(), 4);
        assert_eq!(line_symmetries(&box_edges([0.5, 0.5, 0.5]), 1e-6).len(), 24);
        assert_eq!(line_symmetries(&box_edges([0.5, 0.5, 0.3]), 1e-6).len(), 8);
        // an asymmetric line set has only the identity
        let lines = vec![
            [Vector3::zeros(), Vector3::new(1.0, 0.0, 0.0)],
            [Vector3::zeros(), Vector3::new(0.0, 2.0, 0.0)],
        ];
        assert_eq!(line_symmetries(&lines, 1e-6).len(), 1);
    }

    #[test]
    fn mapped_lines_are_the_images_under_the_inverse_symmetry() {
        let lines = box_edges([0.6, 0.4, 0.3]);
        for s in line_symmetries(&lines, 1e-6) {
            let mut seen = vec![false; lines.len()];
            for j in 0..lines.len() {
                let k = map_line(&lines, &s, j, 1e-6).expect("a symmetry maps lines to lines");
                let back = s.act(&lines[k][0]);
                assert!((back - lines[j][0]).norm() < 1e-9 || (back - lines[j][1]).norm() < 1e-9);
                seen[k] = true;
            }
            assert!(seen.iter().all(|&b| b), "a permutation of the lines");
        }
    }
}
