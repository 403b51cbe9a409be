//! The reprojection overlay as inline SVG: the event map (log-scaled counts, with the projected
//! lidar points painted in) embedded as a base64 PNG, and the projected target lines drawn as
//! vectors on top. A good calibration puts the lines on the event edges and the lidar points on
//! the target.

use super::base64;
use super::markup::escape;
use super::report_data::Overlay;
use crate::events::overlay::RgbImage;
use crate::events::raster::Raster;

/// Largest overlay width or height accepted, pixels (the largest event sensors are 1280 × 720;
/// this bounds the raster an untrusted overlay can make us allocate).
pub const MAX_OVERLAY_SIDE: u32 = 8192;
/// Display width of the plot, CSS pixels.
const DISPLAY_WIDTH: f64 = 560.0;
/// Colour of the projected lidar points.
const LIDAR_RGB: [u8; 3] = [0, 200, 255];

/// Why an overlay cannot be drawn.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum OverlayError {
    /// The size is zero or above [`MAX_OVERLAY_SIDE`].
    #[error("overlay size {width}×{height} is outside 1–{MAX_OVERLAY_SIDE} pixels per side")]
    Size {
        /// Width.
        width: u32,
        /// Height.
        height: u32,
    },
    /// `event_counts` does not hold `width × height` values.
    #[error("overlay has {got} event counts, expected width × height = {expected}")]
    Counts {
        /// Counts given.
        got: usize,
        /// `width × height`.
        expected: usize,
    },
    /// PNG encoding failed.
    #[error("cannot encode the overlay PNG: {0}")]
    Png(String),
}

/// The event map with the lidar points painted in, as PNG bytes.
pub fn overlay_png(o: &Overlay) -> Result<Vec<u8>, OverlayError> {
    if o.width == 0 || o.height == 0 || o.width > MAX_OVERLAY_SIDE || o.height > MAX_OVERLAY_SIDE {
        return Err(OverlayError::Size {
            width: o.width,
            height: o.height,
        });
    }
    let (w, h) = (o.width as usize, o.height as usize);
    if o.event_counts.len() != w * h {
        return Err(OverlayError::Counts {
            got: o.event_counts.len(),
            expected: w * h,
        });
    }
    let raster = Raster {
        width: w,
        height: h,
        data: o.event_counts.iter().map(|&c| c as f32).collect(),
    };
    let mut img = RgbImage::from_raster(&raster);
    for p in &o.lidar_points_px {
        if p[0].is_finite() && p[1].is_finite() {
            let (x, y) = (p[0].round() as i64, p[1].round() as i64);
            for (dx, dy) in [(0, 0), (1, 0), (-1, 0), (0, 1), (0, -1)] {
                img.put(x + dx, y + dy, LIDAR_RGB);
            }
        }
    }
    img.encode_png()
        .map_err(|e| OverlayError::Png(e.to_string()))
}

/// The overlay plot; `label` names it for screen readers.
pub fn overlay_svg(o: &Overlay, label: &str) -> Result<String, OverlayError> {
    let png = overlay_png(o)?;
    let (w, h) = (f64::from(o.width), f64::from(o.height));
    let display_h = (DISPLAY_WIDTH * h / w).round();
    let stroke = (w / DISPLAY_WIDTH).max(0.5) * 1.5;
    let mut svg = format!(
        "<svg class=\"image\" width=\"{DISPLAY_WIDTH}\" height=\"{display_h}\" viewBox=\"-0.5 -0.5 {w} {h}\" role=\"img\" aria-label=\"{}\">\n<image x=\"-0.5\" y=\"-0.5\" width=\"{w}\" height=\"{h}\" style=\"image-rendering:pixelated\" href=\"data:image/png;base64,{}\"/>\n<g class=\"projected\" stroke-width=\"{stroke:.2}\">\n",
        escape(label),
        base64::encode(&png)
    );
    for [p, q] in &o.projected_lines {
        if [p[0], p[1], q[0], q[1]].iter().all(|v| v.is_finite()) {
            svg.push_str(&format!(
                "<line x1=\"{:.2}\" y1=\"{:.2}\" x2=\"{:.2}\" y2=\"{:.2}\"/>\n",
                p[0], p[1], q[0], q[1]
            ));
        }
    }
    svg.push_str("</g>\n</svg>\n");
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn overlay() -> Overlay {
        let mut counts = vec![0u32; 40 * 30];
        counts[5 * 40 + 7] = 9;
        Overlay {
            event_counts: counts,
            width: 40,
            height: 30,
            projected_lines: vec![[[0.0, 0.0], [39.0, 29.0]], [[f64::NAN, 0.0], [1.0, 1.0]]],
            lidar_points_px: vec![[20.0, 10.0], [f64::NAN, 3.0], [-100.0, 5.0]],
        }
    }

    #[test]
    fn the_png_holds_events_and_lidar_points() {
        let png = overlay_png(&overlay()).unwrap();
        let mut dec = png::Decoder::new(std::io::Cursor::new(png))
            .read_info()
            .unwrap();
        let mut buf = vec![0; dec.output_buffer_size().unwrap()];
        let info = dec.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height), (40, 30));
        let px = |x: usize, y: usize| &buf[(y * 40 + x) * 3..(y * 40 + x) * 3 + 3];
        assert_eq!(px(7, 5), [255, 255, 255], "the busiest pixel is white");
        assert_eq!(px(0, 0), [0, 0, 0]);
        assert_eq!(px(20, 10), LIDAR_RGB);
        assert_eq!(px(21, 10), LIDAR_RGB);
        let svg = overlay_svg(&overlay(), "cam").unwrap();
        assert_eq!(svg.matches("<line ").count(), 1);
        assert!(svg.contains("href=\"data:image/png;base64,iVBORw0KGgo"));
    }

    #[test]
    fn bad_sizes_are_refused_before_allocating() {
        let mut o = overlay();
        o.width = 100_000;
        assert!(matches!(overlay_png(&o), Err(OverlayError::Size { .. })));
        let mut o = overlay();
        o.event_counts.pop();
        assert_eq!(
            overlay_png(&o),
            Err(OverlayError::Counts {
                got: 1199,
                expected: 1200
            })
        );
    }
}
