//! Exact ray casting against the scene's rectangles.
//!
//! Brute force over all surfaces: scenes have tens of rectangles, and a ray–rectangle test is a
//! dot product, a division and two range checks, so a BVH would not pay for itself.

use nalgebra::{Point3, Vector3};

use super::scene::PosedScene;

/// The first surface a ray meets.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hit {
    /// Distance along the (unit) ray direction, metres.
    pub distance: f64,
    /// Hit point, world frame.
    pub point: Point3<f64>,
    /// Unit surface normal facing the ray origin, world frame.
    pub normal: Vector3<f64>,
    /// Index into [`Scene::surfaces`](super::scene::Scene::surfaces).
    pub surface: usize,
    /// Surface coordinates `(u, v)` of the hit, metres.
    pub uv: [f64; 2],
    /// Albedo at the hit.
    pub albedo: f64,
    /// Lidar reflectivity at the hit: material reflectivity × albedo.
    pub reflectivity: f64,
    /// `cos` of the angle between the ray and the normal, in (0, 1].
    pub cos_incidence: f64,
}

impl PosedScene<'_> {
    /// The nearest hit of the ray `origin + s·dir`, `s ∈ (s_min, s_max)`; `dir` need not be
    /// unit (it is normalised). `None` when the ray hits nothing.
    pub fn cast(
        &self,
        origin: &Point3<f64>,
        dir: &Vector3<f64>,
        s_min: f64,
        s_max: f64,
    ) -> Option<Hit> {
        let n = dir.norm();
        if n <= 0.0 || !n.is_finite() {
            return None;
        }
        let d = dir / n;
        let mut best: Option<(f64, usize, [f64; 2])> = None;
        let mut far = s_max;
        for (i, s) in self.surfaces.iter().enumerate() {
            let denom = s.normal.dot(&d);
            if denom.abs() < 1e-12 {
                continue;
            }
            let dist = s.normal.dot(&(s.origin - origin)) / denom;
            if !(dist > s_min && dist < far) {
                continue;
            }
            let p = origin + d * dist - s.origin;
            let u = p.dot(&s.u);
            let v = p.dot(&s.v);
            if u >= 0.0 && u <= s.size[0] && v >= 0.0 && v <= s.size[1] {
                far = dist;
                best = Some((dist, i, [u, v]));
            }
        }
        let (distance, surface, uv) = best?;
        let s = &self.surfaces[surface];
        let cos = s.normal.dot(&d);
        let normal = if cos > 0.0 { -s.normal } else { s.normal };
        let mat = &self.scene.surfaces()[surface].material;
        let albedo = mat.texture.albedo(uv[0], uv[1]);
        Some(Hit {
            distance,
            point: origin + d * distance,
            normal,
            surface,
            uv,
            albedo,
            reflectivity: mat.reflectivity * albedo,
            cos_incidence: cos.abs(),
        })
    }

    /// Shaded radiance at a hit (see [`Lighting`](super::scene::Lighting)).
    pub fn radiance(&self, hit: &Hit) -> f64 {
        let l = &self.scene.lighting;
        let diffuse = hit.normal.dot(&l.towards_light).max(0.0);
        hit.albedo * (l.ambient + (1.0 - l.ambient) * diffuse)
    }

    /// Radiance seen along a ray (background radiance when it hits nothing).
    pub fn radiance_along(&self, origin: &Point3<f64>, dir: &Vector3<f64>) -> f64 {
        match self.cast(origin, dir, 1e-6, f64::INFINITY) {
            Some(h) => self.radiance(&h),
            None => self.scene.background_radiance,
        }
    }
}

#[cfg(test)]
mod tests {
    use nalgebra::{Isometry3, Unit};

    use super::super::material::Material;
    use super::super::scene::{Body, Scene, Surface};
    use super::super::texture::Texture;
    use super::*;

    fn wall_scene() -> Scene {
        let mut s = Scene::new();
        // A 2 x 2 m checker wall in the plane x = 3, facing -x.
        s.add_surface(Surface {
            body: Body::World,
            origin: Point3::new(3.0, -1.0, 0.0),
            u_axis: Unit::new_normalize(Vector3::y()),
            v_axis: Unit::new_normalize(Vector3::z()),
            size: [2.0, 2.0],
            material: Material::textured(Texture::Checker {
                square_m: 0.5,
                dark: 0.1,
                light: 0.9,
            })
            .with_reflectivity(0.8),
        });
        s
    }

    #[test]
    fn analytic_hit_on_a_plane() {
        let s = wall_scene();
        let p = s.at(0.0);
        let o = Point3::new(0.0, 0.0, 1.0);
        let d = Vector3::new(3.0, 0.25, 0.1);
        let h = p
            .cast(&o, &d, 0.0, f64::INFINITY)
            .expect("the ray points at the wall");
        let expect = Point3::new(3.0, 0.25, 1.1);
        assert!((h.point - expect).norm() < 1e-12);
        assert!((h.distance - (expect - o).norm()).abs() < 1e-12);
        assert!((h.normal - Vector3::new(-1.0, 0.0, 0.0)).norm() < 1e-12);
        assert!((h.cos_incidence - 3.0 / d.norm()).abs() < 1e-12);
        // (u, v) = (1.25, 1.1): squares (2, 2) -> even -> dark.
        assert!((h.uv[0] - 1.25).abs() < 1e-12 && (h.uv[1] - 1.1).abs() < 1e-12);
        assert_eq!(h.albedo, 0.1);
        assert!((h.reflectivity - 0.08).abs() < 1e-12);
        // Outside the rectangle: miss.
        assert!(
            p.cast(&o, &Vector3::new(3.0, 1.5, 0.0), 0.0, f64::INFINITY)
                .is_none()
        );
        // Pointing away: miss.
        assert!(
            p.cast(&o, &Vector3::new(-1.0, 0.0, 0.0), 0.0, f64::INFINITY)
                .is_none()
        );
    }

    #[test]
    fn nearest_surface_wins_and_target_moves() {
        let mut s = wall_scene();
        s.add_box(
            Body::Target,
            Isometry3::translation(1.0, -0.1, 0.9),
            [0.2, 0.2, 0.2],
            std::array::from_fn(|_| Material::uniform(0.5)),
        );
        let o = Point3::new(0.0, 0.0, 1.0);
        let d = Vector3::x();
        let h = s
            .at(0.0)
            .cast(&o, &d, 0.0, f64::INFINITY)
            .expect("hits the box");
        assert!((h.distance - 1.0).abs() < 1e-12, "{}", h.distance);
        assert_eq!(h.surface, 1); // the box's -x face comes after the wall
        s.target_motion =
            super::super::trajectory::Trajectory::fixed(Isometry3::translation(0.0, 5.0, 0.0));
        let h = s
            .at(0.0)
            .cast(&o, &d, 0.0, f64::INFINITY)
            .expect("hits the wall");
        assert!((h.distance - 3.0).abs() < 1e-12);
    }

    #[test]
    fn demo_room_is_closed() {
        let s = Scene::demo_room();
        let p = s.at(0.0);
        let o = Point3::new(0.0, 0.0, 1.5);
        for k in 0..200 {
            let a = k as f64 * 0.7;
            let d = Vector3::new(a.cos(), a.sin(), (k as f64 * 0.31).sin());
            assert!(
                p.cast(&o, &d, 0.0, f64::INFINITY).is_some(),
                "ray {k} escaped"
            );
        }
        // 6 box faces + 6 room faces; the box has 12 edges, the room 12, plus texture edges.
        assert_eq!(s.surfaces().len(), 12);
        assert!(s.edges().len() > 24 + 4 * 6);
    }
}
