//! A frame camera's `images` source: a folder (every `.png`/`.jpg`/`.jpeg` in it) or a glob
//! such as `"rgb/*.png"`, in file-name order, each image stamped from its file name.
//!
//! Stamps: a file stem of digits is nanoseconds (`0000000000100000000.png`, the simulator's
//! and EuRoC's naming; rosbag exporters commonly write the same); a stem `SECONDS.FRACTION`
//! is seconds (`1305031102.175304.png`, TUM RGB-D), converted exactly to nanoseconds (digits
//! past the ninth are truncated). Anything else has no stamp (`None`). Names sort by time when
//! the stamps are zero-padded to equal width, as the simulator writes them; [`ImageSequence`]
//! sorts by name and checks stamps rise.

use std::path::{Path, PathBuf};

use super::error::SourceError;
use super::image_file::{GrayImage, read_gray_image};

/// One image of a sequence.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ImageFrame {
    /// The file.
    pub path: PathBuf,
    /// The stamp from the file name, ns; `None` when the name is not a timestamp.
    pub t_ns: Option<i64>,
}

/// The images of a folder or glob, in name order.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct ImageSequence {
    /// The folder or glob as given.
    pub source: PathBuf,
    /// The images.
    pub frames: Vec<ImageFrame>,
}

fn is_image(p: &Path) -> bool {
    p.extension()
        .and_then(|e| e.to_str())
        .is_some_and(|e| ["png", "jpg", "jpeg"].contains(&e.to_ascii_lowercase().as_str()))
}

/// The stamp a file stem encodes (see the module doc), ns.
pub fn stamp_from_stem(stem: &str) -> Option<i64> {
    let digits = |s: &str| !s.is_empty() && s.bytes().all(|b| b.is_ascii_digit());
    match stem.split_once('.') {
        None if digits(stem) => stem.parse::<i64>().ok(),
        Some((sec, frac)) if digits(sec) && digits(frac) => {
            let sec: i64 = sec.parse().ok()?;
            let mut nanos = frac.as_bytes()[..frac.len().min(9)].to_vec();
            nanos.resize(9, b'0');
            let nanos: i64 = std::str::from_utf8(&nanos).ok()?.parse().ok()?;
            sec.checked_mul(1_000_000_000)?.checked_add(nanos)
        }
        _ => None,
    }
}

impl ImageSequence {
    /// Lists the images of `source`: a folder, or (when it contains `*`, `?` or `[`) a glob.
    pub fn open(source: impl AsRef<Path>) -> Result<Self, SourceError> {
        let source = source.as_ref();
        let text = source.to_string_lossy();
        let mut paths: Vec<PathBuf> = if text.contains(['*', '?', '[']) {
            let entries = glob::glob(&text).map_err(|e| SourceError::Corrupt {
                path: source.to_path_buf(),
                offset: e.pos as u64,
                what: format!("invalid glob: {}", e.msg),
            })?;
            entries
                .filter_map(Result::ok)
                .filter(|p| p.is_file() && is_image(p))
                .collect()
        } else {
            std::fs::read_dir(source)
                .map_err(|e| SourceError::io(source, e))?
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.is_file() && is_image(p))
                .collect()
        };
        paths.sort();
        let frames = paths
            .into_iter()
            .map(|path| {
                let t_ns = path
                    .file_stem()
                    .and_then(|s| s.to_str())
                    .and_then(stamp_from_stem);
                ImageFrame { path, t_ns }
            })
            .collect();
        Ok(ImageSequence {
            source: source.to_path_buf(),
            frames,
        })
    }

    /// Every frame's stamp, ns. Fails on the first image whose name is not a timestamp or
    /// whose stamp does not rise above the previous one.
    pub fn stamps_ns(&self) -> Result<Vec<i64>, SourceError> {
        let mut out: Vec<i64> = Vec::with_capacity(self.frames.len());
        for f in &self.frames {
            let t = f.t_ns.ok_or_else(|| SourceError::Corrupt {
                path: f.path.clone(),
                offset: 0,
                what: "the file name is not a timestamp (expected integer nanoseconds such as \
                       `0000000000100000000.png` or seconds such as `1305031102.175304.png`)"
                    .into(),
            })?;
            if let Some(&prev) = out.last()
                && t <= prev
            {
                return Err(SourceError::Corrupt {
                    path: f.path.clone(),
                    offset: 0,
                    what: format!(
                        "stamp {t} ns does not rise above the previous image's {prev} ns; \
                         zero-pad the names so they sort by time"
                    ),
                });
            }
            out.push(t);
        }
        Ok(out)
    }

    /// Reads frame `i` as grey levels.
    pub fn read(&self, i: usize) -> Result<GrayImage, SourceError> {
        let f = self.frames.get(i).ok_or_else(|| SourceError::Corrupt {
            path: self.source.clone(),
            offset: 0,
            what: format!(
                "image {i} asked for, the sequence has {}",
                self.frames.len()
            ),
        })?;
        read_gray_image(&f.path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stems_give_nanoseconds() {
        assert_eq!(stamp_from_stem("0000000000100000000"), Some(100_000_000));
        assert_eq!(
            stamp_from_stem("1403636579763555584"),
            Some(1_403_636_579_763_555_584)
        );
        assert_eq!(
            stamp_from_stem("1305031102.175304"),
            Some(1_305_031_102_175_304_000)
        );
        assert_eq!(stamp_from_stem("1.1234567891"), Some(1_123_456_789));
        for bad in [
            "",
            "frame_001",
            "1.2.3",
            "-5",
            "1.",
            ".5",
            "99999999999999999999",
        ] {
            assert_eq!(stamp_from_stem(bad), None, "{bad}");
        }
    }

    #[test]
    fn folders_and_globs_list_images_in_name_order() {
        let dir = tempfile::tempdir().expect("temp dir");
        let png = |name: &str, v: u8| {
            let f = std::fs::File::create(dir.path().join(name)).expect("create");
            let mut enc = png::Encoder::new(f, 2, 1);
            enc.set_color(png::ColorType::Grayscale);
            let mut w = enc.write_header().expect("header");
            w.write_image_data(&[v, 255 - v]).expect("pixels");
        };
        png("0000000000200000000.png", 20);
        png("0000000000100000000.png", 10);
        std::fs::write(dir.path().join("notes.txt"), "not an image").expect("write");
        let seq = ImageSequence::open(dir.path()).expect("folder");
        assert_eq!(
            seq.stamps_ns().expect("stamped"),
            [100_000_000, 200_000_000]
        );
        assert_eq!(
            seq.read(0).expect("png").data,
            [10.0 / 255.0, 245.0 / 255.0]
        );
        let glob = dir.path().join("*00000.png");
        assert_eq!(ImageSequence::open(glob).expect("glob").frames.len(), 2);
        // Unpadded names sort out of time order: reported, not silently misordered.
        png("50000000.png", 90);
        let e = ImageSequence::open(dir.path())
            .expect("folder")
            .stamps_ns()
            .expect_err("50000000 sorts last but is not the latest");
        assert!(e.to_string().contains("does not rise"), "{e}");
        std::fs::remove_file(dir.path().join("50000000.png")).expect("remove");
        png("frame.png", 1);
        let e = ImageSequence::open(dir.path())
            .expect("folder")
            .stamps_ns()
            .expect_err("frame.png has no stamp");
        assert!(e.to_string().contains("frame.png"), "{e}");
        assert!(ImageSequence::open(dir.path().join("missing")).is_err());
    }
}
