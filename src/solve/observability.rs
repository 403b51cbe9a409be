//! Observability of the calibration parameters: which combinations the data constrain
//! weakly.
//!
//! The reduced information matrix `S` over the calibration unknowns (eliminated variables
//! marginalised out) is Jacobi-normalised, `S̃ = D^{-1/2} S D^{-1/2}` with `D = diag(S)`, so
//! that every parameter has unit information on its own and `S̃` has eigenvalues in
//! `[0, n]`. An eigenvalue `λ` of `S̃` means that along its eigenvector `v` the data give
//! `λ` times the information each parameter would have alone: the σ along `v` is inflated by
//! `1/√λ` by correlation with the other parameters. Two perfectly correlated parameters give
//! `λ = 0`; a correlation coefficient `c` between two gives `λ = 1 − |c|`.
//!
//! A direction is reported as weak when `λ < warning_threshold` (default `1e-6`, a σ
//! inflation of 1000× by correlation). Well-posed calibrations routinely show `λ ≈ 1e-4`
//! between a principal point and the extrinsic rotation about the same axis (the synthetic
//! line bundle adjustment does), so the default flags only near-degenerate data; a truly
//! unobservable direction gives `λ` at rounding level (`< 1e-12`). Each direction is printed in named parameters
//! (`cam0/intrinsics.fx`), its largest components first.

use std::fmt;

use super::covariance::{
    CovarianceError, calibration_names, normalised_eigen, reduced_information,
};
use crate::graph::Problem;

/// Options of [`observability`].
#[derive(Debug, Clone)]
pub struct ObservabilityOptions {
    /// Directions with normalised eigenvalue below this are weak. Default `1e-6`.
    pub warning_threshold: f64,
    /// How many of the weakest directions to report. Default `3`.
    pub num_directions: usize,
    /// Components below this absolute weight are omitted from a direction. Default `0.1`.
    pub min_component: f64,
}

impl Default for ObservabilityOptions {
    fn default() -> Self {
        ObservabilityOptions {
            warning_threshold: 1e-6,
            num_directions: 3,
            min_component: 0.1,
        }
    }
}

/// One eigen-direction of the normalised information matrix.
#[derive(Debug, Clone, PartialEq)]
pub struct Direction {
    /// The normalised eigenvalue `λ`.
    pub eigenvalue: f64,
    /// `(parameter name, weight)` of the unit eigenvector, largest `|weight|` first.
    pub components: Vec<(String, f64)>,
    /// Whether `λ < warning_threshold`.
    pub weak: bool,
}

impl fmt::Display for Direction {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} (λ = {:.3e}): ",
            if self.weak { "WEAK" } else { "ok" },
            self.eigenvalue
        )?;
        for (i, (name, w)) in self.components.iter().enumerate() {
            let sign = if *w < 0.0 {
                "−"
            } else if i == 0 {
                ""
            } else {
                "+"
            };
            write!(
                f,
                "{}{sign}{:.2}·{name}",
                if i == 0 { "" } else { " " },
                w.abs()
            )?;
        }
        Ok(())
    }
}

/// The observability analysis of a problem's calibration parameters.
#[derive(Debug, Clone)]
pub struct Observability {
    /// All normalised eigenvalues, ascending.
    pub eigenvalues: Vec<f64>,
    /// The weakest directions, weakest first.
    pub directions: Vec<Direction>,
}

impl Observability {
    /// Whether any reported direction is weak.
    pub fn has_weak_directions(&self) -> bool {
        self.directions.iter().any(|d| d.weak)
    }

    /// The weak directions as warnings, one line each.
    pub fn warnings(&self) -> Vec<String> {
        self.directions
            .iter()
            .filter(|d| d.weak)
            .map(|d| format!("weakly observable {d}"))
            .collect()
    }
}

/// Eigen-analysis of the Jacobi-normalised reduced information matrix at the problem's
/// current values.
pub fn observability(
    problem: &Problem,
    options: &ObservabilityOptions,
) -> Result<Observability, CovarianceError> {
    let info = reduced_information(problem)?;
    let names = calibration_names(problem, &info.layout);
    let (eig, _) = normalised_eigen(&info.s);
    let mut order: Vec<usize> = (0..eig.eigenvalues.len()).collect();
    order.sort_by(|&a, &b| eig.eigenvalues[a].total_cmp(&eig.eigenvalues[b]));
    let directions = order
        .iter()
        .take(options.num_directions)
        .map(|&k| {
            let v = eig.eigenvectors.column(k);
            // Fix the sign: largest component positive, so reports are reproducible.
            let imax = v.iamax();
            let sign = if v[imax] < 0.0 { -1.0 } else { 1.0 };
            let mut components: Vec<(String, f64)> = v
                .iter()
                .enumerate()
                .filter(|(_, w)| w.abs() >= options.min_component)
                .map(|(i, w)| (names[i].clone(), sign * w))
                .collect();
            components.sort_by(|a, b| b.1.abs().total_cmp(&a.1.abs()));
            let eigenvalue = eig.eigenvalues[k].max(0.0);
            Direction {
                eigenvalue,
                components,
                weak: eigenvalue < options.warning_threshold,
            }
        })
        .collect();
    Ok(Observability {
        eigenvalues: order.iter().map(|&k| eig.eigenvalues[k]).collect(),
        directions,
    })
}
