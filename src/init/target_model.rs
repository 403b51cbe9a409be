//! The calibration target as the line matcher sees it: 3-D model segments in the target frame,
//! grouped by direction.
//!
//! [`TargetModel::from_shape`] turns the rig file's `[target]` ([`TargetShape`]) into segments:
//!
//! - **box**: its 12 edges in the *centred* box frame, axes along `size_m` — exactly
//!   [`lidar::TargetShape::Box`]'s [`edges`](crate::lidar::TargetShape::edges), so camera and
//!   lidar agree on the target frame. Three direction groups of four lines.
//! - **checkerboard**: the *inner* grid lines only. With `inner_corners = [c, r]` and square
//!   side `s` the board has `(c+1) × (r+1)` squares; the frame is centred on the squared area
//!   (as [`lidar::TargetShape::Board`]), x along the columns,
//!   y along the rows, z the board normal. Each inner line (`c` lines along y at
//!   `x = (i − (c−1)/2)·s`, `r` lines along x) runs over the whole squared area, and along its
//!   full length the squares on either side have opposite colours, so it is a strong edge
//!   everywhere. The outer border lines are *not* included: on a printed board they separate
//!   the outer squares from the white margin, which gives contrast only along the black
//!   squares — every other square — and a detector sees dashed fragments or nothing.
//!   Two direction groups.
//! - **planar_lines / lines**: as given; direction groups are found by clustering directions
//!   within [`PARALLEL_TOLERANCE_DEG`].

use nalgebra::{Matrix3, Vector3};

use crate::config::TargetShape;
use crate::lidar;

/// Two model lines whose directions differ by less than this many degrees are one direction
/// group. Default 0.5° (model lines come from CAD or a tape measure; truly parallel edges of a
/// box are parallel to far better than that).
pub const PARALLEL_TOLERANCE_DEG: f64 = 0.5;

/// Model lines sharing one direction.
#[derive(Clone, Debug, PartialEq)]
pub struct DirectionGroup {
    /// The unit direction, target frame (the sign of the first member's `b − a`).
    pub direction: Vector3<f64>,
    /// Indices into [`TargetModel::lines`].
    pub lines: Vec<usize>,
}

/// The target's model lines, target frame, metres.
#[derive(Clone, Debug, PartialEq)]
pub struct TargetModel {
    /// Each line as its two endpoints `[a, b]` (a finite segment: the matcher scores overlap
    /// with it).
    pub lines: Vec<[Vector3<f64>; 2]>,
    /// Whether all lines lie in one plane (checkerboard, `planar_lines`).
    pub planar: bool,
    /// The lines grouped by direction, largest group first (ties: smaller first index).
    pub direction_groups: Vec<DirectionGroup>,
    /// The rotations about the target origin that map the line set onto itself (the identity
    /// first). See [`ModelSymmetry`].
    pub symmetries: Vec<ModelSymmetry>,
    /// For a solid target, the faces meeting at each line as `(outward unit normal n, offset
    /// d)` with `nᵀp = d` on the face: the line can be seen only from an eye `e` (target
    /// frame) with `nᵀe > d` for one of them — the other edges are behind the solid. Empty
    /// lists (boards, line sets) mean visible from everywhere. A box's edge has two faces.
    pub line_faces: Vec<Vec<(Vector3<f64>, f64)>>,
}

/// A rotation `S` about the target origin with `S · model = model` as a set of segments.
///
/// Lines alone cannot tell `T_cam_target` from `T_cam_target · S`: both project every model
/// line onto the same image line, only the model indices differ (line `j` of one pose is line
/// `permutation[j]` of the other). A box with three distinct sides has four (the identity and
/// the 180° turns about its axes), a centred checkerboard four (turns about z, and the flips
/// about x and y that show its back). Only the 24 axis-permuting rotations are tried, which
/// covers boxes and boards; a missed symmetry of an exotic line set costs the matcher time,
/// not correctness.
#[derive(Clone, Debug, PartialEq)]
pub struct ModelSymmetry {
    /// `S`, target frame.
    pub rotation: Matrix3<f64>,
    /// `S` maps model line `j` onto model line `permutation[j]`.
    pub permutation: Vec<usize>,
}

impl TargetModel {
    /// The model of a rig file's target. See the module docs for each kind's lines and frame.
    pub fn from_shape(shape: &TargetShape) -> TargetModel {
        match shape {
            TargetShape::Box { size_m } => {
                let edges = lidar::TargetShape::Box { size_m: *size_m }.edges();
                let mut model = TargetModel::from_lines(
                    edges.into_iter().map(|(a, b)| [a, b]).collect(),
                    false,
                );
                model.line_faces = model
                    .lines
                    .iter()
                    .map(|[a, b]| {
                        let mid = (a + b) * 0.5;
                        (0..3)
                            .filter(|&axis| {
                                (mid[axis].abs() - 0.5 * size_m[axis]).abs()
                                    <= 1e-9 * size_m[axis].max(1.0)
                            })
                            .map(|axis| {
                                (Vector3::ith(axis, mid[axis].signum()), 0.5 * size_m[axis])
                            })
                            .collect()
                    })
                    .collect();
                model
            }
            TargetShape::Checkerboard {
                inner_corners,
                square_m,
            } => {
                let [c, r] = *inner_corners;
                let s = *square_m;
                let half_w = 0.5 * (c as f64 + 1.0) * s;
                let half_h = 0.5 * (r as f64 + 1.0) * s;
                let mut lines = Vec::with_capacity((c + r) as usize);
                for i in 0..c {
                    let x = (i as f64 - 0.5 * (c as f64 - 1.0)) * s;
                    lines.push([Vector3::new(x, -half_h, 0.0), Vector3::new(x, half_h, 0.0)]);
                }
                for j in 0..r {
                    let y = (j as f64 - 0.5 * (r as f64 - 1.0)) * s;
                    lines.push([Vector3::new(-half_w, y, 0.0), Vector3::new(half_w, y, 0.0)]);
                }
                TargetModel::from_lines(lines, true)
            }
            TargetShape::Lines { planar, lines } => TargetModel::from_lines(
                lines
                    .iter()
                    .map(|[a, b]| [Vector3::from(*a), Vector3::from(*b)])
                    .collect(),
                *planar,
            ),
        }
    }

    /// A model from explicit segments; direction groups are computed. Zero-length segments
    /// get no group (validation rejects them in rig files).
    pub fn from_lines(lines: Vec<[Vector3<f64>; 2]>, planar: bool) -> TargetModel {
        let cos_tol = PARALLEL_TOLERANCE_DEG.to_radians().cos();
        let mut groups: Vec<DirectionGroup> = Vec::new();
        for (i, [a, b]) in lines.iter().enumerate() {
            let Some(d) = (b - a).try_normalize(1e-12) else {
                continue;
            };
            match groups
                .iter_mut()
                .find(|g| g.direction.dot(&d).abs() >= cos_tol)
            {
                Some(g) => g.lines.push(i),
                None => groups.push(DirectionGroup {
                    direction: d,
                    lines: vec![i],
                }),
            }
        }
        // Stable sort: ties keep first-appearance order.
        groups.sort_by_key(|g| std::cmp::Reverse(g.lines.len()));
        let symmetries = symmetries(&lines);
        let line_faces = vec![Vec::new(); lines.len()];
        TargetModel {
            lines,
            planar,
            direction_groups: groups,
            symmetries,
            line_faces,
        }
    }

    /// Whether model line `j` can be seen from `eye` (target frame), see
    /// [`TargetModel::line_faces`].
    pub fn line_visible_from(&self, j: usize, eye: &Vector3<f64>) -> bool {
        self.line_faces
            .get(j)
            .is_none_or(|faces| faces.is_empty() || faces.iter().any(|(n, d)| n.dot(eye) > *d))
    }

    /// The direction group of model line `j`, if it has one.
    pub fn group_of(&self, j: usize) -> Option<usize> {
        self.direction_groups
            .iter()
            .position(|g| g.lines.contains(&j))
    }

    /// The largest distance of a model point from the target origin, metres (the target's
    /// radius; used to reject poses that put the camera inside the target).
    pub fn radius_m(&self) -> f64 {
        self.lines
            .iter()
            .flat_map(|l| l.iter())
            .map(|p| p.norm())
            .fold(0.0, f64::max)
    }
}

/// The proper rotations among the 24 signed axis permutations that map `lines` onto itself.
fn symmetries(lines: &[[Vector3<f64>; 2]]) -> Vec<ModelSymmetry> {
    let scale = lines
        .iter()
        .flatten()
        .map(|p| p.norm())
        .fold(0.0, f64::max)
        .max(1e-9);
    let tol = 1e-9 * scale.max(1.0);
    let same = |p: &Vector3<f64>, q: &Vector3<f64>| (p - q).norm() <= tol;
    let mut out = Vec::new();
    for perm in [
        [0, 1, 2],
        [0, 2, 1],
        [1, 0, 2],
        [1, 2, 0],
        [2, 0, 1],
        [2, 1, 0],
    ] {
        for signs in 0..8u32 {
            let mut s = Matrix3::zeros();
            for (row, &col) in perm.iter().enumerate() {
                s[(row, col)] = if signs & (1 << row) != 0 { -1.0 } else { 1.0 };
            }
            if s.determinant() < 0.0 {
                continue;
            }
            let permutation: Option<Vec<usize>> = lines
                .iter()
                .map(|[a, b]| {
                    let (sa, sb) = (s * a, s * b);
                    lines.iter().position(|[c, d]| {
                        (same(&sa, c) && same(&sb, d)) || (same(&sa, d) && same(&sb, c))
                    })
                })
                .collect();
            if let Some(permutation) = permutation {
                out.push(ModelSymmetry {
                    rotation: s,
                    permutation,
                });
            }
        }
    }
    // The identity (perm [0,1,2], signs 0) is tried first and always maps the set onto itself.
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_has_twelve_edges_in_three_groups_of_four_along_its_axes() {
        let m = TargetModel::from_shape(&TargetShape::Box {
            size_m: [0.6, 0.4, 0.3],
        });
        assert_eq!(m.lines.len(), 12);
        assert!(!m.planar);
        assert_eq!(m.direction_groups.len(), 3);
        for g in &m.direction_groups {
            assert_eq!(g.lines.len(), 4);
            let axis = g.direction.iamax();
            assert!((g.direction[axis].abs() - 1.0).abs() < 1e-12);
            for &j in &g.lines {
                let [a, b] = m.lines[j];
                let len = (b - a).norm();
                assert!((len - [0.6, 0.4, 0.3][axis]).abs() < 1e-12);
                // centred frame: every endpoint is a corner (±x/2, ±y/2, ±z/2)
                for p in [a, b] {
                    assert!((p.x.abs() - 0.3).abs() < 1e-12);
                    assert!((p.y.abs() - 0.2).abs() < 1e-12);
                    assert!((p.z.abs() - 0.15).abs() < 1e-12);
                }
            }
        }
        assert!((m.radius_m() - (0.09f64 + 0.04 + 0.0225).sqrt()).abs() < 1e-12);
        // every edge joins two faces; from a corner direction 9 edges show, 3 are hidden
        assert!(m.line_faces.iter().all(|f| f.len() == 2));
        let eye = Vector3::new(2.0, 1.5, 1.0);
        let shown = (0..12).filter(|&j| m.line_visible_from(j, &eye)).count();
        assert_eq!(shown, 9);
        // face-on (eye on +x only): the 4 edges of the +x face and none behind it
        let shown = (0..12)
            .filter(|&j| m.line_visible_from(j, &Vector3::new(3.0, 0.0, 0.0)))
            .count();
        assert_eq!(shown, 4);
        // identity + three 180° turns; a cube would have 24
        assert_eq!(m.symmetries.len(), 4);
        assert_eq!(m.symmetries[0].rotation, Matrix3::identity());
        assert_eq!(m.symmetries[0].permutation, (0..12).collect::<Vec<_>>());
        let cube = TargetModel::from_shape(&TargetShape::Box {
            size_m: [0.5, 0.5, 0.5],
        });
        assert_eq!(cube.symmetries.len(), 24);
    }

    #[test]
    fn checkerboard_has_inner_grid_lines_over_the_squared_area() {
        let m = TargetModel::from_shape(&TargetShape::Checkerboard {
            inner_corners: [8, 6],
            square_m: 0.05,
        });
        assert!(m.planar);
        assert_eq!(m.lines.len(), 14);
        assert_eq!(m.direction_groups.len(), 2);
        assert_eq!(m.direction_groups[0].lines.len(), 8); // along y, one per column
        assert_eq!(m.direction_groups[1].lines.len(), 6);
        // first column line at x = -3.5 s, spanning the 7 rows of squares
        let [a, b] = m.lines[0];
        assert!((a.x + 0.175).abs() < 1e-12 && (b.x + 0.175).abs() < 1e-12);
        assert!((a.y + 0.175).abs() < 1e-12 && (b.y - 0.175).abs() < 1e-12);
        // last row line at y = +2.5 s, spanning the 9 columns of squares
        let [a, b] = m.lines[13];
        assert!((a.y - 0.125).abs() < 1e-12);
        assert!((a.x + 0.225).abs() < 1e-12 && (b.x - 0.225).abs() < 1e-12);
        assert!(m.lines.iter().flatten().all(|p| p.z == 0.0));
        assert_eq!(m.symmetries.len(), 4);
        assert!((0..14).all(|j| m.line_visible_from(j, &Vector3::new(0.0, 0.0, -1.0))));
    }

    #[test]
    fn explicit_lines_are_grouped_by_direction_with_sign_ignored() {
        let v = |x, y, z| Vector3::new(x, y, z);
        let m = TargetModel::from_shape(&TargetShape::Lines {
            planar: false,
            lines: vec![
                [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]],
                [[0.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
                [[0.0, 1.0, 0.0], [-1.0, 1.0, 0.001]], // 0.06° off −x: same group
                [[0.0, 0.0, 0.0], [0.0, 0.0, 1.0]],
            ],
        });
        assert_eq!(m.direction_groups.len(), 3);
        assert_eq!(m.direction_groups[0].lines, vec![0, 2]);
        assert_eq!(m.group_of(1), Some(1));
        assert_eq!(m.group_of(3), Some(2));
        assert_eq!(m.lines[1][1], v(0.0, 1.0, 0.0));
        assert_eq!(m.symmetries.len(), 1);
    }
}
