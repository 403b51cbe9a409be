//! Solves the synthetic bundle-adjustment problem (`rigcal::solve::synthetic`) with 10, 100,
//! 1000 and 3000 eliminated point blocks (10 views each) and prints the time per stage and
//! per iteration, then the full report of the largest solve.
//!
//! `cargo run --release --example schur_scaling`

use rigcal::solve::synthetic::{build, scene};
use rigcal::solve::{SolverOptions, solve};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    println!(
        "{:>6} {:>6} {:>10} {:>12} {:>12} {:>12} {:>12}",
        "blocks", "iters", "total ms", "ms/iter", "jacobian ms", "residual ms", "linear ms"
    );
    let mut last = None;
    for n in [10usize, 100, 1000, 3000] {
        let s = scene(n, 10);
        let mut p = build(&s, Some(1), true);
        let summary = solve(&mut p, &SolverOptions::default())?;
        let iters = summary.iterations.len() - 1;
        println!(
            "{:>6} {:>6} {:>10.2} {:>12.3} {:>12.2} {:>12.2} {:>12.2}",
            n,
            iters,
            summary.total_time.as_secs_f64() * 1e3,
            summary.total_time.as_secs_f64() * 1e3 / iters.max(1) as f64,
            summary.jacobian_evaluation_time.as_secs_f64() * 1e3,
            summary.residual_evaluation_time.as_secs_f64() * 1e3,
            summary.linear_solver_time.as_secs_f64() * 1e3,
        );
        last = Some(summary);
    }
    if let Some(summary) = last {
        println!("\n{}", summary.full_report());
    }
    Ok(())
}
