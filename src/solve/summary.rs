//! What a solve did: why it stopped, the cost before and after, one row per iteration and the
//! time per stage; [`Summary::full_report`] prints it all like Ceres' `FullReport()`.

use std::fmt::{self, Write as _};
use std::time::Duration;

/// Why the solver stopped.
#[derive(Debug, Clone, PartialEq)]
pub enum Termination {
    /// `|Δcost| ≤ function_tolerance · cost` on an accepted step.
    FunctionTolerance {
        /// `|Δcost| / cost` when it fired.
        relative_decrease: f64,
    },
    /// `max|g| ≤ gradient_tolerance`.
    GradientTolerance {
        /// `max|g|` when it fired.
        max_gradient: f64,
    },
    /// `‖Δx‖ ≤ parameter_tolerance · (‖x‖ + parameter_tolerance)`.
    ParameterTolerance {
        /// `‖Δx‖` when it fired.
        step_norm: f64,
    },
    /// The trust region shrank below `min_trust_region_radius`: no step decreases the cost
    /// any further (converged as far as this model can tell).
    MinTrustRegionRadius,
    /// `max_iterations` reached before convergence.
    MaxIterations,
    /// `max_time` reached before convergence.
    MaxTime,
    /// The problem cannot be evaluated at the starting point (non-finite or undefined
    /// residual); the values are unchanged.
    Failure(String),
}

impl Termination {
    /// Whether the solver converged (a tolerance fired or no further decrease is possible).
    pub fn is_converged(&self) -> bool {
        matches!(
            self,
            Termination::FunctionTolerance { .. }
                | Termination::GradientTolerance { .. }
                | Termination::ParameterTolerance { .. }
                | Termination::MinTrustRegionRadius
        )
    }
}

impl fmt::Display for Termination {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Termination::FunctionTolerance { relative_decrease } => write!(
                f,
                "CONVERGENCE: function tolerance reached, |Δcost|/cost = {relative_decrease:.3e}"
            ),
            Termination::GradientTolerance { max_gradient } => write!(
                f,
                "CONVERGENCE: gradient tolerance reached, max|g| = {max_gradient:.3e}"
            ),
            Termination::ParameterTolerance { step_norm } => write!(
                f,
                "CONVERGENCE: parameter tolerance reached, |Δx| = {step_norm:.3e}"
            ),
            Termination::MinTrustRegionRadius => {
                write!(f, "CONVERGENCE: minimum trust region radius reached")
            }
            Termination::MaxIterations => {
                write!(f, "NO_CONVERGENCE: maximum number of iterations reached")
            }
            Termination::MaxTime => write!(f, "NO_CONVERGENCE: maximum solver time reached"),
            Termination::Failure(why) => write!(f, "FAILURE: {why}"),
        }
    }
}

/// One iteration of Levenberg–Marquardt.
#[derive(Debug, Clone, PartialEq)]
pub struct IterationSummary {
    /// Iteration number (0 is the starting point).
    pub iteration: usize,
    /// Cost `½Σρ` after the iteration (the current point's cost if the step was rejected).
    pub cost: f64,
    /// `cost_before − cost_candidate` (0 when the candidate could not be evaluated).
    pub cost_change: f64,
    /// `max|g|` at the current point.
    pub gradient_max_norm: f64,
    /// `‖Δx‖` of the step tried.
    pub step_norm: f64,
    /// Trust-region radius `1/μ` used for the step.
    pub trust_region_radius: f64,
    /// Gain ratio `ρ = Δcost/Δmodel` of the step.
    pub step_quality: f64,
    /// Whether the linear system was solved.
    pub step_solved: bool,
    /// Whether the step was accepted.
    pub step_accepted: bool,
    /// Time of this iteration.
    pub iteration_time: Duration,
    /// Time since the solve started.
    pub cumulative_time: Duration,
}

/// The result of a solve.
#[derive(Debug, Clone)]
pub struct Summary {
    /// Why it stopped.
    pub termination: Termination,
    /// Cost at the start.
    pub initial_cost: f64,
    /// Cost at the returned values.
    pub final_cost: f64,
    /// Iteration 0 (start) then one row per iteration.
    pub iterations: Vec<IterationSummary>,
    /// Accepted steps.
    pub num_successful_steps: usize,
    /// Rejected steps.
    pub num_unsuccessful_steps: usize,
    /// Variables with free coordinates (parameter blocks).
    pub num_parameter_blocks: usize,
    /// Free tangent coordinates in the linear system.
    pub num_effective_parameters: usize,
    /// Variables eliminated by the Schur complement.
    pub num_eliminated_blocks: usize,
    /// Unknowns of the reduced system.
    pub num_reduced_parameters: usize,
    /// Residual blocks.
    pub num_residual_blocks: usize,
    /// Residual coordinates.
    pub num_residuals: usize,
    /// How the reduced system was factored ("dense Cholesky", "sparse Cholesky").
    pub linear_solver: &'static str,
    /// Threads used for evaluation.
    pub num_threads: usize,
    /// Symbolic analyses of the sparse reduced system (1 when the cache works; 0 for dense).
    pub num_symbolic_analyses: usize,
    /// Time evaluating residuals only (candidate points).
    pub residual_evaluation_time: Duration,
    /// Time evaluating residuals with Jacobians.
    pub jacobian_evaluation_time: Duration,
    /// Time assembling, reducing and factoring the normal equations.
    pub linear_solver_time: Duration,
    /// Total wall time.
    pub total_time: Duration,
}

impl Summary {
    /// A one-line summary (Ceres' `BriefReport`).
    pub fn brief_report(&self) -> String {
        format!(
            "LM: iterations {}, initial cost {:.6e}, final cost {:.6e}, {}",
            self.iterations.len().saturating_sub(1),
            self.initial_cost,
            self.final_cost,
            self.termination
        )
    }

    /// The full text report, to paste into a bug report: problem size, per-iteration table,
    /// costs, time per stage and the termination reason with the test that fired.
    pub fn full_report(&self) -> String {
        let mut s = String::new();
        let _ = writeln!(s, "rigcal solver report");
        let _ = writeln!(s, "--------------------");
        let _ = writeln!(
            s,
            "{:<32}{:>12}",
            "Parameter blocks", self.num_parameter_blocks
        );
        let _ = writeln!(
            s,
            "{:<32}{:>12}",
            "Parameters (free)", self.num_effective_parameters
        );
        let _ = writeln!(
            s,
            "{:<32}{:>12}",
            "Eliminated blocks (Schur)", self.num_eliminated_blocks
        );
        let _ = writeln!(
            s,
            "{:<32}{:>12}",
            "Reduced system size", self.num_reduced_parameters
        );
        let _ = writeln!(
            s,
            "{:<32}{:>12}",
            "Residual blocks", self.num_residual_blocks
        );
        let _ = writeln!(s, "{:<32}{:>12}", "Residuals", self.num_residuals);
        let _ = writeln!(s, "{:<32}{:>12}", "Linear solver", self.linear_solver);
        let _ = writeln!(s, "{:<32}{:>12}", "Threads", self.num_threads);
        let _ = writeln!(
            s,
            "{:<32}{:>12}",
            "Symbolic analyses", self.num_symbolic_analyses
        );
        let _ = writeln!(s);
        let _ = writeln!(
            s,
            "iter      cost          cost_change   |gradient|    |step|        tr_radius     rho          accepted  iter_time  total_time"
        );
        for it in &self.iterations {
            let _ = writeln!(
                s,
                "{:>4}  {:>12.6e}  {:>12.3e}  {:>12.3e}  {:>12.3e}  {:>12.3e}  {:>11.3e}  {:>8}  {:>8.2e}s  {:>8.2e}s",
                it.iteration,
                it.cost,
                it.cost_change,
                it.gradient_max_norm,
                it.step_norm,
                it.trust_region_radius,
                it.step_quality,
                if it.iteration == 0 {
                    "-"
                } else if it.step_accepted {
                    "yes"
                } else if it.step_solved {
                    "no"
                } else {
                    "no (lin)"
                },
                it.iteration_time.as_secs_f64(),
                it.cumulative_time.as_secs_f64()
            );
        }
        let _ = writeln!(s);
        let _ = writeln!(s, "{:<32}{:>20.12e}", "Initial cost", self.initial_cost);
        let _ = writeln!(s, "{:<32}{:>20.12e}", "Final cost", self.final_cost);
        let _ = writeln!(
            s,
            "{:<32}{:>20.12e}",
            "Change",
            self.initial_cost - self.final_cost
        );
        let _ = writeln!(s);
        let _ = writeln!(
            s,
            "{:<32}{:>12}",
            "Successful steps", self.num_successful_steps
        );
        let _ = writeln!(
            s,
            "{:<32}{:>12}",
            "Unsuccessful steps", self.num_unsuccessful_steps
        );
        let _ = writeln!(s);
        let _ = writeln!(s, "Time (in seconds):");
        let _ = writeln!(
            s,
            "  {:<30}{:>12.6}",
            "Residual evaluation",
            self.residual_evaluation_time.as_secs_f64()
        );
        let _ = writeln!(
            s,
            "  {:<30}{:>12.6}",
            "Jacobian evaluation",
            self.jacobian_evaluation_time.as_secs_f64()
        );
        let _ = writeln!(
            s,
            "  {:<30}{:>12.6}",
            "Linear solver",
            self.linear_solver_time.as_secs_f64()
        );
        let _ = writeln!(
            s,
            "  {:<30}{:>12.6}",
            "Total",
            self.total_time.as_secs_f64()
        );
        let _ = writeln!(s);
        let _ = writeln!(s, "Termination: {}", self.termination);
        s
    }
}
