//! The factor graph: typed keys, variable values on manifolds, factors, noise models and robust
//! losses. The graph describes a problem; `solve` solves it.

pub mod cost_term;
pub mod factor;
pub mod factors;
pub mod key;
pub mod loss;
pub mod noise;
pub mod prior;
pub mod problem;
pub mod values;

pub use cost_term::{CostEvaluation, CostTerm};
pub use factor::{Factor, FactorError};
pub use key::Key;
pub use loss::{Corrector, Loss, LossError};
pub use noise::{NoiseError, NoiseModel};
pub use prior::Prior;
pub use problem::{Problem, ProblemError, ResidualBlock};
pub use values::{Values, ValuesError};
