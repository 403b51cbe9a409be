//! Step A: radius outlier removal. An event with fewer than `m` other events within radius `r`
//! in the spatio-temporal cloud is isolated noise (background activity, shot noise).
//!
//! The test reuses the k-nearest-neighbour search of [`crate::events::normals`]: the event has
//! at least `m` neighbours within `r` exactly when its `m`-th nearest neighbour is within `r`
//! (for `m < k`), so no second tree query is needed. Noise events stay in the tree (they are
//! still somebody's neighbour) but never join or seed a plane.

use crate::events::params::DenoiseParams;

/// Whether an event is noise, from its neighbours' squared distances sorted ascending
/// (self excluded).
pub fn is_noise(sorted_dist2: &[f32], params: &DenoiseParams) -> bool {
    let r2 = (params.radius_px * params.radius_px) as f32;
    match sorted_dist2.get(params.min_neighbours.saturating_sub(1)) {
        Some(&d2) => d2 > r2,
        None => true,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn isolation_is_decided_by_the_mth_neighbour() {
        let p = DenoiseParams {
            radius_px: 2.0,
            min_neighbours: 3,
        };
        assert!(!is_noise(&[0.5, 1.0, 3.9, 100.0], &p));
        assert!(is_noise(&[0.5, 1.0, 4.1, 100.0], &p));
        assert!(is_noise(&[0.5], &p));
    }
}
