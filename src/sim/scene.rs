//! The simulated world: planar textured rectangles (room walls, floor, target box faces,
//! checkerboards, line sets) attached either to the world or to a moving target.
//!
//! Why rectangles only: every calibration target rigcal uses (box, checkerboard, planar line
//! set) and every room is made of planar patches, and planes keep ray casting exact and the
//! set of visual edges finite and known. The scene lists its edges explicitly ([`SceneEdge`]):
//! surface outlines (box edges, room corners) and texture boundaries, deduplicated, so the event
//! camera can render events from edges instead of from pixels.
//!
//! Shading is Lambertian under one directional light plus ambient, so the image is piecewise
//! constant — sharp edges with exactly known positions. Frames: the world is z-up; a surface's
//! geometry is in its body frame (`World` or `Target`), and the target moves with
//! `T_world_target(t)`.

use nalgebra::{Isometry3, Point3, Unit, Vector3};

use super::material::Material;
use super::texture::{PaintedLine, Texture};
use super::trajectory::Trajectory;

/// Which rigid body a surface or edge is attached to.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Body {
    /// Fixed in the world.
    World,
    /// Moves with the target trajectory `T_world_target(t)`.
    Target,
}

/// A textured rectangle `origin + u·u_axis + v·v_axis`, `u ∈ [0, size[0]]`, `v ∈ [0, size[1]]`,
/// in its body's frame. Its normal is `u_axis × v_axis`; both sides are visible.
#[derive(Clone, Debug, PartialEq)]
pub struct Surface {
    /// The body it is attached to.
    pub body: Body,
    /// Corner at `(u, v) = (0, 0)`, body frame, metres.
    pub origin: Point3<f64>,
    /// Unit direction of `u`.
    pub u_axis: Unit<Vector3<f64>>,
    /// Unit direction of `v`, orthogonal to `u_axis`.
    pub v_axis: Unit<Vector3<f64>>,
    /// Width along `u` and height along `v`, metres.
    pub size: [f64; 2],
    /// Material.
    pub material: Material,
}

impl Surface {
    /// The body-frame point at surface coordinates `(u, v)`.
    pub fn point(&self, u: f64, v: f64) -> Point3<f64> {
        self.origin + self.u_axis.into_inner() * u + self.v_axis.into_inner() * v
    }

    /// Unit normal `u_axis × v_axis` in the body frame.
    pub fn normal(&self) -> Vector3<f64> {
        self.u_axis.cross(&self.v_axis).normalize()
    }
}

/// A straight visual edge of the scene, in its body's frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SceneEdge {
    /// The body the edge moves with.
    pub body: Body,
    /// Start point, body frame.
    pub a: Point3<f64>,
    /// End point, body frame.
    pub b: Point3<f64>,
}

/// Illumination: one directional light plus ambient.
///
/// `radiance = albedo · (ambient + (1 − ambient) · max(0, n · l))`, `n` the normal facing the
/// viewer, `l` the unit direction towards the light.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Lighting {
    /// Unit direction towards the light, world frame (default: from above, slightly tilted).
    pub towards_light: Unit<Vector3<f64>>,
    /// Ambient fraction in [0, 1] (default 0.4).
    pub ambient: f64,
}

impl Default for Lighting {
    fn default() -> Self {
        Lighting {
            towards_light: Unit::new_normalize(Vector3::new(-0.3, 0.4, 1.0)),
            ambient: 0.4,
        }
    }
}

/// The scene: surfaces, their edges, lighting and the target's motion.
#[derive(Clone, Debug)]
pub struct Scene {
    surfaces: Vec<Surface>,
    edges: Vec<SceneEdge>,
    /// `T_world_target(t)`.
    pub target_motion: Trajectory,
    /// Illumination.
    pub lighting: Lighting,
    /// Radiance returned by rays that hit nothing (default 0.05).
    pub background_radiance: f64,
}

/// The six faces of an axis-aligned box `[0, sx] × [0, sy] × [0, sz]` in its own frame, in
/// this order: −x, +x, −y, +y, −z, +z.
pub const BOX_FACES: usize = 6;

impl Scene {
    /// An empty scene with a fixed target at the world origin.
    pub fn new() -> Self {
        Scene {
            surfaces: Vec::new(),
            edges: Vec::new(),
            target_motion: Trajectory::fixed(Isometry3::identity()),
            lighting: Lighting::default(),
            background_radiance: 0.05,
        }
    }

    /// The surfaces.
    pub fn surfaces(&self) -> &[Surface] {
        &self.surfaces
    }

    /// Every visual edge (surface outlines and texture boundaries), deduplicated.
    pub fn edges(&self) -> &[SceneEdge] {
        &self.edges
    }

    /// Adds a surface and its edges (outline and texture boundaries).
    pub fn add_surface(&mut self, s: Surface) {
        let [w, h] = s.size;
        let corners = [
            s.point(0.0, 0.0),
            s.point(w, 0.0),
            s.point(w, h),
            s.point(0.0, h),
        ];
        for k in 0..4 {
            self.push_edge(s.body, corners[k], corners[(k + 1) % 4]);
        }
        for e in s.material.texture.edges(w, h) {
            self.push_edge(s.body, s.point(e.a[0], e.a[1]), s.point(e.b[0], e.b[1]));
        }
        self.surfaces.push(s);
    }

    fn push_edge(&mut self, body: Body, a: Point3<f64>, b: Point3<f64>) {
        if (b - a).norm() < 1e-9 {
            return;
        }
        let same = |p: &Point3<f64>, q: &Point3<f64>| (p - q).norm() < 1e-7;
        let dup = self.edges.iter().any(|e| {
            e.body == body
                && ((same(&e.a, &a) && same(&e.b, &b)) || (same(&e.a, &b) && same(&e.b, &a)))
        });
        if !dup {
            self.edges.push(SceneEdge { body, a, b });
        }
    }

    /// Adds an axis-aligned box of `size` (metres) whose corner `(0,0,0)` is at `T_body_box`,
    /// one material per face in the order of [`BOX_FACES`] (−x, +x, −y, +y, −z, +z). Face
    /// coordinates `(u, v)` start at the face's lowest corner.
    pub fn add_box(
        &mut self,
        body: Body,
        t_body_box: Isometry3<f64>,
        size: [f64; 3],
        materials: [Material; BOX_FACES],
    ) {
        let [sx, sy, sz] = size;
        let e = |i: usize| Vector3::ith(i, 1.0);
        // (origin, u axis, v axis, u size, v size), outward normal = u × v.
        let faces: [(Vector3<f64>, usize, usize, f64, f64); BOX_FACES] = [
            (Vector3::zeros(), 2, 1, sz, sy),           // -x: z × y = -x
            (Vector3::new(sx, 0.0, 0.0), 1, 2, sy, sz), // +x: y × z = +x
            (Vector3::zeros(), 0, 2, sx, sz),           // -y: x × z = -y
            (Vector3::new(0.0, sy, 0.0), 2, 0, sz, sx), // +y: z × x = +y
            (Vector3::zeros(), 1, 0, sy, sx),           // -z: y × x = -z
            (Vector3::new(0.0, 0.0, sz), 0, 1, sx, sy), // +z: x × y = +z
        ];
        for ((o, ui, vi, w, h), m) in faces.into_iter().zip(materials) {
            let origin = t_body_box * Point3::from(o);
            self.add_surface(Surface {
                body,
                origin,
                u_axis: Unit::new_normalize(t_body_box.rotation * e(ui)),
                v_axis: Unit::new_normalize(t_body_box.rotation * e(vi)),
                size: [w, h],
                material: m,
            });
        }
    }

    /// Adds the inside of an axis-aligned room `[x0, x1] × [y0, y1] × [0, height]` (world):
    /// floor, ceiling and four walls.
    pub fn add_room(
        &mut self,
        x: [f64; 2],
        y: [f64; 2],
        height: f64,
        floor: Material,
        ceiling: Material,
        walls: [Material; 4],
    ) {
        let size = [x[1] - x[0], y[1] - y[0], height];
        let mut mats = walls.into_iter();
        let mut next = || mats.next().expect("walls has exactly four materials");
        let w_mx = next();
        let w_px = next();
        let w_my = next();
        let w_py = next();
        self.add_box(
            Body::World,
            Isometry3::translation(x[0], y[0], 0.0),
            size,
            [w_mx, w_px, w_my, w_py, floor, ceiling],
        );
    }

    /// Adds a furnished room `[0, sx] × [0, sy] × [0, sz]` in the frame `T_world_room`
    /// (z up, floor at z = 0): a low-contrast checkered floor (1 m squares, reflectivity 0.3),
    /// a uniform ceiling, three walls with stripes of different contrast and, on the +x wall,
    /// four painted background lines (two horizontal 0.6 m above the floor and 0.8 m below the
    /// ceiling, two vertical at a quarter and 0.7 of the wall's width) of albedo 0.35 on the
    /// wall's 0.6 (grey tape: about 2 events per pixel as an edge passes; black tape at 0.15
    /// made 5–6, and these four lines were then 47 % of the events of the demo's first 4 s) and
    /// lidar reflectivity 0.4.
    pub fn add_furnished_room(&mut self, t_world_room: Isometry3<f64>, size: [f64; 3]) {
        let [_, sy, sz] = size;
        let stripes = |period, width, bg, fg| {
            Material::textured(Texture::Stripes {
                period_m: period,
                stripe_width_m: width,
                offset_m: 0.35,
                along_u: false,
                background: bg,
                stripe: fg,
            })
        };
        let lines = Material::textured(Texture::Lines {
            background: 0.6,
            ink: 0.35,
            lines: vec![
                PaintedLine {
                    a: [0.5, 0.6],
                    b: [sy - 0.5, 0.6],
                    width_m: 0.05,
                },
                PaintedLine {
                    a: [0.5, sz - 0.8],
                    b: [sy - 0.5, sz - 0.8],
                    width_m: 0.05,
                },
                PaintedLine {
                    a: [0.25 * sy, 0.3],
                    b: [0.25 * sy, sz - 0.3],
                    width_m: 0.04,
                },
                PaintedLine {
                    a: [sy - 1.8, 0.3],
                    b: [sy - 1.8, sz - 0.3],
                    width_m: 0.04,
                },
            ],
        })
        .with_reflectivity(0.4);
        let floor = Material::textured(Texture::Checker {
            square_m: 1.0,
            dark: 0.3,
            light: 0.45,
        })
        .with_reflectivity(0.3);
        self.add_box(
            Body::World,
            t_world_room,
            size,
            [
                stripes(1.3, 0.25, 0.55, 0.35),
                lines, // +x wall
                stripes(0.9, 0.12, 0.7, 0.25),
                stripes(1.1, 0.2, 0.5, 0.8),
                floor,
                Material::uniform(0.8),
            ],
        );
    }

    /// A furnished demo room (8 × 6 × 3 m, [`Scene::add_furnished_room`] over
    /// `[−4, 4] × [−3, 3] × [0, 3]`) and a 0.6 × 0.4 × 0.3 m box target on a stand at
    /// `(2, 0, 1.0)` whose faces have different albedos and a checkerboard on the face
    /// towards −x.
    pub fn demo_room() -> Self {
        let mut s = Scene::new();
        s.add_furnished_room(Isometry3::translation(-4.0, -3.0, 0.0), [8.0, 6.0, 3.0]);
        let checker = Material::textured(Texture::Checker {
            square_m: 0.1,
            dark: 0.08,
            light: 0.9,
        })
        .with_reflectivity(0.7);
        s.add_box(
            Body::Target,
            Isometry3::translation(2.0 - 0.15, -0.3, 0.85),
            [0.3, 0.6, 0.4],
            [
                checker,
                Material::uniform(0.5),
                Material::uniform(0.35).with_reflectivity(0.9),
                Material::uniform(0.65),
                Material::uniform(0.2),
                Material::uniform(0.75),
            ],
        );
        s
    }

    /// The surfaces placed in the world at time `t_s` (for ray casting).
    pub fn at(&self, t_s: f64) -> PosedScene<'_> {
        let t_world_target = self.target_motion.pose(t_s);
        let surfaces = self
            .surfaces
            .iter()
            .map(|s| {
                let iso = match s.body {
                    Body::World => Isometry3::identity(),
                    Body::Target => t_world_target,
                };
                let u = iso.rotation * s.u_axis.into_inner();
                let v = iso.rotation * s.v_axis.into_inner();
                PosedSurface {
                    origin: iso * s.origin,
                    u,
                    v,
                    normal: u.cross(&v).normalize(),
                    size: s.size,
                }
            })
            .collect();
        PosedScene {
            scene: self,
            surfaces,
            t_world_target,
        }
    }

    /// `T_world_body(t)`.
    pub fn body_pose(&self, body: Body, t_s: f64) -> Isometry3<f64> {
        match body {
            Body::World => Isometry3::identity(),
            Body::Target => self.target_motion.pose(t_s),
        }
    }
}

impl Default for Scene {
    fn default() -> Self {
        Scene::new()
    }
}

/// A surface in world coordinates at one instant.
#[derive(Clone, Copy, Debug)]
pub struct PosedSurface {
    /// Corner `(0, 0)`, world.
    pub origin: Point3<f64>,
    /// Unit `u` direction, world.
    pub u: Vector3<f64>,
    /// Unit `v` direction, world.
    pub v: Vector3<f64>,
    /// Unit normal `u × v`, world.
    pub normal: Vector3<f64>,
    /// Size along `u`, `v`, metres.
    pub size: [f64; 2],
}

/// The scene frozen at one instant: world-frame surfaces, ready for ray casting.
#[derive(Clone, Debug)]
pub struct PosedScene<'a> {
    /// The scene.
    pub scene: &'a Scene,
    /// World-frame surfaces, same order as [`Scene::surfaces`].
    pub surfaces: Vec<PosedSurface>,
    /// `T_world_target` at this instant.
    pub t_world_target: Isometry3<f64>,
}
