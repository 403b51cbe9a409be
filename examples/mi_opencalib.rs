//! Mutual-information refinement of `T_cam_lidar` on real data: OpenCalib's lidar scan and
//! camera image (shared/data/opencalib_lidar2cam), started 3° off in roll, pitch and yaw of
//! the reference extrinsic (upstream's own test perturbation).
//!
//! ```sh
//! RIGCAL_DATA=../shared/data cargo run --release --example mi_opencalib
//! ```

use rigcal::geometry::SE3;
use rigcal::graph::factors::mutual_information::MutualInformation;
use rigcal::init::mi_refine::{MiRefineOptions, multi_start_mi, refine_mi};

fn main() {
    let Some(dir) = rigcal::testing::data_file("opencalib_lidar2cam") else {
        return;
    };
    let (t_ref, camera, scene) = match rigcal::testing::opencalib::lidar2cam_scene(&dir) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("cannot load the OpenCalib sample: {e}");
            std::process::exit(1);
        }
    };
    println!("points in front of the camera: {}", scene.points.len());
    let objective = MutualInformation::new(camera, vec![scene]).expect("consistent scene");
    let err = |t: &SE3| {
        (
            t_ref
                .rotation()
                .inverse()
                .compose(t.rotation())
                .angle()
                .to_degrees(),
            (t.translation() - t_ref.translation()).norm() * 1e3,
        )
    };
    let options = MiRefineOptions {
        rotation_only: std::env::args().any(|a| a == "--rotation-only"),
        ..MiRefineOptions::default()
    };
    let start = t_ref.compose(&SE3::from_xyz_rpy_deg([0.0; 3], [3.0, 3.0, 3.0]));
    let mi_ref = objective
        .evaluate(&t_ref, false)
        .map(|e| e.mi)
        .unwrap_or(f64::NAN);
    println!("MI at the reference: {mi_ref:.5} nats");
    let t0 = std::time::Instant::now();
    match refine_mi(&objective, &start, &options) {
        Ok(r) => {
            let (e0, e1) = (err(&start), err(&r.t_cam_lidar));
            println!(
                "single start: rotation {:.3}° → {:.3}°, translation {:.1} → {:.1} mm, MI {:.5}, {:.2} s",
                e0.0,
                e1.0,
                e0.1,
                e1.1,
                r.mi,
                t0.elapsed().as_secs_f64()
            );
            for l in &r.levels {
                println!(
                    "  blur {:>4.1} px: MI {:.5} → {:.5} in {} steps",
                    l.blur_px, l.mi_start, l.mi_end, l.iterations
                );
            }
        }
        Err(e) => println!("single start failed: {e}"),
    }
    let t0 = std::time::Instant::now();
    match multi_start_mi(&objective, &start, 24, 4.0, 0.05, &options) {
        Ok((best, all)) => {
            let e1 = err(&best.t_cam_lidar);
            println!(
                "multi-start (24 + 1 starts within ±4°, ±5 cm): best MI {:.5}: rotation {:.3}°, translation {:.1} mm, {:.2} s",
                best.mi,
                e1.0,
                e1.1,
                t0.elapsed().as_secs_f64()
            );
            let mut errs: Vec<f64> = all.iter().map(|r| err(&r.t_cam_lidar).0).collect();
            errs.sort_by(f64::total_cmp);
            println!(
                "  rotation errors of all {} ends: {:?}",
                errs.len(),
                errs.iter()
                    .map(|e| (e * 100.0).round() / 100.0)
                    .collect::<Vec<_>>()
            );
        }
        Err(e) => println!("multi-start failed: {e}"),
    }
}
