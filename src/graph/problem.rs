//! The problem container: variables with their values, residual blocks (factor + noise +
//! loss), constant variables and constant tangent coordinates, and the split into
//! calibration variables and variables eliminated by the Schur complement.
//!
//! A `Problem` only describes; [`crate::solve::solve`] solves it. Variables are ordered by
//! [`Key`], which fixes the column order of the normal equations and makes solves
//! reproducible bit for bit.

use std::collections::{BTreeMap, BTreeSet};

use super::{CostTerm, Factor, Key, Loss, NoiseModel, Values};
use crate::geometry::Manifold;

/// Why a problem could not be built as asked.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ProblemError {
    /// A factor refers to a variable with no value.
    #[error("factor `{factor}` uses variable `{key}`, which has no value (insert it first)")]
    MissingVariable {
        /// The factor's kind.
        factor: &'static str,
        /// The key without a value.
        key: Key,
    },
    /// A factor lists the same variable twice.
    #[error("factor `{factor}` lists variable `{key}` twice")]
    DuplicateKey {
        /// The factor's kind.
        factor: &'static str,
        /// The repeated key.
        key: Key,
    },
    /// The noise model's dimension differs from the factor's residual dimension.
    #[error("factor `{factor}` has {residual} residuals but its noise model has dimension {noise}")]
    NoiseDimension {
        /// The factor's kind.
        factor: &'static str,
        /// Residual dimension of the factor.
        residual: usize,
        /// Dimension of the noise model.
        noise: usize,
    },
    /// A variable that is not in the problem was named.
    #[error("variable `{0}` is not in the problem")]
    UnknownVariable(Key),
    /// A tangent coordinate index is out of range.
    #[error("variable `{key}` has {dim} tangent coordinates; coordinate {index} does not exist")]
    BadCoordinate {
        /// The variable.
        key: Key,
        /// Its tangent dimension.
        dim: usize,
        /// The index given.
        index: usize,
    },
    /// The number of coordinate names differs from the tangent dimension.
    #[error("variable `{key}` has {dim} tangent coordinates but {given} names were given")]
    BadNames {
        /// The variable.
        key: Key,
        /// Its tangent dimension.
        dim: usize,
        /// The number of names given.
        given: usize,
    },
}

/// One residual block: a factor with its noise model and robust loss.
pub struct ResidualBlock {
    /// The factor.
    pub factor: Box<dyn Factor>,
    /// Whitening of its residual.
    pub noise: NoiseModel,
    /// Robust loss on the whitened squared norm.
    pub loss: Loss,
}

/// A nonlinear least-squares problem `min_x ½ Σᵢ ρᵢ(‖Lᵢ rᵢ(x)‖²)` on manifolds, optionally
/// with general cost terms `+ Σₖ cₖ(x)` (see [`CostTerm`]).
#[derive(Default)]
pub struct Problem {
    values: Values,
    blocks: Vec<ResidualBlock>,
    cost_terms: Vec<Box<dyn CostTerm>>,
    constant: BTreeSet<Key>,
    constant_coordinates: BTreeMap<Key, BTreeSet<usize>>,
    eliminated: BTreeSet<Key>,
    names: BTreeMap<Key, Vec<String>>,
}

impl Problem {
    /// An empty problem.
    pub fn new() -> Self {
        Self::default()
    }

    /// Inserts (or replaces) the value of a variable.
    pub fn insert<M: Manifold>(&mut self, key: Key, value: M) {
        self.values.insert(key, value);
    }

    /// Adds a residual block; returns its index. The factor's variables must have values.
    pub fn add_factor(
        &mut self,
        factor: Box<dyn Factor>,
        noise: NoiseModel,
        loss: Loss,
    ) -> Result<usize, ProblemError> {
        let kind = factor.kind();
        for (i, key) in factor.keys().iter().enumerate() {
            if !self.values.contains(key) {
                return Err(ProblemError::MissingVariable {
                    factor: kind,
                    key: key.clone(),
                });
            }
            if factor.keys()[..i].contains(key) {
                return Err(ProblemError::DuplicateKey {
                    factor: kind,
                    key: key.clone(),
                });
            }
        }
        if let Some(d) = noise.dim()
            && d != factor.residual_dim()
        {
            return Err(ProblemError::NoiseDimension {
                factor: kind,
                residual: factor.residual_dim(),
                noise: d,
            });
        }
        self.blocks.push(ResidualBlock {
            factor,
            noise,
            loss,
        });
        Ok(self.blocks.len() - 1)
    }

    /// Adds a general cost term `c(x)` (mutual information, …) to the objective; returns its
    /// index. Its variables must have values. The least-squares blocks are unaffected.
    pub fn add_cost_term(&mut self, term: Box<dyn CostTerm>) -> Result<usize, ProblemError> {
        let kind = term.kind();
        for (i, key) in term.keys().iter().enumerate() {
            if !self.values.contains(key) {
                return Err(ProblemError::MissingVariable {
                    factor: kind,
                    key: key.clone(),
                });
            }
            if term.keys()[..i].contains(key) {
                return Err(ProblemError::DuplicateKey {
                    factor: kind,
                    key: key.clone(),
                });
            }
        }
        self.cost_terms.push(term);
        Ok(self.cost_terms.len() - 1)
    }

    /// The general cost terms in insertion order.
    pub fn cost_terms(&self) -> &[Box<dyn CostTerm>] {
        &self.cost_terms
    }

    fn dim_of(&self, key: &Key) -> Result<usize, ProblemError> {
        self.values
            .get_dyn(key)
            .map(|v| v.tangent_dim())
            .ok_or_else(|| ProblemError::UnknownVariable(key.clone()))
    }

    /// Holds a whole variable at its current value.
    pub fn set_constant(&mut self, key: &Key) -> Result<(), ProblemError> {
        self.dim_of(key)?;
        self.constant.insert(key.clone());
        Ok(())
    }

    /// Frees a variable held by [`Problem::set_constant`].
    pub fn set_variable(&mut self, key: &Key) {
        self.constant.remove(key);
    }

    /// Holds some tangent coordinates of a variable (e.g. `cx`, `cy`, `k3` of an intrinsics
    /// vector): they are removed from the linear system and never change.
    pub fn set_constant_coordinates(
        &mut self,
        key: &Key,
        coordinates: &[usize],
    ) -> Result<(), ProblemError> {
        let dim = self.dim_of(key)?;
        if let Some(&index) = coordinates.iter().find(|&&c| c >= dim) {
            return Err(ProblemError::BadCoordinate {
                key: key.clone(),
                dim,
                index,
            });
        }
        self.constant_coordinates
            .entry(key.clone())
            .or_default()
            .extend(coordinates.iter().copied());
        Ok(())
    }

    /// Marks a variable for elimination by the Schur complement (per-view poses, line
    /// landmarks). No residual block may touch two eliminated variables.
    pub fn set_eliminated(&mut self, key: &Key) -> Result<(), ProblemError> {
        self.dim_of(key)?;
        self.eliminated.insert(key.clone());
        Ok(())
    }

    /// Names the tangent coordinates of a variable for reports ("fx", "k1").
    pub fn set_coordinate_names(&mut self, key: &Key, names: &[&str]) -> Result<(), ProblemError> {
        let dim = self.dim_of(key)?;
        if names.len() != dim {
            return Err(ProblemError::BadNames {
                key: key.clone(),
                dim,
                given: names.len(),
            });
        }
        self.names
            .insert(key.clone(), names.iter().map(|s| s.to_string()).collect());
        Ok(())
    }

    /// `"evk4_left/intrinsics.fx"`, or `"param/b[2]"` when the coordinates are unnamed.
    pub fn coordinate_name(&self, key: &Key, coordinate: usize) -> String {
        match self.names.get(key).and_then(|n| n.get(coordinate)) {
            Some(n) => format!("{key}.{n}"),
            None => format!("{key}[{coordinate}]"),
        }
    }

    /// The current values.
    pub fn values(&self) -> &Values {
        &self.values
    }

    /// The current values, mutable (the solver writes its estimate here).
    pub fn values_mut(&mut self) -> &mut Values {
        &mut self.values
    }

    /// The residual blocks in insertion order.
    pub fn blocks(&self) -> &[ResidualBlock] {
        &self.blocks
    }

    /// Whether the whole variable is held constant.
    pub fn is_constant(&self, key: &Key) -> bool {
        self.constant.contains(key)
    }

    /// The held tangent coordinates of a variable (empty when none).
    pub fn constant_coordinates(&self, key: &Key) -> impl Iterator<Item = usize> + '_ {
        self.constant_coordinates
            .get(key)
            .into_iter()
            .flat_map(|s| s.iter().copied())
    }

    /// Whether the variable is eliminated by the Schur complement.
    pub fn is_eliminated(&self, key: &Key) -> bool {
        self.eliminated.contains(key)
    }

    /// Number of residual coordinates over all blocks.
    pub fn num_residuals(&self) -> usize {
        self.blocks.iter().map(|b| b.factor.residual_dim()).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graph::Prior;
    use nalgebra::DVector;

    #[test]
    fn problem_validates_what_it_is_given() {
        let mut p = Problem::new();
        let k = Key::param("x");
        let prior = Prior::new(k.clone(), DVector::from_vec(vec![0.0, 0.0]));
        assert!(matches!(
            p.add_factor(Box::new(prior.clone()), NoiseModel::Unit, Loss::Trivial),
            Err(ProblemError::MissingVariable { .. })
        ));
        p.insert(k.clone(), DVector::from_vec(vec![1.0, 1.0]));
        assert!(matches!(
            p.add_factor(
                Box::new(prior.clone()),
                NoiseModel::diagonal(&[1.0]).unwrap(),
                Loss::Trivial
            ),
            Err(ProblemError::NoiseDimension { .. })
        ));
        assert_eq!(
            p.add_factor(Box::new(prior), NoiseModel::Unit, Loss::Trivial),
            Ok(0)
        );
        assert!(matches!(
            p.set_constant_coordinates(&k, &[2]),
            Err(ProblemError::BadCoordinate { index: 2, .. })
        ));
        p.set_coordinate_names(&k, &["u", "v"]).unwrap();
        assert_eq!(p.coordinate_name(&k, 1), "param/x.v");
        assert_eq!(p.coordinate_name(&Key::param("y"), 0), "param/y[0]");
        assert!(p.set_eliminated(&Key::param("y")).is_err());
    }
}
