//! Levenberg–Marquardt with the Schur complement on the synthetic bundle-adjustment problem
//! (`rigcal::solve::synthetic`): 10, 100 and 1000 eliminated point blocks, each seen from 10
//! views, with 3 calibration unknowns. Measures one iteration (linearise, reduce, factor,
//! back-substitute, evaluate the candidate) and a full solve; with the Schur complement the
//! time per iteration should grow linearly with the number of eliminated blocks.
//!
//! `cargo bench --bench schur_scaling`

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use rigcal::solve::synthetic::{build, scene};
use rigcal::solve::{SolverOptions, solve};

fn bench(c: &mut Criterion) {
    let mut group = c.benchmark_group("schur_lm");
    group.sample_size(10);
    for &n in &[10usize, 100, 1000] {
        let s = scene(n, 10);
        let one = SolverOptions {
            max_iterations: 1,
            ..SolverOptions::default()
        };
        group.bench_with_input(BenchmarkId::new("one_iteration", n), &n, |b, _| {
            b.iter_batched(
                || build(&s, Some(1), true),
                |mut p| solve(&mut p, &one).expect("synthetic problem is well posed"),
                criterion::BatchSize::LargeInput,
            )
        });
        group.bench_with_input(BenchmarkId::new("full_solve", n), &n, |b, _| {
            b.iter_batched(
                || build(&s, Some(1), true),
                |mut p| solve(&mut p, &SolverOptions::default()).expect("well posed"),
                criterion::BatchSize::LargeInput,
            )
        });
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
