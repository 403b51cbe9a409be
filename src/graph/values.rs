//! Variable values: a deterministic map from [`Key`] to a value on its manifold.
//!
//! Values are stored type-erased so that any [`Manifold`] (vectors, SO3, SE3, camera
//! intrinsics) can sit in one problem; factors read them back with their concrete type through
//! [`Values::get`].

use std::any::Any;
use std::collections::BTreeMap;

use nalgebra::DVector;

use super::Key;
use crate::geometry::Manifold;

/// Object-safe view of a [`Manifold`] value, implemented for every `Manifold`.
pub trait AnyManifold: Send + Sync + std::fmt::Debug {
    /// Tangent dimension.
    fn tangent_dim(&self) -> usize;
    /// `self ⊕ delta` as a new boxed value.
    fn retract_boxed(&self, delta: &[f64]) -> Box<dyn AnyManifold>;
    /// `other ⊖ self`, or `None` when `other` is a different type.
    fn local_dyn(&self, other: &dyn AnyManifold) -> Option<DVector<f64>>;
    /// A clone in a box.
    fn clone_boxed(&self) -> Box<dyn AnyManifold>;
    /// For downcasting to the concrete type.
    fn as_any(&self) -> &dyn Any;
    /// The concrete type's name, for error messages.
    fn type_name(&self) -> &'static str;
}

impl<M: Manifold> AnyManifold for M {
    fn tangent_dim(&self) -> usize {
        Manifold::tangent_dim(self)
    }
    fn retract_boxed(&self, delta: &[f64]) -> Box<dyn AnyManifold> {
        Box::new(self.retract(delta))
    }
    fn local_dyn(&self, other: &dyn AnyManifold) -> Option<DVector<f64>> {
        other.as_any().downcast_ref::<M>().map(|o| self.local(o))
    }
    fn clone_boxed(&self) -> Box<dyn AnyManifold> {
        Box::new(self.clone())
    }
    fn as_any(&self) -> &dyn Any {
        self
    }
    fn type_name(&self) -> &'static str {
        std::any::type_name::<M>()
    }
}

/// Why a value could not be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ValuesError {
    /// No value is stored under the key.
    #[error("no value for variable `{0}`")]
    Missing(Key),
    /// A value is stored, but of another type.
    #[error("variable `{key}` holds a {found}, not a {expected}")]
    WrongType {
        /// The key asked for.
        key: Key,
        /// The type the caller expected.
        expected: &'static str,
        /// The type stored.
        found: &'static str,
    },
}

/// A map from keys to values, iterated in key order.
#[derive(Debug, Default)]
pub struct Values {
    map: BTreeMap<Key, Box<dyn AnyManifold>>,
}

impl Clone for Values {
    fn clone(&self) -> Self {
        Values {
            map: self
                .map
                .iter()
                .map(|(k, v)| (k.clone(), v.clone_boxed()))
                .collect(),
        }
    }
}

impl Values {
    /// An empty set of values.
    pub fn new() -> Self {
        Self::default()
    }

    /// Inserts or replaces the value of `key`.
    pub fn insert<M: Manifold>(&mut self, key: Key, value: M) {
        self.map.insert(key, Box::new(value));
    }

    /// Inserts or replaces a type-erased value.
    pub fn insert_boxed(&mut self, key: Key, value: Box<dyn AnyManifold>) {
        self.map.insert(key, value);
    }

    /// The value of `key` as type `M`.
    pub fn get<M: Manifold>(&self, key: &Key) -> Result<&M, ValuesError> {
        let v = self
            .map
            .get(key)
            .ok_or_else(|| ValuesError::Missing(key.clone()))?;
        v.as_any()
            .downcast_ref::<M>()
            .ok_or_else(|| ValuesError::WrongType {
                key: key.clone(),
                expected: std::any::type_name::<M>(),
                found: v.type_name(),
            })
    }

    /// The type-erased value of `key`.
    pub fn get_dyn(&self, key: &Key) -> Option<&dyn AnyManifold> {
        self.map.get(key).map(|b| b.as_ref())
    }

    /// Whether `key` has a value.
    pub fn contains(&self, key: &Key) -> bool {
        self.map.contains_key(key)
    }

    /// Number of variables.
    pub fn len(&self) -> usize {
        self.map.len()
    }

    /// Whether there are no variables.
    pub fn is_empty(&self) -> bool {
        self.map.is_empty()
    }

    /// Keys in their deterministic order.
    pub fn keys(&self) -> impl Iterator<Item = &Key> {
        self.map.keys()
    }

    /// Replaces the value of `key` by `value ⊕ delta`. Returns `false` when `key` is absent.
    pub fn retract_in_place(&mut self, key: &Key, delta: &[f64]) -> bool {
        match self.map.get_mut(key) {
            Some(v) => {
                *v = v.retract_boxed(delta);
                true
            }
            None => false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn values_round_trip_typed_and_report_wrong_types() {
        let mut values = Values::new();
        let k = Key::param("a");
        values.insert(k.clone(), DVector::from_vec(vec![1.0, 2.0]));
        assert_eq!(values.get::<DVector<f64>>(&k).unwrap()[1], 2.0);
        assert!(values.retract_in_place(&k, &[0.5, -1.0]));
        assert_eq!(
            values.get::<DVector<f64>>(&k).unwrap().as_slice(),
            &[1.5, 1.0]
        );
        assert_eq!(
            values.get::<DVector<f64>>(&Key::param("b")),
            Err(ValuesError::Missing(Key::param("b")))
        );
        #[derive(Clone, Debug)]
        struct Other;
        impl Manifold for Other {
            fn tangent_dim(&self) -> usize {
                0
            }
            fn retract(&self, _: &[f64]) -> Self {
                Other
            }
            fn local(&self, _: &Self) -> DVector<f64> {
                DVector::zeros(0)
            }
        }
        assert!(matches!(
            values.get::<Other>(&k),
            Err(ValuesError::WrongType { .. })
        ));
    }
}
