//! Issue 8, criterion 3, on real data (OpenCalib's lidar2camera sample in `shared/data`, see
//! its PROVENANCE.txt): from upstream's own 3°/3°/3° roll/pitch/yaw perturbation of the
//! reference extrinsic, MI of lidar intensity against the locally contrast-normalised image
//! intensity, on a fixed view and maximised by a grid multi-start of the fine ascent
//! (`examples/mi_opencalib`'s second table), returns to within 0.5° of the reference.
//!
//! Measured 0.205° (−0.086° / +0.145° / −0.118° roll / pitch / yaw; release build, 11–17 s on
//! a shared 2-core machine). The margin is narrow: other local maxima score within a few per
//! cent of it, and a fixed-view margin of 160 or 260 px instead of 210 picks one (1.361°,
//! 2.880°; `RIGCAL_MI_FIXED_MARGIN` of `examples/mi_opencalib`). Slow in a debug build, hence
//! ignored:
//!
//! ```sh
//! RIGCAL_DATA=../shared/data cargo test --release --test mi_opencalib_real -- --ignored
//! ```

use rigcal::geometry::SE3;
use rigcal::graph::factors::mutual_information::MutualInformation;
use rigcal::init::mi_refine::MiRefineOptions;
use rigcal::testing::data_file;
use rigcal::testing::opencalib::{Lidar2CamSample, MiChannels, fixed_view, grid_multi_start};

#[test]
#[ignore = "about 15 s in release, a minute in debug: run with --release -- --ignored"]
fn local_contrast_mi_returns_from_upstreams_3_degree_start() {
    let Some(dir) = data_file("opencalib_lidar2cam") else {
        return;
    };
    let sample = Lidar2CamSample::load(&dir).expect("the sample loads");
    let t_ref = sample.t_ref;
    let start = t_ref.compose(&SE3::from_xyz_rpy_deg([0.0; 3], [3.0, 3.0, 3.0]));
    let base = MutualInformation::new(
        sample.camera,
        vec![sample.scene(MiChannels::LocalContrast, 45.0)],
    )
    .unwrap();
    let objective = fixed_view(&base, &start, 210.0);
    let options = MiRefineOptions {
        rotation_only: true,
        blur_px: vec![2.0, 1.0],
        ..MiRefineOptions::default()
    };
    let result = grid_multi_start(&objective, &start, 3.0, 1.5, &options).unwrap();
    let error = |t: &SE3| {
        t_ref
            .rotation()
            .inverse()
            .compose(t.rotation())
            .angle()
            .to_degrees()
    };
    let (start_error, end_error) = (error(&start), error(&result.t_cam_lidar));
    eprintln!("rotation error: start {start_error:.3}°, end {end_error:.3}°");
    assert!((start_error - 5.2).abs() < 0.1, "start {start_error}°");
    assert!(
        end_error < 0.5,
        "end rotation error {end_error}° from a {start_error}° start"
    );
    assert_eq!(result.t_cam_lidar.translation(), start.translation());
}
