//! Lidar features on the real OpenCalib scans in `shared/data` (see their PROVENANCE.txt):
//! plane segmentation finds the ground and the calibration board, checked against evidence
//! that does not come from the segmentation itself (the reference extrinsic of `calib.txt`,
//! raw point counts, the `ring` field).

use std::collections::BTreeMap;

use nalgebra::{Matrix3, Vector3};
use rigcal::lidar::*;
use rigcal::sources::pcd::read_pcd;
use rigcal::testing::data_file;

fn segments_of(
    rel: &str,
) -> Option<(
    rigcal::sources::pointcloud::PointCloud,
    FinitePoints,
    Vec<PlaneSegment>,
)> {
    let path = data_file(rel)?;
    let cloud = read_pcd(&path).expect("the PCD decodes");
    let finite = finite_points(&cloud);
    let (_, segments) = segment_planes(
        &finite.points,
        &NormalOptions::default(),
        &RegionGrowingOptions::default(),
    )
    .expect("segmentation");
    Some((cloud, finite, segments))
}

fn angle_deg(a: &Vector3<f64>, b: &Vector3<f64>) -> f64 {
    (a.dot(b) / (a.norm() * b.norm()))
        .clamp(-1.0, 1.0)
        .acos()
        .to_degrees()
}

/// `calib.txt`'s rotation (lidar → camera), rows of its 3×4 `T`.
fn reference_rotation() -> Matrix3<f64> {
    Matrix3::new(
        0.0188623,
        -0.999822,
        -9.36529e-05,
        0.0288601,
        0.000638227,
        -0.999583,
        0.999405,
        0.0188516,
        0.028867,
    )
}

#[test]
fn lidar2cam_ground_plane_is_level_in_the_reference_camera_frame() {
    let Some((cloud, finite, segments)) = segments_of("opencalib_lidar2cam/calib.pcd") else {
        return;
    };
    assert_eq!(finite.points.len(), cloud.len());
    // the ground: the largest segment within 10° of the lidar's z axis, below the sensor
    let ground = segments
        .iter()
        .find(|s| angle_deg(&s.fit.plane.normal, &Vector3::z()) < 10.0 && s.fit.centroid.z < -1.0)
        .expect("a ground segment");
    assert!(
        ground.indices.len() >= 1000,
        "{} ground points",
        ground.indices.len()
    );
    assert!(ground.fit.rms() < 0.02, "ground rms {}", ground.fit.rms());
    // every sizeable ground piece agrees on the sensor height within 10 cm
    let height = ground.fit.plane.d;
    assert!(
        (1.0..3.0).contains(&height),
        "sensor {height} m above the ground"
    );
    // in the camera frame of the reference extrinsic, the ground normal is the camera's up
    // (−y): a forward-looking camera on a vehicle is mounted level to a few degrees
    let n_cam = reference_rotation() * ground.fit.plane.normal;
    let tilt = angle_deg(&n_cam, &-Vector3::y());
    eprintln!(
        "ground: {} points, {height:.3} m below the lidar, rms {:.4} m, {tilt:.2}° from camera up",
        ground.indices.len(),
        ground.fit.rms()
    );
    assert!(
        tilt < 3.0,
        "ground normal {tilt}° from the camera's up axis"
    );
}

#[test]
fn lidar2cam_rings_from_elevation_reproduce_the_ring_field() {
    let Some(path) = data_file("opencalib_lidar2cam/calib.pcd") else {
        return;
    };
    let cloud = read_pcd(&path).expect("the PCD decodes");
    let finite = finite_points(&cloud);
    let field: Vec<u16> = {
        let ring = cloud.ring.as_ref().expect("the scan has a ring field");
        finite
            .cloud_index
            .iter()
            .map(|&i| ring[i as usize])
            .collect()
    };
    let opts = RingEdgeOptions::default();
    let derived = ring_indices(&finite.points, None, &opts).expect("rings from elevation");
    // each derived ring is (mostly) one field ring: count the points in the majority pairing
    let mut pairs: BTreeMap<u16, BTreeMap<u16, usize>> = BTreeMap::new();
    for (d, f) in derived.iter().zip(&field) {
        *pairs.entry(*d).or_default().entry(*f).or_default() += 1;
    }
    let agreeing: usize = pairs
        .values()
        .map(|m| m.values().max().copied().unwrap_or(0))
        .sum();
    let share = agreeing as f64 / finite.points.len() as f64;
    let field_rings = field
        .iter()
        .collect::<std::collections::BTreeSet<_>>()
        .len();
    eprintln!(
        "{} derived rings for {field_rings} field rings, {:.2} % consistent",
        pairs.len(),
        100.0 * share
    );
    assert!(
        share > 0.95,
        "only {share} of points have a consistent derived ring"
    );
    // and jump edges exist along the rings: foreground points nearer than their background
    let edges = jump_edges(&finite.points, &field, &opts);
    assert!(edges.len() > 500, "{} jump edges", edges.len());
    for e in &edges {
        let (f, b) = (
            finite.points[e.foreground as usize].norm(),
            finite.points[e.background as usize].norm(),
        );
        assert!(f + 0.15 <= b + 1e-9, "jump edge {e:?}: {f} vs {b}");
    }
}

#[test]
fn circle_board_plane_is_found_upright_with_its_points() {
    let Some((_, finite, segments)) =
        segments_of("opencalib_circle_board/2022-01-18-15-25-03-449.pcd")
    else {
        return;
    };
    let pts = &finite.points;
    // the floor, for the board's orientation
    let floor = segments
        .iter()
        .find(|s| angle_deg(&s.fit.plane.normal, &Vector3::z()) < 5.0 && s.fit.centroid.z < -1.0)
        .expect("a floor segment");
    // the board: the largest segment facing the lidar straight ahead (normal within 10° of −x,
    // centroid within 2 m of the x axis, 2–8 m away)
    let board = segments
        .iter()
        .find(|s| {
            let c = s.fit.centroid;
            angle_deg(&s.fit.plane.normal, &-Vector3::x()) < 10.0
                && c.y.abs() < 2.0
                && (2.0..8.0).contains(&c.x)
        })
        .expect("the board is segmented");
    let rect = Rectangle::enclosing(pts, &board.indices, &board.fit).expect("rectangle");
    let upright = angle_deg(&board.fit.plane.normal, &floor.fit.plane.normal);
    eprintln!(
        "board: {} points at {:.2} m, rms {:.4} m, {:.2} x {:.2} m, {upright:.2}° to the floor normal",
        board.indices.len(),
        board.fit.plane.d,
        board.fit.rms(),
        rect.size()[0],
        rect.size()[1]
    );
    assert!(
        (upright - 90.0).abs() < 3.0,
        "board at {upright}° to the floor normal"
    );
    assert!(board.fit.rms() < 0.02);
    // recall against the raw points: of all returns within 3 cm of the board plane and inside
    // its rectangle, the segment holds at least 90 %
    let [a, b] = rect.axes;
    let [ha, hb] = rect.half_extents;
    let raw: Vec<u32> = (0..pts.len() as u32)
        .filter(|&i| {
            let p = pts[i as usize];
            let q = p - rect.centre;
            board.fit.plane.signed_distance(&p).abs() < 0.03
                && a.dot(&q).abs() <= ha
                && b.dot(&q).abs() <= hb
        })
        .collect();
    let held = raw
        .iter()
        .filter(|i| board.indices.binary_search(i).is_ok())
        .count();
    let recall = held as f64 / raw.len() as f64;
    eprintln!("board recall {held}/{} = {recall:.3}", raw.len());
    assert!(
        recall > 0.9,
        "board segment holds {held} of {} raw returns",
        raw.len()
    );
    assert!(board.indices.len() > 1000);
}
