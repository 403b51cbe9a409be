//! The factor graph: typed keys, variable values on manifolds, factors, noise models and robust
//! losses. The graph describes a problem; `solve` solves it.

pub mod factor;
pub mod factors;
pub mod key;
pub mod values;

pub use factor::{Factor, FactorError};
pub use key::Key;
pub use values::{Values, ValuesError};
