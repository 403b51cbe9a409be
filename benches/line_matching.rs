//! Automatic line-to-target matching of one view from scratch (`rigcal::init::match_view`,
//! no prior): a 0.6 × 0.4 × 0.3 m box 1–3 m away, 1280×720, f = 1650 px, 0.5 px noise, with
//! 0 % and 50 % spurious detections (the synthetic views of `rigcal::testing::line_matching`).
//!
//! `cargo bench --bench line_matching`

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use rigcal::config::TargetShape;
use rigcal::init::{MatchOptions, TargetModel, match_view};
use rigcal::rng::SplitMix64;
use rigcal::testing::line_matching::{ViewSpec, synthetic_view, true_k};

fn bench(c: &mut Criterion) {
    let model = TargetModel::from_shape(&TargetShape::Box {
        size_m: [0.6, 0.4, 0.3],
    });
    let mut group = c.benchmark_group("line_matching");
    group.sample_size(10);
    for spurious in [0.0, 0.5] {
        let spec = ViewSpec {
            spurious_fraction: spurious,
            ..ViewSpec::default()
        };
        let mut rng = SplitMix64(42);
        let views: Vec<_> = std::iter::repeat_with(|| synthetic_view(&model, &spec, &mut rng))
            .filter(|v| v.truth.iter().flatten().count() >= 7)
            .take(10)
            .collect();
        let opts = MatchOptions::default();
        group.bench_with_input(
            BenchmarkId::new(
                "ten_views_from_scratch",
                format!("{}pct_spurious", spurious * 100.0),
            ),
            &views,
            |b, views| {
                b.iter(|| {
                    views
                        .iter()
                        .filter(|v| match_view(&v.observed, &model, &true_k(), None, &opts).is_ok())
                        .count()
                })
            },
        );
    }
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
