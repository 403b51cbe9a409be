//! Mutual-information refinement of `T_cam_lidar` on real data: OpenCalib's lidar scan and
//! camera image (shared/data/opencalib_lidar2cam), started 3° off in roll, pitch and yaw of
//! the reference extrinsic (upstream's own test perturbation, applied on the right as
//! upstream's `extrinsic_ *= deltaT`), for two channel pairs: lidar intensity against image
//! intensity, and lidar ring edges against image gradient magnitude.
//!
//! For each pair it prints where MI peaks along each rotation axis through the reference
//! (1-D sweeps, ±4° in 0.05° steps, unblurred), then the start and end errors per axis of a
//! coarse-to-fine ascent from the 3° start, with the translation free and held.
//!
//! Then the pipeline that meets issue 8's criterion 3 (end rotation error < 0.5° from the
//! 3°/3°/3° start): lidar intensity against the *locally contrast-normalised* image intensity
//! (`rigcal::testing::opencalib::local_contrast`, σ = 45 px), scored on a fixed point set (the points inside the image
//! shrunk by 210 px ≈ f·tan 5.5° at the start, so that no point leaves the image during the
//! search: `fixed_view`), maximised by a multi-start of the fine MI ascent over a 5×5×5
//! rotation grid (±3° in 1.5° steps around the start, `grid_multi_start`), translation
//! held. It is run from upstream's start and from four other ±3° corners, to show how far
//! the result depends on the start (on this single frame MI has several local maxima of
//! nearly equal height, 1.3–2.9° away in roll or yaw; the margin decides which wins).
//!
//! ```sh
//! RIGCAL_DATA=../shared/data cargo run --release --example mi_opencalib
//! ```
//!
//! `RIGCAL_MI_BLUR=64,32,16,8,4,2,1` sets the coarse-to-fine blur schedule (pixels) and
//! `RIGCAL_MI_GRADIENT_SIGMA=1` the blur before the image gradient (first table);
//! `RIGCAL_MI_LCN_SIGMA=45` the local-contrast scale and `RIGCAL_MI_FIXED_MARGIN=210` the
//! fixed view's margin in pixels (second table).

use rigcal::geometry::SE3;
use rigcal::graph::factors::mutual_information::MutualInformation;
use rigcal::init::mi_refine::{MiRefineOptions, refine_mi, rotation_grid_search};
use rigcal::testing::opencalib::{Lidar2CamSample, MiChannels, fixed_view, grid_multi_start};

/// Per-axis rotation error `rpy(R_ref⁻¹ R)` in degrees and translation error in mm.
fn errors(t_ref: &SE3, t: &SE3) -> ([f64; 3], f64, f64) {
    let d = t_ref.inverse().compose(t);
    let (_, rpy) = d.to_xyz_rpy_deg();
    (
        rpy,
        d.rotation().angle().to_degrees(),
        (t.translation() - t_ref.translation()).norm() * 1e3,
    )
}

fn main() {
    let Some(dir) = rigcal::testing::data_file("opencalib_lidar2cam") else {
        eprintln!("RIGCAL_DATA is not set: nothing to do");
        return;
    };
    let sample = match Lidar2CamSample::load(&dir) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("cannot load the OpenCalib sample: {e}");
            std::process::exit(1);
        }
    };
    let t_ref = sample.t_ref;
    // A 3° start is ~110 px off at f = 2150 px: the coarsest blur must be of that order.
    let blur_px: Vec<f64> = std::env::var("RIGCAL_MI_BLUR")
        .ok()
        .map(|v| v.split(',').filter_map(|x| x.parse().ok()).collect())
        .unwrap_or_else(|| vec![64.0, 32.0, 16.0, 8.0, 4.0, 2.0, 1.0]);
    let gradient_sigma: f64 = std::env::var("RIGCAL_MI_GRADIENT_SIGMA")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1.0);
    println!("blur schedule {blur_px:?} px, gradient blur {gradient_sigma} px");
    let start = t_ref.compose(&SE3::from_xyz_rpy_deg([0.0; 3], [3.0, 3.0, 3.0]));
    println!(
        "| channels | sweep peak roll/pitch/yaw (°) | translation | start error r/p/y (°) | end error r/p/y (°) | end rotation (°) | end translation (mm) | time (s) |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    for (name, channels) in [
        ("intensity / image", MiChannels::Intensity),
        ("ring edges / image gradient", MiChannels::Edges),
    ] {
        let scene = sample.scene(channels, gradient_sigma);
        let objective = match MutualInformation::new(sample.camera, vec![scene]) {
            Ok(o) => {
                // The points that can be seen near the start (image widened by 25 %).
                // `RIGCAL_MI_MARGIN=-0.15` keeps only the inner 70 % of the image at the
                // start, a point set fixed for every pose within ~4° (no overlap bias); on
                // this scan that moves the peaks further from the reference.
                let margin = std::env::var("RIGCAL_MI_MARGIN")
                    .ok()
                    .and_then(|v| v.parse().ok())
                    .unwrap_or(0.25);
                let mut o = o.restricted_to_view(&start, margin);
                // Optionally a point that leaves the image counts as "no edge there"
                // (gradient 0). Off by default: on this scan it biases pitch to the bound
                // (non-edge points leaving the image raise MI).
                if channels == MiChannels::Edges
                    && std::env::var_os("RIGCAL_MI_ZERO_OUTSIDE").is_some()
                {
                    o.outside_value = Some(0.0);
                }
                o
            }
            Err(e) => {
                eprintln!("{name}: {e}");
                continue;
            }
        };
        let mut peaks = [0.0; 3];
        for (axis, peak) in peaks.iter_mut().enumerate() {
            let mut best = (f64::NEG_INFINITY, 0.0);
            for k in -80..=80 {
                let mut rpy = [0.0; 3];
                rpy[axis] = k as f64 * 0.05;
                let pose = t_ref.compose(&SE3::from_xyz_rpy_deg([0.0; 3], rpy));
                if let Ok(e) = objective.evaluate(&pose, false)
                    && e.mi > best.0
                {
                    best = (e.mi, rpy[axis]);
                }
            }
            *peak = best.1;
        }
        for (grid, rotation_only) in [(false, false), (false, true), (true, true)] {
            let options = MiRefineOptions {
                rotation_only,
                blur_px: blur_px.clone(),
                ..MiRefineOptions::default()
            };
            let t0 = std::time::Instant::now();
            let refined = if grid {
                // Coarse to fine: rotation grids at decreasing blur, then the ascent.
                rotation_grid_search(&objective, &start, 4.5, 1.5, 24.0)
                    .and_then(|(p, _)| rotation_grid_search(&objective, &p, 1.0, 0.5, 8.0))
                    .and_then(|(p, _)| refine_mi(&objective, &p, &options))
            } else {
                refine_mi(&objective, &start, &options)
            };
            match refined {
                Ok(r) => {
                    let (s, _, _) = errors(&t_ref, &start);
                    let (e, angle, trans) = errors(&t_ref, &r.t_cam_lidar);
                    println!(
                        "| {name} | {:+.2} / {:+.2} / {:+.2} | {} | {:+.2} / {:+.2} / {:+.2} | {:+.3} / {:+.3} / {:+.3} | {angle:.3} | {trans:.1} | {:.2} |",
                        peaks[0],
                        peaks[1],
                        peaks[2],
                        match (grid, rotation_only) {
                            (true, _) => "held, grid first",
                            (false, true) => "held",
                            (false, false) => "free",
                        },
                        s[0],
                        s[1],
                        s[2],
                        e[0],
                        e[1],
                        e[2],
                        t0.elapsed().as_secs_f64()
                    );
                }
                Err(e) => println!("| {name} | refinement failed: {e} |"),
            }
        }
    }
    local_contrast_table(&sample);
}

/// The second table: local-contrast intensity MI on a fixed view, grid multi-start.
fn local_contrast_table(sample: &Lidar2CamSample) {
    let env = |key: &str, default: f64| {
        std::env::var(key)
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(default)
    };
    let sigma = env("RIGCAL_MI_LCN_SIGMA", 45.0);
    let margin_px = env("RIGCAL_MI_FIXED_MARGIN", 210.0);
    let t_ref = sample.t_ref;
    let base = match MutualInformation::new(
        sample.camera,
        vec![sample.scene(MiChannels::LocalContrast, sigma)],
    ) {
        Ok(o) => o,
        Err(e) => {
            eprintln!("local contrast: {e}");
            return;
        }
    };
    let options = MiRefineOptions {
        rotation_only: true,
        blur_px: vec![2.0, 1.0],
        ..MiRefineOptions::default()
    };
    println!();
    println!(
        "intensity / local-contrast image (σ {sigma} px), fixed view (margin {margin_px} px at the start), \
         5×5×5 grid multi-start (±3°, 1.5°) of the fine ascent (blur 2, 1 px), translation held"
    );
    println!(
        "| start (r/p/y offset, °) | points | start error r/p/y (°) | end error r/p/y (°) | end rotation (°) | MI end / at reference | time (s) |"
    );
    println!("|---|---|---|---|---|---|---|");
    for offset in [
        [3.0, 3.0, 3.0],
        [-3.0, -3.0, -3.0],
        [3.0, -3.0, 3.0],
        [-3.0, 3.0, 3.0],
        [3.0, 3.0, -3.0],
    ] {
        let start = t_ref.compose(&SE3::from_xyz_rpy_deg([0.0; 3], offset));
        let objective = fixed_view(&base, &start, margin_px);
        let points: usize = objective.scenes.iter().map(|s| s.points.len()).sum();
        let t0 = std::time::Instant::now();
        match grid_multi_start(&objective, &start, 3.0, 1.5, &options) {
            Ok(r) => {
                let (s, _, _) = errors(&t_ref, &start);
                let (e, angle, _) = errors(&t_ref, &r.t_cam_lidar);
                let at_ref = objective
                    .evaluate(&t_ref, false)
                    .map(|e| format!("{:.4}", e.mi))
                    .unwrap_or_else(|e| e.to_string());
                println!(
                    "| {:+.0} / {:+.0} / {:+.0} | {points} | {:+.2} / {:+.2} / {:+.2} | {:+.3} / {:+.3} / {:+.3} | {angle:.3} | {:.4} / {at_ref} | {:.1} |",
                    offset[0],
                    offset[1],
                    offset[2],
                    s[0],
                    s[1],
                    s[2],
                    e[0],
                    e[1],
                    e[2],
                    r.mi,
                    t0.elapsed().as_secs_f64()
                );
            }
            Err(e) => println!("| {offset:?} | search failed: {e} |"),
        }
    }
}
