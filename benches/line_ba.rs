//! The synthetic line bundle adjustment (`rigcal::testing::line_ba`: 2 cameras, 12 model
//! lines, 0.5 px noise, start perturbed by 5 % focal, 10°, 10 cm) at 10, 100 and 1000 views.
//! Measures one Levenberg–Marquardt iteration (linearise, Schur-reduce, factor,
//! back-substitute, evaluate the candidate) and a full solve. The target poses are
//! eliminated, so the time per iteration should grow linearly with the number of views.
//!
//! `cargo bench --bench line_ba`

use criterion::{BatchSize, BenchmarkId, Criterion, criterion_group, criterion_main};
use rigcal::solve::{SolverOptions, solve};
use rigcal::testing::line_ba;

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("line_ba");
    group.sample_size(10);
    for &views in &[10usize, 100, 1000] {
        let truth = line_ba::truth(views);
        let one = SolverOptions {
            max_iterations: 1,
            ..SolverOptions::default()
        };
        group.bench_with_input(BenchmarkId::new("one_iteration", views), &views, |b, _| {
            b.iter_batched(
                || line_ba::build(&truth, 0.5, 1),
                |mut p| solve(&mut p, &one).expect("synthetic problem is well posed"),
                BatchSize::LargeInput,
            )
        });
        group.bench_with_input(BenchmarkId::new("full_solve", views), &views, |b, _| {
            b.iter_batched(
                || line_ba::build(&truth, 0.5, 1),
                |mut p| solve(&mut p, &SolverOptions::default()).expect("well posed"),
                BatchSize::LargeInput,
            )
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
