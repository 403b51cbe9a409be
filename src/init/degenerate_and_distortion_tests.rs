//! Tests of issue 7's degenerate-input criterion (parallel lines give a warning naming the
//! weak intrinsics, with large σ) and of the linear distortion initialisation, on
//! synthetic multi-view line data with known truth.

use nalgebra::{DVector, Vector3};

use super::*;
use crate::geometry::camera::{Camera, CameraModel, CameraModelKind};
use crate::geometry::{SE3, SO3};
use crate::rng::SplitMix64;
use crate::testing::line_scene::{RESOLUTION, observe_lines, random_view};

const TRUTH: [f64; 4] = [900.0, 905.0, 645.0, 352.0];

/// `n` views of a target about 1.2–2 m ahead, tilted up to ±0.4 rad about x and y.
fn poses(rng: &mut SplitMix64, n: usize) -> Vec<SE3> {
    (0..n)
        .map(|_| {
            SE3::from_parts(
                SO3::exp(&Vector3::new(
                    rng.uniform(-0.4, 0.4),
                    rng.uniform(-0.4, 0.4),
                    rng.uniform(-0.1, 0.1),
                )),
                Vector3::new(
                    rng.uniform(-0.1, 0.1),
                    rng.uniform(-0.1, 0.1),
                    rng.uniform(1.2, 2.0),
                ),
            )
        })
        .collect()
}

/// Eight stripes along `along` (a unit axis of the target), spread across the other
/// in-plane axis and over three depths (a box's parallel edges).
fn stripes(along: Vector3<f64>) -> Vec<[Vector3<f64>; 2]> {
    let across = Vector3::z().cross(&along);
    (0..8)
        .map(|i| {
            let c = across * (-0.35 + 0.1 * i as f64) + Vector3::z() * (0.05 * (i % 3) as f64);
            [c - along * 0.3, c + along * 0.3]
        })
        .collect()
}

fn init_at(params: &[f64], poses: &[SE3]) -> CameraInit {
    CameraInit {
        params: DVector::from_column_slice(params),
        poses: poses.iter().copied().map(Some).collect(),
        report: CameraInitReport {
            method: IntrinsicsMethod::DltMedian {
                views: 0,
                max_abs_skew: 0.0,
            },
            distortion: DistortionInit::Zero,
            views: Vec::new(),
        },
    }
}

#[test]
fn parallel_lines_warn_that_the_intrinsics_along_them_are_weak() {
    let mut rng = SplitMix64(21);
    let camera = Camera::from_kalibr("pinhole-none", &TRUTH).expect("valid");
    let kind = CameraModelKind::PinholeNone;
    let truth = poses(&mut rng, 5);
    let options = RefineOptions {
        sigma_px: 0.5,
        ..RefineOptions::default()
    };
    // Stripes along the target's y axis image as near-vertical lines: the points constrain
    // u only, so fy and cy are weak; along x, fx and cx. Derived from the covariance, not
    // from the stripes' orientation.
    for (along, weak, strong) in [
        (Vector3::y(), ["fy", "cy"], [0, 2]),
        (Vector3::x(), ["fx", "cx"], [1, 3]),
    ] {
        let model = stripes(along);
        let views = observe_lines(&camera, &model, &truth, 10, 0.5, &mut rng);
        // The linear initialiser refuses all-parallel lines.
        assert!(matches!(
            init_camera(&views, false, RESOLUTION, kind),
            Err(LineInitError::AllParallel { lines: 8 })
        ));
        // Refined from a guess 2 % off, the poses at the truth.
        let init = init_at(&[918.0, 890.0, 650.0, 345.0], &truth);
        let r = refine_camera(&views, kind, &init, &options).expect("refines");
        let w = r.weak_intrinsics.as_ref().expect("covariance available");
        eprintln!(
            "{:?}: worst ratio {:.2}; {:?}",
            weak, w.worst_ratio, r.warnings
        );
        assert_eq!(w.weak_names(), weak.to_vec(), "{w:?}");
        let text = &r.warnings[0];
        assert!(
            text.starts_with("all observed lines are near-parallel (3-D directions within 0.0°)")
                && text.contains(&format!("{} and {} are weakly observed", weak[0], weak[1])),
            "{text}"
        );
        // Not a confident wrong answer: the weak coordinates' σ is large (measured: σ fy =
        // 155 px, σ cy = 42 px for the vertical stripes, σ fx = 133 px, σ cx = 38 px for the
        // horizontal ones) and covers their error.
        let cov = r.covariance.as_ref().expect("covariance");
        for (i, name) in ["fx", "fy", "cx", "cy"].iter().enumerate() {
            let sigma = cov[(i, i)].sqrt();
            let err = (r.params[i] - TRUTH[i]).abs();
            assert!(err < 4.0 * sigma, "{name}: error {err} vs σ {sigma}");
            if weak.contains(name) {
                let best = strong
                    .iter()
                    .map(|&j| cov[(j, j)].sqrt())
                    .fold(f64::INFINITY, f64::min);
                assert!(sigma > 10.0 * best, "{name}: σ {sigma} vs {best}");
            }
        }
    }
}

#[test]
fn crossing_lines_give_no_weak_intrinsics_warning() {
    let mut rng = SplitMix64(21);
    let camera = Camera::from_kalibr("pinhole-none", &TRUTH).expect("valid");
    let kind = CameraModelKind::PinholeNone;
    let truth = poses(&mut rng, 5);
    // The vertical stripes plus four horizontal lines.
    let mut model = stripes(Vector3::y());
    model.extend((0..4).map(|i| {
        let y = -0.3 + 0.2 * i as f64;
        [Vector3::new(-0.35, y, 0.0), Vector3::new(0.35, y, 0.0)]
    }));
    let views = observe_lines(&camera, &model, &truth, 10, 0.5, &mut rng);
    let init = init_at(&[918.0, 890.0, 650.0, 345.0], &truth);
    let options = RefineOptions {
        sigma_px: 0.5,
        ..RefineOptions::default()
    };
    let r = refine_camera(&views, kind, &init, &options).expect("refines");
    let w = r.weak_intrinsics.as_ref().expect("covariance available");
    eprintln!("crossing: worst ratio {:.2}; {w:?}", w.worst_ratio);
    assert!(w.directions.is_empty(), "{w:?}");
    assert!(w.line_spread_deg.expect("lines") > 80.0);
    assert!(r.warnings.is_empty(), "{:?}", r.warnings);
    for (p, t) in r.params.iter().zip(TRUTH) {
        assert!((p - t).abs() < 20.0, "{}", r.params);
    }
}

#[test]
fn linear_distortion_init_recovers_k1_and_shortens_the_bundle_adjustment() {
    let mut rng = SplitMix64(31);
    let truth_params = [900.0, 905.0, 645.0, 352.0, -0.08, 0.0, 0.0, 0.0, 0.0];
    let camera = Camera::from_kalibr("pinhole-radtan", &truth_params).expect("valid");
    let kind = CameraModelKind::PinholeRadtan;
    let options = RefineOptions {
        sigma_px: 0.5,
        ..RefineOptions::default()
    };
    for planar in [false, true] {
        let scenes: Vec<_> = (0..5)
            .map(|_| random_view(&mut rng, &camera.pinhole().matrix(), planar, 12))
            .collect();
        let views: Vec<_> = scenes
            .iter()
            .map(|s| {
                observe_lines(
                    &camera,
                    &s.model,
                    std::slice::from_ref(&s.t_cam_target),
                    10,
                    0.5,
                    &mut rng,
                )
                .remove(0)
            })
            .collect();
        let linear = init_camera(&views, planar, RESOLUTION, kind).expect("five views");
        let DistortionInit::Linear { k1, .. } = linear.report.distortion else {
            panic!("planar {planar}: {}", linear.report);
        };
        assert!((k1 + 0.08).abs() < 0.01, "planar {planar}: k1 = {k1}");
        let text = linear.report.to_string();
        assert!(text.contains("distortion: linear k1 = -0.0"), "{text}");
        // Endpoints alone carry no straightness information: the distortion starts at zero.
        let endpoints: Vec<Vec<LineObservation>> = views
            .iter()
            .map(|v| {
                v.iter()
                    .map(|o| LineObservation {
                        model: o.model,
                        points: vec![o.points[0], o.points[o.points.len() - 1]],
                    })
                    .collect()
            })
            .collect();
        let ends = init_camera(&endpoints, planar, RESOLUTION, kind).expect("five views");
        assert_eq!(ends.report.distortion, DistortionInit::Zero);
        assert!(ends.params.rows_range(4..).iter().all(|&d| d == 0.0));
        // The same data with the distortion started at zero.
        let plain = init_camera(&views, planar, RESOLUTION, CameraModelKind::PinholeNone)
            .expect("five views");
        let mut zero = plain.clone();
        zero.params = DVector::zeros(9);
        zero.params.rows_mut(0, 4).copy_from(&plain.params);
        let from_linear = refine_camera(&views, kind, &linear, &options).expect("refines");
        let from_zero = refine_camera(&views, kind, &zero, &options).expect("refines");
        let (n_lin, n_zero) = (
            from_linear.summary.iterations.len(),
            from_zero.summary.iterations.len(),
        );
        let sigma_k1 = from_linear
            .covariance
            .as_ref()
            .map(|c| c[(4, 4)].sqrt())
            .expect("covariance");
        eprintln!(
            "planar {planar}: linear k1 = {k1:.5}; BA from linear: {n_lin} iterations, initial cost {:.4e}; from zero: {n_zero} iterations, initial cost {:.4e}; k1 after BA {:.5} ± {sigma_k1:.5} / {:.5}",
            from_linear.summary.initial_cost,
            from_zero.summary.initial_cost,
            from_linear.params[4],
            from_zero.params[4]
        );
        assert!(from_linear.summary.termination.is_converged());
        assert!(n_lin < n_zero, "planar {planar}: {n_lin} vs {n_zero}");
        // Measured (non-planar): initial cost 196.5 from the linear start, 687.6 from zero.
        assert!(
            from_linear.summary.initial_cost < 0.5 * from_zero.summary.initial_cost,
            "planar {planar}: the linear distortion starts the BA closer"
        );
        // The same minimum from both starts, and the truth within 4 σ of it.
        assert!((&from_linear.params - &from_zero.params).amax() < 1e-3 * 900.0);
        assert!((from_linear.params[4] + 0.08).abs() < 4.0 * sigma_k1);
        assert!(
            (from_linear.params[0] - 900.0).abs() < 9.0,
            "{}",
            from_linear.params
        );
    }
}
