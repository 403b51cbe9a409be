//! Finding the calibration target's faces among the planar segments of a scan.
//!
//! The target's size and shape are known, and that is what identifies it among floor, walls
//! and clutter:
//!
//! - **board** (`TargetShape::Board`): one planar rectangle of the given width and height;
//! - **box** (`TargetShape::Box`): each face is a rectangle whose sides are two of the box's
//!   three dimensions (a 0.6 × 0.4 × 0.3 m box has 0.6 × 0.4, 0.6 × 0.3 and 0.4 × 0.3 m faces),
//!   and the visible faces (two or three from any viewpoint) are mutually orthogonal and sit
//!   where the box puts them: seen from the sensor, the centre of the face with normal axis
//!   `j` lies `size[i]/2` behind the plane of the face with normal axis `i`.
//!
//! Each segment's extent is its smallest-area enclosing [`Rectangle`]. A lidar samples a face
//! in rings, so the measured extent falls short of the true one by up to one ring spacing
//! (and the range noise widens it slightly): [`TargetFaceOptions::extent_tolerance_m`] must
//! cover that, and it is the one figure to adapt to a sensor and distance (about the ring
//! spacing at the target's range plus 2σ of the noise). Floor and walls are rejected because
//! they are far larger; clutter because its sides do not match, or because its faces do not
//! fit together as the target's do.

use nalgebra::Vector3;

use super::plane::{Plane, fit_plane};
use super::rectangle::Rectangle;
use super::region_growing::PlaneSegment;

/// The calibration target's shape and size.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TargetShape {
    /// A box with side lengths `size_m = [x, y, z]` along its own frame's axes, metres. Its
    /// frame has the origin at the box's centre.
    Box {
        /// Side lengths along the target frame's x, y and z, metres.
        size_m: [f64; 3],
    },
    /// A planar board `width_m × height_m` (along the target frame's x and y; its normal is
    /// the target frame's z).
    Board {
        /// Along x, metres.
        width_m: f64,
        /// Along y, metres.
        height_m: f64,
    },
}

impl TargetShape {
    /// The face with normal along target axis `axis` as `[long, short]` side lengths, with the
    /// target axes they run along.
    fn face(&self, axis: usize) -> Option<([f64; 2], [usize; 2])> {
        match *self {
            TargetShape::Box { size_m } if axis < 3 => {
                let (a, b) = ((axis + 1) % 3, (axis + 2) % 3);
                Some(if size_m[a] >= size_m[b] {
                    ([size_m[a], size_m[b]], [a, b])
                } else {
                    ([size_m[b], size_m[a]], [b, a])
                })
            }
            TargetShape::Board { width_m, height_m } if axis == 2 => Some(if width_m >= height_m {
                ([width_m, height_m], [0, 1])
            } else {
                ([height_m, width_m], [1, 0])
            }),
            _ => None,
        }
    }

    /// Side lengths along the target frame's x, y, z, metres (a board has thickness 0).
    pub fn size_m(&self) -> [f64; 3] {
        match *self {
            TargetShape::Box { size_m } => size_m,
            TargetShape::Board { width_m, height_m } => [width_m, height_m, 0.0],
        }
    }

    /// The target-frame plane of the face with normal along `axis` that faces `viewpoint`
    /// (a point in the target frame, e.g. the camera centre `T_cam_target⁻¹ · 0`): outward
    /// normal `±e_axis`, offset `−size[axis]/2`. This pairs a lidar [`TargetFace`] with the
    /// model face when camera and lidar see the same side of the target. `None` for an axis
    /// the shape has no face on (a board has only `axis = 2`).
    pub fn face_plane(&self, axis: usize, viewpoint: &Vector3<f64>) -> Option<Plane> {
        if !self.axes().contains(&axis) {
            return None;
        }
        let sign = if viewpoint[axis] >= 0.0 { 1.0 } else { -1.0 };
        Some(Plane {
            normal: Vector3::ith(axis, sign),
            d: -0.5 * self.size_m()[axis],
        })
    }

    /// The target's boundary edges in its frame as `(start, end)`: the 12 edges of a box, the 4
    /// sides of a board.
    pub fn edges(&self) -> Vec<(Vector3<f64>, Vector3<f64>)> {
        let size = self.size_m();
        let mut edges = vec![];
        for along in 0..3 {
            let (a, b) = ((along + 1) % 3, (along + 2) % 3);
            let corners: &[(f64, f64)] = match self {
                TargetShape::Box { .. } => &[(-1.0, -1.0), (-1.0, 1.0), (1.0, -1.0), (1.0, 1.0)],
                // a board's sides run along x (at ±y) and y (at ±x), all at z = 0
                TargetShape::Board { .. } if along == 2 => &[],
                TargetShape::Board { .. } => &[(-1.0, 0.0), (1.0, 0.0)],
            };
            for &(sa, sb) in corners {
                let mut p = Vector3::zeros();
                p[a] = sa * 0.5 * size[a];
                p[b] = sb * 0.5 * size[b];
                let mut q = p;
                p[along] = -0.5 * size[along];
                q[along] = 0.5 * size[along];
                edges.push((p, q));
            }
        }
        edges
    }

    fn axes(&self) -> std::ops::Range<usize> {
        match self {
            TargetShape::Box { .. } => 0..3,
            TargetShape::Board { .. } => 2..3,
        }
    }
}

/// Options of [`find_target_faces`].
#[derive(Clone, Debug, PartialEq)]
pub struct TargetFaceOptions {
    /// Largest difference between a segment's rectangle sides and the face's, metres.
    /// Default 0.08 (a 64-ring lidar with 0.45° ring spacing at 5 m: 4 cm, plus noise).
    pub extent_tolerance_m: f64,
    /// Largest RMS distance of a face's points to its plane, metres. Default 0.05.
    pub max_rms_m: f64,
    /// Largest deviation from 90° between two faces of a box, radians. Default 8°.
    pub orthogonality_tolerance_rad: f64,
    /// Fewest faces that make a box. Default 2: one rectangle alone cannot be told from a
    /// piece of clutter of the same size.
    pub min_box_faces: usize,
}

impl Default for TargetFaceOptions {
    fn default() -> Self {
        TargetFaceOptions {
            extent_tolerance_m: 0.08,
            max_rms_m: 0.05,
            orthogonality_tolerance_rad: 8f64.to_radians(),
            min_box_faces: 2,
        }
    }
}

/// One face of the target, as the lidar sees it.
#[derive(Clone, Debug, PartialEq)]
pub struct TargetFace {
    /// Index of the segment in the list given to [`find_target_faces`].
    pub segment: usize,
    /// The face's points (indices into the point list), ascending: the segment's points less
    /// those nearer to another found face's plane (shared-edge points).
    pub indices: Vec<u32>,
    /// The face's least-squares plane in the lidar frame. Its normal points towards the sensor, which for a
    /// convex target is the face's **outward** normal.
    pub plane: Plane,
    /// The face's enclosing rectangle in the lidar frame.
    pub rectangle: Rectangle,
    /// The target-frame axis (0 = x, 1 = y, 2 = z) along which the face's normal lies. Which
    /// of the two faces on that axis it is (`+` or `−`) the lidar alone cannot say for a
    /// symmetric target; the side that faces the sensor is the one to pair it with.
    pub normal_axis: usize,
    /// The target-frame axes along which `rectangle.axes[0]` and `rectangle.axes[1]` run.
    pub side_axes: [usize; 2],
    /// Largest difference between the measured and the true side lengths, metres.
    pub extent_error_m: f64,
}

/// A segment that could be a face: its rectangle and the best-matching face axis.
struct Candidate {
    segment: usize,
    rectangle: Rectangle,
    axis: usize,
    side_axes: [usize; 2],
    error: f64,
}

/// Finds the faces of one target among `segments` (from [`grow_planes`](super::grow_planes)),
/// using its known shape (see the module documentation). Returns the faces of the best
/// instance — most faces, then most points — ordered by segment index, or nothing when no
/// segment group fits.
pub fn find_target_faces(
    points: &[Vector3<f64>],
    segments: &[PlaneSegment],
    shape: &TargetShape,
    options: &TargetFaceOptions,
) -> Vec<TargetFace> {
    let tol = options.extent_tolerance_m;
    let mut candidates: Vec<Candidate> = vec![];
    for (s, seg) in segments.iter().enumerate() {
        if seg.fit.rms() > options.max_rms_m {
            continue;
        }
        let Some(rect) = Rectangle::enclosing(points, &seg.indices, &seg.fit) else {
            continue;
        };
        let measured = rect.size();
        // every face axis whose sides match: near-ties (a 0.57 × 0.35 patch fits both
        // 0.6 × 0.4 and 0.6 × 0.3 within tolerance) are settled by the box's geometry
        for axis in shape.axes() {
            let Some((sides, side_axes)) = shape.face(axis) else {
                continue;
            };
            let error = (measured[0] - sides[0])
                .abs()
                .max((measured[1] - sides[1]).abs());
            if error <= tol {
                candidates.push(Candidate {
                    segment: s,
                    rectangle: rect,
                    axis,
                    side_axes,
                    error,
                });
            }
        }
    }

    let chosen: Vec<usize> = match shape {
        TargetShape::Board { .. } => {
            // the best-fitting rectangle, ties by size of the segment
            let best = (0..candidates.len()).min_by(|&a, &b| {
                candidates[a].error.total_cmp(&candidates[b].error).then(
                    segments[candidates[b].segment]
                        .indices
                        .len()
                        .cmp(&segments[candidates[a].segment].indices.len()),
                )
            });
            best.into_iter().collect()
        }
        TargetShape::Box { size_m } => best_box_group(&candidates, segments, size_m, options),
    };

    let mut faces: Vec<TargetFace> = chosen
        .into_iter()
        .map(|c| {
            let cand = &candidates[c];
            let seg = &segments[cand.segment];
            TargetFace {
                segment: cand.segment,
                indices: seg.indices.clone(),
                plane: seg.fit.plane,
                rectangle: cand.rectangle,
                normal_axis: cand.axis,
                side_axes: cand.side_axes,
                extent_error_m: cand.error,
            }
        })
        .collect();
    faces.sort_by_key(|f| f.segment);
    separate_shared_edges(points, &mut faces);
    faces
}

/// Near an edge shared by two faces, region growing may let a few points of one face into the
/// other (they lie within the growing distance of both planes). Each face keeps only the points
/// that are nearer to its own plane than to every other face's plane, and is refitted.
fn separate_shared_edges(points: &[Vector3<f64>], faces: &mut [TargetFace]) {
    if faces.len() < 2 {
        return;
    }
    let planes: Vec<Plane> = faces.iter().map(|f| f.plane).collect();
    for (k, face) in faces.iter_mut().enumerate() {
        let kept: Vec<u32> = face
            .indices
            .iter()
            .copied()
            .filter(|&i| {
                let p = &points[i as usize];
                let own = planes[k].signed_distance(p).abs();
                planes
                    .iter()
                    .enumerate()
                    .all(|(j, other)| j == k || other.signed_distance(p).abs() > own)
            })
            .collect();
        if kept.len() == face.indices.len() {
            continue;
        }
        if let Some(fit) = fit_plane(points, &kept) {
            face.plane = fit.plane;
            face.indices = kept;
        }
    }
}

/// Whether candidates `a` and `b` can be two faces of the same box.
fn fit_together(
    a: &Candidate,
    b: &Candidate,
    segments: &[PlaneSegment],
    size: &[f64; 3],
    o: &TargetFaceOptions,
) -> bool {
    if a.axis == b.axis || a.segment == b.segment {
        return false;
    }
    let (pa, pb) = (
        &segments[a.segment].fit.plane,
        &segments[b.segment].fit.plane,
    );
    if pa.normal.dot(&pb.normal).abs() > o.orthogonality_tolerance_rad.sin() {
        return false;
    }
    // b's centre lies size[a.axis]/2 behind a's plane, and vice versa.
    let tol = o.extent_tolerance_m;
    let behind_a = -pa.signed_distance(&b.rectangle.centre);
    let behind_b = -pb.signed_distance(&a.rectangle.centre);
    (behind_a - 0.5 * size[a.axis]).abs() <= tol && (behind_b - 0.5 * size[b.axis]).abs() <= tol
}

/// The largest mutually consistent group of candidates (at most three faces), ties by the
/// number of points, then by the smallest summed extent error.
fn best_box_group(
    cands: &[Candidate],
    segments: &[PlaneSegment],
    size: &[f64; 3],
    o: &TargetFaceOptions,
) -> Vec<usize> {
    let n = cands.len();
    let ok = |a: usize, b: usize| fit_together(&cands[a], &cands[b], segments, size, o);
    let mut groups: Vec<Vec<usize>> = vec![];
    for a in 0..n {
        if o.min_box_faces <= 1 {
            groups.push(vec![a]);
        }
        for b in a + 1..n {
            if !ok(a, b) {
                continue;
            }
            groups.push(vec![a, b]);
            for c in b + 1..n {
                if ok(a, c) && ok(b, c) {
                    groups.push(vec![a, b, c]);
                }
            }
        }
    }
    let points = |g: &Vec<usize>| -> usize {
        g.iter()
            .map(|&c| segments[cands[c].segment].indices.len())
            .sum()
    };
    let error = |g: &Vec<usize>| -> f64 { g.iter().map(|&c| cands[c].error).sum() };
    groups
        .into_iter()
        .filter(|g| g.len() >= o.min_box_faces.max(1))
        .max_by(|a, b| {
            a.len()
                .cmp(&b.len())
                .then(points(a).cmp(&points(b)))
                .then(error(b).total_cmp(&error(a)))
        })
        .unwrap_or_default()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::lidar::fit_plane;

    fn patch(
        pts: &mut Vec<Vector3<f64>>,
        c: Vector3<f64>,
        a: Vector3<f64>,
        b: Vector3<f64>,
        step: f64,
    ) -> PlaneSegment {
        let start = pts.len() as u32;
        let (na, nb) = ((a.norm() / step) as usize, (b.norm() / step) as usize);
        for i in 0..=na {
            for j in 0..=nb {
                pts.push(c + a * (i as f64 / na as f64 - 0.5) + b * (j as f64 / nb as f64 - 0.5));
            }
        }
        let indices: Vec<u32> = (start..pts.len() as u32).collect();
        let fit = fit_plane(pts, &indices).unwrap();
        PlaneSegment { indices, fit }
    }

    #[test]
    fn model_faces_and_edges_of_box_and_board() {
        let b = TargetShape::Box {
            size_m: [0.6, 0.4, 0.3],
        };
        let p = b.face_plane(1, &Vector3::new(0.0, -2.0, 0.5)).unwrap();
        assert_eq!(p.normal, -Vector3::y());
        assert!(p.signed_distance(&Vector3::new(0.1, -0.2, 0.1)).abs() < 1e-15);
        let edges = b.edges();
        assert_eq!(edges.len(), 12);
        let total: f64 = edges.iter().map(|(s, e)| (e - s).norm()).sum();
        assert!((total - 4.0 * 1.3).abs() < 1e-12);
        let board = TargetShape::Board {
            width_m: 0.8,
            height_m: 0.5,
        };
        assert!(board.face_plane(0, &Vector3::x()).is_none());
        let edges = board.edges();
        assert_eq!(edges.len(), 4);
        let total: f64 = edges.iter().map(|(s, e)| (e - s).norm()).sum();
        assert!((total - 2.6).abs() < 1e-12);
        assert!(edges.iter().all(|(s, e)| s.z == 0.0 && e.z == 0.0));
    }

    #[test]
    fn box_faces_are_told_from_floor_wall_and_a_lone_matching_rectangle() {
        let mut pts = vec![];
        let x = Vector3::x();
        let y = Vector3::y();
        let z = Vector3::z();
        // box 0.6 (x) × 0.4 (y) × 0.3 (z) centred at (3, 0, 0), seen from the origin: faces
        // -x (0.4 × 0.3), +z on top is not visible from z = 0 … use the -y face (0.6 × 0.3).
        let c = Vector3::new(3.0, 0.5, 0.0);
        let segs = vec![
            patch(&mut pts, c - 0.3 * x, 0.4 * y, 0.3 * z, 0.02), // -x face: 0.4 × 0.3
            patch(&mut pts, c - 0.2 * y, 0.6 * x, 0.3 * z, 0.02), // -y face: 0.6 × 0.3
            patch(
                &mut pts,
                Vector3::new(3.0, 0.0, -1.0),
                6.0 * x,
                6.0 * y,
                0.1,
            ), // floor
            patch(
                &mut pts,
                Vector3::new(8.0, 0.0, 0.0),
                10.0 * y,
                3.0 * z,
                0.1,
            ), // wall
            // a lone 0.6 × 0.4 rectangle elsewhere: the right size, but not part of a box
            patch(
                &mut pts,
                Vector3::new(4.0, -2.0, 0.5),
                0.6 * y,
                0.4 * z,
                0.02,
            ),
        ];
        let shape = TargetShape::Box {
            size_m: [0.6, 0.4, 0.3],
        };
        let faces = find_target_faces(&pts, &segs, &shape, &TargetFaceOptions::default());
        let found: Vec<(usize, usize)> = faces.iter().map(|f| (f.segment, f.normal_axis)).collect();
        assert_eq!(found, vec![(0, 0), (1, 1)]);
        assert!(
            faces
                .iter()
                .all(|f| f.plane.signed_distance(&Vector3::zeros()) > 0.0)
        );
        assert!(faces[0].extent_error_m < 1e-9);

        // the same segments as a 0.6 × 0.4 board: only the lone rectangle fits
        let board = TargetShape::Board {
            width_m: 0.4,
            height_m: 0.6,
        };
        let faces = find_target_faces(&pts, &segs, &board, &TargetFaceOptions::default());
        assert_eq!(faces.iter().map(|f| f.segment).collect::<Vec<_>>(), vec![4]);
        assert_eq!(faces[0].side_axes, [1, 0]);
    }
}
