//! Normals and plane segmentation of a 100 000-point spinning-lidar scan (issue 8's speed
//! figure for the lidar features), on a ray-cast room scan and, when `RIGCAL_DATA` is set, on
//! the real 101 340-point OpenCalib scan.
//!
//! `cargo bench --bench lidar_features`

#[path = "../tests/lidar_common/mod.rs"]
mod common;

use std::hint::black_box;

use common::*;
use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::Vector3;
use rigcal::geometry::SE3;
use rigcal::lidar::*;

/// A closed room (floor, four walls) with the clutter and the target, scanned over 360° by 64
/// rings at 0.23°: every ray hits, 64 × 1566 = 100 224 points.
fn room_scan() -> Vec<Vector3<f64>> {
    let mut scene = scene_with_target(&SE3::from_xyz_rpy_deg([3.0, 0.3, -0.4], [0.0, 0.0, 35.0]));
    scene.push(Surface::Plane {
        normal: Vector3::x(),
        d: 8.0,
    });
    scene.push(Surface::Plane {
        normal: -Vector3::y(),
        d: 5.0,
    });
    scene.push(Surface::Plane {
        normal: -Vector3::z(),
        d: 3.0,
    });
    let pattern = ScanPattern::spinning(64, (-24.9, 2.0), (-180.0, 179.77), 0.23);
    let (cloud, _) = cast(&scene, &pattern, SIGMA, 1);
    finite_points(&cloud).points
}

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("lidar_features");
    group.sample_size(10);
    let mut scans = vec![("synthetic_100k", room_scan())];
    if let Ok(dir) = std::env::var("RIGCAL_DATA") {
        let path = std::path::Path::new(&dir).join("opencalib_lidar2cam/calib.pcd");
        if let Ok(cloud) = rigcal::sources::pcd::read_pcd(&path) {
            scans.push(("opencalib_101k", finite_points(&cloud).points));
        }
    }
    for (name, points) in &scans {
        eprintln!("{name}: {} points", points.len());
        group.bench_function(format!("normals/{name}"), |b| {
            b.iter(|| {
                estimate_normals(black_box(points), &NormalOptions::default()).expect("normals")
            })
        });
        group.bench_function(format!("normals+segmentation/{name}"), |b| {
            b.iter(|| {
                segment_planes(
                    black_box(points),
                    &NormalOptions::default(),
                    &RegionGrowingOptions::default(),
                )
                .expect("segmentation")
            })
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
