//! The input of the line-based camera initialisers: one model line of the target matched to
//! the pixels of one detected image line.
//!
//! The image line is fitted to the observed points by total least squares: with the centroid
//! `p̄` and the unit direction `d` of largest spread (the principal eigenvector of the 2×2
//! scatter matrix), the line is `l = (a, b, c)` with `(a, b) = d^⊥` and `c = −(a, b)·p̄`, so
//! `a² + b² = 1` and `l·(u, v, 1)` is the signed distance in pixels. Points may first be mapped
//! by a similarity `T` (Hartley normalisation); the fitted line is then in the normalised
//! image.

use nalgebra::{Matrix2, Matrix3, Vector2, Vector3};

use super::LineInitError;

/// One model line (two points in the target frame, metres) and the observed pixels of its
/// image (OpenCV convention: the centre of the top-left pixel is (0, 0); distorted pixels as
/// measured — the initialisers treat them as undistorted).
#[derive(Clone, Debug, PartialEq)]
pub struct LineObservation {
    /// Two distinct points of the model line, target frame (m); the DLT uses exactly these.
    pub model: [Vector3<f64>; 2],
    /// At least two distinct pixels on the observed image line (endpoints or samples).
    pub points: Vec<Vector2<f64>>,
}

impl LineObservation {
    /// An observation of the model line `a`–`b` through the pixels `points`.
    pub fn new(a: Vector3<f64>, b: Vector3<f64>, points: Vec<Vector2<f64>>) -> Self {
        LineObservation {
            model: [a, b],
            points,
        }
    }

    /// Checks that the model line has two distinct finite points and the image at least two
    /// distinct finite pixels; `index` names the line in errors.
    pub fn validate(&self, index: usize) -> Result<(), LineInitError> {
        let [a, b] = &self.model;
        let len = (b - a).norm();
        if !(len.is_finite() && len > 0.0 && a.iter().all(|v| v.is_finite())) {
            return Err(LineInitError::BadObservation {
                line: index,
                reason: format!(
                    "model points ({}, {}, {}) and ({}, {}, {}) do not define a line",
                    a.x, a.y, a.z, b.x, b.y, b.z
                ),
            });
        }
        if let Some((i, p)) = self
            .points
            .iter()
            .enumerate()
            .find(|(_, p)| !(p.x.is_finite() && p.y.is_finite()))
        {
            return Err(LineInitError::BadObservation {
                line: index,
                reason: format!("observed point {i} is not finite: ({}, {})", p.x, p.y),
            });
        }
        let spread = self
            .points
            .iter()
            .map(|p| (p - self.points[0]).norm())
            .fold(0.0, f64::max);
        if self.points.len() < 2 || spread <= 0.0 {
            return Err(LineInitError::BadObservation {
                line: index,
                reason: format!(
                    "an image line needs at least 2 distinct observed points, got {}",
                    self.points.len()
                ),
            });
        }
        Ok(())
    }

    /// The total-least-squares image line `(a, b, c)`, `a² + b² = 1`, of the points mapped by
    /// the similarity `t` (pass the identity for pixels). Call [`LineObservation::validate`]
    /// first: with fewer than two distinct points the direction is arbitrary.
    pub fn image_line(&self, t: &Matrix3<f64>) -> Vector3<f64> {
        let mapped: Vec<Vector2<f64>> = self
            .points
            .iter()
            .map(|p| (t * p.push(1.0)).xy() / (t * p.push(1.0)).z)
            .collect();
        let n = mapped.len() as f64;
        let mean = mapped.iter().fold(Vector2::zeros(), |s, p| s + p) / n;
        let scatter = mapped.iter().fold(Matrix2::zeros(), |s, p| {
            let d = p - mean;
            s + d * d.transpose()
        });
        // Normal of the line: the eigenvector of the smallest eigenvalue of the scatter.
        let eig = scatter.symmetric_eigen();
        let k = if eig.eigenvalues[0] <= eig.eigenvalues[1] {
            0
        } else {
            1
        };
        let normal: Vector2<f64> = eig.eigenvectors.column(k).into_owned();
        Vector3::new(normal.x, normal.y, -normal.dot(&mean))
    }
}
