//! Plücker lines in 3-D and their images.
//!
//! A line through points `p` and `q` is `L = (d, m)` with direction `d = q − p` and moment
//! `m = p × d` (the same for every point of the line; `d · m = 0`). Plücker coordinates are
//! homogeneous: `(λd, λm)` is the same line. They transform linearly under a rigid motion
//! `T_a_b = (R, t)`:
//!
//! $$ d_a = R d_b, \qquad m_a = R m_b + t \times R d_b $$
//!
//! and project linearly: in a camera frame the moment is the normal of the plane through the
//! optical centre and the line, so its image in normalized coordinates is the homogeneous line
//! `m`, and in pixels `l ∝ K^{-T} m ∝ K_L m` with
//! `K_L = det(K) K^{-T} = [[f_y, 0, 0], [0, f_x, 0], [−f_y c_x, −f_x c_y, f_x f_y]]`. For a
//! general 3×4 projection `P = [M | p₄]` the 3×6 line projection matrix is
//! `𝒫 = [[p₄]_× M, cof(M)]` (see [`line_projection_matrix`]).
//!
//! These are *undistorted* (pinhole) images of lines; with lens distortion a 3-D line images
//! to a curve, which the line reprojection factor handles by projecting points of the line.

use nalgebra::{
    Matrix3, Matrix3x4, Matrix3x6, Matrix6, RowVector2, RowVector3, Vector2, Vector3, Vector6,
};

use super::camera::Pinhole;
use super::{SE3, hat};

/// A 3-D line in Plücker coordinates `(d, m)`, `d ≠ 0`, `d · m = 0`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PluckerLine {
    direction: Vector3<f64>,
    moment: Vector3<f64>,
}

impl PluckerLine {
    /// The line through `p` and `q` (direction `q − p`, moment `p × (q − p)`); `None` when the
    /// points coincide or are not finite.
    pub fn from_points(p: &Vector3<f64>, q: &Vector3<f64>) -> Option<Self> {
        let d = q - p;
        let n = d.norm();
        if !(n.is_finite() && n > 0.0 && p.iter().all(|v| v.is_finite())) {
            return None;
        }
        Some(PluckerLine {
            direction: d,
            moment: p.cross(&d),
        })
    }

    /// From a direction and a moment; `None` unless `d ≠ 0` and `|d · m| ≤ 1e-9 ‖d‖ ‖m‖`
    /// (the Klein quadric constraint).
    pub fn new(direction: Vector3<f64>, moment: Vector3<f64>) -> Option<Self> {
        let dn = direction.norm();
        if !(dn.is_finite() && dn > 0.0 && moment.iter().all(|v| v.is_finite())) {
            return None;
        }
        if direction.dot(&moment).abs() > 1e-9 * dn * moment.norm() {
            return None;
        }
        Some(PluckerLine { direction, moment })
    }

    /// The direction `d` (not normalised).
    pub fn direction(&self) -> &Vector3<f64> {
        &self.direction
    }

    /// The moment `m`.
    pub fn moment(&self) -> &Vector3<f64> {
        &self.moment
    }

    /// `[d; m]` as a 6-vector.
    pub fn to_vector(&self) -> Vector6<f64> {
        let (d, m) = (&self.direction, &self.moment);
        Vector6::new(d.x, d.y, d.z, m.x, m.y, m.z)
    }

    /// The same line scaled to a unit direction (then `‖m‖` is the distance to the origin).
    pub fn normalized(&self) -> Self {
        let n = self.direction.norm();
        PluckerLine {
            direction: self.direction / n,
            moment: self.moment / n,
        }
    }

    /// The point of the line closest to the origin, `d × m / ‖d‖²`.
    pub fn closest_point_to_origin(&self) -> Vector3<f64> {
        self.direction.cross(&self.moment) / self.direction.norm_squared()
    }

    /// Distance of a point to the line, `‖p × d − m‖ / ‖d‖`.
    pub fn distance_to_point(&self, p: &Vector3<f64>) -> f64 {
        (p.cross(&self.direction) - self.moment).norm() / self.direction.norm()
    }

    /// The line in frame a, given it in frame b and `T_a_b`: `d_a = R d`, `m_a = R m + t × R d`.
    pub fn transform(&self, t_a_b: &SE3) -> Self {
        let r = t_a_b.rotation();
        let d = r.act(&self.direction);
        PluckerLine {
            direction: d,
            moment: r.act(&self.moment) + t_a_b.translation().cross(&d),
        }
    }

    /// [`PluckerLine::transform`] with its Jacobians, both for `[d_a; m_a]`:
    /// with respect to a right perturbation `ξ = [ρ; φ]` of `T_a_b`,
    ///
    /// $$ \frac{\partial (d_a, m_a)}{\partial \xi} = \begin{bmatrix} 0 & -R d^\wedge \\
    ///    -R d^\wedge & -R m^\wedge - t^\wedge R d^\wedge \end{bmatrix} $$
    ///
    /// and with respect to `[d; m]`, `[[R, 0], [t^R, R]]`.
    pub fn transform_with_jacobians(&self, t_a_b: &SE3) -> (Self, Matrix6<f64>, Matrix6<f64>) {
        let r = t_a_b.rotation().matrix();
        let tx = hat(t_a_b.translation());
        let rdx = r * hat(&self.direction);
        let out = self.transform(t_a_b);
        let mut j_pose = Matrix6::zeros();
        j_pose.fixed_view_mut::<3, 3>(0, 3).copy_from(&(-rdx));
        j_pose.fixed_view_mut::<3, 3>(3, 0).copy_from(&(-rdx));
        j_pose
            .fixed_view_mut::<3, 3>(3, 3)
            .copy_from(&(-r * hat(&self.moment) - tx * rdx));
        let mut j_line = Matrix6::zeros();
        j_line.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
        j_line.fixed_view_mut::<3, 3>(3, 0).copy_from(&(tx * r));
        j_line.fixed_view_mut::<3, 3>(3, 3).copy_from(&r);
        (out, j_pose, j_line)
    }
}

/// `K_L = det(K) K^{-T}`: maps the moment of a line in the camera frame to its (undistorted)
/// image line in pixels, `l = K_L m`.
pub fn line_intrinsics_matrix(k: &Pinhole) -> Matrix3<f64> {
    Matrix3::new(
        k.fy,
        0.0,
        0.0,
        0.0,
        k.fx,
        0.0,
        -k.fy * k.cx,
        -k.fx * k.cy,
        k.fx * k.fy,
    )
}

/// The (undistorted) pinhole image `l = K_L m` of a line given in the camera frame.
pub fn project_line(k: &Pinhole, line_cam: &PluckerLine) -> Vector3<f64> {
    line_intrinsics_matrix(k) * line_cam.moment()
}

/// The 3×6 line projection matrix of a 3×4 point projection `P = [M | p₄]`:
/// `𝒫 = [[p₄]_× M, cof(M)]`, so that the image of the line `(d, m)` (in P's world frame) is
/// `l = 𝒫 [d; m]` (up to scale `det M`). `cof(M) = det(M) M^{-T}` is computed from cross
/// products of M's columns, so it exists for any M.
///
/// Derivation: for `P = K[R | t]`, the camera-frame moment is `R m + t × R d` and
/// `K^{-T}(t × R d) = (K t) × (K R d) / det K`, `K^{-T} R = (KR)^{-T}`.
pub fn line_projection_matrix(p: &Matrix3x4<f64>) -> Matrix3x6<f64> {
    let m = p.fixed_view::<3, 3>(0, 0).into_owned();
    let p4 = p.column(3).into_owned();
    let (c0, c1, c2) = (m.column(0), m.column(1), m.column(2));
    // Cofactor matrix: its columns are c1×c2, c2×c0, c0×c1.
    let cof = Matrix3::from_columns(&[c1.cross(&c2), c2.cross(&c0), c0.cross(&c1)]);
    let mut out = Matrix3x6::zeros();
    out.fixed_view_mut::<3, 3>(0, 0).copy_from(&(hat(&p4) * m));
    out.fixed_view_mut::<3, 3>(0, 3).copy_from(&cof);
    out
}

/// The homogeneous image line through two pixels, `p̃ × q̃`.
pub fn image_line_through(p: &Vector2<f64>, q: &Vector2<f64>) -> Vector3<f64> {
    Vector3::new(p.x, p.y, 1.0).cross(&Vector3::new(q.x, q.y, 1.0))
}

/// Signed distance (in the units of `p`) of a point to the image line `l = (a, b, c)`:
/// `(a u + b v + c) / √(a² + b²)`. The sign says on which side of the line `p` is; it flips
/// with the sign of `l`.
pub fn signed_distance(l: &Vector3<f64>, p: &Vector2<f64>) -> f64 {
    (l.x * p.x + l.y * p.y + l.z) / (l.x * l.x + l.y * l.y).sqrt()
}

/// [`signed_distance`] with its Jacobians: with `n = √(a² + b²)` and `s` the distance,
/// `∂s/∂l = [u/n − s a/n², v/n − s b/n², 1/n]`, `∂s/∂p = [a/n, b/n]`.
pub fn signed_distance_with_jacobians(
    l: &Vector3<f64>,
    p: &Vector2<f64>,
) -> (f64, RowVector3<f64>, RowVector2<f64>) {
    let n2 = l.x * l.x + l.y * l.y;
    let n = n2.sqrt();
    let s = (l.x * p.x + l.y * p.y + l.z) / n;
    (
        s,
        RowVector3::new(p.x / n - s * l.x / n2, p.y / n - s * l.y / n2, 1.0 / n),
        RowVector2::new(l.x / n, l.y / n),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::LieGroup;
    use crate::geometry::camera::camera_tests::SplitMix;
    use crate::geometry::test_support::numeric_jacobian;

    fn random_pose(rng: &mut SplitMix) -> SE3 {
        let xi = Vector6::from_fn(|i, _| {
            if i < 3 {
                rng.uniform(-2.0, 2.0)
            } else {
                rng.uniform(-1.5, 1.5)
            }
        });
        SE3::exp(&xi)
    }

    fn random_point(rng: &mut SplitMix) -> Vector3<f64> {
        Vector3::new(
            rng.uniform(-1.0, 1.0),
            rng.uniform(-1.0, 1.0),
            rng.uniform(-1.0, 1.0),
        )
    }

    #[test]
    fn moment_is_independent_of_the_points_chosen() {
        let p = Vector3::new(1.0, 2.0, 3.0);
        let d = Vector3::new(0.3, -0.4, 1.0);
        let a = PluckerLine::from_points(&p, &(p + d)).expect("distinct");
        let b = PluckerLine::from_points(&(p + d * 2.0), &(p + d * 3.0)).expect("distinct");
        assert!((a.moment() - b.moment()).norm() < 1e-14);
        assert!(a.distance_to_point(&(p + d * 7.5)) < 1e-14);
        assert!(a.distance_to_point(&a.closest_point_to_origin()) < 1e-14);
        assert!(a.closest_point_to_origin().dot(a.direction()).abs() < 1e-13);
        assert!(PluckerLine::from_points(&p, &p).is_none());
        assert!(PluckerLine::new(d, d).is_none(), "d·m ≠ 0 is not a line");
    }

    #[test]
    fn transform_agrees_with_transforming_points_and_jacobians_match() {
        let mut rng = SplitMix(7);
        for _ in 0..50 {
            let (p, q) = (random_point(&mut rng), random_point(&mut rng));
            let t = random_pose(&mut rng);
            let line = PluckerLine::from_points(&p, &q).expect("distinct");
            let moved = line.transform(&t);
            let direct = PluckerLine::from_points(&t.act(&p), &t.act(&q)).expect("distinct");
            assert!((moved.to_vector() - direct.to_vector()).norm() < 1e-12);
            let (_, j_pose, j_line) = line.transform_with_jacobians(&t);
            let num_pose = numeric_jacobian::<6, 6>(&Vector6::zeros(), |xi| {
                line.transform(&t.plus(xi)).to_vector()
            });
            assert!((j_pose - num_pose).abs().max() < 1e-6, "{j_pose}{num_pose}");
            let num_line = numeric_jacobian::<6, 6>(&line.to_vector(), |v| {
                // The transform is linear in [d; m]; apply the formula to raw coordinates.
                let d = Vector3::new(v[0], v[1], v[2]);
                let m = Vector3::new(v[3], v[4], v[5]);
                let r = t.rotation();
                let da = r.act(&d);
                let ma = r.act(&m) + t.translation().cross(&da);
                Vector6::new(da.x, da.y, da.z, ma.x, ma.y, ma.z)
            });
            assert!((j_line - num_line).abs().max() < 1e-8);
        }
    }

    #[test]
    fn projected_lines_contain_the_projected_points() {
        let mut rng = SplitMix(11);
        let k = Pinhole {
            fx: 1650.0,
            fy: 1640.0,
            cx: 640.0,
            cy: 360.0,
        };
        for _ in 0..50 {
            let t_cam_world = random_pose(&mut rng);
            let (p, q) = (random_point(&mut rng), random_point(&mut rng));
            let world = PluckerLine::from_points(&p, &q).expect("distinct");
            // Through the pinhole K_L.
            let l = project_line(&k, &world.transform(&t_cam_world));
            // Through the general 3x6 line projection matrix of P = K [R | t].
            let mut rt = Matrix3x4::zeros();
            rt.fixed_view_mut::<3, 3>(0, 0)
                .copy_from(&t_cam_world.rotation().matrix());
            rt.fixed_view_mut::<3, 1>(0, 3)
                .copy_from(t_cam_world.translation());
            let pm = k.matrix() * rt;
            let l2 = line_projection_matrix(&pm) * world.to_vector();
            assert!(
                (l.normalize().cross(&l2.normalize())).norm() < 1e-9,
                "{l} vs {l2}"
            );
            for s in [-1.0, 0.0, 0.3, 1.0, 2.5] {
                let x = t_cam_world.act(&(p + (q - p) * s));
                if x.z.abs() < 1e-3 {
                    continue;
                }
                let px = Vector2::new(k.fx * x.x / x.z + k.cx, k.fy * x.y / x.z + k.cy);
                let d = signed_distance(&l, &px);
                assert!(d.abs() < 1e-7 * px.norm().max(1.0), "distance {d} px");
            }
        }
    }

    #[test]
    fn signed_distance_is_euclidean_and_its_jacobians_match() {
        // The line y = 2 (0·u + 1·v − 2 = 0), scaled: distance of (5, 7) is +5.
        let l = Vector3::new(0.0, 3.0, -6.0);
        assert!((signed_distance(&l, &Vector2::new(5.0, 7.0)) - 5.0).abs() < 1e-15);
        assert!((signed_distance(&(-l), &Vector2::new(5.0, 7.0)) + 5.0).abs() < 1e-15);
        let line = image_line_through(&Vector2::new(0.0, 0.0), &Vector2::new(10.0, 10.0));
        let d = signed_distance(&line, &Vector2::new(0.0, 2.0)).abs();
        assert!((d - 2.0f64.sqrt()).abs() < 1e-14);
        let l = Vector3::new(0.3, -0.8, 120.0);
        let p = Vector2::new(400.0, 250.0);
        let (_, jl, jp) = signed_distance_with_jacobians(&l, &p);
        let nl = numeric_jacobian::<1, 3>(&l, |v| nalgebra::Vector1::new(signed_distance(v, &p)));
        let np = numeric_jacobian::<1, 2>(&p, |v| nalgebra::Vector1::new(signed_distance(&l, v)));
        assert!(
            (jl - nl).abs().max() < 1e-4 * jl.abs().max(),
            "{jl} vs {nl}"
        );
        assert!((jp - np).abs().max() < 1e-8);
    }
}
