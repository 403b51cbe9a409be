//! Overlay PNGs for `rigcal detect`: the window's accumulated events in gray with each detected
//! line drawn (start line solid, end line dotted) and numbered with a tiny built-in bitmap font,
//! so a user sees what the calibrator will use.

use std::io::{BufWriter, Write};
use std::path::Path;

use crate::events::WindowLines;
use crate::events::raster::Raster;

/// 3×5 glyphs of the digits 0–9, one row per `u8` (3 low bits, MSB left).
const DIGITS: [[u8; 5]; 10] = [
    [0b111, 0b101, 0b101, 0b101, 0b111],
    [0b010, 0b110, 0b010, 0b010, 0b111],
    [0b111, 0b001, 0b111, 0b100, 0b111],
    [0b111, 0b001, 0b111, 0b001, 0b111],
    [0b101, 0b101, 0b111, 0b001, 0b001],
    [0b111, 0b100, 0b111, 0b001, 0b111],
    [0b111, 0b100, 0b111, 0b101, 0b111],
    [0b111, 0b001, 0b010, 0b010, 0b010],
    [0b111, 0b101, 0b111, 0b101, 0b111],
    [0b111, 0b101, 0b111, 0b001, 0b111],
];

/// Distinct colours for consecutive line numbers.
const PALETTE: [[u8; 3]; 8] = [
    [255, 60, 60],
    [60, 220, 60],
    [70, 130, 255],
    [255, 200, 0],
    [255, 0, 255],
    [0, 230, 230],
    [255, 140, 0],
    [180, 120, 255],
];

/// An 8-bit RGB image.
#[derive(Clone, Debug, PartialEq)]
pub struct RgbImage {
    /// Width in pixels.
    pub width: usize,
    /// Height in pixels.
    pub height: usize,
    /// Row-major RGB triples.
    pub data: Vec<u8>,
}

impl RgbImage {
    /// Gray image of `r`, `log(1 + v)` scaled so the largest value is white.
    pub fn from_raster(r: &Raster) -> Self {
        let m = (1.0 + r.max()).ln().max(1e-6);
        let mut data = Vec::with_capacity(r.data.len() * 3);
        for &v in &r.data {
            let g = ((1.0 + v.max(0.0)).ln() / m * 255.0).round() as u8;
            data.extend_from_slice(&[g, g, g]);
        }
        RgbImage {
            width: r.width,
            height: r.height,
            data,
        }
    }

    /// Sets one pixel (ignored outside the image).
    pub fn put(&mut self, x: i64, y: i64, c: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as usize) < self.width && (y as usize) < self.height {
            let i = (y as usize * self.width + x as usize) * 3;
            self.data[i..i + 3].copy_from_slice(&c);
        }
    }

    /// Draws the segment `p–q`; with `dotted`, every other 2-pixel run is skipped.
    pub fn segment(&mut self, p: [f64; 2], q: [f64; 2], c: [u8; 3], dotted: bool) {
        let n = ((q[0] - p[0]).abs().max((q[1] - p[1]).abs()).ceil() as usize).clamp(1, 100_000);
        for k in 0..=n {
            if dotted && (k / 2) % 2 == 1 {
                continue;
            }
            let f = k as f64 / n as f64;
            let x = p[0] + f * (q[0] - p[0]);
            let y = p[1] + f * (q[1] - p[1]);
            self.put(x.round() as i64, y.round() as i64, c);
        }
    }

    /// Writes `number` with its top-left corner at `(x, y)`, glyphs scaled by `scale`.
    pub fn number(&mut self, number: usize, x: i64, y: i64, scale: i64, c: [u8; 3]) {
        let text = number.to_string();
        for (i, ch) in text.bytes().enumerate() {
            let g = DIGITS[(ch - b'0') as usize];
            let ox = x + i as i64 * 4 * scale;
            for (row, bits) in g.iter().enumerate() {
                for col in 0..3 {
                    if bits & (0b100 >> col) != 0 {
                        for dy in 0..scale {
                            for dx in 0..scale {
                                self.put(ox + col * scale + dx, y + row as i64 * scale + dy, c);
                            }
                        }
                    }
                }
            }
        }
    }

    /// Encodes as PNG bytes (8-bit RGB).
    pub fn encode_png(&self) -> std::io::Result<Vec<u8>> {
        let mut bytes = Vec::new();
        {
            let mut enc = png::Encoder::new(&mut bytes, self.width as u32, self.height as u32);
            enc.set_color(png::ColorType::Rgb);
            enc.set_depth(png::BitDepth::Eight);
            let mut w = enc.write_header().map_err(std::io::Error::other)?;
            w.write_image_data(&self.data)
                .map_err(std::io::Error::other)?;
            w.finish().map_err(std::io::Error::other)?;
        }
        Ok(bytes)
    }

    /// Encodes as PNG into `path`.
    pub fn write_png(&self, path: &Path) -> std::io::Result<()> {
        let bytes = self.encode_png()?;
        let mut file = BufWriter::new(std::fs::File::create(path)?);
        file.write_all(&bytes)?;
        file.flush()
    }
}

/// The overlay of one window: `events` accumulated (gray), each line's start (solid) and end
/// (dotted) segments in its colour, its number beside the start segment's midpoint. Small
/// sensors are upscaled (integer factor) so that numbers stay legible.
pub fn render_overlay(events: &Raster, lines: &WindowLines) -> RgbImage {
    let scale = (640 / events.width.max(1)).clamp(1, 4);
    let mut up = Raster::zeros(events.width * scale, events.height * scale);
    for y in 0..up.height {
        for x in 0..up.width {
            up.data[y * up.width + x] = events.at(x / scale, y / scale);
        }
    }
    let mut img = RgbImage::from_raster(&up);
    let s = scale as f64;
    let px = |p: [f64; 2]| [(p[0] + 0.5) * s - 0.5, (p[1] + 0.5) * s - 0.5];
    for l in &lines.lines {
        let c = PALETTE[l.index % PALETTE.len()];
        let [a, b] = l.start.endpoints;
        img.segment(px(a), px(b), c, false);
        let [a, b] = l.end.endpoints;
        img.segment(px(a), px(b), c, true);
        let m = px(l.start.midpoint());
        let nrm = [l.start.coeffs[0], l.start.coeffs[1]];
        let off = 6.0 * s.max(2.0);
        img.number(
            l.index,
            (m[0] + nrm[0] * off) as i64,
            (m[1] + nrm[1] * off) as i64,
            scale.max(2) as i64,
            c,
        );
    }
    img
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn digits_and_segments_land_on_the_expected_pixels() {
        let mut img = RgbImage::from_raster(&Raster::zeros(20, 10));
        img.number(17, 0, 0, 1, [255, 0, 0]);
        // "1" column 1 is set in every row; "7" top row is full at x = 4..7.
        for row in 0..5 {
            assert_eq!(img.data[(row * 20 + 1) * 3], 255);
        }
        for x in 4..7 {
            assert_eq!(img.data[x * 3], 255);
        }
        img.segment([0.0, 9.0], [19.0, 9.0], [0, 255, 0], false);
        assert!((0..20).all(|x| img.data[(9 * 20 + x) * 3 + 1] == 255));
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("o.png");
        img.write_png(&p).unwrap();
        let dec = png::Decoder::new(std::io::BufReader::new(std::fs::File::open(&p).unwrap()));
        let info = dec.read_info().unwrap();
        assert_eq!((info.info().width, info.info().height), (20, 10));
    }
}
