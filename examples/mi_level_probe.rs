//! Diagnostic for the coarse-to-fine refinement on L2E's protocol captures: from one start,
//! each level in turn (correlation levels, then MI), with the pose error after it and the
//! level's objective at its end against its value at the truth (a level whose end scores
//! above the truth has its maximum elsewhere).
//!
//! ```sh
//! cargo run --release --example mi_level_probe -- 10 0     # 10 scenes, protocol start 0
//! MI_NCC_BLUR=32,16,8,4 cargo run --release --example mi_level_probe
//! ```

use rigcal::geometry::SE3;
use rigcal::geometry::camera::CameraModel;
use rigcal::graph::factors::mutual_information::MutualInformation;
use rigcal::graph::factors::rendered_mi::RenderedMi;
use rigcal::graph::factors::rendered_ncc::RenderedNcc;
use rigcal::init::mi_refine::{MiRefineOptions, RenderedMeasure, RenderedWeights, refine_mi};
use rigcal::rng::SplitMix64;
use rigcal::testing::mi_static_scenes::{StaticCaptureOptions, static_captures};

fn main() {
    let args: Vec<usize> = std::env::args()
        .skip(1)
        .filter_map(|a| a.parse().ok())
        .collect();
    let n_scenes = args.first().copied().unwrap_or(10);
    let which = args.get(1).copied().unwrap_or(0);
    let env_list = |name: &str| -> Option<Vec<f64>> {
        std::env::var(name)
            .ok()
            .map(|v| v.split(',').filter_map(|x| x.trim().parse().ok()).collect())
    };
    let captures = static_captures(&StaticCaptureOptions {
        scenes: n_scenes,
        ..StaticCaptureOptions::default()
    })
    .expect("the demo room simulates");
    let truth = captures.t_cam_lidar;
    let objective = MutualInformation {
        outside_value: Some(0.0),
        ..MutualInformation::new(captures.camera, captures.scenes).expect("consistent")
    };
    // The protocol's start number `which` (same generator and seed as examples/mi_protocol).
    let range = env_list("MI_RANGE").unwrap_or_default();
    let (rot_deg, trans_m) = (
        range.first().copied().unwrap_or(5.0),
        range.get(1).copied().unwrap_or(0.2),
    );
    let mut rng = SplitMix64(7);
    let mut start = truth;
    for _ in 0..=which {
        let mut xi = nalgebra::Vector6::zeros();
        for i in 0..3 {
            xi[i] = rng.uniform(-trans_m, trans_m);
            xi[3 + i] = rng.uniform(-rot_deg, rot_deg).to_radians();
        }
        start = SE3::exp(&xi).compose(&truth);
    }
    let err = |t: &SE3| {
        let e = truth.inverse().compose(t);
        (
            e.rotation().angle().to_degrees(),
            (t.translation() - truth.translation()).norm() * 1e3,
        )
    };
    let mut view = objective.restricted_to_view(
        &start,
        std::env::var("MI_NCC_MARGIN")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(0.25),
    );
    // Experiments: MI_W transforms the lidar weights of the correlation levels (unit, sqrt,
    // sq), MI_MAPT the maps (bin, sqrt, synthetic: the points rendered at the truth, one
    // count per point proportional to its intensity, rounded to the pixel).
    let w_mode = std::env::var("MI_W").unwrap_or_default();
    let m_mode = std::env::var("MI_MAPT").unwrap_or_default();
    let camera = view.camera;
    let mut ncc_view = view.clone();
    for s in &mut ncc_view.scenes {
        if m_mode == "synthetic" {
            let (w, h) = (s.map.width, s.map.height);
            s.map.data.iter_mut().for_each(|v| *v = 0.0);
            for (p, &i) in s.points.iter().zip(&s.intensities) {
                if let Some(q) = camera.project(&truth.act(p)) {
                    let (u, v) = (q.x.round(), q.y.round());
                    if u >= 0.0 && v >= 0.0 && (u as usize) < w && (v as usize) < h {
                        s.map.data[v as usize * w + u as usize] += i as f32;
                    }
                }
            }
        }
        for v in &mut s.map.data {
            *v = match m_mode.as_str() {
                "bin" => f32::from(*v > 0.0),
                "sqrt" => v.sqrt(),
                _ => *v,
            };
        }
        let ranges: Vec<f64> = s.points.iter().map(|p| p.norm()).collect();
        if w_mode == "oracle" {
            // The best a lidar-side feature could do: each point weighted by the map blurred
            // by 3 px at its true pixel.
            let blurred = s.map.gaussian_blur(3.0);
            for (p, w) in s.points.iter().zip(s.intensities.iter_mut()) {
                *w = camera
                    .project(&truth.act(p))
                    .and_then(|q| blurred.bilinear(q.x, q.y))
                    .map_or(0.0, |b| b.0);
            }
            continue;
        }
        for (w, r) in s.intensities.iter_mut().zip(&ranges) {
            *w = match w_mode.as_str() {
                "invr2" => (1.0 / (r * r)).min(1.0),
                "invr2i" => (*w / (r * r)).min(1.0),
                "unit" => 1.0,
                "sqrt" => w.sqrt(),
                "sq" => *w * *w,
                "step" => f64::from(*w > 0.17),
                _ => *w,
            };
        }
    }
    std::mem::swap(&mut view, &mut ncc_view);
    if let Ok(dir) = std::env::var("MI_DUMP") {
        // Scene images as PGM: the map, and the points rendered at the truth with their
        // intensities, both blurred by MI_DUMP_BLUR px (default 4), side by side.
        let sigma: f64 = std::env::var("MI_DUMP_BLUR")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(4.0);
        for (k, s) in ncc_view.scenes.iter().enumerate().take(4) {
            let (w, h) = (s.map.width, s.map.height);
            let mut rendered = rigcal::sources::image_file::GrayImage::new(w, h);
            for (p, &i) in s.points.iter().zip(&s.intensities) {
                if let Some(q) = camera.project(&truth.act(p)) {
                    let (u, v) = (q.x.round(), q.y.round());
                    if u >= 0.0 && v >= 0.0 && (u as usize) < w && (v as usize) < h {
                        rendered.data[v as usize * w + u as usize] += i as f32;
                    }
                }
            }
            let a = s.map.gaussian_blur(sigma);
            let b = rendered.gaussian_blur(sigma);
            let top = |g: &rigcal::sources::image_file::GrayImage| {
                g.data.iter().copied().fold(1e-9f32, f32::max)
            };
            let (ta, tb) = (top(&a), top(&b));
            let mut bytes = format!("P5\n{} {}\n255\n", 2 * w + 4, h).into_bytes();
            for y in 0..h {
                for x in 0..w {
                    bytes.push((a.data[y * w + x] / ta * 255.0) as u8);
                }
                bytes.extend([128u8; 4]);
                for x in 0..w {
                    bytes.push((b.data[y * w + x] / tb * 255.0) as u8);
                }
            }
            std::fs::write(format!("{dir}/scene{k}.pgm"), bytes).expect("writable");
        }
    }
    if std::env::var("MI_STATS").is_ok() {
        // How much of each map is laser spots: the map's sum on pixels a point projects to at
        // the truth, against the rest; and the map's histogram.
        let (mut on, mut off, mut n_on, mut n_off) = (0.0f64, 0.0f64, 0usize, 0usize);
        let mut hist = [0usize; 11];
        let mut pairs = Vec::new();
        for s in &ncc_view.scenes {
            let (w, h) = (s.map.width, s.map.height);
            let mut spot = vec![0.0f64; w * h];
            for (p, &i) in s.points.iter().zip(&s.intensities) {
                if let Some(q) = camera.project(&truth.act(p)) {
                    let (u, v) = (q.x.round(), q.y.round());
                    if u >= 0.0 && v >= 0.0 && (u as usize) < w && (v as usize) < h {
                        spot[v as usize * w + u as usize] += i;
                    }
                }
            }
            for (m, sp) in s.map.data.iter().zip(&spot) {
                let m = *m as f64;
                hist[(m * 10.0).round().clamp(0.0, 10.0) as usize] += 1;
                if *sp > 0.0 {
                    on += m;
                    n_on += 1;
                    pairs.push((*sp, m));
                } else {
                    off += m;
                    n_off += 1;
                }
            }
        }
        println!(
            "map sum on spot pixels {on:.0} ({n_on} px), off {off:.0} ({n_off} px); histogram (0, 0.1, …, 1): {hist:?}"
        );
        // Mean map value per decile of the rendered intensity.
        pairs.sort_by(|a, b| a.0.total_cmp(&b.0));
        let k = pairs.len() / 10;
        let row: Vec<String> = (0..10)
            .map(|d| {
                let sl = &pairs[d * k..(d + 1) * k];
                let mi = sl.iter().map(|p| p.0).sum::<f64>() / k as f64;
                let mm = sl.iter().map(|p| p.1).sum::<f64>() / k as f64;
                format!("{mi:.2}->{mm:.2}")
            })
            .collect();
        println!(
            "rendered intensity decile -> mean map value: {}",
            row.join(" ")
        );
    }
    let defaults = MiRefineOptions::laser_spots();
    let blur = env_list("MI_NCC_BLUR").unwrap_or(defaults.rendered_blur_px.clone());
    let stride = env_list("MI_NCC_STRIDE")
        .and_then(|v| v.first().copied())
        .map_or(defaults.rendered_stride, |s| s as usize);
    println!("start error {:.3}° {:.1} mm", err(&start).0, err(&start).1);
    let mut pose = start;
    for &sigma in &blur {
        let options = MiRefineOptions {
            rendered_blur_px: vec![sigma],
            rendered_stride: stride,
            rendered_measure: if std::env::var("MI_MEASURE").as_deref() == Ok("ncc") {
                RenderedMeasure::Correlation
            } else {
                RenderedMeasure::MutualInformation
            },
            rendered_weights: if w_mode.is_empty() {
                defaults.rendered_weights
            } else {
                RenderedWeights::Intensity
            },
            blur_px: vec![],
            ..defaults.clone()
        };
        let start_of_level = pose;
        let t = std::time::Instant::now();
        let r = refine_mi(&view, &pose, &options).expect("in view");
        let secs = t.elapsed().as_secs_f64();
        pose = r.t_cam_lidar;
        let at_truth = if options.rendered_measure == RenderedMeasure::Correlation {
            let level = RenderedNcc::new(&view, sigma, stride).expect("maps");
            level.evaluate(&truth, false).map_or(f64::NAN, |e| e.ncc)
        } else {
            let level = RenderedMi::new(&view, sigma, stride, &start_of_level).expect("maps");
            level.evaluate(&truth, false).map_or(f64::NAN, |e| e.mi)
        };
        let lv = &r.levels[0];
        println!(
            "{:?} {sigma:>4} px: {:>3} it {:>3} ev {secs:.2} s, {:.5} -> {:.5} (truth {:.5}); error {:.3}° {:.1} mm",
            options.rendered_measure,
            lv.iterations,
            lv.evaluations,
            lv.mi_start,
            lv.mi_end,
            at_truth,
            err(&pose).0,
            err(&pose).1
        );
        let xi = pose.compose(&truth.inverse()).log();
        println!(
            "    left error (camera frame): t {:.1} {:.1} {:.1} mm, r {:.2} {:.2} {:.2}°",
            xi[0] * 1e3,
            xi[1] * 1e3,
            xi[2] * 1e3,
            xi[3].to_degrees(),
            xi[4].to_degrees(),
            xi[5].to_degrees()
        );
    }
    let view = ncc_view;
    if std::env::var("MI_YAW_SCAN").is_ok() {
        // Unblurred MI about the lidar's spin axis (lidar z, right perturbation).
        let fine = view.restricted_to_view(&pose, -0.15);
        let mut best = (f64::NEG_INFINITY, 0.0);
        let mut row = String::new();
        for k in -60..=60 {
            let th = (k as f64 * 0.05).to_radians();
            let p = pose.compose(&SE3::exp(&nalgebra::Vector6::new(
                0.0, 0.0, 0.0, 0.0, 0.0, th,
            )));
            let mi = fine.evaluate(&p, false).map_or(f64::NAN, |e| e.mi);
            if k % 5 == 0 {
                row += &format!(" {mi:.3}");
            }
            if mi > best.0 {
                best = (mi, th);
            }
        }
        println!(
            "yaw scan (every 0.25°):{row}\n  best {:.2}° MI {:.4}",
            best.1.to_degrees(),
            best.0
        );
        pose = pose.compose(&SE3::exp(&nalgebra::Vector6::new(
            0.0, 0.0, 0.0, 0.0, 0.0, best.1,
        )));
        println!(
            "  after scan: error {:.3}° {:.1} mm",
            err(&pose).0,
            err(&pose).1
        );
    }
    let options = MiRefineOptions {
        rendered_blur_px: vec![],
        mi_view_margin: Some(-0.15),
        ..defaults
    };
    let t = std::time::Instant::now();
    let r = refine_mi(&view, &pose, &options).expect("in view");
    let lv = &r.levels[0];
    let final_view = view.restricted_to_view(&pose, -0.15);
    println!(
        "MI: {} it {} ev {:.2} s, MI {:.5} -> {:.5} (truth {:.5}); error {:.4}° {:.2} mm",
        lv.iterations,
        lv.evaluations,
        t.elapsed().as_secs_f64(),
        lv.mi_start,
        lv.mi_end,
        final_view
            .evaluate(&truth, false)
            .map_or(f64::NAN, |e| e.mi),
        err(&r.t_cam_lidar).0,
        err(&r.t_cam_lidar).1
    );
}
