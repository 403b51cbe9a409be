//! σ of the calibration from residuals that are not independent.
//!
//! The observation points of one detected line are bins of that line's supporting events,
//! moved to the view instant by the line's own fitted motion: an error of the line as a whole
//! (its timing, the lag of events behind a moving edge, the transport) is shared by all of
//! its bins. The usual covariance `(JᵀJ)⁻¹ · s²` counts 24 bins as 24 independent
//! measurements and comes out several times too small; inflating it by a design effect
//! (`1 + (m − 1) ρ`) overshoots instead, because a shared offset of a line moves parameters
//! whose sensitivity varies along the line far less than it moves an offset.
//!
//! The cluster-robust ("sandwich", Liang–Zeger) covariance needs neither assumption:
//!
//! ```text
//! V = A⁻¹ B A⁻¹ · G / (G − 1),   A = Σᵢ JᵢᵀJᵢ,   B = Σ_c (Σ_{i∈c} Jᵢᵀrᵢ)(Σ_{i∈c} Jᵢᵀrᵢ)ᵀ
//! ```
//!
//! over whitened residual blocks `i` grouped into `G` clusters `c` (one per line, one per
//! lidar point), at the solution. Correlation inside a cluster is measured, not modelled;
//! clusters are assumed independent of each other. Dense: the problems `solve` builds have a
//! few hundred free coordinates (intrinsics, extrinsics, a pose per view).

use std::collections::BTreeMap;

use nalgebra::{DMatrix, DVector};

use crate::graph::{Key, Problem};

/// Per requested key, the 1-σ of each tangent coordinate (0 where held constant).
pub type Sigmas = BTreeMap<Key, DVector<f64>>;

/// The cluster-robust σ of `keys`; `clusters` lists residual-block indices of `problem` that
/// share errors (every block must be in exactly one cluster to count). `Err` says why (a
/// block that cannot be evaluated, a singular information matrix, fewer than 2 clusters).
pub fn cluster_robust_sigma(
    problem: &Problem,
    clusters: &[Vec<usize>],
    keys: &[Key],
) -> Result<Sigmas, String> {
    if clusters.len() < 2 {
        return Err("fewer than 2 independent residual groups".into());
    }
    // free tangent coordinates of every variable, in key order
    let mut offset: BTreeMap<Key, (usize, Vec<Option<usize>>)> = BTreeMap::new();
    let mut n = 0;
    for key in problem.values().keys() {
        if problem.is_constant(key) {
            continue;
        }
        let dim = problem.values().get_dyn(key).map_or(0, |v| v.tangent_dim());
        let held: Vec<usize> = problem.constant_coordinates(key).collect();
        let map: Vec<Option<usize>> = (0..dim)
            .map(|c| {
                (!held.contains(&c)).then(|| {
                    n += 1;
                    n - 1
                })
            })
            .collect();
        offset.insert(key.clone(), (dim, map));
    }
    let mut a = DMatrix::<f64>::zeros(n, n);
    let mut b = DMatrix::<f64>::zeros(n, n);
    // A cluster's score `g` touches only the coordinates of its blocks' variables (a few
    // dozen of several hundred): `B += g gᵀ` over those alone, exactly the sums of the dense
    // outer product (the rest adds zeros), without its n² work per cluster.
    let mut g = DVector::<f64>::zeros(n);
    let mut touched: Vec<usize> = Vec::new();
    let mut is_touched = vec![false; n];
    for cluster in clusters {
        for &bi in cluster {
            let block = problem
                .blocks()
                .get(bi)
                .ok_or_else(|| format!("no residual block {bi}"))?;
            let f = &block.factor;
            let mut r = vec![0.0; f.residual_dim()];
            let mut jac: Vec<DMatrix<f64>> = f
                .keys()
                .iter()
                .map(|k| {
                    let d = problem.values().get_dyn(k).map_or(0, |v| v.tangent_dim());
                    DMatrix::zeros(r.len(), d)
                })
                .collect();
            f.evaluate(problem.values(), &mut r, Some(&mut jac))
                .map_err(|e| format!("a {} residual: {e}", f.kind()))?;
            block.noise.whiten_residual(&mut r);
            // columns of this block in the free layout
            let mut cols: Vec<(usize, usize, usize)> = Vec::new(); // (jac index, column, free index)
            for (ji, k) in f.keys().iter().enumerate() {
                block.noise.whiten_jacobian(&mut jac[ji]);
                if let Some((_, map)) = offset.get(k) {
                    for (c, m) in map.iter().enumerate() {
                        if let Some(m) = m {
                            cols.push((ji, c, *m));
                        }
                    }
                }
            }
            for &(ja, ca, ma) in &cols {
                let col_a = jac[ja].column(ca);
                g[ma] += col_a.iter().zip(&r).map(|(x, y)| x * y).sum::<f64>();
                if !is_touched[ma] {
                    is_touched[ma] = true;
                    touched.push(ma);
                }
                for &(jb, cb, mb) in &cols {
                    a[(ma, mb)] += col_a.dot(&jac[jb].column(cb));
                }
            }
        }
        for &i in &touched {
            for &j in &touched {
                b[(i, j)] += g[i] * g[j];
            }
        }
        for &i in &touched {
            g[i] = 0.0;
            is_touched[i] = false;
        }
        touched.clear();
    }
    let chol = a
        .clone()
        .cholesky()
        .ok_or("the information matrix is singular (a parameter is not constrained)")?;
    let a_inv = chol.inverse();
    let groups = clusters.len() as f64;
    let v = &a_inv * b * &a_inv * (groups / (groups - 1.0));
    let mut out = Sigmas::new();
    for key in keys {
        let Some((dim, map)) = offset.get(key) else {
            continue;
        };
        out.insert(
            key.clone(),
            DVector::from_iterator(
                *dim,
                map.iter()
                    .map(|m| m.map_or(0.0, |m| v[(m, m)].max(0.0).sqrt())),
            ),
        );
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::graph::{Factor, FactorError, Loss, NoiseModel, Values};

    /// `r = x − y` for a scalar-offset variable (a 1-D SE3 translation coordinate stands in).
    struct Offset(Key, Vec<f64>);
    impl Factor for Offset {
        fn keys(&self) -> &[Key] {
            std::slice::from_ref(&self.0)
        }
        fn residual_dim(&self) -> usize {
            self.1.len()
        }
        fn evaluate(
            &self,
            values: &Values,
            r: &mut [f64],
            jac: Option<&mut [DMatrix<f64>]>,
        ) -> Result<(), FactorError> {
            let x = values.get::<DVector<f64>>(&self.0)?[0];
            for (ri, y) in r.iter_mut().zip(&self.1) {
                *ri = x - y;
            }
            if let Some(j) = jac {
                j[0].fill(1.0);
            }
            Ok(())
        }
        fn kind(&self) -> &'static str {
            "offset"
        }
    }

    /// The mean of grouped samples: with each group sharing an offset, the sandwich σ of the
    /// mean is the spread of the group means over √G, not the naive s/√N.
    #[test]
    fn shared_errors_within_a_group_widen_the_sigma_to_the_spread_of_the_groups() {
        let mut rng = crate::rng::SplitMix64(11);
        let (groups, per) = (200, 20);
        let mut data: Vec<Vec<f64>> = Vec::new();
        for _ in 0..groups {
            let shared = rng.normal();
            data.push((0..per).map(|_| shared + 0.1 * rng.normal()).collect());
        }
        let all: Vec<f64> = data.iter().flatten().copied().collect();
        let mean = all.iter().sum::<f64>() / all.len() as f64;
        let mut p = Problem::new();
        let k = Key::intrinsics("x");
        p.insert(k.clone(), DVector::from_element(1, mean));
        let noise = NoiseModel::isotropic(1.0).expect("σ > 0");
        let mut clusters = Vec::new();
        for d in &data {
            let b = p
                .add_factor(
                    Box::new(Offset(k.clone(), d.clone())),
                    noise.clone(),
                    Loss::Trivial,
                )
                .expect("block");
            clusters.push(vec![b]);
        }
        let s = cluster_robust_sigma(&p, &clusters, std::slice::from_ref(&k)).expect("σ")[&k][0];
        // truth: the shared offsets (σ 1) dominate: σ(mean) ≈ 1/√200 = 0.0707
        assert!((s - 0.0707).abs() < 0.012, "{s}");
        // one cluster per sample instead: the naive, independent answer ≈ 1/√4000 = 0.0158
        let mut p2 = Problem::new();
        p2.insert(k.clone(), DVector::from_element(1, mean));
        let mut per_sample = Vec::new();
        for y in &all {
            per_sample.push(vec![
                p2.add_factor(
                    Box::new(Offset(k.clone(), vec![*y])),
                    noise.clone(),
                    Loss::Trivial,
                )
                .expect("block"),
            ]);
        }
        let naive =
            cluster_robust_sigma(&p2, &per_sample, std::slice::from_ref(&k)).expect("σ")[&k][0];
        assert!((naive - 0.0158).abs() < 0.003, "{naive}");
        assert!(cluster_robust_sigma(&p, &clusters[..1], &[k]).is_err());
    }
}
