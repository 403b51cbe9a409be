//! Speed of the certified lidar–camera initialiser: stacking the terms and solving the SDP for
//! 10 box poses (100 points per face, 30 per edge).

use criterion::{Criterion, criterion_group, criterion_main};
use rigcal::init::{PoseTerms, solve_pose_sdp};
use rigcal::testing::box_registration::{BoxScene, random_extrinsic};
use rigcal::testing::rng::SplitMix64;

fn bench(c: &mut Criterion) {
    let mut rng = SplitMix64(5);
    let truth = random_extrinsic(&mut rng);
    let scene = BoxScene {
        views: 10,
        points_per_face: 100,
        points_per_edge: 30,
        sigma_m: 0.02,
        ..BoxScene::default()
    };
    let terms: PoseTerms = scene.terms(&mut rng, &truth);
    c.bench_function("sdp_init_10_poses", |b| {
        b.iter(|| solve_pose_sdp(std::hint::black_box(&terms)).expect("well-posed"))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
