//! Solves the 27 NIST StRD nonlinear regression problems from both official starting points
//! and prints, per problem and start, the log relative error (LRE: correct significant
//! digits of the worst parameter) against the certified values.
//!
//! Derivatives are exact (forward-mode dual numbers per model). The step is solved by a dense
//! QR of the damped Jacobian (as Ceres' `nist.cc` does); `-- cholesky` uses the normal
//! equations' Cholesky instead (the solver's default path, which squares the condition
//! number). Run with `RIGCAL_DATA=/work/shared/data cargo run --release --example nist`.

#[path = "../tests/nist_common/nist.rs"]
mod nist;

use std::process::ExitCode;

fn main() -> ExitCode {
    let Some(dir) = rigcal::testing::data_dir() else {
        eprintln!("nist: no reference data (set RIGCAL_DATA)");
        return ExitCode::from(2);
    };
    let mut paths: Vec<_> = match std::fs::read_dir(dir.join("nist")) {
        Ok(rd) => rd
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.extension().is_some_and(|x| x == "dat"))
            .collect(),
        Err(e) => {
            eprintln!("nist: {}: {e}", dir.join("nist").display());
            return ExitCode::from(2);
        }
    };
    paths.sort();
    let cholesky = std::env::args().nth(1).is_some_and(|a| a == "cholesky");
    let options = nist::nist_options_with(if cholesky {
        rigcal::solve::LinearSolverKind::Dense
    } else {
        rigcal::solve::LinearSolverKind::DenseQr
    });
    println!(
        "linear solver: {}",
        if cholesky {
            "dense Cholesky of the normal equations"
        } else {
            "dense QR of the Jacobian"
        }
    );
    let mut good = 0;
    let mut total = 0;
    println!(
        "{:<10} {:>5} {:>6} {:>6} {:>14}  termination",
        "problem", "start", "LRE", "iters", "final cost"
    );
    for path in &paths {
        let data = match nist::parse(path) {
            Ok(d) => d,
            Err(e) => {
                eprintln!("nist: {e}");
                return ExitCode::from(2);
            }
        };
        for start in 0..2 {
            total += 1;
            match nist::solve_dataset(&data, start, &options) {
                Ok((lre, _, summary)) => {
                    if lre >= 4.0 {
                        good += 1;
                    }
                    println!(
                        "{:<10} {:>5} {:>6.1} {:>6} {:>14.8e}  {}",
                        data.name,
                        start + 1,
                        lre,
                        summary.iterations.len() - 1,
                        summary.final_cost,
                        summary.termination
                    );
                }
                Err(e) => println!("{:<10} {:>5} error: {e}", data.name, start + 1),
            }
        }
    }
    println!("nist: {good}/{total} with LRE >= 4");
    ExitCode::SUCCESS
}
