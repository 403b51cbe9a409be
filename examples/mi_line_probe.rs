//! Diagnostic for the non-converging mutual-information refinement: on the case of
//! `benches/mi_refine` (30 static captures, OS1-128 1024 columns, one sweep, start 2° / 5 cm
//! off), MI of every refinement level along the line from the truth (s = 0) to the start
//! (s = 1), and the gradient's slope towards the truth at the start against a central
//! difference.
//!
//! ```sh
//! cargo run --release --example mi_line_probe                 # the bench's objective
//! MI_OUTSIDE=0 cargo run --release --example mi_line_probe    # outside points count as 0
//! MI_SCENES=10 cargo run --release --example mi_line_probe
//! ```

use rigcal::geometry::SE3;
use rigcal::graph::factors::mutual_information::MutualInformation;
use rigcal::init::mi_refine::{MiRefineOptions, level_objective};
use rigcal::sim::LidarPreset;
use rigcal::testing::mi_static_scenes::{StaticCaptureOptions, static_captures};

fn main() {
    let env = |k: &str| std::env::var(k).ok();
    let scenes = env("MI_SCENES").and_then(|v| v.parse().ok()).unwrap_or(30);
    let captures = static_captures(&StaticCaptureOptions {
        scenes,
        sweeps: env("MI_SWEEPS").and_then(|v| v.parse().ok()).unwrap_or(1),
        lidar: LidarPreset::ouster_os1(128, 1024),
        ..StaticCaptureOptions::default()
    })
    .expect("the demo room simulates");
    let truth = captures.t_cam_lidar;
    let objective = MutualInformation {
        outside_value: env("MI_OUTSIDE").and_then(|v| v.parse().ok()),
        ..MutualInformation::new(captures.camera, captures.scenes).expect("consistent")
    };
    // MI_START_TRANS=0: the start is off in rotation only.
    let trans_scale: f64 = env("MI_START_TRANS")
        .and_then(|v| v.parse().ok())
        .unwrap_or(1.0);
    let delta = SE3::from_xyz_rpy_deg(
        [0.03 * trans_scale, -0.03 * trans_scale, 0.02 * trans_scale],
        [1.2, -1.0, 1.1],
    )
    .log();
    let start = SE3::exp(&delta).compose(&truth);
    let view = objective.restricted_to_view(&start, -0.15);
    let options = MiRefineOptions::default();
    let ss: Vec<f64> = (-4..=12).map(|k| k as f64 * 0.125).collect();
    println!(
        "s (0 truth, 1 start): {}",
        ss.iter().map(|s| format!("{s:>7.3}")).collect::<String>()
    );
    // The correlation levels (rendered lidar and map blurred alike): where does each peak?
    // They render every point that can land in the image (a margin of 25 %), as the map holds
    // every spot the camera saw. MI_NCC_BLUR="16,8,4,2" (default: the library's levels).
    let ncc_view = objective.restricted_to_view(&start, 0.25);
    let ncc_blur: Vec<f64> = env("MI_NCC_BLUR")
        .map(|v| v.split(',').filter_map(|x| x.trim().parse().ok()).collect())
        .unwrap_or(MiRefineOptions::laser_spots().rendered_blur_px);
    for &sigma in &ncc_blur {
        let level = rigcal::graph::factors::rendered_ncc::RenderedNcc::new(
            &ncc_view,
            sigma,
            options.rendered_stride,
        )
        .expect("maps with events");
        let ncc = |t: &SE3| level.evaluate(t, false).map_or(f64::NAN, |e| e.ncc);
        let row: Vec<f64> = ss
            .iter()
            .map(|s| ncc(&SE3::exp(&(delta * *s)).compose(&truth)))
            .collect();
        let best = ss[row
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .map_or(0, |b| b.0)];
        println!(
            "NCC blur {sigma} (cell {} px): {}  max at s={best}",
            level.cell_px(),
            row.iter().map(|v| format!("{v:>7.4}")).collect::<String>()
        );
    }
    let mut levels: Vec<(f64, usize, bool)> = vec![(0.0, 1, false)];
    for (l, &sigma) in options.blur_px.iter().enumerate() {
        let stride = if l + 1 < options.blur_px.len() {
            options.coarse_stride
        } else {
            1
        };
        levels.push((sigma, stride, options.renormalise_blurred));
        if sigma > 0.0 {
            levels.push((sigma, stride, false));
        }
    }
    for (sigma, stride, renorm) in levels {
        let level = level_objective(&view, sigma, stride, renorm);
        let mi = |t: &SE3| level.evaluate(t, false).map_or(f64::NAN, |e| e.mi);
        let row: Vec<f64> = ss
            .iter()
            .map(|s| mi(&SE3::exp(&(delta * *s)).compose(&truth)))
            .collect();
        let best = ss[row
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .map_or(0, |b| b.0)];
        println!(
            "blur {sigma} stride {stride} renorm {renorm}: {}  max at s={best}",
            row.iter().map(|v| format!("{v:>7.4}")).collect::<String>()
        );
        // Slope towards the truth at the start: the right-perturbation direction
        // ξ_r = log(start⁻¹ truth), analytic gᵀξ_r against a central difference, and the
        // Newton direction's projection on it.
        let xi_r = start.inverse().compose(&truth).log();
        let e = level.evaluate(&start, true).expect("in view");
        let h = 1e-3;
        let fd = (mi(&start.compose(&SE3::exp(&(xi_r * h))))
            - mi(&start.compose(&SE3::exp(&(xi_r * -h)))))
            / (2.0 * h);
        let step = (e.hessian + nalgebra::Matrix6::from_diagonal(&e.hessian.diagonal()) * 1e-3)
            .cholesky()
            .map(|c| c.solve(&e.gradient));
        println!(
            "    at start: g·ξ_r {:.5} (central difference {:.5}), newton step·ξ_r/|ξ_r|² {:?}, used {}",
            e.gradient.dot(&xi_r),
            fd,
            step.map(|s| s.dot(&xi_r) / xi_r.norm_squared()),
            e.points_used
        );
        // The ascent's first step (λ = 1e-3) scaled by α: is the Hessian approximation's
        // step the right length?
        if let Some(step) = step {
            let row: String = [0.0, 1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0, 128.0]
                .iter()
                .map(|a| format!(" α={a}:{:.5}", mi(&start.compose(&SE3::exp(&(step * *a))))))
                .collect();
            println!(
                "    |step| {:.2e} (rot {:.4}°, trans {:.3} mm);{row}",
                step.norm(),
                step.fixed_rows::<3>(3).norm().to_degrees(),
                step.fixed_rows::<3>(0).norm() * 1e3
            );
        }
    }
    // The refinement itself, level by level: pose error after each prefix of the schedule
    // (MI_BLUR="8,4,2,1" by default; MI_MAXIT iterations per level).
    let blur: Vec<f64> = env("MI_BLUR")
        .map(|v| v.split(',').filter_map(|x| x.trim().parse().ok()).collect())
        .unwrap_or(options.blur_px.clone());
    let max_iterations = env("MI_MAXIT")
        .and_then(|v| v.parse().ok())
        .unwrap_or(options.max_iterations);
    // MI_ROT_LEVELS=n: the first n levels refine the rotation only.
    let rot_levels: usize = env("MI_ROT_LEVELS")
        .and_then(|v| v.parse().ok())
        .unwrap_or(0);
    let mut pose = start;
    let err = |t: &SE3| {
        let e = truth.inverse().compose(t);
        (
            e.rotation().angle().to_degrees(),
            e.translation().norm() * 1e3,
        )
    };
    println!("start error {:.3}° {:.1} mm", err(&start).0, err(&start).1);
    for (l, &sigma) in blur.iter().enumerate() {
        let opts = MiRefineOptions {
            blur_px: vec![sigma],
            max_iterations,
            coarse_stride: if l + 1 < blur.len() {
                options.coarse_stride
            } else {
                1
            },
            rotation_only: l < rot_levels,
            ..options.clone()
        };
        // A one-level schedule uses stride 1; emulate the coarse stride by pre-subsampling.
        let level_view = if opts.coarse_stride > 1 {
            level_objective(&view, 0.0, opts.coarse_stride, false)
        } else {
            view.clone()
        };
        let r = rigcal::init::mi_refine::refine_mi(&level_view, &pose, &opts).expect("in view");
        pose = r.t_cam_lidar;
        let lv = &r.levels[0];
        println!(
            "  after blur {sigma}: {} iterations, {} evaluations, MI {:.5} -> {:.5}; error {:.3}° {:.1} mm",
            lv.iterations,
            lv.evaluations,
            lv.mi_start,
            lv.mi_end,
            err(&pose).0,
            err(&pose).1
        );
        println!(
            "    translation error (camera frame) {:?} mm",
            ((pose.translation() - truth.translation()) * 1e3).as_slice()
        );
    }
}
