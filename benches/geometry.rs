//! Micro-benchmarks of the geometry hot paths: Lie group maps, camera projection with
//! Jacobians, unprojection, and one line reprojection factor evaluation.
//!
//! `cargo bench --bench geometry`

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::{DMatrix, DVector, Vector2, Vector3, Vector6};
use rigcal::geometry::camera::{Camera, CameraModel, CameraModelKind};
use rigcal::geometry::{SE3, SO3};
use rigcal::graph::factors::LineReprojectionFactor;
use rigcal::graph::{Factor, Key, Values};

const RADTAN: [f64; 9] = [
    1650.0, 1645.0, 640.3, 359.2, -0.12, 0.05, 1e-3, -5e-4, -0.01,
];

fn lie(c: &mut Criterion) {
    let phi = Vector3::new(0.3, -0.2, 0.9);
    let r = SO3::exp(&phi);
    let xi = Vector6::new(0.4, -1.0, 2.0, 0.5, -0.3, 0.8);
    let t = SE3::exp(&xi);
    c.bench_function("so3_exp", |b| b.iter(|| SO3::exp(black_box(&phi))));
    c.bench_function("so3_log", |b| b.iter(|| black_box(&r).log()));
    c.bench_function("se3_exp", |b| b.iter(|| SE3::exp(black_box(&xi))));
    c.bench_function("se3_log", |b| b.iter(|| black_box(&t).log()));
    c.bench_function("se3_compose", |b| {
        b.iter(|| black_box(&t).compose(black_box(&t)))
    });
    c.bench_function("se3_right_jacobian", |b| {
        b.iter(|| SE3::right_jacobian(black_box(&xi)))
    });
}

fn camera(c: &mut Criterion) {
    let cam = Camera::from_kalibr("pinhole-radtan", &RADTAN).expect("valid");
    let p = Vector3::new(0.4, -0.3, 2.5);
    let px = Vector2::new(1100.0, 650.0);
    c.bench_function("radtan_project", |b| b.iter(|| cam.project(black_box(&p))));
    c.bench_function("radtan_project_with_jacobians", |b| {
        b.iter(|| cam.project_with_jacobians(black_box(&p)))
    });
    c.bench_function("radtan_unproject_corner", |b| {
        b.iter(|| cam.unproject(black_box(&px)))
    });
}

fn factor(c: &mut Criterion) {
    let cam = Camera::from_kalibr("pinhole-radtan", &RADTAN).expect("valid");
    let t_rig_cam = SE3::from_xyz_rpy_deg([0.1, 0.0, 0.02], [1.0, -2.0, 0.5]);
    let t_rig_target = SE3::from_xyz_rpy_deg([0.05, -0.1, 2.5], [10.0, 5.0, 30.0]);
    let t_cam_target = t_rig_cam.inverse().compose(&t_rig_target);
    let (a, b) = (Vector3::new(-0.3, -0.2, 0.0), Vector3::new(0.3, 0.2, 0.1));
    let observed: Vec<Vector2<f64>> = [0.0, 0.33, 0.66, 1.0]
        .iter()
        .map(|&s| {
            cam.project(&t_cam_target.act(&(a + (b - a) * s)))
                .expect("front")
                + Vector2::new(0.3, -0.2)
        })
        .collect();
    let mut values = Values::new();
    values.insert(Key::intrinsics("cam"), DVector::from_row_slice(&RADTAN));
    values.insert(Key::extrinsic("cam"), t_rig_cam);
    values.insert(Key::TargetPose(0), t_rig_target);
    let f = LineReprojectionFactor::new(
        CameraModelKind::PinholeRadtan,
        Key::intrinsics("cam"),
        Some(Key::extrinsic("cam")),
        Key::TargetPose(0),
        [a, b],
        observed,
    )
    .expect("valid");
    let mut r = vec![0.0; 4];
    let mut jac = vec![
        DMatrix::zeros(4, 9),
        DMatrix::zeros(4, 6),
        DMatrix::zeros(4, 6),
    ];
    c.bench_function("line_factor_4pts_residual", |bch| {
        bch.iter(|| f.evaluate(black_box(&values), &mut r, None))
    });
    c.bench_function("line_factor_4pts_with_jacobians", |bch| {
        bch.iter(|| f.evaluate(black_box(&values), &mut r, Some(&mut jac)))
    });
}

criterion_group!(benches, lie, camera, factor);
criterion_main!(benches);
