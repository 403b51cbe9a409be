//! Lidar target features on ray-cast scans: a 64-ring spinning lidar looking at floor, two
//! walls, clutter boxes of other sizes and the 0.6 × 0.4 × 0.3 m target box in several poses,
//! with 1.5 cm range noise. The target's faces must be found (all visible faces, nothing
//! else), their planes must agree with the truth within bounds derived from the noise, and
//! the edge points must lie on the box's true edges.

mod lidar_common;

use std::collections::BTreeMap;
use std::sync::OnceLock;

use lidar_common::*;
use rigcal::lidar::*;

/// Every view's extraction, computed once and shared by the tests (each scan takes ~0.5 s in a
/// debug build).
fn extracted() -> &'static [(rigcal::geometry::SE3, Extracted)] {
    static ALL: OnceLock<Vec<(rigcal::geometry::SE3, Extracted)>> = OnceLock::new();
    ALL.get_or_init(|| {
        target_poses()
            .into_iter()
            .enumerate()
            .map(|(v, pose)| {
                let ex = extract(&pose, SIGMA, 100 + v as u64);
                (pose, ex)
            })
            .collect()
    })
}

#[test]
fn target_faces_are_found_with_precision_and_recall_one_and_planes_within_noise_bounds() {
    for (v, (pose, ex)) in extracted().iter().enumerate() {
        // true visible faces: target faces with at least 100 returns. (A face seen at grazing
        // incidence by two or three rings gets fewer; its k-NN normals are ill-conditioned and
        // it is not reliably segmented — a known limit, see the module docs of `normals`.)
        let mut hits: BTreeMap<usize, usize> = BTreeMap::new();
        for l in &ex.labels {
            if l.surface == TARGET {
                *hits
                    .entry(l.face.expect("box hits have a face"))
                    .or_default() += 1;
            }
        }
        let visible: Vec<usize> = hits
            .iter()
            .filter(|(_, n)| **n >= 100)
            .map(|(f, _)| *f)
            .collect();
        assert!(
            visible.len() >= 2,
            "view {v}: the scene shows at least two faces ({hits:?})"
        );

        let mut matched = vec![];
        for face in &ex.faces {
            // the face's majority label and its purity
            let mut count: BTreeMap<Label, usize> = BTreeMap::new();
            for &i in &face.indices {
                *count.entry(ex.labels[i as usize]).or_default() += 1;
            }
            let (label, n) = count
                .iter()
                .max_by_key(|(_, n)| **n)
                .expect("faces have points");
            let purity = *n as f64 / face.indices.len() as f64;
            assert_eq!(
                label.surface, TARGET,
                "view {v}: a found face is not on the target: {label:?}"
            );
            let true_face = label.face.expect("target face");
            assert!(
                purity >= 0.95,
                "view {v}: face {true_face} purity {purity}: {count:?}"
            );
            // the points from elsewhere are edge-ambiguous ones: within 3σ of a true box edge,
            // where range noise along the ray can carry a return closer to the other plane
            let box_edges = box_edges(pose, &TARGET_SIZE);
            for &i in &face.indices {
                if ex.labels[i as usize] != *label {
                    let p = ex.points[i as usize];
                    let d = box_edges
                        .iter()
                        .map(|(a, b)| segment_distance(&p, a, b))
                        .fold(f64::INFINITY, f64::min);
                    assert!(
                        d < 3.0 * SIGMA,
                        "view {v}: point {i} of face {true_face} is from {:?}, {d} m from any edge",
                        ex.labels[i as usize]
                    );
                }
            }
            assert_eq!(face.normal_axis, true_face / 2, "view {v}: face identity");
            assert!(
                !matched.contains(&true_face),
                "view {v}: face {true_face} found twice"
            );
            matched.push(true_face);

            // plane bounds from the noise: normal within 5σ_θ, offset at the centroid within
            // 5σ/√N, σ_θ = σ / (√N · s_min) with s_min the smaller in-plane spread
            let fit = fit_plane(&ex.points, &face.indices).expect("plane");
            let (n_true, d_true) = face_plane(pose, &TARGET_SIZE, true_face);
            let count = face.indices.len() as f64;
            let s_min = fit.eigenvalues[1].sqrt();
            let angle = face.plane.normal.dot(&n_true).clamp(-1.0, 1.0).acos();
            let angle_bound = 5.0 * SIGMA / (count.sqrt() * s_min);
            assert!(
                angle < angle_bound,
                "view {v} face {true_face}: normal off by {angle} rad > {angle_bound}"
            );
            let offset = n_true.dot(&fit.centroid) + d_true;
            let offset_bound = 5.0 * SIGMA / count.sqrt();
            assert!(
                offset.abs() < offset_bound,
                "view {v} face {true_face}: offset {offset} m > {offset_bound}"
            );
        }
        // recall: every face with enough returns is found (a face with fewer may be found too;
        // precision was checked above by label)
        for f in &visible {
            assert!(
                matched.contains(f),
                "view {v}: visible face {f} not found ({matched:?})"
            );
        }
    }
}

#[test]
fn edge_points_lie_on_the_true_box_edges() {
    for (v, (pose, ex)) in extracted().iter().enumerate() {
        let edges = box_edges(pose, &TARGET_SIZE);
        assert!(
            ex.edges.len() >= 15,
            "view {v}: only {} edge points",
            ex.edges.len()
        );
        let mut dist: Vec<f64> = vec![];
        for e in &ex.edges {
            let p = ex.points[e.index as usize];
            let d = edges
                .iter()
                .map(|(a, b)| segment_distance(&p, a, b))
                .fold(f64::INFINITY, f64::min);
            dist.push(d);
            assert_eq!(
                ex.labels[e.index as usize].surface, TARGET,
                "view {v}: edge point off the target"
            );
        }
        dist.sort_by(f64::total_cmp);
        let median = dist[dist.len() / 2];
        let worst = dist[dist.len() - 1];
        eprintln!(
            "view {v}: {} edge points, median {median:.4} m, max {worst:.4} m",
            dist.len()
        );
        // An edge return lies within one azimuth step (0.2° · 4.5 m ≈ 1.6 cm) or, for an edge
        // running along the ring, one ring spacing (0.43° · 4.5 m ≈ 3.4 cm) of the edge; the
        // range noise (σ = 1.5 cm) adds to that along grazing rays.
        assert!(
            median < 0.02,
            "view {v}: median edge-point distance {median} m"
        );
        assert!(
            worst < 0.06,
            "view {v}: an edge point is {worst} m from every true edge"
        );
    }
}

#[test]
fn segmentation_is_bit_identical_with_one_or_two_threads() {
    let (cloud, _) = cast(
        &scene_with_target(&target_poses()[1]),
        &ScanPattern::hdl64_front(),
        SIGMA,
        7,
    );
    let points = finite_points(&cloud).points;
    let run = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .expect("a thread pool");
        pool.install(|| {
            segment_planes(
                &points,
                &NormalOptions::default(),
                &RegionGrowingOptions::default(),
            )
            .expect("segmentation")
        })
    };
    let (n1, s1) = run(1);
    let (n2, s2) = run(2);
    assert!(n1 == n2, "normals differ between thread counts");
    assert!(s1 == s2, "segments differ between thread counts");
    assert!(s1.len() > 5);
}
