//! LCE-Calib's noise protocol for the certified lidar–camera initialiser, on synthetic box
//! scenes, plus the certificate's tightness over random configurations.
//!
//! ```sh
//! cargo run --release --example lidar_camera_sdp
//! ```
//!
//! Table 1: point noise σ ∈ {0, 1, 2, 5, 10} cm on the lidar points of a 0.6 x 0.4 x 0.3 m box
//! seen at 10, 20 and 30 poses (100 points per visible face, 30 per shared edge, per pose);
//! median rotation (°) and translation (mm) error over 50 trials and the certified fraction.
//! Table 2: 100 random configurations (10–30 poses, σ 1–10 cm): how often the relaxation is
//! tight, and whether the certified cost matches the best of 100 local searches from random
//! rotations.

use std::time::Instant;

use nalgebra::{Rotation3, UnitQuaternion};
use rigcal::init::{CertificateStatus, local_pose_search, solve_pose_sdp};
use rigcal::testing::box_registration::{BoxScene, random_extrinsic};
use rigcal::testing::rng::SplitMix64;

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

fn main() {
    let mut rng = SplitMix64(2026);
    println!("LCE-Calib noise protocol (50 trials per cell; box 0.6 x 0.4 x 0.3 m)");
    println!(
        "{:>8} {:>6} {:>14} {:>14} {:>10} {:>12}",
        "sigma_cm", "poses", "rot_err_deg", "trans_err_mm", "certified", "sdp_ms"
    );
    for sigma_cm in [0.0, 1.0, 2.0, 5.0, 10.0] {
        for views in [10, 20, 30] {
            let scene = BoxScene {
                views,
                points_per_face: 100,
                points_per_edge: 30,
                sigma_m: sigma_cm / 100.0,
                ..BoxScene::default()
            };
            let (mut rot, mut trans, mut ms) = (Vec::new(), Vec::new(), Vec::new());
            let mut certified = 0;
            let trials = 50;
            for _ in 0..trials {
                let truth = random_extrinsic(&mut rng);
                let terms = scene.terms(&mut rng, &truth);
                let start = Instant::now();
                let pose = match solve_pose_sdp(&terms) {
                    Ok(p) => p,
                    Err(e) => {
                        println!("  trial failed: {e}");
                        continue;
                    }
                };
                ms.push(start.elapsed().as_secs_f64() * 1e3);
                let q = UnitQuaternion::from_rotation_matrix(&pose.rotation);
                rot.push((q.inverse() * truth.rotation).angle().to_degrees());
                trans.push((pose.translation - truth.translation.vector).norm() * 1e3);
                if pose.certificate.status == CertificateStatus::CertifiedGlobalOptimum {
                    certified += 1;
                }
            }
            println!(
                "{:>8.0} {:>6} {:>14.4} {:>14.3} {:>7}/{:<2} {:>12.2}",
                sigma_cm,
                views,
                median(&mut rot),
                median(&mut trans),
                certified,
                trials,
                median(&mut ms)
            );
        }
    }

    println!();
    println!("Certificate over 100 random configurations (10-30 poses, sigma 1-10 cm)");
    let (mut tight, mut matches, mut local_worse) = (0, 0, 0);
    let configs = 100;
    for _ in 0..configs {
        let scene = BoxScene {
            views: 10 + (rng.next_u64() % 21) as usize,
            points_per_face: 50,
            points_per_edge: 15,
            sigma_m: rng.uniform(0.01, 0.10),
            ..BoxScene::default()
        };
        let truth = random_extrinsic(&mut rng);
        let terms = scene.terms(&mut rng, &truth);
        let Ok(pose) = solve_pose_sdp(&terms) else {
            continue;
        };
        if pose.certificate.status == CertificateStatus::CertifiedGlobalOptimum {
            tight += 1;
        }
        let best = (0..100)
            .filter_map(|_| {
                let start = Rotation3::from(rng.rotation(std::f64::consts::PI));
                local_pose_search(&terms, start).ok().map(|r| r.2)
            })
            .fold(f64::INFINITY, f64::min);
        let tolerance = 1e-9 * best.max(1.0);
        if (pose.cost - best).abs() <= tolerance.max(pose.certificate.tolerance) {
            matches += 1;
        } else if pose.cost < best {
            local_worse += 1;
        }
    }
    println!("tight (certified global optimum): {tight}/{configs}");
    println!("certified cost equals best of 100 local searches: {matches}/{configs}");
    println!("SDP strictly better than every local search: {local_worse}/{configs}");
}
