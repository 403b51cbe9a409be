//! The one error type of the line-based camera initialisers (DLT, line homography, IAC, PnL,
//! one-camera refinement).
//!
//! Every variant says what was found and what was needed, so that "the box is half out of
//! view" reads as "view 3: only 4 usable lines were found, 6 are needed" and not as a
//! singular matrix.

/// Why a line-based initialisation failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum LineInitError {
    /// Not enough usable line correspondences (4 for a planar target, 6 for a non-planar one).
    #[error(
        "only {found} usable line correspondences were found, {needed} are needed (4 for a planar target, 6 for a non-planar one; 8 or more are robust)"
    )]
    TooFewLines {
        /// Usable lines found.
        found: usize,
        /// Lines needed.
        needed: usize,
    },
    /// Not enough usable views.
    #[error("only {found} usable views were found, {needed} are needed: {why}")]
    TooFewViews {
        /// Usable views found.
        found: usize,
        /// Views needed.
        needed: usize,
        /// What the views are needed for.
        why: &'static str,
    },
    /// One line observation cannot be used.
    #[error("line {line}: {reason}")]
    BadObservation {
        /// Index of the line in its view.
        line: usize,
        /// What is wrong with it.
        reason: String,
    },
    /// A planar initialiser was given a model line outside the target's `z = 0` plane.
    #[error(
        "line {line}: model point has z = {z} m, but a planar target's lines must lie in its z = 0 plane"
    )]
    NotPlanar {
        /// Index of the line.
        line: usize,
        /// The offending z coordinate (m).
        z: f64,
    },
    /// The non-planar DLT was given lines that all lie in one plane.
    #[error(
        "all {lines} model lines lie in one plane (flatness {flatness:.1e}): a 3x4 projection is not determined; use the planar initialisation"
    )]
    Coplanar {
        /// Number of lines.
        lines: usize,
        /// Smallest over largest singular value of the centred model points.
        flatness: f64,
    },
    /// All model lines are parallel.
    #[error(
        "all {lines} model lines are parallel: their images do not determine the camera; add lines of other directions"
    )]
    AllParallel {
        /// Number of lines.
        lines: usize,
    },
    /// The linear system has more than one solution (e.g. all lines through one point).
    #[error(
        "{what}: the lines do not determine a unique solution (second-smallest singular value {ratio:.1e} of the largest); add lines of other directions and positions"
    )]
    Degenerate {
        /// Which estimate.
        what: &'static str,
        /// Second-smallest over largest singular value of the normalised DLT matrix.
        ratio: f64,
    },
    /// The estimated intrinsics are not physical (the image of the absolute conic is not
    /// positive definite, a focal length is not positive): too little perspective in the views.
    #[error("intrinsics not recoverable: {0}")]
    NoIntrinsics(String),
    /// The one-camera refinement could not be run.
    #[error("refinement: {0}")]
    Refine(String),
    /// A grey image whose buffer does not hold `width · height` values.
    #[error("a {width}x{height} grey image needs {expected} values, the buffer has {got}")]
    BadImage {
        /// Columns.
        width: usize,
        /// Rows.
        height: usize,
        /// `width · height`.
        expected: usize,
        /// The buffer's length.
        got: usize,
    },
}
