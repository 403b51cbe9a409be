//! Diagnostic: mutual information on OpenCalib's real sample along each rotation axis around
//! the reference, and along the line from the reference to the 3°/3°/3° start, for several
//! blur levels, bin counts and intensity normalisations.
//!
//! ```sh
//! RIGCAL_DATA=../shared/data cargo run --release --example mi_landscape
//! ```

use rigcal::geometry::SE3;
use rigcal::geometry::camera::CameraModel;
use rigcal::graph::factors::mutual_information::MutualInformation;

fn rank_normalise(v: &[f64]) -> Vec<f64> {
    let mut idx: Vec<usize> = (0..v.len()).collect();
    idx.sort_by(|&a, &b| v[a].total_cmp(&v[b]));
    let mut out = vec![0.0; v.len()];
    let n = v.len().max(2) as f64 - 1.0;
    let mut i = 0;
    while i < idx.len() {
        let mut j = i;
        while j + 1 < idx.len() && v[idx[j + 1]] == v[idx[i]] {
            j += 1;
        }
        let r = 0.5 * (i + j) as f64 / n;
        for k in i..=j {
            out[idx[k]] = r;
        }
        i = j + 1;
    }
    out
}

fn equalise(img: &mut rigcal::sources::image_file::GrayImage) {
    let vals: Vec<f64> = img.data.iter().map(|&v| v as f64).collect();
    let r = rank_normalise(&vals);
    for (d, r) in img.data.iter_mut().zip(r) {
        *d = r as f32;
    }
}

fn main() {
    let Some(dir) = rigcal::testing::data_file("opencalib_lidar2cam") else {
        return;
    };
    let (t_ref, camera, scene) = rigcal::testing::opencalib::lidar2cam_scene(&dir).unwrap();
    let args: Vec<String> = std::env::args().collect();
    let rank = args.iter().any(|a| a == "--rank");
    let eq = args.iter().any(|a| a == "--eq");
    let mut scene = scene;
    if args.iter().any(|a| a == "--ring") {
        let cloud = rigcal::sources::pcd::read_pcd(dir.join("calib.pcd")).unwrap();
        let ring = cloud.ring.clone().unwrap();
        let raw: Vec<f64> = cloud
            .intensity
            .as_ref()
            .unwrap()
            .iter()
            .map(|&v| v as f64)
            .collect();
        let mut norm = vec![0.0; raw.len()];
        let nr = *ring.iter().max().unwrap() as usize + 1;
        for r in 0..nr {
            let idx: Vec<usize> = (0..raw.len()).filter(|&i| ring[i] as usize == r).collect();
            let vals: Vec<f64> = idx.iter().map(|&i| raw[i]).collect();
            let rn = rank_normalise(&vals);
            for (k, &i) in idx.iter().enumerate() {
                norm[i] = rn[k];
            }
        }
        let keep: Vec<usize> = (0..cloud.len())
            .filter(|&i| {
                t_ref
                    .act(&nalgebra::Vector3::new(cloud.x[i], cloud.y[i], cloud.z[i]))
                    .z
                    > 1.0
            })
            .collect();
        assert_eq!(keep.len(), scene.points.len());
        scene.intensities = keep.iter().map(|&i| norm[i]).collect();
        println!("per-ring rank intensities over {nr} rings");
    }
    if let Some(i) = args.iter().position(|a| a == "--hp") {
        let sig: f64 = args[i + 1].parse().unwrap();
        let low = scene.map.gaussian_blur(sig);
        for (d, l) in scene.map.data.iter_mut().zip(&low.data) {
            *d -= l;
        }
        equalise(&mut scene.map);
    }
    if let Some(i) = args.iter().position(|a| a == "--edges") {
        let sig: f64 = args[i + 1].parse().unwrap();
        let cloud = rigcal::sources::pcd::read_pcd(dir.join("calib.pcd")).unwrap();
        let pts: Vec<nalgebra::Vector3<f64>> = (0..cloud.len())
            .map(|i| nalgebra::Vector3::new(cloud.x[i], cloud.y[i], cloud.z[i]))
            .collect();
        let opts = rigcal::lidar::ring_edges::RingEdgeOptions::default();
        let rings =
            rigcal::lidar::ring_edges::ring_indices(&pts, cloud.ring.as_deref(), &opts).unwrap();
        let edges = rigcal::lidar::ring_edges::jump_edges(&pts, &rings, &opts);
        let mut feat = vec![0.0; pts.len()];
        for e in &edges {
            feat[e.foreground as usize] = 1.0;
        }
        let keep: Vec<usize> = (0..cloud.len())
            .filter(|&i| t_ref.act(&pts[i]).z > 1.0)
            .collect();
        scene.intensities = keep.iter().map(|&i| feat[i]).collect();
        println!(
            "{} edge points, {} kept",
            edges.len(),
            keep.iter().filter(|&&i| feat[i] > 0.5).count()
        );
        let b = scene.map.gaussian_blur(sig);
        let (w, h) = (b.width, b.height);
        let mut g = b.clone();
        for y in 0..h {
            for x in 0..w {
                let gx = b.at((x + 1).min(w - 1), y) - b.at(x.saturating_sub(1), y);
                let gy = b.at(x, (y + 1).min(h - 1)) - b.at(x, y.saturating_sub(1));
                g.data[y * w + x] = (gx * gx + gy * gy).sqrt();
            }
        }
        scene.map = g;
        equalise(&mut scene.map);
    }
    if rank {
        scene.intensities = rank_normalise(&scene.intensities);
    }
    if eq {
        equalise(&mut scene.map);
    }
    if let Some(i) = args.iter().position(|a| a == "--zmin") {
        let z: f64 = args[i + 1].parse().unwrap();
        let rmax: f64 = args[i + 2].parse().unwrap();
        let keep: Vec<usize> = (0..scene.points.len())
            .filter(|&k| scene.points[k].z > z && scene.points[k].norm() < rmax)
            .collect();
        scene.points = keep.iter().map(|&k| scene.points[k]).collect();
        scene.intensities = keep.iter().map(|&k| scene.intensities[k]).collect();
        println!("{} points kept with z > {z}, range < {rmax}", keep.len());
    }
    if let Some(i) = args.iter().position(|a| a == "--margin") {
        let m: f64 = args[i + 1].parse().unwrap();
        let (w, h) = (scene.map.width as f64, scene.map.height as f64);
        let keep: Vec<usize> = (0..scene.points.len())
            .filter(|&k| {
                camera
                    .project(&t_ref.act(&scene.points[k]))
                    .is_some_and(|p| {
                        p.x >= m && p.y >= m && p.x <= w - 1.0 - m && p.y <= h - 1.0 - m
                    })
            })
            .collect();
        scene.points = keep.iter().map(|&k| scene.points[k]).collect();
        scene.intensities = keep.iter().map(|&k| scene.intensities[k]).collect();
        println!("{} points kept with margin {m}", keep.len());
    }
    let hist: Vec<usize> = {
        let mut h = vec![0; 10];
        for &r in &scene.intensities {
            h[((r * 10.0) as usize).min(9)] += 1;
        }
        h
    };
    println!("lidar intensity deciles: {hist:?}");
    let base = MutualInformation::new(camera, vec![scene]).unwrap();
    if let Some(i) = args.iter().position(|a| a == "--overlay") {
        overlay(&base, &t_ref, &args[i + 1]);
        let t5 = t_ref.compose(&SE3::from_xyz_rpy_deg([0.0; 3], [3.0, 0.0, 5.0]));
        overlay(&base, &t5, &format!("{}.peak.png", args[i + 1]));
        return;
    }
    let start = t_ref.compose(&SE3::from_xyz_rpy_deg([0.0; 3], [3.0, 3.0, 3.0]));
    for bins in [8usize, 16, 32] {
        for blur in [0.0, 2.0, 8.0, 24.0] {
            let mut o = base.clone();
            o.bins = bins;
            for s in &mut o.scenes {
                s.map = s.map.gaussian_blur(blur);
            }
            println!("bins {bins} blur {blur}");
            for axis in 0..3 {
                let mut line = format!("  axis {axis}:");
                for k in -8..=8 {
                    let mut rpy = [0.0; 3];
                    rpy[axis] = k as f64;
                    let t = t_ref.compose(&SE3::from_xyz_rpy_deg([0.0; 3], rpy));
                    let mi = o.evaluate(&t, false).map(|e| e.mi).unwrap_or(f64::NAN);
                    line += &format!(" {:.4}", mi);
                }
                println!("{line}");
            }
            let mut line = "  ref→start:".to_string();
            for k in 0..=8 {
                let f = k as f64 * 0.25;
                let t = t_ref.compose(&SE3::from_xyz_rpy_deg(
                    [0.0; 3],
                    [3.0 * f, 3.0 * f, 3.0 * f],
                ));
                let mi = o.evaluate(&t, false).map(|e| e.mi).unwrap_or(f64::NAN);
                line += &format!(" {:.4}", mi);
            }
            println!("{line}");
            let _ = start;
        }
    }
}

/// Writes a half-size RGB overlay of the projected points (red = lidar intensity) on the image.
#[allow(dead_code)]
pub fn overlay(o: &MutualInformation, t: &SE3, path: &str) {
    let s = &o.scenes[0];
    let (w, h) = (s.map.width / 2, s.map.height / 2);
    let mut rgb = vec![0u8; w * h * 3];
    for y in 0..h {
        for x in 0..w {
            let g = (s.map.at(2 * x, 2 * y) * 255.0) as u8;
            rgb[(y * w + x) * 3..(y * w + x) * 3 + 3].copy_from_slice(&[g, g, g]);
        }
    }
    for (p, &r) in s.points.iter().zip(&s.intensities) {
        let pc = t.act(p);
        if let Some(px) = o.camera.project(&pc) {
            let (x, y) = ((px.x / 2.0) as isize, (px.y / 2.0) as isize);
            if x >= 0 && y >= 0 && (x as usize) < w && (y as usize) < h {
                let i = (y as usize * w + x as usize) * 3;
                rgb[i] = (r * 255.0) as u8;
                rgb[i + 1] = 0;
                rgb[i + 2] = 255 - (r * 255.0) as u8;
            }
        }
    }
    let f = std::fs::File::create(path).unwrap();
    let mut enc = png::Encoder::new(std::io::BufWriter::new(f), w as u32, h as u32);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    enc.write_header().unwrap().write_image_data(&rgb).unwrap();
}
