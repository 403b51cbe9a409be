//! LECalib's simulation protocol for the line-based initialisation and bundle adjustment
//! (issue 7, accuracy item 1): one view of 25 model lines, 1280×720, f = 1650 px, the target
//! 1–3 m away, endpoint noise σ ∈ {0, 0.5, 1, 2, 3, 4, 5} px, 100 trials per σ.
//!
//! ```text
//! cargo run --release --example line_protocol [-- trials]
//! ```
//!
//! **The seed paper's own setup** (LECalib's released MATLAB code,
//! `github.com/Zibin6/line_based_event_camera_calib`, `simulated test/noise_test_both.m` with
//! `func/gendata_both.m`, `func/DLT_planar.m`, `func/Optim_Lines_All.m`, `func/err_both.m`;
//! read 2026-12-14): 640×480, fx = fy = 400 px, principal point at the image centre; 50
//! endpoints = 25 lines per trial, **endpoints only** (no sampled points); each endpoint a
//! pixel uniform over the whole image, back-projected to a depth **uniform in [5, 10]**
//! (non-planar) or onto the plane of a uniformly random rotation `R` with translation `t`
//! uniform in `[0, 2.5]³` (planar); the noise is `b·rand(2, n)`, i.e. **uniform in [0, b]**
//! per coordinate (mean b/2, standard deviation 0.29·b) although the figure's axis reads
//! "Gaussian image noise"; distortion `k1 = k2 = 0.1` in the data; the planar DLT takes the
//! principal point at the image centre, then the LM frees `fx, fy, cx, cy`, the pose and
//! `k1, k2` (**K is estimated, not known**); errors are the rotation angle, `|t − t̂| / |t|`
//! with `t` the target origin in the camera, `|f − f̂| / f`, and **medians** over 1000 trials.
//!
//! Where the issue fixes the protocol it wins (1280×720, f = 1650 px, target 1–3 m,
//! Gaussian σ, 100 trials); where it is silent the paper's choices are followed in the
//! scored **non-planar (paper generator)** variant: endpoints only, each endpoint's depth
//! uniform over the issue's 1–3 m (the paper's `[d_min, d_max]`), a uniformly random
//! rotation, the target origin `t` uniform in `[0, d_min/2]³` = `[0, 0.5 m]³` (the paper's
//! `min_depth/2·rand(3,1)`) so the translation error is normalised as in the paper, K
//! estimated (DLT, then BA freeing `fx, fy, cx, cy`), medians. Not followed: the paper's
//! distortion (the issue's protocol has none; endpoints alone observe it only through the
//! model) and, for the planar variants, its generator (a uniformly random plane puts part of
//! the back-projected points behind the camera — data only a projective DLT accepts), so the
//! planar variants keep the tilted-plane generator below. The **paper noise model** variant
//! repeats the paper-generator run with the paper code's uniform `[0, σ]` noise, the noise
//! under which the seed's figures were most likely produced (unscored: the issue says σ).
//!
//! Variants:
//! - **non-planar (paper generator)**: as above; scored.
//! - **non-planar, tilted generator**: 25 lines with endpoints at depths within ±25 % of the target distance;
//!   the 3×4 DLT + RQ gives `K` and the pose; the bundle adjustment frees `fx, fy, cx, cy`
//!   and the pose.
//! - **planar**: 25 lines in a plane tilted 10–45°; one view's homography has 8 degrees of
//!   freedom, so (as in the seed, "cx, cy fixed or known") the principal point is assumed at
//!   the image centre — where the truth is — and held there in the bundle adjustment.
//! - **planar, pp off by (12, −8) px**: the same with the true principal point off the image
//!   centre, to show what that assumption costs when it is wrong.
//! - **K known** (non-planar, planar): pose only, for comparison with the seed's pose errors.
//! - **3 views** (non-planar, planar): the same protocol with three views of the target, as
//!   rigcal calibrates (view 0's pose error is reported); outside the seed's protocol.
//!
//! Printed per σ: the number of failed trials and the medians of the rotation error (deg),
//! translation error (% of the distance), focal error (% , mean of fx and fy) and
//! principal-point error (px), from the linear initialisation ("lin") and after the bundle
//! adjustment ("BA"). The seed (LECalib, simulation) reports only ranges: rotation errors
//! "∼0.05° to 2.5°" and translation errors "up to 5 %" as σ goes 0 → 5 px. The `seed` column
//! interpolates those linearly, `0.05° + 0.49°·σ` and `1 %·σ`; the target is at most half of
//! it after refinement (at σ = 0, where the seed's translation figure is 0, the target is
//! exactness: both errors below 1e-6). Deterministic: every trial draws from a seeded
//! SplitMix64.
//!
//! The `z_f` column is the median over trials of `|fx − f| / σ_fx`, σ from the bundle
//! adjustment's covariance: about 0.674 when the estimator is efficient and its covariance
//! honest (with the paper's uniform noise it reads about 0.2: the BA is told σ, the noise's
//! standard deviation is 0.29 σ). What the table shows (100 trials, `cargo run --release
//! --example line_protocol`, measured 2026-12-14), BA medians at σ = 1 / 3 / 5 px:
//! - scored **non-planar, paper generator**, Gaussian σ: 0.32° / 0.99° / 1.66°, 0.89 % /
//!   2.57 % / 4.58 % — on the seed's curve, not half of it (FAIL at σ ≥ 0.5 px), with
//!   `z_f` ≈ 0.6–0.8: the errors match the covariance, so this is the Cramér–Rao limit of one
//!   view with `K` unknown at this field of view (42°×25°; the paper's 640×480 at f = 400 px
//!   sees 77°×62°), not a weakness of the solver;
//! - **paper noise model** (uniform [0, σ], the seed code's): 0.11° / 0.32° / 0.49°, 0.27 % /
//!   0.84 % / 1.15 % — PASS at every σ, 2–5× below the seed's curve. The seed's figures were
//!   most likely made under this noise, so at equal noise the refinement meets "half the
//!   seed's error"; at the issue's Gaussian σ one view cannot;
//! - **planar, pp known** (scored): about the seed's curve in rotation and 1–1.5× it in
//!   translation (FAIL); with `K` known both variants are 3–25× below the curve (PASS); three
//!   non-planar views reach about half of it (σ = 5 px: 1.06°, 2.43 %).

use nalgebra::{DVector, Matrix3, Quaternion, UnitQuaternion, Vector2, Vector3};
use rigcal::geometry::camera::CameraModelKind;
use rigcal::geometry::{SE3, SO3};
use rigcal::init::{
    CameraInit, CameraInitReport, DistortionInit, IntrinsicsMethod, LineObservation, RefineOptions,
    init_camera, pose_from_lines, refine_camera,
};
use rigcal::rng::SplitMix64;
use rigcal::testing::line_scene::{FOCAL_PX, LineScene, PRINCIPAL_POINT, RESOLUTION, random_view};

const SIGMAS: [f64; 7] = [0.0, 0.5, 1.0, 2.0, 3.0, 4.0, 5.0];
const LINES: usize = 25;

/// Errors of one estimate: rotation (deg), translation (%), focal (%), principal point (px).
#[derive(Clone, Copy)]
struct Errors([f64; 4]);

fn errors(k_true: &Matrix3<f64>, t_true: &SE3, params: &[f64], t: &SE3) -> Errors {
    let rot = t_true
        .rotation()
        .inverse()
        .compose(t.rotation())
        .angle()
        .to_degrees();
    let trans =
        100.0 * (t.translation() - t_true.translation()).norm() / t_true.translation().norm();
    let f = k_true[(0, 0)];
    let focal = 100.0 * 0.5 * ((params[0] - f).abs() + (params[1] - k_true[(1, 1)]).abs()) / f;
    let pp = ((params[2] - k_true[(0, 2)]).powi(2) + (params[3] - k_true[(1, 2)]).powi(2)).sqrt();
    Errors([rot, trans, focal, pp])
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

struct Row {
    failures: usize,
    lin: [f64; 4],
    ba: [f64; 4],
    /// Median of |fx − f| / σ_fx (BA, σ from its covariance): 0.674 for an efficient,
    /// consistent estimator.
    z_focal: f64,
}

/// How the views of a variant are drawn.
#[derive(Clone, Copy, PartialEq)]
enum Generator {
    /// [`random_view`]: the target origin 1–3 m ahead, endpoints within ±25 % of it
    /// (non-planar) or on a plane tilted 10–45°.
    Tilted,
    /// The seed paper's `gendata_both.m` on the issue's scale (module docs; non-planar only).
    Paper,
}

/// The endpoint noise of a variant.
#[derive(Clone, Copy, PartialEq)]
enum Noise {
    /// `N(0, σ²)` per coordinate (the issue).
    Gaussian,
    /// Uniform in `[0, σ]` per coordinate (the paper's code, `b·rand`).
    UniformPaper,
}

/// The seed paper's non-planar generator at the issue's scale: every endpoint a pixel
/// uniform over the image, back-projected to a depth uniform in `[D_MIN, D_MAX]`; a
/// uniformly random rotation and the target origin uniform in `[0, D_MIN/2]³`.
fn paper_view(rng: &mut SplitMix64, k: &Matrix3<f64>, num_lines: usize) -> LineScene {
    const D_MIN: f64 = 1.0;
    const D_MAX: f64 = 3.0;
    // Uniform on SO(3): a normalised 4-D Gaussian quaternion.
    let q = Quaternion::new(rng.normal(), rng.normal(), rng.normal(), rng.normal());
    let rot = SO3::from_quaternion(UnitQuaternion::from_quaternion(q));
    let t = Vector3::new(
        rng.uniform(0.0, D_MIN / 2.0),
        rng.uniform(0.0, D_MIN / 2.0),
        rng.uniform(0.0, D_MIN / 2.0),
    );
    let t_cam_target = SE3::from_parts(rot, t);
    let k_inv = k.try_inverse().expect("positive focal lengths");
    let [w, h] = RESOLUTION.map(f64::from);
    let mut endpoint = || {
        let px = Vector2::new(rng.uniform(0.0, w), rng.uniform(0.0, h));
        let d = rng.uniform(D_MIN, D_MAX);
        (px, t_cam_target.inverse_act(&(k_inv * px.push(1.0) * d)))
    };
    let mut model = Vec::with_capacity(num_lines);
    let mut endpoints_px = Vec::with_capacity(num_lines);
    for _ in 0..num_lines {
        let (pa, a) = endpoint();
        let (pb, b) = endpoint();
        model.push([a, b]);
        endpoints_px.push([pa, pb]);
    }
    LineScene {
        k: *k,
        t_cam_target,
        model,
        endpoints_px,
    }
}

/// The scene's endpoints observed under `noise` of scale `sigma`.
fn observe(
    scene: &LineScene,
    noise: Noise,
    sigma: f64,
    rng: &mut SplitMix64,
) -> Vec<LineObservation> {
    match noise {
        Noise::Gaussian => scene.observe(sigma, rng),
        Noise::UniformPaper => scene
            .model
            .iter()
            .zip(&scene.endpoints_px)
            .map(|(m, e)| {
                let points = e
                    .iter()
                    .map(|p| p + Vector2::new(rng.uniform(0.0, 1.0), rng.uniform(0.0, 1.0)) * sigma)
                    .collect();
                LineObservation::new(m[0], m[1], points)
            })
            .collect(),
    }
}

/// One variant of the protocol.
struct Variant {
    /// How the views are drawn.
    generator: Generator,
    /// The endpoint noise.
    noise: Noise,
    name: &'static str,
    planar: bool,
    pp_offset: [f64; 2],
    /// The intrinsics are given (truth): only the pose is estimated.
    k_known: bool,
    /// Counted in the PASS/FAIL verdict.
    scored: bool,
    /// Views of the target (same camera); errors are those of view 0's pose.
    views: usize,
}

fn run(variant: &Variant, sigma: f64, trials: usize, seed: u64) -> Row {
    let Variant {
        planar,
        pp_offset,
        k_known,
        views: num_views,
        generator,
        noise,
        ..
    } = *variant;
    let k = Matrix3::new(
        FOCAL_PX,
        0.0,
        PRINCIPAL_POINT[0] + pp_offset[0],
        0.0,
        FOCAL_PX,
        PRINCIPAL_POINT[1] + pp_offset[1],
        0.0,
        0.0,
        1.0,
    );
    let kind = CameraModelKind::PinholeNone;
    let mut rng = SplitMix64(seed);
    let mut lin = Vec::new();
    let mut ba = Vec::new();
    let mut z_focal = Vec::new();
    let mut failures = 0;
    for _ in 0..trials {
        let scenes: Vec<_> = (0..num_views)
            .map(|_| match generator {
                Generator::Tilted => random_view(&mut rng, &k, planar, LINES),
                Generator::Paper => paper_view(&mut rng, &k, LINES),
            })
            .collect();
        let scene = &scenes[0];
        let views: Vec<_> = scenes
            .iter()
            .map(|s| observe(s, noise, sigma, &mut rng))
            .collect();
        let init = if k_known {
            pose_from_lines(&k, &views[0], planar).map(|t| CameraInit {
                params: DVector::from_vec(vec![k[(0, 0)], k[(1, 1)], k[(0, 2)], k[(1, 2)]]),
                poses: vec![Some(t)],
                report: CameraInitReport {
                    method: IntrinsicsMethod::DltMedian {
                        views: 0,
                        max_abs_skew: 0.0,
                    },
                    distortion: DistortionInit::Zero,
                    views: Vec::new(),
                },
            })
        } else {
            init_camera(&views, planar, RESOLUTION, kind)
        };
        let Ok(init) = init else {
            failures += 1;
            continue;
        };
        let Some(t0) = init.poses[0] else {
            failures += 1;
            continue;
        };
        let options = RefineOptions {
            sigma_px: sigma.max(0.1),
            fixed_intrinsics: if k_known {
                vec![0, 1, 2, 3]
            } else if planar && num_views == 1 {
                vec![2, 3]
            } else {
                Vec::new()
            },
            ..RefineOptions::default()
        };
        let Ok(refined) = refine_camera(&views, kind, &init, &options) else {
            failures += 1;
            continue;
        };
        if init.poses.iter().any(Option::is_none) {
            failures += 1;
            continue;
        }
        let Some(t1) = refined.poses[0] else {
            failures += 1;
            continue;
        };
        if let Ok(c) = &refined.covariance
            && c[(0, 0)] > 0.0
        {
            z_focal.push((refined.params[0] - k[(0, 0)]).abs() / c[(0, 0)].sqrt());
        }
        lin.push(errors(&k, &scene.t_cam_target, init.params.as_slice(), &t0));
        ba.push(errors(
            &k,
            &scene.t_cam_target,
            refined.params.as_slice(),
            &t1,
        ));
    }
    let med = |e: &[Errors], i: usize| median(e.iter().map(|x| x.0[i]).collect());
    Row {
        failures,
        lin: std::array::from_fn(|i| med(&lin, i)),
        ba: std::array::from_fn(|i| med(&ba, i)),
        z_focal: median(z_focal),
    }
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let trials: usize = std::env::args()
        .nth(1)
        .map(|a| a.parse())
        .transpose()?
        .unwrap_or(100);
    let variants = [
        Variant {
            generator: Generator::Paper,
            noise: Noise::Gaussian,
            name: "non-planar, paper generator (depths uniform 1-3 m, random rotation, |t| as the paper; DLT + RQ; BA frees fx, fy, cx, cy)",
            planar: false,
            pp_offset: [0.0, 0.0],
            k_known: false,
            scored: true,
            views: 1,
        },
        Variant {
            generator: Generator::Paper,
            noise: Noise::UniformPaper,
            name: "non-planar, paper generator, paper noise model (uniform [0, sigma] per coordinate)",
            planar: false,
            pp_offset: [0.0, 0.0],
            k_known: false,
            scored: false,
            views: 1,
        },
        Variant {
            generator: Generator::Tilted,
            noise: Noise::Gaussian,
            name: "non-planar, tilted generator (origin 1-3 m, depths within 25 %; DLT + RQ; BA frees fx, fy, cx, cy)",
            planar: false,
            pp_offset: [0.0, 0.0],
            k_known: false,
            scored: false,
            views: 1,
        },
        Variant {
            generator: Generator::Tilted,
            noise: Noise::Gaussian,
            name: "planar (1-view IAC, pp assumed = image centre = truth; BA holds cx, cy)",
            planar: true,
            pp_offset: [0.0, 0.0],
            k_known: false,
            scored: true,
            views: 1,
        },
        Variant {
            generator: Generator::Tilted,
            noise: Noise::Gaussian,
            name: "planar, true pp off the centre by (12, -8) px (the assumption is wrong)",
            planar: true,
            pp_offset: [12.0, -8.0],
            k_known: false,
            scored: false,
            views: 1,
        },
        Variant {
            generator: Generator::Tilted,
            noise: Noise::Gaussian,
            name: "non-planar, K known (pose only: linear + Gauss-Newton, then BA)",
            planar: false,
            pp_offset: [0.0, 0.0],
            k_known: true,
            scored: false,
            views: 1,
        },
        Variant {
            generator: Generator::Tilted,
            noise: Noise::Gaussian,
            name: "planar, K known (pose only: homography + Gauss-Newton, then BA)",
            planar: true,
            pp_offset: [0.0, 0.0],
            k_known: true,
            scored: false,
            views: 1,
        },
        Variant {
            generator: Generator::Tilted,
            noise: Noise::Gaussian,
            name: "non-planar, 3 views (K from the per-view DLT median; BA frees fx, fy, cx, cy)",
            planar: false,
            pp_offset: [0.0, 0.0],
            k_known: false,
            scored: false,
            views: 3,
        },
        Variant {
            generator: Generator::Tilted,
            noise: Noise::Gaussian,
            name: "planar, 3 views (IAC, zero skew; BA frees fx, fy, cx, cy)",
            planar: true,
            pp_offset: [0.0, 0.0],
            k_known: false,
            scored: false,
            views: 3,
        },
    ];
    println!(
        "LECalib protocol: 1 view, {LINES} lines, {}x{}, f = {FOCAL_PX} px, target 1-3 m, {trials} trials per sigma; medians",
        RESOLUTION[0], RESOLUTION[1]
    );
    let mut all_pass = true;
    for (v, variant) in variants.iter().enumerate() {
        println!("\n{}", variant.name);
        println!(
            "{:>5} {:>4} | {:>8} {:>8} | {:>8} {:>8} | {:>8} {:>8} | {:>7} {:>7} | {:>5} | {:>6} {:>6} | {:>6} {:>6} | result",
            "σ px",
            "fail",
            "rot° lin",
            "BA",
            "tr% lin",
            "BA",
            "f% lin",
            "BA",
            "pp lin",
            "BA",
            "z_f",
            "seed°",
            "seed%",
            "goal°",
            "goal%"
        );
        for (si, &sigma) in SIGMAS.iter().enumerate() {
            let row = run(
                variant,
                sigma,
                trials,
                0x117E_0000 + 16 * v as u64 + si as u64,
            );
            let seed_rot = 0.05 + (2.5 - 0.05) * sigma / 5.0;
            let seed_tr = 5.0 * sigma / 5.0;
            let (goal_rot, goal_tr) = if sigma == 0.0 {
                (1e-6, 1e-6)
            } else {
                (0.5 * seed_rot, 0.5 * seed_tr)
            };
            let pass = row.failures == 0 && row.ba[0] <= goal_rot && row.ba[1] <= goal_tr;
            if variant.scored {
                all_pass &= pass;
            }
            println!(
                "{sigma:>5.1} {:>4} | {:>8.4} {:>8.4} | {:>8.4} {:>8.4} | {:>8.4} {:>8.4} | {:>7.3} {:>7.3} | {:>5.2} | {seed_rot:>6.3} {seed_tr:>6.2} | {goal_rot:>6.3} {goal_tr:>6.2} | {}",
                row.failures,
                row.lin[0],
                row.ba[0],
                row.lin[1],
                row.ba[1],
                row.lin[2],
                row.ba[2],
                row.lin[3],
                row.ba[3],
                row.z_focal,
                if pass { "PASS" } else { "FAIL" }
            );
        }
    }
    println!(
        "\nscored variants (non-planar paper generator; planar, pp known): {}",
        if all_pass {
            "every σ PASS (at most half the seed's error after refinement)"
        } else {
            "some σ FAIL"
        }
    );
    Ok(())
}
