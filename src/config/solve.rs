//! Solver options (`[solve]`): the robust loss and Ceres-style stopping tests, each with its
//! documented default.

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use super::span::Spanned;

/// Robust loss kinds (Ceres' `ρ(s)` with `s = ‖r‖²` in whitened units).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Deserialize, Serialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum LossKind {
    /// `ρ(s) = s` for `s ≤ a²`, `2a√s − a²` beyond.
    Huber,
    /// `ρ(s) = a² log(1 + s/a²)`.
    Cauchy,
    /// `ρ(s) = s` (plain least squares).
    Trivial,
}

/// `loss = { kind = "huber", scale = 1.0 }`.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RobustLoss {
    /// `huber`, `cauchy` or `trivial`.
    pub kind: Spanned<LossKind>,
    /// The loss scale `a`, in σ of the residual's noise model (> 0). Default 1.0.
    pub scale: Option<Spanned<f64>>,
}

/// Default of `[solve] max_views`.
pub const DEFAULT_MAX_VIEWS: u32 = 60;

/// `[solve]`. Every key is optional.
#[derive(Debug, Clone, Default, PartialEq, Deserialize, Serialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SolveOptions {
    /// Robust loss. Default `{ kind = "huber", scale = 1.0 }`.
    pub loss: Option<RobustLoss>,
    /// Stop when `|Δcost| < function_tolerance · cost` (> 0). Default 1e-6.
    pub function_tolerance: Option<Spanned<f64>>,
    /// Stop when `max|gradient| < gradient_tolerance` (> 0). Default 1e-10.
    pub gradient_tolerance: Option<Spanned<f64>>,
    /// Stop when `‖Δx‖ < parameter_tolerance · (‖x‖ + parameter_tolerance)` (> 0).
    /// Default 1e-8.
    pub parameter_tolerance: Option<Spanned<f64>>,
    /// Most Levenberg–Marquardt iterations (≥ 1). Default 50.
    pub max_iterations: Option<Spanned<u32>>,
    /// Views (event windows or images) per `lines` capture at most (≥ 1): more views average
    /// more line noise and take longer (each event camera's window is detected and matched).
    /// `rigcal solve --max-views` overrides it. Default 60.
    pub max_views: Option<Spanned<u32>>,
    /// Wall-clock limit of the solve, seconds (> 0). Default: none.
    pub time_limit_s: Option<Spanned<f64>>,
    /// Use the captures with `use = ["mutual_information"]`: an MI refinement of each
    /// camera–lidar pose after the SDP, and MI terms in the joint solve. Default `false`
    /// (opt-in: on the simulated demo rig MI made the lidar–camera extrinsic less accurate
    /// than lines and planes alone).
    pub mutual_information: Option<Spanned<bool>>,
}

impl SolveOptions {
    /// Loss kind, default Huber.
    pub fn loss_kind(&self) -> LossKind {
        self.loss.as_ref().map_or(LossKind::Huber, |l| *l.kind)
    }
    /// Loss scale in σ, default 1.0.
    pub fn loss_scale(&self) -> f64 {
        self.loss
            .as_ref()
            .and_then(|l| l.scale.as_ref())
            .map_or(1.0, |s| **s)
    }
    /// `function_tolerance`, default 1e-6.
    pub fn function_tolerance(&self) -> f64 {
        self.function_tolerance.as_ref().map_or(1e-6, |v| **v)
    }
    /// `gradient_tolerance`, default 1e-10.
    pub fn gradient_tolerance(&self) -> f64 {
        self.gradient_tolerance.as_ref().map_or(1e-10, |v| **v)
    }
    /// `parameter_tolerance`, default 1e-8.
    pub fn parameter_tolerance(&self) -> f64 {
        self.parameter_tolerance.as_ref().map_or(1e-8, |v| **v)
    }
    /// `max_iterations`, default 50.
    pub fn max_iterations(&self) -> u32 {
        self.max_iterations.as_ref().map_or(50, |v| **v)
    }
    /// `max_views`, default 60.
    pub fn max_views(&self) -> u32 {
        self.max_views.as_ref().map_or(DEFAULT_MAX_VIEWS, |v| **v)
    }
    /// `mutual_information`, default `false`.
    pub fn mutual_information(&self) -> bool {
        self.mutual_information.as_ref().is_some_and(|v| **v)
    }
    /// `time_limit_s`, default none.
    pub fn time_limit_s(&self) -> Option<f64> {
        self.time_limit_s.as_ref().map(|v| **v)
    }
}
