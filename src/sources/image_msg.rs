//! `sensor_msgs/msg/Image` (ROS 2, CDR): encode and decode, and conversion of the common
//! pixel encodings to grey levels.
//!
//! Layout: `std_msgs/Header header`, `uint32 height`, `uint32 width`, `string encoding`,
//! `uint8 is_bigendian`, `uint32 step` (bytes per row), `uint8[] data` (`step · height` bytes).
//! The decoder never trusts the fields: the data length must equal `step · height`, `step`
//! must hold `width` pixels of the encoding, and the size is bounded by
//! [`image_file::MAX_PIXELS`](super::image_file::MAX_PIXELS) before anything is allocated.
//! Grey conversion knows `mono8`, `mono16`, `8UC1`, `16UC1`, `rgb8`, `bgr8`, `rgba8`, `bgra8`
//! (ITU-R BT.601 luma for colour, as [`read_gray_image`](super::image_file::read_gray_image)).

use super::cdr::{CdrReader, CdrWriter, RosHeader};
use super::error::DecodeError;
use super::image_file::{GrayImage, MAX_PIXELS};

/// ROS 2 type name.
pub const IMAGE_TYPE: &str = "sensor_msgs/msg/Image";

/// The `ros2msg` definition written into MCAP schemas.
pub const IMAGE_MSG_DEFINITION: &str = "\
std_msgs/Header header
uint32 height
uint32 width
string encoding
uint8 is_bigendian
uint32 step
uint8[] data
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
";

/// One `sensor_msgs/msg/Image`, borrowing its pixel bytes.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ImageMessage<'a> {
    /// Stamp (exposure time) and camera frame.
    pub header: RosHeader,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// Pixel encoding (`mono8`, `rgb8`, …).
    pub encoding: &'a str,
    /// Whether multi-byte pixels are big-endian.
    pub is_bigendian: bool,
    /// Bytes per row.
    pub step: u32,
    /// `step · height` bytes, row 0 first.
    pub data: &'a [u8],
}

/// Serialises an image message (little-endian CDR).
pub fn encode_image(m: &ImageMessage<'_>) -> Vec<u8> {
    let mut w = CdrWriter::new(false);
    m.header.write(&mut w);
    w.write_u32(m.height);
    w.write_u32(m.width);
    w.write_string(m.encoding);
    w.write_u8(u8::from(m.is_bigendian));
    w.write_u32(m.step);
    w.write_bytes(m.data);
    w.into_bytes()
}

/// Bytes per pixel of the encodings [`ImageMessage::to_gray`] converts; `None` otherwise.
pub fn bytes_per_pixel(encoding: &str) -> Option<usize> {
    match encoding {
        "mono8" | "8UC1" => Some(1),
        "mono16" | "16UC1" => Some(2),
        "rgb8" | "bgr8" => Some(3),
        "rgba8" | "bgra8" => Some(4),
        _ => None,
    }
}

/// Decodes an image message and checks that its fields agree with each other.
pub fn decode_image(msg: &[u8]) -> Result<ImageMessage<'_>, DecodeError> {
    let mut r = CdrReader::new(msg)?;
    let header = RosHeader::read(&mut r)?;
    let height = r.read_u32()?;
    let width = r.read_u32()?;
    let encoding = r.read_string()?;
    let is_bigendian = r.read_u8()? != 0;
    let step = r.read_u32()?;
    let at = r.position() as u64;
    let data = r.read_bytes()?;
    if u64::from(width) * u64::from(height) > MAX_PIXELS {
        return Err(DecodeError::new(
            at,
            format!("image size {width}x{height} is above the {MAX_PIXELS}-pixel limit"),
        ));
    }
    if data.len() as u64 != u64::from(step) * u64::from(height) {
        return Err(DecodeError::new(
            at,
            format!(
                "image data has {} bytes, expected step {step} × height {height} = {}",
                data.len(),
                u64::from(step) * u64::from(height)
            ),
        ));
    }
    if let Some(bpp) = bytes_per_pixel(encoding)
        && (u64::from(step)) < u64::from(width) * bpp as u64
    {
        return Err(DecodeError::new(
            at,
            format!("image step {step} is less than width {width} × {bpp} bytes of `{encoding}`"),
        ));
    }
    Ok(ImageMessage {
        header,
        height,
        width,
        encoding,
        is_bigendian,
        step,
        data,
    })
}

impl ImageMessage<'_> {
    /// The image as grey levels in `[0, 1]` (8-bit values / 255, 16-bit values / 65535,
    /// BT.601 luma for colour). An unknown encoding gives an error naming it.
    pub fn to_gray(&self) -> Result<GrayImage, String> {
        let bpp = bytes_per_pixel(self.encoding).ok_or_else(|| {
            format!(
                "image encoding `{}` is not one of mono8, mono16, 8UC1, 16UC1, rgb8, bgr8, rgba8, bgra8",
                self.encoding
            )
        })?;
        let (w, h) = (self.width as usize, self.height as usize);
        let step = self.step as usize;
        // decode_image checked data.len() = step · h, step ≥ w · bpp and w · h ≤ MAX_PIXELS.
        if self.data.len() != step * h || step < w * bpp {
            return Err("image fields are inconsistent (not from decode_image)".into());
        }
        let mut out = GrayImage::new(w, h);
        for y in 0..h {
            let row = &self.data[y * step..y * step + w * bpp];
            let dst = &mut out.data[y * w..(y + 1) * w];
            for (x, v) in dst.iter_mut().enumerate() {
                let p = &row[x * bpp..(x + 1) * bpp];
                *v = match self.encoding {
                    "mono8" | "8UC1" => p[0] as f32 / 255.0,
                    "mono16" | "16UC1" => {
                        let b = [p[0], p[1]];
                        let raw = if self.is_bigendian {
                            u16::from_be_bytes(b)
                        } else {
                            u16::from_le_bytes(b)
                        };
                        raw as f32 / 65535.0
                    }
                    "rgb8" | "rgba8" => luma(p[0], p[1], p[2]),
                    _ => luma(p[2], p[1], p[0]),
                };
            }
        }
        Ok(out)
    }
}

fn luma(r: u8, g: u8, b: u8) -> f32 {
    (0.299 * r as f32 + 0.587 * g as f32 + 0.114 * b as f32) / 255.0
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mono(data: &[u8], w: u32, h: u32) -> Vec<u8> {
        encode_image(&ImageMessage {
            header: RosHeader {
                stamp_ns: -1_500_000_001,
                frame_id: "cam".into(),
            },
            height: h,
            width: w,
            encoding: "mono8",
            is_bigendian: false,
            step: w,
            data,
        })
    }

    #[test]
    fn mono8_round_trips_with_stamp_and_pixels() {
        let px: Vec<u8> = (0..12u8).map(|v| v * 20).collect();
        let bytes = mono(&px, 4, 3);
        let m = decode_image(&bytes).expect("own message");
        assert_eq!(m.header.stamp_ns, -1_500_000_001);
        assert_eq!(m.header.frame_id, "cam");
        assert_eq!((m.width, m.height, m.step, m.encoding), (4, 3, 4, "mono8"));
        assert_eq!(m.data, &px[..]);
        let g = m.to_gray().expect("mono8");
        assert_eq!(g.at(3, 2), 220.0 / 255.0);
    }

    #[test]
    fn colour_and_16_bit_encodings_convert_to_luma() {
        let data = [10u8, 200, 30, 0, 0, 255];
        let m = ImageMessage {
            header: RosHeader::default(),
            height: 1,
            width: 2,
            encoding: "bgr8",
            is_bigendian: false,
            step: 6,
            data: &data,
        };
        let bytes = encode_image(&m);
        let g = decode_image(&bytes)
            .expect("valid")
            .to_gray()
            .expect("bgr8");
        assert!((g.at(0, 0) - luma(30, 200, 10)).abs() < 1e-7);
        assert!((g.at(1, 0) - luma(255, 0, 0)).abs() < 1e-7);
        let data = [0x12u8, 0x34];
        let m = ImageMessage {
            encoding: "mono16",
            is_bigendian: true,
            width: 1,
            step: 2,
            data: &data,
            ..m
        };
        let g = decode_image(&encode_image(&m)).expect("valid").to_gray();
        assert_eq!(g.expect("mono16").at(0, 0), 0x1234 as f32 / 65535.0);
    }

    #[test]
    fn inconsistent_or_hostile_fields_are_rejected_with_their_offset() {
        let px = [0u8; 12];
        // step · height ≠ data length.
        let short = encode_image(&ImageMessage {
            header: RosHeader::default(),
            height: 4,
            width: 4,
            encoding: "mono8",
            is_bigendian: false,
            step: 4,
            data: &px,
        });
        let e = decode_image(&short).expect_err("12 bytes for 16 pixels");
        assert!(
            e.to_string().contains("expected step 4 × height 4 = 16"),
            "{e}"
        );
        // step too small for the width.
        let narrow = encode_image(&ImageMessage {
            header: RosHeader::default(),
            height: 2,
            width: 4,
            encoding: "rgb8",
            is_bigendian: false,
            step: 6,
            data: &px,
        });
        let e = decode_image(&narrow).expect_err("6-byte rows for 4 rgb pixels");
        assert!(e.to_string().contains("less than width 4 × 3"), "{e}");
        // A huge size claim with no data behind it.
        let huge = encode_image(&ImageMessage {
            header: RosHeader::default(),
            height: 1 << 20,
            width: 1 << 20,
            encoding: "mono8",
            is_bigendian: false,
            step: 1 << 20,
            data: &[],
        });
        let e = decode_image(&huge).expect_err("2^40 pixels");
        assert!(e.to_string().contains("pixel limit"), "{e}");
        // Truncated messages fail, never panic.
        let ok = mono(&px, 4, 3);
        for n in 0..ok.len() {
            assert!(decode_image(&ok[..n]).is_err(), "prefix of {n} bytes");
        }
        // Unknown encodings decode but do not convert.
        let odd = encode_image(&ImageMessage {
            header: RosHeader::default(),
            height: 3,
            width: 4,
            encoding: "bayer_rggb8",
            is_bigendian: false,
            step: 4,
            data: &px,
        });
        let e = decode_image(&odd).expect("consistent").to_gray();
        assert!(e.expect_err("bayer").contains("bayer_rggb8"));
    }
}
