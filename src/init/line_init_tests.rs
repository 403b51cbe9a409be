//! Tests of the line-based camera initialisers on synthetic views with known truth.

use nalgebra::{Matrix3, Matrix3x4, Vector2, Vector3};

use super::*;
use crate::geometry::camera::CameraModelKind;
use crate::geometry::{SE3, SO3};
use crate::rng::SplitMix64;
use crate::testing::line_scene::{self, RESOLUTION, k_true, random_view, random_view_at};

fn rotation_error_deg(a: &SE3, b: &SE3) -> f64 {
    a.rotation()
        .inverse()
        .compose(b.rotation())
        .angle()
        .to_degrees()
}

fn translation_error(a: &SE3, b: &SE3) -> f64 {
    (a.translation() - b.translation()).norm() / a.translation().norm()
}

#[test]
fn rq_decomposition_gives_positive_triangular_k_and_a_proper_rotation() {
    let mut rng = SplitMix64(7);
    for _ in 0..50 {
        let k = Matrix3::new(
            rng.uniform(300.0, 2000.0),
            rng.uniform(-5.0, 5.0),
            rng.uniform(200.0, 800.0),
            0.0,
            rng.uniform(300.0, 2000.0),
            rng.uniform(200.0, 600.0),
            0.0,
            0.0,
            1.0,
        );
        let r = SO3::from_quaternion(rng.rotation(3.1)).matrix();
        let scale = rng.uniform(-3.0, 3.0);
        let m = k * r * scale;
        let (kk, rr) = rq_decomposition(&m);
        assert!((kk * rr - m).norm() < 1e-9 * m.norm(), "K R = M");
        assert!(kk[(1, 0)] == 0.0 || kk[(1, 0)].abs() < 1e-12 * kk.norm());
        assert!(kk[(2, 0)].abs() < 1e-12 * kk.norm() && kk[(2, 1)].abs() < 1e-12 * kk.norm());
        assert!((0..3).all(|i| kk[(i, i)] > 0.0), "positive diagonal");
        assert!((rr * rr.transpose() - Matrix3::identity()).norm() < 1e-12);
        assert!((rr.determinant() - scale.signum()).abs() < 1e-12);
        // Scale and sign removed: K recovered exactly.
        let (k2, rot, _) = decompose_projection(&Matrix3x4::from_columns(&[
            m.column(0).into_owned(),
            m.column(1).into_owned(),
            m.column(2).into_owned(),
            Vector3::new(1.0, 2.0, 3.0),
        ]))
        .expect("non-singular");
        assert!((k2 - k).norm() < 1e-9 * k.norm());
        assert!((rot.matrix() - r).norm() < 1e-9);
    }
}

#[test]
fn dlt_is_exact_on_noise_free_non_planar_lines() {
    let mut rng = SplitMix64(1);
    let k = Matrix3::new(1650.0, 0.0, 641.2, 0.0, 1648.0, 357.9, 0.0, 0.0, 1.0);
    for n in [6, 8, 25] {
        let scene = random_view(&mut rng, &k, false, n);
        let obs = scene.observe(0.0, &mut rng);
        let p = projection_from_lines(&obs).expect("6+ non-planar lines");
        assert!((p.k - k).norm() < 1e-6, "K {} vs {k}", p.k);
        assert!(rotation_error_deg(&scene.t_cam_target, &p.t_cam_target) < 1e-6);
        assert!((p.t_cam_target.translation() - scene.t_cam_target.translation()).norm() < 1e-6);
        // The projection reproduces the endpoints.
        for (m, e) in scene.model.iter().zip(&scene.endpoints_px) {
            let x = p.projection * m[0].push(1.0);
            assert!((x.xy() / x.z - e[0]).norm() < 1e-6);
        }
    }
}

#[test]
fn homography_and_pose_are_exact_on_noise_free_planar_lines() {
    let mut rng = SplitMix64(2);
    let k = k_true();
    for n in [4, 5, 25] {
        let scene = random_view(&mut rng, &k, true, n);
        let obs = scene.observe(0.0, &mut rng);
        let h = homography_from_lines(&obs).expect("4+ planar lines");
        for (m, e) in scene.model.iter().zip(&scene.endpoints_px) {
            let x = h * Vector3::new(m[1].x, m[1].y, 1.0);
            assert!((x.xy() / x.z - e[1]).norm() < 1e-6);
        }
        let t = pose_from_homography(&k, &h).expect("regular");
        assert!(rotation_error_deg(&scene.t_cam_target, &t) < 1e-6);
        assert!(translation_error(&scene.t_cam_target, &t) < 1e-8);
    }
}

#[test]
fn iac_recovers_k_from_planar_views() {
    let mut rng = SplitMix64(3);
    let k = Matrix3::new(1210.0, 0.0, 650.3, 0.0, 1195.0, 352.1, 0.0, 0.0, 1.0);
    let hs: Vec<Matrix3<f64>> = (0..4)
        .map(|_| {
            let scene = random_view(&mut rng, &k, true, 10);
            homography_from_lines(&scene.observe(0.0, &mut rng)).expect("planar")
        })
        .collect();
    for views in [2, 3, 4] {
        let est = intrinsics_from_homographies(&hs[..views], RESOLUTION).expect("general views");
        assert_eq!(est.model, IacModel::ZeroSkew);
        assert!((est.k - k).norm() < 1e-5, "{views} views: {}", est.k);
    }
    // One view: the principal point is assumed at the centre; with the truth there, exact.
    let scene = random_view(&mut rng, &k_true(), true, 10);
    let h = homography_from_lines(&scene.observe(0.0, &mut rng)).expect("planar");
    let est = intrinsics_from_homographies(&[h], RESOLUTION).expect("tilted view");
    assert_eq!(est.model, IacModel::CentredPrincipalPoint);
    assert!((est.k - k_true()).norm() < 1e-5, "{}", est.k);
    // Fronto-parallel views carry no perspective: an error, not a made-up K.
    let front = SE3::from_parts(SO3::exp(&(Vector3::z() * 0.4)), Vector3::new(0.0, 0.0, 2.0));
    let scene = random_view_at(&mut rng, &k_true(), true, 10, &front);
    let h = homography_from_lines(&scene.observe(0.0, &mut rng)).expect("planar");
    assert!(intrinsics_from_homographies(&[h], RESOLUTION).is_err());
}

#[test]
fn too_few_and_degenerate_lines_are_errors_that_say_why() {
    let mut rng = SplitMix64(4);
    let k = k_true();
    let scene = random_view(&mut rng, &k, false, 5);
    let obs = scene.observe(0.0, &mut rng);
    let err = projection_from_lines(&obs).unwrap_err();
    assert_eq!(
        err,
        LineInitError::TooFewLines {
            found: 5,
            needed: 6
        }
    );
    assert!(err.to_string().contains("only 5 usable"), "{err}");
    let planar = random_view(&mut rng, &k, true, 8).observe(0.0, &mut rng);
    assert_eq!(
        homography_from_lines(&planar[..3]).unwrap_err(),
        LineInitError::TooFewLines {
            found: 3,
            needed: 4
        }
    );
    assert!(matches!(
        projection_from_lines(&planar),
        Err(LineInitError::Coplanar { lines: 8, .. })
    ));
    assert!(matches!(
        homography_from_lines(&obs),
        Err(LineInitError::NotPlanar { line: 0, .. })
    ));
    // All parallel: lines along x at different heights and depths.
    let t = SE3::from_parts(
        SO3::exp(&Vector3::new(0.3, 0.2, 0.0)),
        Vector3::new(0.0, 0.0, 2.0),
    );
    let parallel: Vec<LineObservation> = (0..8)
        .map(|i| {
            let a = Vector3::new(-0.2, -0.2 + 0.05 * i as f64, 0.03 * (i % 3) as f64);
            let b = a + Vector3::new(0.4, 0.0, 0.0);
            let px = [a, b].map(|x| {
                let p = k * t.act(&x);
                p.xy() / p.z
            });
            LineObservation::new(a, b, px.to_vec())
        })
        .collect();
    assert_eq!(
        projection_from_lines(&parallel).unwrap_err(),
        LineInitError::AllParallel { lines: 8 }
    );
    let flat: Vec<LineObservation> = parallel
        .iter()
        .map(|o| {
            let mut o = o.clone();
            o.model.iter_mut().for_each(|m| m.z = 0.0);
            o
        })
        .collect();
    assert!(matches!(
        homography_from_lines(&flat),
        Err(LineInitError::AllParallel { .. })
    ));
    // A line with one observed point.
    let mut bad = obs.clone();
    bad.push(obs[0].clone());
    bad[2].points.truncate(1);
    assert!(matches!(
        projection_from_lines(&bad),
        Err(LineInitError::BadObservation { line: 2, .. })
    ));
    // init_camera reports the per-view error when no view is usable.
    let err = init_camera(&[obs], false, RESOLUTION, CameraModelKind::PinholeNone).unwrap_err();
    assert_eq!(
        err,
        LineInitError::TooFewLines {
            found: 5,
            needed: 6
        }
    );
}

#[test]
fn init_camera_recovers_k_and_poses_from_several_views() {
    let mut rng = SplitMix64(5);
    let k = Matrix3::new(900.0, 0.0, 645.0, 0.0, 905.0, 352.0, 0.0, 0.0, 1.0);
    for planar in [true, false] {
        let scenes: Vec<_> = (0..4)
            .map(|_| random_view(&mut rng, &k, planar, 12))
            .collect();
        let mut views: Vec<Vec<LineObservation>> =
            scenes.iter().map(|s| s.observe(0.0, &mut rng)).collect();
        views[2].truncate(3); // Too few lines: posed as None, reported.
        let init = init_camera(&views, planar, RESOLUTION, CameraModelKind::PinholeRadtan)
            .expect("three good views");
        assert_eq!(init.params.len(), 9);
        assert!(
            (init.k() - k).norm() < 1e-5,
            "planar {planar}: {}",
            init.k()
        );
        // Zero distortion: the linear solve finds none (or is not kept).
        assert!(
            init.params.rows_range(4..).iter().all(|&d| d.abs() < 1e-9),
            "{}",
            init.params
        );
        assert!(init.poses[2].is_none());
        assert!(matches!(
            init.report.views[2],
            ViewInit::Skipped(LineInitError::TooFewLines { found: 3, .. })
        ));
        for v in [0, 1, 3] {
            let t = init.poses[v].expect("posed");
            assert!(rotation_error_deg(&scenes[v].t_cam_target, &t) < 1e-6);
            assert!(translation_error(&scenes[v].t_cam_target, &t) < 1e-8);
        }
        let text = init.report.to_string();
        assert!(text.contains("view 2: skipped: only 3 usable"), "{text}");
    }
}

#[test]
fn pose_from_lines_refines_a_noisy_linear_pose() {
    let mut rng = SplitMix64(6);
    let k = k_true();
    let mut linear_worse = 0;
    for planar in [true, false] {
        for _ in 0..10 {
            let scene = random_view(&mut rng, &k, planar, 12);
            let obs = scene.observe(1.0, &mut rng);
            let t = pose_from_lines(&k, &obs, planar).expect("12 lines");
            assert!(rotation_error_deg(&scene.t_cam_target, &t) < 1.0);
            assert!(translation_error(&scene.t_cam_target, &t) < 0.03);
            let linear = if planar {
                pose_from_homography(&k, &homography_from_lines(&obs).unwrap()).unwrap()
            } else {
                projection_from_lines(&obs).unwrap().t_cam_target
            };
            let rms_lin = camera_init::line_rms_px(&k, &obs, &linear);
            let rms = camera_init::line_rms_px(&k, &obs, &t);
            assert!(rms <= rms_lin + 1e-9, "refinement never increases the RMS");
            linear_worse += usize::from(rms < rms_lin);
        }
    }
    assert!(
        linear_worse >= 15,
        "Gauss–Newton improved {linear_worse}/20"
    );
}

#[test]
fn refine_camera_improves_a_noisy_init_and_rejects_an_outlier() {
    let mut rng = SplitMix64(8);
    let k = Matrix3::new(900.0, 0.0, 645.0, 0.0, 905.0, 352.0, 0.0, 0.0, 1.0);
    let scenes: Vec<_> = (0..5)
        .map(|_| random_view(&mut rng, &k, true, 12))
        .collect();
    let mut views: Vec<Vec<LineObservation>> =
        scenes.iter().map(|s| s.observe(0.5, &mut rng)).collect();
    // One gross outlier: a line observed 40 px away from where it is.
    views[1][4]
        .points
        .iter_mut()
        .for_each(|p| *p += Vector2::new(0.0, 40.0));
    let kind = CameraModelKind::PinholeNone;
    let init = init_camera(&views, true, RESOLUTION, kind).expect("five views");
    let options = RefineOptions {
        sigma_px: 0.5,
        ..RefineOptions::default()
    };
    let refined = refine_camera(&views, kind, &init, &options).expect("refines");
    assert_eq!(refined.rejected, vec![(1, 4)]);
    let err = |p: &nalgebra::DVector<f64>| {
        ((p[0] - 900.0) / 900.0)
            .abs()
            .max(((p[1] - 905.0) / 905.0).abs())
    };
    assert!(err(&refined.params) < 0.005, "{}", refined.params);
    assert!(
        err(&refined.params) < err(&init.params),
        "BA {} vs init {}",
        refined.params,
        init.params
    );
    assert!(refined.rms_px < 0.7, "rms {}", refined.rms_px);
    let cov = refined.covariance.as_ref().expect("well-posed");
    // fx within 4 σ of the truth.
    assert!((refined.params[0] - 900.0).abs() < 4.0 * cov[(0, 0)].sqrt());
    assert!(
        refined.summary.termination.is_converged(),
        "{}",
        refined.summary.termination
    );
    // Poses: the single-view rotation is weakly determined (tilt trades with translation),
    // so the test is that the joint refinement improves on the initial poses overall.
    let mean_err = |poses: &[Option<SE3>]| {
        poses
            .iter()
            .zip(&scenes)
            .map(|(t, s)| rotation_error_deg(&s.t_cam_target, &t.expect("posed")))
            .sum::<f64>()
            / scenes.len() as f64
    };
    let (before, after) = (mean_err(&init.poses), mean_err(&refined.poses));
    assert!(
        after < before && after < 0.5,
        "mean rotation error {before}° → {after}°"
    );
}

#[test]
fn protocol_scene_lines_are_visible_and_long() {
    let mut rng = SplitMix64(9);
    for planar in [true, false] {
        let s = line_scene::random_view(&mut rng, &k_true(), planar, 25);
        for (m, e) in s.model.iter().zip(&s.endpoints_px) {
            assert!((e[0] - e[1]).norm() >= 100.0);
            for (x, p) in m.iter().zip(e) {
                let c = s.t_cam_target.act(x);
                assert!(c.z > 0.5 && c.z < 4.0);
                assert!((0.0..1280.0).contains(&p.x) && (0.0..720.0).contains(&p.y));
                if planar {
                    assert_eq!(x.z, 0.0);
                }
            }
        }
    }
}

#[test]
fn noisy_non_planar_views_give_k_within_bounds_and_the_median_resists_a_bad_view() {
    let mut rng = SplitMix64(10);
    let k = k_true();
    let mut views: Vec<Vec<LineObservation>> = (0..5)
        .map(|_| random_view(&mut rng, &k, false, 25).observe(0.5, &mut rng))
        .collect();
    // One view's lines all observed 25 px off: its DLT K is wrong, the median is not.
    views[3].iter_mut().for_each(|o| {
        o.points
            .iter_mut()
            .for_each(|p| *p += Vector2::new(25.0, 0.0))
    });
    let init =
        init_camera(&views, false, RESOLUTION, CameraModelKind::PinholeNone).expect("five views");
    let p = &init.params;
    // Measured: fx, fy within 0.05 %, pp within 6 px (a single view pins the principal
    // point only loosely); bounds with margin.
    assert!(((p[0] - 1650.0) / 1650.0).abs() < 0.005 && ((p[1] - 1650.0) / 1650.0).abs() < 0.005);
    assert!((p[2] - 639.5).abs() < 10.0 && (p[3] - 359.5).abs() < 10.0);
    assert!(matches!(
        init.report.method,
        IntrinsicsMethod::DltMedian { views: 5, .. }
    ));
}

#[test]
fn refine_camera_with_every_intrinsic_held_refines_only_the_poses() {
    let mut rng = SplitMix64(11);
    let k = k_true();
    let scene = random_view(&mut rng, &k, false, 10);
    let views = vec![scene.observe(1.0, &mut rng)];
    let kind = CameraModelKind::PinholeNone;
    let mut init = init_camera(&views, false, RESOLUTION, kind).expect("10 lines");
    init.params = nalgebra::DVector::from_vec(vec![1650.0, 1650.0, 639.5, 359.5]);
    let options = RefineOptions {
        fixed_intrinsics: vec![0, 1, 2, 3],
        ..RefineOptions::default()
    };
    let refined = refine_camera(&views, kind, &init, &options).expect("poses only");
    assert_eq!(refined.params, init.params);
    assert!(matches!(
        refined.covariance,
        Err(crate::solve::CovarianceError::NotEstimated(_))
    ));
    let t = refined.poses[0].expect("posed");
    assert!(rotation_error_deg(&scene.t_cam_target, &t) < 0.5);
}

/// One noisy planar view (σ = 4 px) of the protocol drawn from `seed`.
fn noisy_planar_view(seed: u64) -> Vec<LineObservation> {
    let mut rng = SplitMix64(seed);
    let scene = random_view(&mut rng, &k_true(), true, 25);
    scene.observe(4.0, &mut rng)
}

#[test]
fn one_planar_view_with_an_indefinite_conic_gets_its_focal_length_from_the_sweep() {
    // Seed 96: 4 px of noise makes both one-view conics indefinite.
    let obs = noisy_planar_view(96);
    let h = homography_from_lines(&obs).expect("25 planar lines");
    assert!(intrinsics_from_homographies(&[h], RESOLUTION).is_err());
    let init = init_camera(
        std::slice::from_ref(&obs),
        true,
        RESOLUTION,
        CameraModelKind::PinholeNone,
    )
    .expect("the sweep bounds f");
    let IntrinsicsMethod::FocalSweep { rms_px } = init.report.method else {
        panic!("{:?}", init.report.method);
    };
    assert!(rms_px > 2.0 && rms_px < 6.0, "rms {rms_px}");
    let f = line_scene::FOCAL_PX;
    assert!((init.params[0] - f).abs() < 0.05 * f, "{}", init.params);
    assert_eq!(init.params[0], init.params[1], "square pixels");
    assert_eq!((init.params[2], init.params[3]), (639.5, 359.5));
    assert!(init.poses[0].is_some());
    assert!(init.report.to_string().contains("sweep of the line RMS"));
    // The bundle adjustment starts from it; the view observes f weakly, and the refinement
    // says so instead of giving a confident wrong answer.
    let refined = refine_camera(
        std::slice::from_ref(&obs),
        CameraModelKind::PinholeNone,
        &init,
        &RefineOptions {
            sigma_px: 4.0,
            fixed_intrinsics: vec![2, 3],
            ..RefineOptions::default()
        },
    )
    .expect("refines");
    let cov = refined.covariance.as_ref().expect("a covariance");
    for i in 0..2 {
        let z = (refined.params[i] - f).abs() / cov[(i, i)].sqrt();
        assert!(z < 3.0, "{} ± {}", refined.params[i], cov[(i, i)].sqrt());
        assert!(cov[(i, i)].sqrt() > 0.5 * f, "σ {}", cov[(i, i)].sqrt());
    }
    let text = refined.warnings.first().expect("a weak-intrinsics warning");
    assert!(
        text.contains("weakly observed (σ fx = ")
            && text.contains("σ fy = ")
            && text.contains("px of image displacement"),
        "{text}"
    );
}

#[test]
fn one_fronto_parallel_view_is_an_error_that_says_why_the_conic_and_the_sweep_failed() {
    // Facing the camera, every focal length fits the lines exactly: nothing bounds f.
    let mut rng = SplitMix64(670);
    let facing = SE3::from_parts(SO3::exp(&Vector3::zeros()), Vector3::new(0.0, 0.0, 2.0));
    let obs = random_view_at(&mut rng, &k_true(), true, 25, &facing).observe(0.0, &mut rng);
    let err = init_camera(&[obs], true, RESOLUTION, CameraModelKind::PinholeNone)
        .expect_err("f is not bounded");
    let msg = err.to_string();
    assert!(
        msg.contains("image of the absolute conic")
            && msg.contains("focal sweep of")
            && msg.contains("does not rise by 3σ")
            && msg.contains("too little perspective to bound the focal length"),
        "{msg}"
    );
}

/// Medians of the rotation error (deg) and translation error (% of the target origin's
/// distance) after the bundle adjustment, over `trials` single views of LECalib's protocol
/// with the seed code's uniform `[0, b]` noise: the paper's non-planar generator at the
/// issue's scale (1–3 m), or the tilted planar view with the principal point held at the
/// image centre.
fn seed_protocol_medians(planar: bool, b_px: f64, trials: usize, seed: u64) -> [f64; 2] {
    let k = k_true();
    let mut rng = SplitMix64(seed);
    let (mut rot, mut tr) = (Vec::new(), Vec::new());
    for _ in 0..trials {
        let scene = if planar {
            random_view(&mut rng, &k, true, 25)
        } else {
            line_scene::paper_view(&mut rng, &k, RESOLUTION, [1.0, 3.0], 25)
        };
        let views = [scene.observe_uniform(b_px, &mut rng)];
        let init = init_camera(&views, planar, RESOLUTION, CameraModelKind::PinholeNone)
            .expect("every protocol view initialises");
        let options = RefineOptions {
            sigma_px: b_px,
            fixed_intrinsics: if planar { vec![2, 3] } else { Vec::new() },
            ..RefineOptions::default()
        };
        let refined = refine_camera(&views, CameraModelKind::PinholeNone, &init, &options)
            .expect("every protocol view refines");
        let t = refined.poses[0].expect("the view stays posed");
        rot.push(rotation_error_deg(&scene.t_cam_target, &t));
        tr.push(100.0 * translation_error(&scene.t_cam_target, &t));
    }
    [median(rot), median(tr)]
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

#[test]
fn the_seed_protocol_at_the_seed_noise_is_within_half_the_seed_errors() {
    // Issue 7, accuracy 1: half of the seed's errors (0.05° + 0.49°·b and 1 %·b, its ranges
    // interpolated) after refinement. `cargo run --release --example line_protocol` prints
    // the whole table; here as there 1000 trials per cell. Over 8 other seeds the planar
    // translation medians spread by ±6–7 % and stay 1.10× or more below the goal; with 300
    // trials one cell of this seed sat 4 % above it, so fewer trials do not make a test.
    for planar in [false, true] {
        for (i, b) in [1.0, 3.0, 5.0].into_iter().enumerate() {
            let [rot, tr] = seed_protocol_medians(planar, b, 1000, 0x5EED_0000 + i as u64);
            let (goal_rot, goal_tr) = (0.5 * (0.05 + 0.49 * b), 0.5 * b);
            assert!(
                rot <= goal_rot && tr <= goal_tr,
                "planar {planar}, b = {b} px: {rot:.3}° / {tr:.3} % against {goal_rot:.3}° / {goal_tr:.2} %"
            );
        }
    }
}
