//! Which pinhole intrinsics a line calibration leaves weakly observed, and why: the warning
//! of issue 7's degenerate-input criterion ("all observed lines are near-parallel: fy and
//! skew are weakly observed").
//!
//! The solver's observability check ([`crate::solve::observability()`]) normalises the
//! reduced information matrix by its own diagonal, so it sees weakness *by correlation
//! between the calibration parameters* only. Parallel lines are weak in another way: the
//! observed points constrain only the image coordinate across the lines, and after the
//! per-view poses are marginalised the intrinsics along the lines keep almost no
//! information of their own — measured on five views of eight vertical stripes (σ = 0.5
//! px, `init::degenerate_and_distortion_tests`): σ(fy) = 155 px, σ(cy) = 42 px against
//! σ(fx) = 8.1 px, σ(cx) = 2.9 px, and in an exploratory run of the same kind every
//! correlation coefficient between the intrinsics stayed below 0.45, so the normalised
//! eigenvalues stay far above any threshold and the solver's check reports nothing.
//!
//! This check therefore works in image units. The marginal covariance `C` of the free
//! pinhole coordinates `[fx, fy, cx, cy]` (distortion and poses marginalised) is scaled to
//! pixel displacements, `C̃ = S C S` with `S = diag(ρx/fx, ρy/fy, 1, 1)`, where `ρx, ρy` are
//! the largest distances of an observed point from the principal point along x and y: a
//! change `Δfx` moves the farthest observed point by `Δfx·ρx/fx` pixels. Every eigenvector
//! `v` of `C̃` with `σ_v = √λ_v` is a combination of intrinsics known to `σ_v` pixels of
//! image displacement. A direction is **weak** when `σ_v > weak_ratio · σ_best`, where
//! `σ_best` is the smallest marginal σ (px) of a single free coordinate: some combination is
//! known `weak_ratio` times worse than the best-known single parameter. (The smallest
//! eigenvalue itself is not the reference: the aspect ratio `fx − fy` is routinely known
//! ten times better than the focal length, which trades with the distance.)
//!
//! The warning names the coordinates of each weak direction (components of at least
//! `min_component`), their marginal σ, and — when the 3-D directions of all observed model
//! lines lie within `parallel_deg` of one line — the cause.

use nalgebra::{DMatrix, DVector, Matrix3, Vector2, Vector3};

/// Options of [`weak_intrinsics`], with their defaults.
#[derive(Clone, Debug)]
pub struct WeakIntrinsicsOptions {
    /// A direction is weak when its σ exceeds this many times the smallest marginal σ of a
    /// single free pinhole coordinate (both in pixels of image displacement). Default `5.0`
    /// ([`WeakIntrinsics::worst_ratio`] measured in `init::degenerate_and_distortion_tests`:
    /// five views of eight parallel stripes give 20.6 (vertical) and 20.5 (horizontal), the
    /// same views with four crossing lines added 1.7).
    pub weak_ratio: f64,
    /// The observed lines are called near-parallel when every model line's 3-D direction is
    /// within this angle (degrees) of their principal direction. Default `10.0`.
    pub parallel_deg: f64,
    /// Coordinates below this absolute weight in a weak eigenvector are not named. Default
    /// `0.3`.
    pub min_component: f64,
}

impl Default for WeakIntrinsicsOptions {
    fn default() -> Self {
        WeakIntrinsicsOptions {
            weak_ratio: 5.0,
            parallel_deg: 10.0,
            min_component: 0.3,
        }
    }
}

/// One weakly observed combination of pinhole intrinsics.
#[derive(Clone, Debug, PartialEq)]
pub struct WeakDirection {
    /// σ along the direction, in pixels of image displacement.
    pub sigma_px: f64,
    /// `(coordinate name, weight)` of the unit eigenvector, largest `|weight|` first.
    pub components: Vec<(&'static str, f64)>,
}

/// The weakly observed pinhole intrinsics of one camera, see the module docs.
#[derive(Clone, Debug, PartialEq)]
pub struct WeakIntrinsics {
    /// Weak directions, weakest first (empty: the pinhole part is well observed).
    pub directions: Vec<WeakDirection>,
    /// Marginal σ of every pinhole coordinate `[fx, fy, cx, cy]` in its own unit (px).
    pub sigma: [f64; 4],
    /// The same σ in pixels of image displacement: how far each moves the farthest observed
    /// point (`σ·ρ/f` for the focal lengths, `σ` for the principal point).
    pub sigma_shift_px: [f64; 4],
    /// Largest angle (deg) of an observed model line's direction from their principal
    /// direction; `None` without lines.
    pub line_spread_deg: Option<f64>,
    /// The `parallel_deg` the spread was compared to.
    pub parallel_deg: f64,
    /// σ of the least-known direction over the smallest marginal σ of a single free
    /// coordinate (both px of image displacement); weak directions are those above
    /// `weak_ratio`.
    pub worst_ratio: f64,
}

/// The pinhole coordinates in parameter order.
pub const PINHOLE_NAMES: [&str; 4] = ["fx", "fy", "cx", "cy"];

impl WeakIntrinsics {
    /// The names of the weak coordinates, in the order `fx, fy, cx, cy`.
    pub fn weak_names(&self) -> Vec<&'static str> {
        PINHOLE_NAMES
            .into_iter()
            .filter(|n| {
                self.directions
                    .iter()
                    .any(|d| d.components.iter().any(|(c, _)| c == n))
            })
            .collect()
    }

    /// "all observed lines are near-parallel (3-D directions within 0.5°): " when they are,
    /// else empty: the cause that starts a warning.
    pub fn cause(&self) -> String {
        match self.line_spread_deg {
            Some(s) if s <= self.parallel_deg => {
                format!("all observed lines are near-parallel (3-D directions within {s:.1}°): ")
            }
            _ => String::new(),
        }
    }

    /// One warning line, or `None` when no direction is weak, e.g. "all observed lines are
    /// near-parallel (3-D directions within 0.0°): fy and cy are weakly observed (σ fy =
    /// 147 px, σ cy = 42.4 px; best-known σ cx = 3.31 px)".
    pub fn warning(&self) -> Option<String> {
        let names = self.weak_names();
        if names.is_empty() {
            return None;
        }
        let listed = match names.as_slice() {
            [a] => a.to_string(),
            [init @ .., last] => format!("{} and {last}", init.join(", ")),
            [] => unreachable!("checked non-empty above"),
        };
        let verb = if names.len() == 1 { "is" } else { "are" };
        let sig = |n: &str| {
            let i = PINHOLE_NAMES
                .iter()
                .position(|p| *p == n)
                .expect("names come from PINHOLE_NAMES");
            format!("σ {n} = {:.3} px", self.sigma[i])
        };
        let sigmas: Vec<String> = names.iter().map(|n| sig(n)).collect();
        let cause = self.cause();
        let strongest: Vec<&str> = PINHOLE_NAMES
            .into_iter()
            .filter(|n| !names.contains(n))
            .collect();
        let compare = if strongest.is_empty() {
            String::new()
        } else {
            let s: Vec<String> = strongest.iter().map(|n| sig(n)).collect();
            format!("; against {}", s.join(", "))
        };
        Some(format!(
            "{cause}{listed} {verb} weakly observed ({}{compare})",
            sigmas.join(", ")
        ))
    }

    /// The warning when every coordinate is weak alike, which the relative test of
    /// [`WeakIntrinsics::warning`] cannot see: the coordinates whose σ moves the farthest
    /// observed point by more than `threshold_px` (e.g. [`WEAK_SHIFT_PX`]), or `None` when
    /// there are none.
    pub fn absolute_warning(&self, threshold_px: f64) -> Option<String> {
        let weak: Vec<String> = (0..4)
            .filter(|&i| self.sigma_shift_px[i] > threshold_px)
            .map(|i| format!("σ {} = {:.3} px", PINHOLE_NAMES[i], self.sigma[i]))
            .collect();
        if weak.is_empty() {
            return None;
        }
        Some(format!(
            "{}the lines leave the intrinsics weakly observed ({}; more than {threshold_px} px \
             of image displacement): show the camera lines in more directions, across the image",
            self.cause(),
            weak.join(", ")
        ))
    }
}

/// Weak intrinsics are worth a warning when their σ moves the farthest observed point by
/// more than this, px (the demo's least-known, cx and cy, have σ ≈ 1 px).
pub const WEAK_SHIFT_PX: f64 = 5.0;

/// Largest angle (deg) of a line's direction from the principal direction of all of them
/// (sign-agnostic: the principal eigenvector of `Σ d dᵀ` over unit directions `d`); `None`
/// without a line of non-zero length.
pub fn line_direction_spread_deg<'a>(
    lines: impl IntoIterator<Item = &'a [Vector3<f64>; 2]>,
) -> Option<f64> {
    let dirs: Vec<Vector3<f64>> = lines
        .into_iter()
        .filter_map(|[a, b]| (b - a).try_normalize(1e-300))
        .collect();
    if dirs.is_empty() {
        return None;
    }
    let scatter = dirs
        .iter()
        .fold(Matrix3::zeros(), |s, d| s + d * d.transpose());
    let eig = scatter.symmetric_eigen();
    let imax = eig.eigenvalues.imax();
    let principal = eig.eigenvectors.column(imax).into_owned();
    let worst = dirs
        .iter()
        .map(|d| d.dot(&principal).abs().min(1.0).acos())
        .fold(0.0, f64::max);
    Some(worst.to_degrees())
}

/// The weak pinhole directions of a camera with parameters `params` (`[fx, fy, cx, cy, …]`),
/// covariance `cov` of those parameters (rows of zeros where held constant), the observed
/// `points` (px) and the model `lines` they belong to (see the module docs). `None` when
/// fewer than two pinhole coordinates are free or the covariance is not finite.
pub fn weak_intrinsics<'a>(
    params: &DVector<f64>,
    cov: &DMatrix<f64>,
    points: impl IntoIterator<Item = &'a Vector2<f64>>,
    lines: impl IntoIterator<Item = &'a [Vector3<f64>; 2]>,
    options: &WeakIntrinsicsOptions,
) -> Option<WeakIntrinsics> {
    if params.len() < 4 || cov.nrows() < 4 || cov.ncols() < 4 {
        return None;
    }
    let (fx, fy, cx, cy) = (params[0], params[1], params[2], params[3]);
    let (mut rx, mut ry) = (0.0f64, 0.0f64);
    for p in points {
        rx = rx.max((p.x - cx).abs());
        ry = ry.max((p.y - cy).abs());
    }
    let scale = [rx / fx, ry / fy, 1.0, 1.0];
    let free: Vec<usize> = (0..4).filter(|&i| cov[(i, i)] > 0.0).collect();
    if free.len() < 2 || !free.iter().all(|&i| scale[i].is_finite() && scale[i] > 0.0) {
        return None;
    }
    let n = free.len();
    let c = DMatrix::from_fn(n, n, |a, b| {
        cov[(free[a], free[b])] * scale[free[a]] * scale[free[b]]
    });
    if !c.iter().all(|x| x.is_finite()) {
        return None;
    }
    let sigma: [f64; 4] = std::array::from_fn(|i| cov[(i, i)].max(0.0).sqrt());
    let best = free
        .iter()
        .map(|&i| sigma[i] * scale[i])
        .fold(f64::INFINITY, f64::min);
    let eig = c.symmetric_eigen();
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| eig.eigenvalues[b].total_cmp(&eig.eigenvalues[a]));
    let worst_ratio = eig.eigenvalues.max().max(0.0).sqrt() / best;
    let directions = order
        .into_iter()
        .map(|k| (eig.eigenvalues[k].max(0.0).sqrt(), k))
        .filter(|(s, _)| *s > options.weak_ratio * best)
        .map(|(sigma_px, k)| {
            let v = eig.eigenvectors.column(k);
            let sign = if v[v.iamax()] < 0.0 { -1.0 } else { 1.0 };
            let mut components: Vec<(&'static str, f64)> = v
                .iter()
                .enumerate()
                .filter(|(_, w)| w.abs() >= options.min_component)
                .map(|(a, w)| (PINHOLE_NAMES[free[a]], sign * w))
                .collect();
            components.sort_by(|a, b| b.1.abs().total_cmp(&a.1.abs()));
            WeakDirection {
                sigma_px,
                components,
            }
        })
        .collect();
    Some(WeakIntrinsics {
        directions,
        sigma,
        sigma_shift_px: std::array::from_fn(|i| sigma[i] * scale[i]),
        line_spread_deg: line_direction_spread_deg(lines),
        parallel_deg: options.parallel_deg,
        worst_ratio,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spread_of_parallel_and_crossing_lines() {
        let par: Vec<[Vector3<f64>; 2]> = (0..4)
            .map(|i| {
                let a = Vector3::new(i as f64, 0.0, 0.0);
                [
                    a,
                    a + Vector3::new(0.0, if i % 2 == 0 { 1.0 } else { -2.0 }, 0.0),
                ]
            })
            .collect();
        assert!(line_direction_spread_deg(&par).expect("lines") < 1e-6);
        let mut crossing = par.clone();
        crossing.push([Vector3::zeros(), Vector3::new(1.0, 0.0, 0.0)]);
        let s = line_direction_spread_deg(&crossing).expect("lines");
        assert!(s > 80.0, "{s}");
        assert_eq!(line_direction_spread_deg(&[]), None);
    }

    #[test]
    fn an_uncertain_coordinate_is_named_and_an_even_covariance_is_not() {
        let params = DVector::from_vec(vec![900.0, 900.0, 640.0, 360.0]);
        let points = [Vector2::new(0.0, 0.0), Vector2::new(1279.0, 719.0)];
        let lines = [[Vector3::zeros(), Vector3::y()]];
        let even = DMatrix::from_diagonal(&DVector::from_vec(vec![4.0, 4.0, 1.0, 1.0]));
        let w = weak_intrinsics(&params, &even, &points, &lines, &Default::default())
            .expect("free pinhole");
        assert!(w.directions.is_empty() && w.warning().is_none());
        let mut weak = even.clone();
        weak[(1, 1)] = 150.0f64.powi(2);
        weak[(3, 3)] = 40.0f64.powi(2);
        let w = weak_intrinsics(&params, &weak, &points, &lines, &Default::default())
            .expect("free pinhole");
        assert_eq!(w.weak_names(), vec!["fy", "cy"]);
        let text = w.warning().expect("weak");
        assert!(
            text.starts_with("all observed lines are near-parallel")
                && text.contains("fy and cy are weakly observed"),
            "{text}"
        );
        // Held coordinates (zero rows) are not analysed; one free coordinate is no analysis.
        let mut held = weak.clone();
        for i in 1..4 {
            held[(i, i)] = 0.0;
        }
        assert!(weak_intrinsics(&params, &held, &points, &lines, &Default::default()).is_none());
    }
}
