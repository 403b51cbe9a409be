//! Shared test helpers: a minimal spinning-lidar ray caster over a scene of planes and boxes.
//!
//! The scene is given in the lidar frame (origin at the sensor). Rays are cast on a grid of
//! rings (elevations) × azimuths, every hit gets Gaussian range noise along its ray, and every
//! point keeps the identity of the surface (and box face) it came from, so tests can measure
//! precision and recall by plane identity. Used by the lidar integration tests and the
//! lidar-features bench.

#![allow(dead_code)]

use nalgebra::Vector3;
use rigcal::geometry::SE3;
use rigcal::lidar::*;
use rigcal::sources::pointcloud::PointCloud;
use rigcal::testing::rng::SplitMix64;

/// What a ray can hit.
#[derive(Clone, Debug)]
pub enum Surface {
    /// An infinite plane `nᵀx + d = 0` (floor, wall).
    Plane { normal: Vector3<f64>, d: f64 },
    /// A box: pose `T_lidar_box` (origin at its centre) and side lengths along its axes.
    Cuboid { pose: SE3, size: [f64; 3] },
}

/// Which surface a point came from: surface index, and for a box the face as
/// `2·axis + (1 if +axis else 0)`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub struct Label {
    pub surface: usize,
    pub face: Option<usize>,
}

/// A spinning lidar's sampling pattern.
#[derive(Clone, Debug)]
pub struct ScanPattern {
    /// Ring elevations, radians, lowest first.
    pub elevations: Vec<f64>,
    /// Azimuths swept, radians.
    pub azimuths: Vec<f64>,
    /// Longest range, metres.
    pub max_range: f64,
}

impl ScanPattern {
    /// `rings` rings evenly from `el_lo` to `el_hi` degrees, azimuths from `az_lo` to `az_hi`
    /// degrees in steps of `az_step` degrees.
    pub fn spinning(
        rings: usize,
        el_deg: (f64, f64),
        az_deg: (f64, f64),
        az_step_deg: f64,
    ) -> Self {
        let elevations = (0..rings)
            .map(|k| {
                (el_deg.0 + (el_deg.1 - el_deg.0) * k as f64 / (rings - 1) as f64).to_radians()
            })
            .collect();
        let n_az = ((az_deg.1 - az_deg.0) / az_step_deg).round() as usize + 1;
        let azimuths = (0..n_az)
            .map(|k| (az_deg.0 + az_step_deg * k as f64).to_radians())
            .collect();
        ScanPattern {
            elevations,
            azimuths,
            max_range: 80.0,
        }
    }

    /// A 64-ring pattern (HDL-64-like elevations −24.9° … +2°) over ±40° azimuth (the part of
    /// the sweep that holds the scene) at 0.2°.
    pub fn hdl64_front() -> Self {
        Self::spinning(64, (-24.9, 2.0), (-40.0, 40.0), 0.2)
    }
}

/// Distance along the unit ray `d` from the origin to the surface, and the face hit.
fn intersect(surface: &Surface, d: &Vector3<f64>) -> Option<(f64, Option<usize>)> {
    match surface {
        Surface::Plane { normal, d: off } => {
            let denom = normal.dot(d);
            if denom.abs() < 1e-12 {
                return None;
            }
            let t = -off / denom;
            (t > 0.0).then_some((t, None))
        }
        Surface::Cuboid { pose, size } => {
            let o = pose.inverse_act(&Vector3::zeros());
            let dir = pose.rotation().inverse().act(d);
            let (mut t_in, mut t_out, mut face) = (f64::NEG_INFINITY, f64::INFINITY, 0usize);
            for a in 0..3 {
                let h = 0.5 * size[a];
                if dir[a].abs() < 1e-15 {
                    if o[a].abs() > h {
                        return None;
                    }
                    continue;
                }
                let (t1, t2) = ((-h - o[a]) / dir[a], (h - o[a]) / dir[a]);
                let (lo, hi) = if t1 < t2 { (t1, t2) } else { (t2, t1) };
                if lo > t_in {
                    t_in = lo;
                    // entering through the face whose outward normal opposes the ray
                    face = 2 * a + usize::from(dir[a] < 0.0);
                }
                t_out = t_out.min(hi);
            }
            (t_in <= t_out && t_in > 0.0).then_some((t_in, Some(face)))
        }
    }
}

/// Casts every ray of `pattern` into `scene`; the nearest hit gets range noise `sigma_m`.
/// Returns the cloud (with `ring` set and unit `intensity`) and each point's label.
pub fn cast(
    scene: &[Surface],
    pattern: &ScanPattern,
    sigma_m: f64,
    seed: u64,
) -> (PointCloud, Vec<Label>) {
    let mut rng = SplitMix64(seed);
    let mut cloud = PointCloud::with_capacity(pattern.elevations.len() * pattern.azimuths.len());
    let mut rings = vec![];
    let mut labels = vec![];
    for (ring, el) in pattern.elevations.iter().enumerate() {
        for az in &pattern.azimuths {
            let d = Vector3::new(el.cos() * az.cos(), el.cos() * az.sin(), el.sin());
            let mut best: Option<(f64, Label)> = None;
            for (s, surface) in scene.iter().enumerate() {
                if let Some((t, face)) = intersect(surface, &d)
                    && t < pattern.max_range
                    && best.is_none_or(|(b, _)| t < b)
                {
                    best = Some((t, Label { surface: s, face }));
                }
            }
            if let Some((t, label)) = best {
                let p = d * (t + sigma_m * rng.normal());
                cloud.x.push(p.x);
                cloud.y.push(p.y);
                cloud.z.push(p.z);
                rings.push(ring as u16);
                labels.push(label);
            }
        }
    }
    cloud.width = cloud.x.len() as u32;
    cloud.intensity = Some(vec![1.0; cloud.x.len()]);
    cloud.ring = Some(rings);
    (cloud, labels)
}

/// The target box's size, metres.
pub const TARGET_SIZE: [f64; 3] = [0.6, 0.4, 0.3];
/// Floor height below the lidar, metres.
pub const FLOOR_Z: f64 = -1.2;

/// Floor, two walls and clutter boxes of other sizes (one shares two of the target's side
/// lengths), in the lidar frame; the target is appended by [`scene_with_target`].
pub fn clutter_scene() -> Vec<Surface> {
    let on_floor = |x: f64, y: f64, yaw_deg: f64, size: [f64; 3]| Surface::Cuboid {
        pose: SE3::from_xyz_rpy_deg([x, y, FLOOR_Z + 0.5 * size[2]], [0.0, 0.0, yaw_deg]),
        size,
    };
    vec![
        Surface::Plane {
            normal: Vector3::z(),
            d: -FLOOR_Z,
        },
        Surface::Plane {
            normal: -Vector3::x(),
            d: 8.0,
        },
        Surface::Plane {
            normal: Vector3::y(),
            d: 5.0,
        },
        on_floor(4.5, 2.2, 20.0, [1.0, 0.8, 0.5]),
        on_floor(2.5, -1.8, -35.0, [0.25, 0.25, 0.25]),
        on_floor(5.5, -2.8, 10.0, [0.6, 0.6, 0.3]),
        on_floor(6.5, 0.8, 45.0, [1.2, 0.5, 1.5]),
    ]
}

/// Index of the target in [`scene_with_target`]'s list.
pub const TARGET: usize = 7;

/// The clutter scene plus the target box at `T_lidar_target`.
pub fn scene_with_target(t_lidar_target: &SE3) -> Vec<Surface> {
    let mut s = clutter_scene();
    s.push(Surface::Cuboid {
        pose: *t_lidar_target,
        size: TARGET_SIZE,
    });
    s
}

/// Target poses in the lidar frame: 3–4.5 m ahead, on a stand above the floor, turned so that
/// two or three faces are visible.
pub fn target_poses() -> Vec<SE3> {
    vec![
        SE3::from_xyz_rpy_deg([3.0, 0.3, -0.4], [0.0, 0.0, 35.0]),
        SE3::from_xyz_rpy_deg([3.5, -0.6, -0.2], [10.0, -15.0, -30.0]),
        SE3::from_xyz_rpy_deg([4.2, 0.9, -0.5], [-20.0, 5.0, 60.0]),
        SE3::from_xyz_rpy_deg([3.2, -0.1, -0.6], [30.0, 20.0, 10.0]),
        SE3::from_xyz_rpy_deg([2.8, 1.2, -0.3], [0.0, -25.0, -50.0]),
    ]
}

/// The plane of box face `face` (`2·axis + positive`) in the lidar frame, outward normal.
pub fn face_plane(pose: &SE3, size: &[f64; 3], face: usize) -> (Vector3<f64>, f64) {
    let axis = face / 2;
    let sign = if face % 2 == 1 { 1.0 } else { -1.0 };
    let n_t = Vector3::ith(axis, sign);
    let n = pose.rotation().act(&n_t);
    let centre = pose.act(&(n_t * 0.5 * size[axis]));
    (n, -n.dot(&centre))
}

/// The 12 edges of a box as `(start, end)` in the frame `pose` maps into.
pub fn box_edges(pose: &SE3, size: &[f64; 3]) -> Vec<(Vector3<f64>, Vector3<f64>)> {
    let mut edges = vec![];
    for along in 0..3 {
        let (a, b) = ((along + 1) % 3, (along + 2) % 3);
        for (sa, sb) in [(-1.0, -1.0), (-1.0, 1.0), (1.0, -1.0), (1.0, 1.0)] {
            let mut p = Vector3::zeros();
            p[a] = sa * 0.5 * size[a];
            p[b] = sb * 0.5 * size[b];
            let mut q = p;
            p[along] = -0.5 * size[along];
            q[along] = 0.5 * size[along];
            edges.push((pose.act(&p), pose.act(&q)));
        }
    }
    edges
}

/// Distance from `p` to the segment `(a, b)`.
pub fn segment_distance(p: &Vector3<f64>, a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    let ab = b - a;
    let s = (ab.dot(&(p - a)) / ab.norm_squared()).clamp(0.0, 1.0);
    (p - (a + s * ab)).norm()
}

/// Range noise of the synthetic scans, metres.
pub const SIGMA: f64 = 0.015;

/// Faces, edge points and per-point labels of one scan.
pub struct Extracted {
    pub points: Vec<Vector3<f64>>,
    pub labels: Vec<Label>,
    pub faces: Vec<TargetFace>,
    pub edges: Vec<TargetEdgePoint>,
}

/// Casts a scan of the target at `pose` with range noise `sigma` and runs the lidar feature
/// pipeline with default options.
pub fn extract(pose: &SE3, sigma: f64, seed: u64) -> Extracted {
    let (cloud, labels) = cast(
        &scene_with_target(pose),
        &ScanPattern::hdl64_front(),
        sigma,
        seed,
    );
    let finite = finite_points(&cloud);
    assert_eq!(
        finite.points.len(),
        cloud.len(),
        "the ray caster writes finite points only"
    );
    let (_, segments) = segment_planes(
        &finite.points,
        &NormalOptions::default(),
        &RegionGrowingOptions::default(),
    )
    .expect("segmentation");
    let shape = TargetShape::Box {
        size_m: TARGET_SIZE,
    };
    let faces = find_target_faces(
        &finite.points,
        &segments,
        &shape,
        &TargetFaceOptions::default(),
    );
    let opts = RingEdgeOptions::default();
    let rings = ring_indices(&finite.points, cloud.ring.as_deref(), &opts).expect("rings");
    let jumps = jump_edges(&finite.points, &rings, &opts);
    let edges = target_edge_points(&finite.points, &jumps, &faces, 0.05);
    Extracted {
        points: finite.points,
        labels,
        faces,
        edges,
    }
}
