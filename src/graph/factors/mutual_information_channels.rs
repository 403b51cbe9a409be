//! Channel pairs for [`MutualInformation`](super::mutual_information::MutualInformation)
//! other than raw lidar intensity against raw image intensity.
//!
//! On real street scenes raw intensity MI is a weak, biased objective: lidar reflectance and
//! image brightness agree only on a few surfaces (lane paint, signs), while shading, sky,
//! exposure and the viewpoint difference decorrelate the rest. What both sensors see
//! reliably are *discontinuities*: a range jump along a lidar ring (an object's silhouette)
//! or a reflectance step (paint on asphalt) lies on an image edge. Levinson & Thrun
//! ("Automatic online calibration of cameras and lasers", RSS 2013) score exactly this pairing;
//! here it feeds the same Parzen-histogram MI, so value, gradient and PSD Hessian come from
//! one implementation:
//!
//! - lidar side, per point: [`ring_edge_strength`] `eᵢ = max(dᵢ, cᵢ)` ∈ `[0, 1]` with `dᵢ = 1`
//!   on the foreground side of a range jump ([`jump_edges`]), `0` elsewhere, and `cᵢ` the
//!   largest intensity step to an azimuth neighbour on the same ring, divided by the 99th
//!   percentile of the non-zero steps and clamped to 1;
//! - camera side: [`gradient_magnitude`], `‖∇(G_σ * I)‖` (Sobel) normalised by its 99th
//!   percentile and clamped to `[0, 1]`.

use nalgebra::Vector3;

use crate::lidar::ring_edges::{RingEdgeOptions, jump_edges};
use crate::sources::image_file::GrayImage;

/// `‖∇(G_σ * I)‖` by the Sobel operator (edges clamped) on `image` blurred with
/// `sigma_px`, divided by its 99th percentile and clamped to `[0, 1]`. An image without any
/// gradient gives zeros.
pub fn gradient_magnitude(image: &GrayImage, sigma_px: f64) -> GrayImage {
    let g = image.gaussian_blur(sigma_px);
    let (w, h) = (g.width, g.height);
    let mut out = GrayImage::new(w, h);
    if w < 2 || h < 2 {
        return out;
    }
    let at = |x: isize, y: isize| {
        g.data[(y.clamp(0, h as isize - 1) as usize) * w + x.clamp(0, w as isize - 1) as usize]
    };
    for y in 0..h as isize {
        for x in 0..w as isize {
            let gx = (at(x + 1, y - 1) + 2.0 * at(x + 1, y) + at(x + 1, y + 1))
                - (at(x - 1, y - 1) + 2.0 * at(x - 1, y) + at(x - 1, y + 1));
            let gy = (at(x - 1, y + 1) + 2.0 * at(x, y + 1) + at(x + 1, y + 1))
                - (at(x - 1, y - 1) + 2.0 * at(x, y - 1) + at(x + 1, y - 1));
            out.data[y as usize * w + x as usize] = 0.125 * (gx * gx + gy * gy).sqrt();
        }
    }
    let mut sorted = out.data.clone();
    let k = ((sorted.len() - 1) as f64 * 0.99).round() as usize;
    let p99 = *sorted.select_nth_unstable_by(k, f32::total_cmp).1;
    if p99 > 0.0 {
        for v in &mut out.data {
            *v = (*v / p99).min(1.0);
        }
    }
    out
}

/// The per-point edge strength `eᵢ = max(dᵢ, cᵢ) ∈ [0, 1]` of the module documentation:
/// `dᵢ = 1` on the foreground side of a range jump along a ring (with `options`), `cᵢ` the
/// largest intensity step (divided by the 99th percentile of the non-zero steps, clamped to 1) to an azimuth neighbour of the same ring (neighbours as
/// in [`jump_edges`]: at most `options.max_azimuth_gap_factor` median steps apart).
/// `intensities` are those of
/// [`normalise_intensities`](super::mutual_information::normalise_intensities); pass `None` for range jumps only.
/// Points beyond the shorter of `points`, `rings` (and `intensities`) get 0.
pub fn ring_edge_strength(
    points: &[Vector3<f64>],
    rings: &[u16],
    intensities: Option<&[f64]>,
    options: &RingEdgeOptions,
) -> Vec<f64> {
    let n = points.len().min(rings.len());
    let mut strength = vec![0.0; points.len()];
    for e in jump_edges(&points[..n], &rings[..n], options) {
        strength[e.foreground as usize] = 1.0;
    }
    let Some(intensities) = intensities else {
        return strength;
    };
    let n = n.min(intensities.len());
    let mut by_ring: std::collections::BTreeMap<u16, Vec<(f64, u32)>> = Default::default();
    for i in 0..n {
        by_ring
            .entry(rings[i])
            .or_default()
            .push((points[i].y.atan2(points[i].x), i as u32));
    }
    let mut step = vec![0.0; n];
    for pts in by_ring.values_mut() {
        if pts.len() < 3 {
            continue;
        }
        pts.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        let gaps: Vec<f64> = pts.windows(2).map(|w| w[1].0 - w[0].0).collect();
        let mut positive: Vec<f64> = gaps.iter().copied().filter(|g| *g > 0.0).collect();
        if positive.is_empty() {
            continue;
        }
        let mid = positive.len() / 2;
        let median = *positive.select_nth_unstable_by(mid, f64::total_cmp).1;
        let max_gap = options.max_azimuth_gap_factor * median;
        for (w, gap) in pts.windows(2).zip(&gaps) {
            if *gap > max_gap {
                continue;
            }
            let (a, b) = (w[0].1 as usize, w[1].1 as usize);
            let d = (intensities[a] - intensities[b]).abs();
            step[a] = f64::max(step[a], d);
            step[b] = f64::max(step[b], d);
        }
    }
    let mut positive: Vec<f64> = step.iter().copied().filter(|d| *d > 0.0).collect();
    if positive.is_empty() {
        return strength;
    }
    let k = ((positive.len() - 1) as f64 * 0.99).round() as usize;
    let q = *positive.select_nth_unstable_by(k, f64::total_cmp).1;
    for (s, d) in strength.iter_mut().zip(&step) {
        *s = f64::max(*s, (d / q).min(1.0));
    }
    strength
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gradient_magnitude_peaks_on_a_step_edge() {
        let mut img = GrayImage::new(40, 20);
        for y in 0..20 {
            for x in 20..40 {
                img.data[y * 40 + x] = 0.8;
            }
        }
        let g = gradient_magnitude(&img, 1.0);
        let row: Vec<f32> = (0..40).map(|x| g.at(x, 10)).collect();
        let argmax = (0..40).max_by(|&a, &b| row[a].total_cmp(&row[b])).unwrap();
        assert!(argmax == 19 || argmax == 20, "peak at {argmax}: {row:?}");
        assert_eq!(row[argmax], 1.0);
        assert!(row[5] < 1e-6 && row[35] < 1e-6);
        assert!(
            gradient_magnitude(&GrayImage::new(8, 8), 1.0)
                .data
                .iter()
                .all(|v| *v == 0.0)
        );
    }

    /// One ring in front of the sensor: a wall at 10 m with a post at 5 m in the middle, and a
    /// reflectance step on the wall. The post's silhouette points and the step's points are
    /// edges; the rest are not.
    #[test]
    fn ring_edges_mark_silhouettes_and_reflectance_steps() {
        let mut points = vec![];
        let mut intensity = vec![];
        for k in 0..200 {
            let az = (k as f64 - 100.0) * 0.2f64.to_radians();
            let r = if (95..105).contains(&k) { 5.0 } else { 10.0 };
            points.push(Vector3::new(r * az.cos(), r * az.sin(), 0.0));
            intensity.push(if k < 40 { 0.2 } else { 0.7 });
        }
        let rings = vec![0u16; points.len()];
        let e = ring_edge_strength(&points, &rings, Some(&intensity), &Default::default());
        assert_eq!(e[95], 1.0);
        assert_eq!(e[104], 1.0);
        assert_eq!(e[94], 0.0, "the background side of a jump is no edge");
        assert_eq!(e[39], 1.0);
        assert_eq!(e[40], 1.0);
        let others = (0..200).filter(|k| ![39, 40, 95, 104].contains(k));
        assert!(others.into_iter().all(|k| e[k] == 0.0));
        let depth_only = ring_edge_strength(&points, &rings, None, &Default::default());
        assert_eq!(depth_only[39], 0.0);
        assert_eq!(depth_only[95], 1.0);
    }
}
