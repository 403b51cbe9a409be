//! The machinery every DLT here shares: Hartley normalisation and the null vector of the
//! stacked constraint matrix.
//!
//! **Normalisation** (Hartley 1997): a similarity `T` moves the centroid of the points to
//! the origin and scales their mean distance to `√2` (image) or `√3` (model), so that every
//! entry of the DLT matrix is O(1) and its smallest singular vector is not swamped by
//! rounding. A constraint `lᵀ P X = 0` in pixels becomes `l'ᵀ P' X' = 0` with
//! `l' = T⁻ᵀ l`, `X' = U X`, `P' = T P U⁻¹`; the estimate is mapped back by `P = T⁻¹ P' U`.
//!
//! **Null vector**: the right singular vector of the smallest singular value of `A`. The
//! ratio of the *second*-smallest singular value to the largest tells whether that vector is
//! unique: near zero, a whole family of solutions fits (degenerate lines).

use nalgebra::{DMatrix, DVector, Matrix3, Matrix4, Vector2, Vector3};

/// The similarity `T` (3×3) with `T (p, 1)` centred and at mean distance `√2`.
pub(crate) fn normalise_2d(points: &[Vector2<f64>]) -> Matrix3<f64> {
    let n = points.len().max(1) as f64;
    let mean = points.iter().fold(Vector2::zeros(), |s, p| s + p) / n;
    let dist = points.iter().map(|p| (p - mean).norm()).sum::<f64>() / n;
    let s = if dist > 0.0 {
        std::f64::consts::SQRT_2 / dist
    } else {
        1.0
    };
    Matrix3::new(s, 0.0, -s * mean.x, 0.0, s, -s * mean.y, 0.0, 0.0, 1.0)
}

/// The similarity `U` (4×4) with `U (X, 1)` centred and at mean distance `√3`.
pub(crate) fn normalise_3d(points: &[Vector3<f64>]) -> Matrix4<f64> {
    let n = points.len().max(1) as f64;
    let mean = points.iter().fold(Vector3::zeros(), |s, p| s + p) / n;
    let dist = points.iter().map(|p| (p - mean).norm()).sum::<f64>() / n;
    let s = if dist > 0.0 { 3f64.sqrt() / dist } else { 1.0 };
    let mut u = Matrix4::identity() * s;
    u[(3, 3)] = 1.0;
    u.fixed_view_mut::<3, 1>(0, 3).copy_from(&(-s * mean));
    u
}

/// The unit null vector of `a` (smallest right singular vector) and the ratio
/// `σ_{n−1} / σ_max` of its second-smallest singular value to the largest (0 when the null
/// space has dimension ≥ 2). `a` may have fewer rows than columns: it is padded with zeros.
pub(crate) fn null_vector(a: &DMatrix<f64>) -> (DVector<f64>, f64) {
    let n = a.ncols();
    let padded;
    let a = if a.nrows() < n {
        let mut p = DMatrix::zeros(n, n);
        p.view_mut((0, 0), (a.nrows(), n)).copy_from(a);
        padded = p;
        &padded
    } else {
        a
    };
    let svd = a.clone().svd(false, true);
    let v_t = svd
        .v_t
        .expect("SVD was asked for V^T, and a has at least as many rows as columns");
    let s = &svd.singular_values;
    let mut order: Vec<usize> = (0..s.len()).collect();
    order.sort_by(|&i, &j| s[i].total_cmp(&s[j]));
    let smax = s[order[s.len() - 1]];
    let ratio = if smax > 0.0 { s[order[1]] / smax } else { 0.0 };
    (v_t.row(order[0]).transpose(), ratio)
}

/// Whether every direction is parallel to the first (within `1e-9` in the sine of the angle).
pub(crate) fn all_parallel(directions: &[Vector3<f64>]) -> bool {
    let Some(d0) = directions.first().map(|d| d.normalize()) else {
        return true;
    };
    directions
        .iter()
        .all(|d| d.normalize().cross(&d0).norm() < 1e-9)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normalisation_centres_and_scales() {
        let pts = [
            Vector2::new(100.0, 200.0),
            Vector2::new(300.0, 250.0),
            Vector2::new(500.0, 100.0),
        ];
        let t = normalise_2d(&pts);
        let mapped: Vec<Vector2<f64>> = pts.iter().map(|p| (t * p.push(1.0)).xy()).collect();
        let mean = mapped.iter().fold(Vector2::zeros(), |s, p| s + p) / 3.0;
        assert!(mean.norm() < 1e-12);
        let dist = mapped.iter().map(|p| p.norm()).sum::<f64>() / 3.0;
        assert!((dist - std::f64::consts::SQRT_2).abs() < 1e-12);
        let model = [
            Vector3::new(0.0, 0.0, 1.0),
            Vector3::new(1.0, 0.0, 2.0),
            Vector3::new(0.0, 3.0, 1.5),
        ];
        let u = normalise_3d(&model);
        let mapped: Vec<Vector3<f64>> = model.iter().map(|p| (u * p.push(1.0)).xyz()).collect();
        let mean = mapped.iter().fold(Vector3::zeros(), |s, p| s + p) / 3.0;
        assert!(mean.norm() < 1e-12);
        let dist = mapped.iter().map(|p| p.norm()).sum::<f64>() / 3.0;
        assert!((dist - 3f64.sqrt()).abs() < 1e-12);
    }

    #[test]
    fn null_vector_of_a_rank_deficient_matrix() {
        // Rows orthogonal to (1, 2, 3) / √14; a wide matrix is padded.
        let a = DMatrix::from_row_slice(2, 3, &[2.0, -1.0, 0.0, 3.0, 0.0, -1.0]);
        let (v, ratio) = null_vector(&a);
        let truth = Vector3::new(1.0, 2.0, 3.0).normalize();
        assert!((v.dot(&DVector::from_column_slice(truth.as_slice())).abs() - 1.0).abs() < 1e-12);
        assert!(ratio > 0.1);
        // Two null directions: the ratio says so.
        let a = DMatrix::from_row_slice(1, 3, &[1.0, 0.0, 0.0]);
        assert!(null_vector(&a).1 < 1e-12);
    }
}
