//! Why a lidar feature could not be extracted.

/// Errors of the lidar feature extractors. They name what was expected and what was found.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum LidarError {
    /// The cloud has neither an `intensity` nor a `reflectivity` field.
    #[error("the point cloud has no intensity or reflectivity field (fields: {fields})")]
    NoIntensity {
        /// The fields the cloud has.
        fields: String,
    },
    /// Every finite intensity value is the same, so nothing can be normalised.
    #[error("the {field} field is constant ({value}) over all {count} finite values")]
    ConstantIntensity {
        /// `intensity` or `reflectivity`.
        field: &'static str,
        /// The one value.
        value: f32,
        /// How many finite values there were.
        count: usize,
    },
    /// Rings derived from elevation angles are implausibly many: the cloud is probably not
    /// from a spinning lidar, or it was motion-compensated so that rings no longer have one
    /// elevation each.
    #[error(
        "found {found} distinct elevation rings (at most {max} expected): the cloud has no \
         `ring` field and its elevation angles do not form rings"
    )]
    TooManyRings {
        /// Rings found.
        found: usize,
        /// The limit.
        max: usize,
    },
    /// A per-point field has a different length than the point list.
    #[error("field `{field}` has {found} values for {expected} points")]
    FieldLength {
        /// The field.
        field: &'static str,
        /// Number of points.
        expected: usize,
        /// Number of values.
        found: usize,
    },
    /// An option is out of its valid range.
    #[error("invalid option {name} = {value}: {expected}")]
    InvalidOption {
        /// The option's field name.
        name: &'static str,
        /// The value given.
        value: f64,
        /// What is allowed.
        expected: &'static str,
    },
    /// The k-d tree could not be built.
    #[error("could not build the k-d tree over {points} points: {reason}")]
    Index {
        /// Number of points.
        points: usize,
        /// kiddo's error.
        reason: String,
    },
}
