//! A 2-D line-segment detector for grayscale images, LSD-like (Grompone von Gioi et al. 2010):
//! frame cameras reuse it on their images, and it runs on accumulated-event images.
//!
//! 1. Gradient with LSD's 2×2 mask, located at pixel corners `(x + ½, y + ½)`; pixels with
//!    magnitude below `gradient_threshold` are ignored (LSD's `q / sin τ` with quantisation
//!    error `q = 2` grey levels and `τ = 22.5°` gives 5.2 for 8-bit images).
//! 2. Pixels are visited in decreasing gradient magnitude (1024-bin pseudo-sort, ties by
//!    position, so deterministic); each unused one seeds a *line-support region*: 8-connected
//!    pixels whose level-line angle is within `angle_tolerance_deg` of the region's mean angle.
//! 3. The region's rectangle: gradient-weighted centroid, principal axis of the weighted
//!    inertia, extent along and across it.
//! 4. Validation (instead of LSD's a-contrario NFA, which this does not implement): the
//!    rectangle must be at least `min_length_px` long and at least `min_density` of the pixels
//!    inside it must be aligned with it; otherwise it is dropped (LSD's region shrinking is
//!    not done either).
//! 5. Sub-pixel refinement: the line is the gradient-weighted total-least-squares fit of the
//!    region's corner positions. For a blurred step edge the region straddles the edge
//!    symmetrically, so the weighted fit passes through it.

use crate::events::raster::Raster;

/// Parameters of the segment detector.
#[derive(Clone, Debug, PartialEq)]
pub struct SegmentParams {
    /// Smallest gradient magnitude (grey levels per pixel) a pixel needs to take part.
    /// Default 5.2 (LSD's value for 8-bit images); scale it with the image's value range.
    pub gradient_threshold: f64,
    /// Angle tolerance of region growing. Default 22.5°.
    pub angle_tolerance_deg: f64,
    /// Shortest segment kept. Default 15 px.
    pub min_length_px: f64,
    /// Smallest fraction of aligned pixels in a segment's rectangle. Default 0.7.
    pub min_density: f64,
}

impl Default for SegmentParams {
    fn default() -> Self {
        SegmentParams {
            gradient_threshold: 5.2,
            angle_tolerance_deg: 22.5,
            min_length_px: 15.0,
            min_density: 0.7,
        }
    }
}

/// One detected segment.
#[derive(Clone, Debug, PartialEq)]
pub struct Segment {
    /// Endpoints (pixels, OpenCV convention).
    pub endpoints: [[f64; 2]; 2],
    /// `a·x + b·y + c = 0`, `a² + b² = 1`, `(a, b)` along the gradient (dark → bright).
    pub coeffs: [f64; 3],
    /// Width of the support rectangle (px).
    pub width: f64,
    /// Pixels in the line-support region.
    pub support: usize,
}

impl Segment {
    /// Length in pixels.
    pub fn length(&self) -> f64 {
        let [p, q] = self.endpoints;
        (q[0] - p[0]).hypot(q[1] - p[1])
    }
}

fn angle_diff(a: f64, b: f64) -> f64 {
    let mut d = (a - b).rem_euclid(2.0 * std::f64::consts::PI);
    if d > std::f64::consts::PI {
        d = 2.0 * std::f64::consts::PI - d;
    }
    d
}

/// Detects line segments in `img`, longest first.
pub fn detect_segments(img: &Raster, params: &SegmentParams) -> Vec<Segment> {
    let (w, h) = (img.width, img.height);
    if w < 3 || h < 3 {
        return Vec::new();
    }
    // 1. Gradient at corners (x + ½, y + ½), x < w − 1, y < h − 1.
    let (gw, gh) = (w - 1, h - 1);
    let mut mag = vec![0f32; gw * gh];
    let mut ang = vec![0f32; gw * gh];
    let mut gxs = vec![0f32; gw * gh];
    let mut gys = vec![0f32; gw * gh];
    let mut max_mag = 0f32;
    for y in 0..gh {
        for x in 0..gw {
            let (a, b, c, d) = (
                img.at(x, y),
                img.at(x + 1, y),
                img.at(x, y + 1),
                img.at(x + 1, y + 1),
            );
            let gx = (b + d - a - c) / 2.0;
            let gy = (c + d - a - b) / 2.0;
            let m = gx.hypot(gy);
            let i = y * gw + x;
            mag[i] = m;
            gxs[i] = gx;
            gys[i] = gy;
            // Level-line angle: perpendicular to the gradient.
            ang[i] = gx.atan2(-gy);
            max_mag = max_mag.max(m);
        }
    }
    let thr = params.gradient_threshold as f32;
    if max_mag < thr {
        return Vec::new();
    }
    // 2. Pseudo-sort by magnitude.
    const BINS: usize = 1024;
    let mut bins: Vec<Vec<u32>> = vec![Vec::new(); BINS];
    for (i, &m) in mag.iter().enumerate() {
        if m >= thr {
            let b = ((m / max_mag) * (BINS - 1) as f32) as usize;
            bins[BINS - 1 - b.min(BINS - 1)].push(i as u32);
        }
    }
    let tol = params.angle_tolerance_deg.to_radians();
    let mut used = vec![false; gw * gh];
    let mut out = Vec::new();
    let mut region: Vec<u32> = Vec::new();
    for seed in bins.iter().flatten().copied() {
        if used[seed as usize] {
            continue;
        }
        // Region growing.
        region.clear();
        region.push(seed);
        used[seed as usize] = true;
        let a0 = ang[seed as usize] as f64;
        let (mut sx, mut sy) = (a0.cos(), a0.sin());
        let mut reg_ang = a0;
        let mut head = 0;
        while head < region.len() {
            let p = region[head] as usize;
            head += 1;
            let (px, py) = ((p % gw) as i64, (p / gw) as i64);
            for dy in -1..=1 {
                for dx in -1..=1 {
                    let (qx, qy) = (px + dx, py + dy);
                    if qx < 0 || qy < 0 || qx >= gw as i64 || qy >= gh as i64 {
                        continue;
                    }
                    let q = qy as usize * gw + qx as usize;
                    if used[q] || mag[q] < thr {
                        continue;
                    }
                    if angle_diff(ang[q] as f64, reg_ang) > tol {
                        continue;
                    }
                    used[q] = true;
                    region.push(q as u32);
                    let aq = ang[q] as f64;
                    sx += aq.cos();
                    sy += aq.sin();
                    reg_ang = sy.atan2(sx);
                }
            }
        }
        if region.len() < 5 {
            continue;
        }
        if let Some(s) = fit_segment(&region, gw, &mag, &gxs, &gys, &ang, reg_ang, tol, params) {
            out.push(s);
        }
    }
    out.sort_by(|a, b| {
        b.length()
            .total_cmp(&a.length())
            .then(a.coeffs[2].total_cmp(&b.coeffs[2]))
    });
    out
}

#[allow(clippy::too_many_arguments)]
fn fit_segment(
    region: &[u32],
    gw: usize,
    mag: &[f32],
    gxs: &[f32],
    gys: &[f32],
    ang: &[f32],
    reg_ang: f64,
    tol: f64,
    params: &SegmentParams,
) -> Option<Segment> {
    // 3 + 5: weighted centroid and principal axis of the corner positions.
    let pos = |i: u32| {
        let i = i as usize;
        [(i % gw) as f64 + 0.5, (i / gw) as f64 + 0.5]
    };
    let (mut sw, mut cx, mut cy) = (0.0, 0.0, 0.0);
    for &i in region {
        let m = mag[i as usize] as f64;
        let p = pos(i);
        sw += m;
        cx += m * p[0];
        cy += m * p[1];
    }
    cx /= sw;
    cy /= sw;
    let (mut ixx, mut ixy, mut iyy) = (0.0, 0.0, 0.0);
    for &i in region {
        let m = mag[i as usize] as f64;
        let p = pos(i);
        let (dx, dy) = (p[0] - cx, p[1] - cy);
        ixx += m * dx * dx;
        ixy += m * dx * dy;
        iyy += m * dy * dy;
    }
    // Direction: eigenvector of the largest eigenvalue.
    let theta = 0.5 * (2.0 * ixy).atan2(ixx - iyy);
    let mut dir = [theta.cos(), theta.sin()];
    // Orient the normal along the mean gradient.
    let (mut mgx, mut mgy) = (0.0, 0.0);
    for &i in region {
        mgx += gxs[i as usize] as f64;
        mgy += gys[i as usize] as f64;
    }
    let mut nrm = [-dir[1], dir[0]];
    if nrm[0] * mgx + nrm[1] * mgy < 0.0 {
        nrm = [-nrm[0], -nrm[1]];
        dir = [-dir[0], -dir[1]];
    }
    let (mut lo, mut hi, mut wlo, mut whi) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for &i in region {
        let p = pos(i);
        let (dx, dy) = (p[0] - cx, p[1] - cy);
        let u = dx * dir[0] + dy * dir[1];
        let v = dx * nrm[0] + dy * nrm[1];
        lo = lo.min(u);
        hi = hi.max(u);
        wlo = wlo.min(v);
        whi = whi.max(v);
    }
    let length = hi - lo;
    let width = (whi - wlo).max(1.0);
    if length < params.min_length_px {
        return None;
    }
    // 4: density of aligned pixels in the rectangle.
    let line_ang = dir[1].atan2(dir[0]);
    let aligned = region
        .iter()
        .filter(|&&i| {
            let a = ang[i as usize] as f64;
            angle_diff(a, line_ang).min(angle_diff(a, line_ang + std::f64::consts::PI)) <= tol
        })
        .count();
    let area = (length + 1.0) * width;
    if (aligned as f64) < params.min_density * area {
        return None;
    }
    let _ = reg_ang;
    let c = -(nrm[0] * cx + nrm[1] * cy);
    let e = |u: f64| [cx + u * dir[0], cy + u * dir[1]];
    Some(Segment {
        endpoints: [e(lo), e(hi)],
        coeffs: [nrm[0], nrm[1], c],
        width,
        support: region.len(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A bright image with a dark quadrilateral, 4×4 supersampled (anti-aliased edges).
    fn quad_image(w: usize, h: usize, quad: &[[f64; 2]; 4]) -> Raster {
        let inside = |x: f64, y: f64| {
            (0..4).all(|i| {
                let (a, b) = (quad[i], quad[(i + 1) % 4]);
                (b[0] - a[0]) * (y - a[1]) - (b[1] - a[1]) * (x - a[0]) >= 0.0
            })
        };
        let mut r = Raster::zeros(w, h);
        for y in 0..h {
            for x in 0..w {
                let mut dark = 0;
                for sy in 0..4 {
                    for sx in 0..4 {
                        let (px, py) = (
                            x as f64 - 0.5 + (sx as f64 + 0.5) / 4.0,
                            y as f64 - 0.5 + (sy as f64 + 0.5) / 4.0,
                        );
                        dark += inside(px, py) as i32;
                    }
                }
                r.data[y * w + x] = 200.0 - 150.0 * dark as f32 / 16.0;
            }
        }
        r
    }

    #[test]
    fn finds_the_four_edges_of_a_quadrilateral_sub_pixel() {
        let quad = [[30.3, 20.7], [150.2, 35.1], [140.6, 110.4], [25.1, 95.8]];
        let img = quad_image(180, 130, &quad);
        let segs = detect_segments(&img, &SegmentParams::default());
        assert!(segs.len() >= 4, "{segs:?}");
        for i in 0..4 {
            let (a, b) = (quad[i], quad[(i + 1) % 4]);
            // Best segment for this edge.
            let err = segs
                .iter()
                .map(|s| {
                    let d = |p: [f64; 2]| s.coeffs[0] * p[0] + s.coeffs[1] * p[1] + s.coeffs[2];
                    // Distance of the edge's inner 60 % to the detected line.
                    let p = [a[0] + 0.2 * (b[0] - a[0]), a[1] + 0.2 * (b[1] - a[1])];
                    let q = [a[0] + 0.8 * (b[0] - a[0]), a[1] + 0.8 * (b[1] - a[1])];
                    d(p).abs().max(d(q).abs())
                })
                .fold(f64::INFINITY, f64::min);
            assert!(err < 0.25, "edge {i}: {err} px");
        }
    }

    #[test]
    fn flat_and_noise_images_give_no_long_segments() {
        assert!(detect_segments(&Raster::zeros(50, 40), &SegmentParams::default()).is_empty());
        let mut r = Raster::zeros(120, 90);
        let mut s = 12345u64;
        for v in &mut r.data {
            s = s
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            *v = 100.0 + ((s >> 40) % 20) as f32;
        }
        let segs = detect_segments(&r, &SegmentParams::default());
        assert!(segs.iter().all(|s| s.length() < 20.0), "{segs:?}");
    }
}
