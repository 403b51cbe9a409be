//! Looks at the OpenCalib lidar2camera sample (shared/data/opencalib_lidar2cam) with one's own
//! eyes: draws the lidar points projected with the reference `T_cam_lidar` (optionally moved by
//! a roll/pitch/yaw offset in the lidar frame, as upstream's `initial_error.txt`) over the
//! distorted JPEG, coloured by depth or by lidar intensity, and writes a PNG.
//!
//! ```sh
//! RIGCAL_DATA=../shared/data cargo run --release --example mi_opencalib_overlay -- \
//!     /tmp/overlay.png [depth|intensity] [roll pitch yaw (degrees)]
//! ```
//!
//! With `RIGCAL_CROP=x,y,w,h` only that window is written, enlarged 3×, one pixel per point
//! (to judge alignment to a pixel).

use rigcal::events::overlay::RgbImage;
use rigcal::geometry::SE3;
use rigcal::geometry::camera::CameraModel;

/// Blue (near, 0) → red (far, 1).
fn colour(f: f64) -> [u8; 3] {
    let f = f.clamp(0.0, 1.0);
    let r = (255.0 * (1.5 - (4.0 * f - 3.0).abs()).clamp(0.0, 1.0)) as u8;
    let g = (255.0 * (1.5 - (4.0 * f - 2.0).abs()).clamp(0.0, 1.0)) as u8;
    let b = (255.0 * (1.5 - (4.0 * f - 1.0).abs()).clamp(0.0, 1.0)) as u8;
    [r, g, b]
}

/// The window `(x0, y0, w, h)` of `img`, each pixel repeated `k`×`k` times.
fn enlarged_crop(img: &RgbImage, x0: usize, y0: usize, w: usize, h: usize, k: usize) -> RgbImage {
    let (w, h) = (
        w.min(img.width.saturating_sub(x0)),
        h.min(img.height.saturating_sub(y0)),
    );
    let mut out = RgbImage {
        width: w * k,
        height: h * k,
        data: vec![0; w * h * k * k * 3],
    };
    for y in 0..h * k {
        for x in 0..w * k {
            let i = ((y0 + y / k) * img.width + x0 + x / k) * 3;
            let c = [img.data[i], img.data[i + 1], img.data[i + 2]];
            out.put(x as i64, y as i64, c);
        }
    }
    out
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let out = args
        .first()
        .map_or("/tmp/opencalib_overlay.png", |s| s.as_str());
    let by_intensity = args.get(1).is_some_and(|s| s == "intensity");
    let rpy: Vec<f64> = args.iter().skip(2).filter_map(|s| s.parse().ok()).collect();
    let offset = if rpy.len() == 3 {
        [rpy[0], rpy[1], rpy[2]]
    } else {
        [0.0; 3]
    };
    let Some(dir) = rigcal::testing::data_file("opencalib_lidar2cam") else {
        eprintln!("RIGCAL_DATA is not set");
        return;
    };
    let (t_ref, camera, scene) = match rigcal::testing::opencalib::lidar2cam_scene(&dir) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("cannot load the OpenCalib sample: {e}");
            std::process::exit(1);
        }
    };
    let pose = t_ref.compose(&SE3::from_xyz_rpy_deg([0.0; 3], offset));
    let (w, h) = (scene.map.width, scene.map.height);
    let mut img = RgbImage {
        width: w,
        height: h,
        data: scene
            .map
            .data
            .iter()
            .flat_map(|&v| {
                let g = (v.clamp(0.0, 1.0) * 200.0) as u8;
                [g, g, g]
            })
            .collect(),
    };
    let mut drawn = 0;
    for (p, &r) in scene.points.iter().zip(&scene.intensities) {
        let pc = pose.act(p);
        let Some(q) = camera.project(&pc) else {
            continue;
        };
        let f = if by_intensity {
            r
        } else {
            // log depth, 2 m … 60 m
            ((pc.z.max(2.0) / 2.0).ln() / 30f64.ln()).min(1.0)
        };
        let (x, y) = (q.x.round() as i64, q.y.round() as i64);
        if x < 0 || y < 0 || x >= w as i64 || y >= h as i64 {
            continue;
        }
        drawn += 1;
        img.put(x, y, colour(f));
        if std::env::var_os("RIGCAL_CROP").is_none() {
            for (dx, dy) in [(1, 0), (0, 1), (1, 1)] {
                img.put(x + dx, y + dy, colour(f));
            }
        }
    }
    let crop: Vec<usize> = std::env::var("RIGCAL_CROP")
        .ok()
        .map(|c| c.split(',').filter_map(|v| v.parse().ok()).collect())
        .unwrap_or_default();
    if let [x0, y0, cw, ch] = crop[..] {
        img = enlarged_crop(&img, x0, y0, cw, ch, 3);
    }
    match img.write_png(std::path::Path::new(out)) {
        Ok(()) => println!("{drawn} points drawn into {out} ({w}x{h}), offset rpy {offset:?}°"),
        Err(e) => eprintln!("cannot write {out}: {e}"),
    }
}
