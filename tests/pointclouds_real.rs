//! Real PCD files from OpenCalib (shared/data) decode with the point counts and fields their
//! PROVENANCE files give, and survive a write → read round trip through rigcal's own writers.

use rigcal::sources::pcd::{PcdData, read_pcd, read_pcd_header};
use rigcal::sources::pcd_writer::encode_pcd;
use rigcal::testing::data_file;

fn bounds(v: &[f64]) -> (f64, f64) {
    v.iter()
        .filter(|a| a.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), &a| {
            (lo.min(a), hi.max(a))
        })
}

#[test]
fn lidar2cam_binary_compressed_has_101340_finite_points_with_all_fields() {
    let Some(p) = data_file("opencalib_lidar2cam/calib.pcd") else {
        return;
    };
    let h = read_pcd_header(&p).expect("header");
    assert_eq!(h.data, PcdData::BinaryCompressed);
    let c = read_pcd(&p).expect("decodes");
    assert_eq!(c.len(), 101_340);
    assert_eq!(c.finite_count(), 101_340, "PROVENANCE: every point finite");
    assert_eq!(
        c.source_fields,
        ["x", "y", "z", "intensity", "ring", "timestamp"]
    );
    assert!(c.intensity.is_some() && c.ring.is_some());
    assert_eq!(c.time_field.as_deref(), Some("timestamp"));
    let ring = c.ring.as_ref().expect("ring");
    assert!(
        *ring.iter().max().expect("points") < 256,
        "ring is a beam index"
    );
    c.check().expect("consistent");
}

#[test]
fn circle_board_has_114535_finite_points_in_published_bounds() {
    let Some(p) = data_file("opencalib_circle_board/2022-01-18-15-25-03-449.pcd") else {
        return;
    };
    let c = read_pcd(&p).expect("decodes");
    assert_eq!(c.finite_count(), 114_535);
    // PROVENANCE: x -85.13..12.15, z -5.18..4.60.
    let (xlo, xhi) = bounds(&c.x);
    let (zlo, zhi) = bounds(&c.z);
    assert!(
        (xlo + 85.13).abs() < 0.01 && (xhi - 12.15).abs() < 0.01,
        "x {xlo}..{xhi}"
    );
    assert!(
        (zlo + 5.18).abs() < 0.01 && (zhi - 4.60).abs() < 0.01,
        "z {zlo}..{zhi}"
    );
}

#[test]
fn lidar2lidar_pair_compressed_and_plain_binary() {
    let Some(p64) = data_file("opencalib_lidar2lidar/p64.pcd") else {
        return;
    };
    let Some(qt) = data_file("opencalib_lidar2lidar/qt.pcd") else {
        return;
    };
    let a = read_pcd(&p64).expect("p64 decodes");
    assert_eq!(a.len(), 77_547);
    let b = read_pcd(&qt).expect("qt decodes");
    assert_eq!(read_pcd_header(&qt).expect("header").data, PcdData::Binary);
    assert_eq!(b.len(), 12_414);
    assert_eq!(b.source_fields, ["x", "y", "z", "intensity", "t"]);
    assert_eq!(b.time_field.as_deref(), Some("t"));
}

#[test]
fn real_clouds_round_trip_through_the_pcd_writer() {
    let Some(p) = data_file("opencalib_lidar2cam/calib.pcd") else {
        return;
    };
    let c = read_pcd(&p).expect("decodes");
    let bytes = encode_pcd(&c).expect("consistent");
    let (_, back) = rigcal::sources::pcd::parse_pcd(&bytes).expect("own output");
    assert_eq!(back.x, c.x);
    assert_eq!(back.y, c.y);
    assert_eq!(back.z, c.z);
    assert_eq!(back.intensity, c.intensity);
    assert_eq!(back.ring, c.ring);
    assert_eq!(back.t_ns, c.t_ns);
}
