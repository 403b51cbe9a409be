//! Grey-level images for frame cameras and for intensity-based registration: PNG (any bit
//! depth, grey/RGB/palette) and JPEG, decoded to `f32` intensities in `[0, 1]`.

use std::path::Path;

use super::SourceError;

/// The largest image accepted, in pixels (a guard against hostile headers: 64 Mpx).
pub const MAX_PIXELS: u64 = 64 * 1024 * 1024;

/// A grey-level image, row-major, intensities in `[0, 1]`.
#[derive(Clone, Debug, PartialEq)]
pub struct GrayImage {
    /// Width, pixels.
    pub width: usize,
    /// Height, pixels.
    pub height: usize,
    /// `height × width` intensities, row-major.
    pub data: Vec<f32>,
}

impl GrayImage {
    /// A `width × height` image of zeros.
    pub fn new(width: usize, height: usize) -> Self {
        GrayImage {
            width,
            height,
            data: vec![0.0; width * height],
        }
    }

    /// The intensity at integer pixel `(x, y)`.
    #[inline]
    pub fn at(&self, x: usize, y: usize) -> f32 {
        self.data[y * self.width + x]
    }

    /// Bilinear interpolation at `(u, v)` (OpenCV pixel centres) with the exact derivative of
    /// the interpolant, `(I, ∂I/∂u, ∂I/∂v)`; `None` outside `[0, w−1] × [0, h−1]`.
    #[inline]
    pub fn bilinear(&self, u: f64, v: f64) -> Option<(f64, f64, f64)> {
        if !(u >= 0.0 && v >= 0.0) || self.width < 2 || self.height < 2 {
            return None;
        }
        // `u, v ≥ 0`: truncation is `floor` (and saturates alike for +∞), without the libm
        // call that `f64::floor` is on baseline x86-64.
        let (x0, y0) = (u as usize, v as usize);
        let (x0, y0) = (x0.min(self.width - 2), y0.min(self.height - 2));
        let (fx, fy) = (u - x0 as f64, v - y0 as f64);
        if fx > 1.0 || fy > 1.0 {
            return None;
        }
        let i00 = self.at(x0, y0) as f64;
        let i10 = self.at(x0 + 1, y0) as f64;
        let i01 = self.at(x0, y0 + 1) as f64;
        let i11 = self.at(x0 + 1, y0 + 1) as f64;
        let top = i00 + fx * (i10 - i00);
        let bottom = i01 + fx * (i11 - i01);
        let value = top + fy * (bottom - top);
        let du = (1.0 - fy) * (i10 - i00) + fy * (i11 - i01);
        let dv = bottom - top;
        Some((value, du, dv))
    }

    /// A Gaussian blur with standard deviation `sigma_px`, edges clamped. Small σ (≤ 3 px):
    /// exact separable kernel truncated at 3σ; larger σ: three box passes of matched variance
    /// (Wells, 1986), whose cost does not grow with σ. `sigma_px ≤ 0` returns a copy.
    pub fn gaussian_blur(&self, sigma_px: f64) -> GrayImage {
        if sigma_px <= 0.0 || self.data.is_empty() {
            return self.clone();
        }
        if sigma_px > 3.0 {
            return self.box_blur_gaussian(sigma_px);
        }
        let radius = (3.0 * sigma_px).ceil() as isize;
        let kernel: Vec<f32> = (-radius..=radius)
            .map(|i| (-(i * i) as f64 / (2.0 * sigma_px * sigma_px)).exp() as f32)
            .collect();
        let norm: f32 = kernel.iter().sum();
        let kernel: Vec<f32> = kernel.iter().map(|k| k / norm).collect();
        // Per output pixel the taps are summed in kernel order from 0, clamped at the edges;
        // the loops below are arranged for speed (no clamping inside the image, rows of
        // accumulators for the vertical pass) without changing that order.
        let (w, h) = (self.width, self.height);
        let r = radius as usize;
        let mut tmp = vec![0.0f32; self.data.len()];
        for (src, dst) in self.data.chunks_exact(w).zip(tmp.chunks_exact_mut(w)) {
            for (x, d) in dst.iter_mut().enumerate() {
                let mut acc = 0.0;
                if x >= r && x + r < w {
                    for (kv, v) in kernel.iter().zip(&src[x - r..=x + r]) {
                        acc += kv * v;
                    }
                } else {
                    for (k, &kv) in kernel.iter().enumerate() {
                        let xx = (x as isize + k as isize - radius).clamp(0, w as isize - 1);
                        acc += kv * src[xx as usize];
                    }
                }
                *d = acc;
            }
        }
        let mut out = vec![0.0f32; self.data.len()];
        for (y, dst) in out.chunks_exact_mut(w).enumerate() {
            for (k, &kv) in kernel.iter().enumerate() {
                let yy = (y as isize + k as isize - radius).clamp(0, h as isize - 1) as usize;
                for (d, v) in dst.iter_mut().zip(&tmp[yy * w..(yy + 1) * w]) {
                    *d += kv * v;
                }
            }
        }
        GrayImage {
            width: self.width,
            height: self.height,
            data: out,
        }
    }
}

impl GrayImage {
    /// Three box blurs whose combined variance is `σ²` (each box of width `w` adds
    /// `(w² − 1)/12`), horizontally then vertically.
    fn box_blur_gaussian(&self, sigma: f64) -> GrayImage {
        let w_ideal = (12.0 * sigma * sigma / 3.0 + 1.0).sqrt();
        let radius = (((w_ideal - 1.0) / 2.0).round() as usize).max(1);
        let mut out = self.clone();
        for _ in 0..3 {
            out = out.box_pass(radius, true).box_pass(radius, false);
        }
        out
    }

    /// One running-sum box filter of half-width `r` along rows (`horizontal`) or columns.
    /// Each line's sum starts from its first `2r + 1` samples (edges clamped) and runs along
    /// it; the vertical pass runs the sums of all columns side by side, row after row (the
    /// same operations per column, in the same order, read row by row).
    fn box_pass(&self, r: usize, horizontal: bool) -> GrayImage {
        let (w, h) = (self.width, self.height);
        let mut out = vec![0.0f32; self.data.len()];
        let norm = 1.0 / (2 * r + 1) as f64;
        let ri = r as isize;
        if horizontal {
            for (src, dst) in self.data.chunks_exact(w).zip(out.chunks_exact_mut(w)) {
                let at = |i: isize| src[i.clamp(0, w as isize - 1) as usize] as f64;
                let mut acc: f64 = (-ri..=ri).map(at).sum();
                for (i, d) in dst.iter_mut().enumerate() {
                    *d = (acc * norm) as f32;
                    acc += at(i as isize + ri + 1) - at(i as isize - ri);
                }
            }
        } else if w > 0 && h > 0 {
            let row = |i: isize| {
                let y = i.clamp(0, h as isize - 1) as usize;
                &self.data[y * w..(y + 1) * w]
            };
            let mut acc: Vec<f64> = (0..w)
                .map(|x| (-ri..=ri).map(|i| row(i)[x] as f64).sum())
                .collect();
            for (i, dst) in out.chunks_exact_mut(w).enumerate() {
                let (add, sub) = (row(i as isize + ri + 1), row(i as isize - ri));
                for (((d, a), p), m) in dst.iter_mut().zip(&mut acc).zip(add).zip(sub) {
                    *d = (*a * norm) as f32;
                    *a += *p as f64 - *m as f64;
                }
            }
        }
        GrayImage {
            width: w,
            height: h,
            data: out,
        }
    }
}

/// Reads a PNG or JPEG file (by content, not by extension) as grey levels in `[0, 1]`
/// (ITU-R BT.601 luma for colour images).
pub fn read_gray_image(path: &Path) -> Result<GrayImage, SourceError> {
    let bytes = std::fs::read(path).map_err(|e| SourceError::io(path, e))?;
    decode_gray_image(&bytes).map_err(|what| SourceError::Corrupt {
        path: path.to_path_buf(),
        offset: 0,
        what,
    })
}

/// Decodes PNG or JPEG bytes; the error says what was wrong.
pub fn decode_gray_image(bytes: &[u8]) -> Result<GrayImage, String> {
    if bytes.starts_with(b"\x89PNG\r\n\x1a\n") {
        decode_png(bytes)
    } else if bytes.starts_with(&[0xFF, 0xD8]) {
        decode_jpeg(bytes)
    } else {
        Err("not a PNG or JPEG image (unknown signature)".into())
    }
}

fn check_size(width: usize, height: usize) -> Result<(), String> {
    if width == 0 || height == 0 || (width as u64) * (height as u64) > MAX_PIXELS {
        return Err(format!(
            "image size {width}x{height} is empty or above the {MAX_PIXELS}-pixel limit"
        ));
    }
    Ok(())
}

fn luma(r: f32, g: f32, b: f32) -> f32 {
    0.299 * r + 0.587 * g + 0.114 * b
}

fn decode_png(bytes: &[u8]) -> Result<GrayImage, String> {
    let mut decoder = png::Decoder::new(std::io::Cursor::new(bytes));
    decoder.set_transformations(png::Transformations::EXPAND);
    let mut reader = decoder.read_info().map_err(|e| format!("PNG: {e}"))?;
    let info = reader.info();
    check_size(info.width as usize, info.height as usize)?;
    let size = reader
        .output_buffer_size()
        .ok_or("PNG: image too large for this machine")?;
    let mut buf = vec![0u8; size];
    let frame = reader
        .next_frame(&mut buf)
        .map_err(|e| format!("PNG: {e}"))?;
    let (w, h) = (frame.width as usize, frame.height as usize);
    let channels = frame.color_type.samples();
    let wide = frame.bit_depth == png::BitDepth::Sixteen;
    let sample = |i: usize| -> f32 {
        if wide {
            u16::from_be_bytes([buf[2 * i], buf[2 * i + 1]]) as f32 / 65535.0
        } else {
            buf[i] as f32 / 255.0
        }
    };
    let mut data = Vec::with_capacity(w * h);
    for p in 0..w * h {
        let base = p * channels;
        data.push(match channels {
            1 | 2 => sample(base),
            _ => luma(sample(base), sample(base + 1), sample(base + 2)),
        });
    }
    Ok(GrayImage {
        width: w,
        height: h,
        data,
    })
}

fn decode_jpeg(bytes: &[u8]) -> Result<GrayImage, String> {
    use zune_jpeg::zune_core::colorspace::ColorSpace;
    use zune_jpeg::zune_core::options::DecoderOptions;
    let options = DecoderOptions::default().jpeg_set_out_colorspace(ColorSpace::Luma);
    let mut decoder =
        zune_jpeg::JpegDecoder::new_with_options(std::io::Cursor::new(bytes), options);
    decoder
        .decode_headers()
        .map_err(|e| format!("JPEG: {e:?}"))?;
    let (w, h) = decoder.dimensions().ok_or("JPEG: no dimensions")?;
    check_size(w, h)?;
    let pixels = decoder.decode().map_err(|e| format!("JPEG: {e:?}"))?;
    if pixels.len() != w * h {
        return Err(format!(
            "JPEG: decoded {} samples for a {w}x{h} grey image",
            pixels.len()
        ));
    }
    Ok(GrayImage {
        width: w,
        height: h,
        data: pixels.iter().map(|&p| p as f32 / 255.0).collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bilinear_matches_its_derivative_and_corners() {
        let img = GrayImage {
            width: 3,
            height: 2,
            data: vec![0.0, 1.0, 4.0, 2.0, 3.0, 5.0],
        };
        assert_eq!(img.bilinear(1.0, 1.0).unwrap().0, 3.0);
        let (v, du, dv) = img.bilinear(0.25, 0.5).unwrap();
        let h = 1e-6;
        let fu = (img.bilinear(0.25 + h, 0.5).unwrap().0 - img.bilinear(0.25 - h, 0.5).unwrap().0)
            / (2.0 * h);
        let fv = (img.bilinear(0.25, 0.5 + h).unwrap().0 - img.bilinear(0.25, 0.5 - h).unwrap().0)
            / (2.0 * h);
        assert!(
            (du - fu).abs() < 1e-6 && (dv - fv).abs() < 1e-6,
            "{v} {du} {dv}"
        );
        assert!(img.bilinear(-0.1, 0.0).is_none());
        assert!(img.bilinear(2.5, 0.0).is_none());
        assert!(img.bilinear(f64::NAN, 0.0).is_none());
    }

    /// The blur as it was first written (clamped index per tap, pixel by pixel): the
    /// rearranged loops of `gaussian_blur` and `box_pass` must give the same bits, since the
    /// mutual-information refinement's path (and its end pose) depends on every one of them.
    fn plain_blur(img: &GrayImage, sigma: f64) -> Vec<f32> {
        let (w, h) = (img.width as isize, img.height as isize);
        if sigma > 3.0 {
            let w_ideal = (12.0 * sigma * sigma / 3.0 + 1.0).sqrt();
            let r = (((w_ideal - 1.0) / 2.0).round() as isize).max(1);
            let mut data = img.data.clone();
            for _ in 0..3 {
                for horizontal in [true, false] {
                    let (lines, len) = if horizontal { (h, w) } else { (w, h) };
                    let idx = |l: isize, i: isize| if horizontal { l * w + i } else { i * w + l };
                    let mut out = vec![0.0f32; data.len()];
                    let norm = 1.0 / (2 * r + 1) as f64;
                    for l in 0..lines {
                        let at = |i: isize| data[idx(l, i.clamp(0, len - 1)) as usize] as f64;
                        let mut acc: f64 = (-r..=r).map(at).sum();
                        for i in 0..len {
                            out[idx(l, i) as usize] = (acc * norm) as f32;
                            acc += at(i + r + 1) - at(i - r);
                        }
                    }
                    data = out;
                }
            }
            return data;
        }
        let radius = (3.0 * sigma).ceil() as isize;
        let kernel: Vec<f32> = (-radius..=radius)
            .map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp() as f32)
            .collect();
        let norm: f32 = kernel.iter().sum();
        let kernel: Vec<f32> = kernel.iter().map(|k| k / norm).collect();
        let mut tmp = vec![0.0f32; img.data.len()];
        for y in 0..h {
            for x in 0..w {
                let mut acc = 0.0;
                for (k, &kv) in kernel.iter().enumerate() {
                    let xx = (x + k as isize - radius).clamp(0, w - 1);
                    acc += kv * img.data[(y * w + xx) as usize];
                }
                tmp[(y * w + x) as usize] = acc;
            }
        }
        let mut out = vec![0.0f32; img.data.len()];
        for y in 0..h {
            for x in 0..w {
                let mut acc = 0.0;
                for (k, &kv) in kernel.iter().enumerate() {
                    let yy = (y + k as isize - radius).clamp(0, h - 1);
                    acc += kv * tmp[(yy * w + x) as usize];
                }
                out[(y * w + x) as usize] = acc;
            }
        }
        out
    }

    #[test]
    fn blur_gives_the_bits_of_the_plain_loops() {
        let mut rng = crate::rng::SplitMix64(17);
        for (w, h) in [(37, 23), (5, 3), (1, 9), (12, 1), (346, 260)] {
            let mut img = GrayImage::new(w, h);
            for v in &mut img.data {
                let u = rng.uniform(0.0, 1.0);
                // sparse, with tiny values next to large ones (as blurred spot maps have)
                *v = if u < 0.7 {
                    0.0
                } else {
                    (u * u * u * u) as f32 * 1e-3f32.powf(u as f32)
                };
            }
            for sigma in [0.5, 1.0, 2.0, 3.0, 4.0, 8.0, 12.0] {
                let fast = img.gaussian_blur(sigma);
                let plain = plain_blur(&img, sigma);
                assert!(
                    fast.data
                        .iter()
                        .zip(&plain)
                        .all(|(a, b)| a.to_bits() == b.to_bits()),
                    "{w}x{h}, σ {sigma}: the blur changed"
                );
            }
        }
    }

    #[test]
    fn blur_preserves_mean_of_a_constant_and_png_round_trips() {
        let mut img = GrayImage::new(20, 10);
        img.data.iter_mut().for_each(|v| *v = 0.5);
        let b = img.gaussian_blur(2.0);
        assert!(b.data.iter().all(|v| (v - 0.5).abs() < 1e-6));
        let b = img.gaussian_blur(6.0);
        assert!(b.data.iter().all(|v| (v - 0.5).abs() < 1e-5));
        // A delta spreads with the requested σ (box approximation within 10 %).
        let mut delta = GrayImage::new(101, 1);
        delta.data[50] = 1.0;
        let spread = delta.gaussian_blur(8.0);
        let var: f64 = spread
            .data
            .iter()
            .enumerate()
            .map(|(i, &v)| v as f64 * (i as f64 - 50.0).powi(2))
            .sum();
        assert!((var.sqrt() - 8.0).abs() < 0.8, "σ {}", var.sqrt());

        let mut bytes = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut bytes, 4, 2);
            enc.set_color(png::ColorType::Grayscale);
            enc.set_depth(png::BitDepth::Eight);
            let mut w = enc.write_header().unwrap();
            w.write_image_data(&[0, 51, 102, 255, 255, 0, 0, 0])
                .unwrap();
        }
        let img = decode_gray_image(&bytes).unwrap();
        assert_eq!((img.width, img.height), (4, 2));
        assert!((img.data[1] - 0.2).abs() < 1e-6 && img.data[3] == 1.0);
        assert!(decode_gray_image(b"GIF89a").is_err());
        assert!(decode_gray_image(&bytes[..20]).is_err());
    }

    #[test]
    fn reads_the_real_jpeg() {
        let Some(path) = crate::testing::data_file("opencalib_lidar2cam/calib.jpg") else {
            return;
        };
        let img = read_gray_image(&path).unwrap();
        assert_eq!((img.width, img.height), (1920, 1200));
        let mean = img.data.iter().map(|&v| v as f64).sum::<f64>() / img.data.len() as f64;
        assert!(mean > 0.05 && mean < 0.95, "mean {mean}");
    }
}
