//! The synthetic line bundle adjustment of issue 3 (`rigcal::testing::line_ba`): 2 cameras,
//! 30 views of a planar grid target (12 model lines), 0.5 px noise, start perturbed by 5 % in focal
//! length, 10° and 10 cm. Prints the solver's full report, the estimates against the truth
//! in σ, the observability check, then a Monte Carlo over 50 noise draws comparing the
//! reported σ with the spread of the estimates.
//!
//! `cargo run --release --example line_ba [-- runs]`

use nalgebra::DVector;
use rigcal::geometry::{Manifold, SE3};
use rigcal::solve::{
    CovarianceOptions, ObservabilityOptions, SolverOptions, covariance, observability, solve,
};
use rigcal::testing::line_ba;

const SIGMA_PX: f64 = 0.5;

/// Errors of the calibration parameters against the truth: 9 + 9 intrinsics, then
/// `T_true ⊖ T_est` of the extrinsic (6, tangent coordinates).
fn errors(
    p: &rigcal::graph::Problem,
    truth: &line_ba::Truth,
) -> Result<Vec<f64>, Box<dyn std::error::Error>> {
    let mut e = Vec::new();
    for c in 0..2 {
        let k: &DVector<f64> = p.values().get(&line_ba::intrinsics(c))?;
        e.extend((k - &truth.intrinsics[c]).iter());
    }
    let t: &SE3 = p.values().get(&line_ba::extrinsic_key())?;
    e.extend(truth.t_rig_cam1.local(t).iter());
    Ok(e)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let runs: usize = std::env::args()
        .nth(1)
        .map(|a| a.parse())
        .transpose()?
        .unwrap_or(50);
    let truth = line_ba::truth(30);
    let options = SolverOptions::default();
    let mut p = line_ba::build(&truth, SIGMA_PX, 1);
    let summary = solve(&mut p, &options)?;
    println!("{}", summary.full_report());
    let keys = line_ba::calibration_keys();
    let cov = covariance(&p, &keys, &CovarianceOptions::default())?;
    let sigma: Vec<f64> = keys
        .iter()
        .flat_map(|k| {
            cov.sigma(k)
                .map(|s| s.as_slice().to_vec())
                .unwrap_or_default()
        })
        .collect();
    let names: Vec<String> = keys
        .iter()
        .flat_map(|k| {
            let d = p.values().get_dyn(k).map_or(0, |v| v.tangent_dim());
            (0..d).map(|i| p.coordinate_name(k, i)).collect::<Vec<_>>()
        })
        .collect();
    let err = errors(&p, &truth)?;
    println!(
        "{:<28} {:>14} {:>12} {:>8}",
        "parameter", "error", "σ", "error/σ"
    );
    for ((n, e), s) in names.iter().zip(&err).zip(&sigma) {
        println!("{n:<28} {e:>14.6e} {s:>12.4e} {:>8.2}", e / s);
    }
    let obs = observability(&p, &ObservabilityOptions::default())?;
    println!("\nobservability (normalised eigenvalues, weakest first):");
    for d in &obs.directions {
        println!("  {d}");
    }

    println!("\nMonte Carlo over {runs} noise draws:");
    let mut sum_sq = vec![0.0; err.len()];
    let mut worst_z: f64 = 0.0;
    for run in 0..runs {
        let mut q = line_ba::build(&truth, SIGMA_PX, 1000 + run as u64);
        let s = solve(&mut q, &options)?;
        if !s.termination.is_converged() {
            println!("  run {run}: {}", s.termination);
        }
        let e = errors(&q, &truth)?;
        for (i, x) in e.iter().enumerate() {
            sum_sq[i] += x * x;
            worst_z = worst_z.max((x / sigma[i]).abs());
        }
    }
    println!(
        "{:<28} {:>12} {:>12} {:>8}",
        "parameter", "σ reported", "MC spread", "ratio"
    );
    let mut worst_ratio: f64 = 1.0;
    for (i, n) in names.iter().enumerate() {
        let spread = (sum_sq[i] / runs as f64).sqrt();
        let ratio = sigma[i] / spread;
        worst_ratio = if (ratio - 1.0).abs() > (worst_ratio - 1.0).abs() {
            ratio
        } else {
            worst_ratio
        };
        println!("{n:<28} {:>12.4e} {spread:>12.4e} {ratio:>8.3}", sigma[i]);
    }
    println!(
        "line_ba: worst σ/spread ratio {worst_ratio:.3}, largest |error|/σ over all runs {worst_z:.2}"
    );
    Ok(())
}
