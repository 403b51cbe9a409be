//! End to end on ray-cast scans: target faces and edge points extracted from the lidar scans,
//! paired with the target's faces and edges whose poses the camera side provides, stacked as
//! `PoseTerms`, solved without an initial guess by the certified SDP, and refined by
//! Levenberg–Marquardt over the point-to-plane and point-to-line factors. The known
//! `T_cam_lidar` must be recovered within bounds from the noise.

mod lidar_common;

use lidar_common::*;
use nalgebra::{DMatrix, Matrix3, Matrix6, Vector3, Vector6};
use rigcal::geometry::{LieGroup, Manifold, SE3, SO3};
use rigcal::graph::factors::{LidarToTarget, PointToLineFactor, PointToPlaneFactor};
use rigcal::graph::{Factor, Key, Values};
use rigcal::init::{CertificateStatus, PoseTerms, solve_pose_sdp};

/// Edge points sit up to one ring spacing inside the true edge: weight them as σ = 3 cm.
const SIGMA_EDGE: f64 = 0.03;

fn truth() -> SE3 {
    // lidar x forward, y left, z up → camera z forward, x right, y down, plus a small tilt
    let axes = Matrix3::new(0.0, -1.0, 0.0, 0.0, 0.0, -1.0, 1.0, 0.0, 0.0);
    let r = SO3::from_matrix(&axes)
        .expect("a rotation")
        .compose(&SO3::from_rpy_deg([2.0, -1.5, 3.0]));
    SE3::from_parts(r, Vector3::new(0.05, -0.12, 0.08))
}

/// The target-frame face `(n, d)` a lidar face pairs with: its normal axis, on the side that
/// faces the camera (`c_t`: the camera centre in the target frame).
fn target_face(axis: usize, c_t: &Vector3<f64>) -> (Vector3<f64>, f64) {
    let sign = if c_t[axis] >= 0.0 { 1.0 } else { -1.0 };
    (Vector3::ith(axis, sign), -0.5 * TARGET_SIZE[axis])
}

/// A point-to-line pairing: view, lidar point, a point of the target edge and its direction.
type EdgeTerm = (u32, Vector3<f64>, Vector3<f64>, Vector3<f64>);

/// One view: the lidar points with their target-frame planes and lines.
struct ViewTerms {
    t_cam_target: SE3,
    planes: Vec<(Vector3<f64>, Vector3<f64>, f64)>,
    edges: Vec<Vector3<f64>>,
}

/// `(Σ r²/σ², H, g)` of the factors, over the lidar extrinsic only.
fn normal_equations(
    factors: &[(Box<dyn Factor>, f64)],
    values: &Values,
) -> (f64, Matrix6<f64>, Vector6<f64>) {
    let mut cost = 0.0;
    let mut h = Matrix6::zeros();
    let mut g = Vector6::zeros();
    for (f, sigma) in factors {
        let m = f.residual_dim();
        let mut r = vec![0.0; m];
        let mut jac: Vec<DMatrix<f64>> = f.keys().iter().map(|_| DMatrix::zeros(m, 6)).collect();
        f.evaluate(values, &mut r, Some(&mut jac))
            .expect("factor evaluates");
        let w = 1.0 / (sigma * sigma);
        let j = &jac[0]; // keys: [lidar extrinsic, target pose]
        for a in 0..m {
            cost += w * r[a] * r[a];
            let row = Vector6::from_fn(|c, _| j[(a, c)]);
            h += w * row * row.transpose();
            g += w * row * r[a];
        }
    }
    (cost, h, g)
}

/// Levenberg–Marquardt on the lidar extrinsic, target poses held at the camera's estimate.
fn refine(factors: &[(Box<dyn Factor>, f64)], values: &mut Values) -> (f64, Matrix6<f64>, usize) {
    let key = Key::extrinsic("lidar");
    let mut lambda = 1e-4;
    let (mut cost, mut h, mut g) = normal_equations(factors, values);
    let mut iterations = 0;
    for _ in 0..50 {
        iterations += 1;
        let mut damped = h;
        for i in 0..6 {
            damped[(i, i)] *= 1.0 + lambda;
        }
        let Some(chol) = damped.cholesky() else {
            lambda *= 10.0;
            continue;
        };
        let delta = -chol.solve(&g);
        let mut trial = values.clone();
        trial.retract_in_place(&key, delta.as_slice());
        let (c, h2, g2) = normal_equations(factors, &trial);
        if c < cost {
            let done = (cost - c) < 1e-12 * cost;
            *values = trial;
            (cost, h, g) = (c, h2, g2);
            lambda = (lambda * 0.1).max(1e-12);
            if done || delta.norm() < 1e-12 {
                break;
            }
        } else {
            lambda *= 10.0;
            if lambda > 1e12 {
                break;
            }
        }
    }
    (cost, h, iterations)
}

fn errors(estimate: &SE3, truth: &SE3) -> (f64, f64) {
    let e = estimate.inverse().compose(truth);
    (
        e.rotation().angle().to_degrees(),
        (estimate.translation() - truth.translation()).norm(),
    )
}

#[test]
fn faces_and_edges_through_the_certified_sdp_and_lm_recover_t_cam_lidar() {
    let t_cam_lidar = truth();
    // four of the five poses keep the debug-build test under 5 s
    let views: Vec<ViewTerms> = target_poses()[..4]
        .iter()
        .enumerate()
        .map(|(v, t_lidar_target)| {
            let ex = extract(t_lidar_target, SIGMA, 300 + v as u64);
            let t_cam_target = t_cam_lidar.compose(t_lidar_target);
            let c_t = t_cam_target.inverse_act(&Vector3::zeros());
            let mut planes = vec![];
            for f in &ex.faces {
                let (n, d) = target_face(f.normal_axis, &c_t);
                for &i in &f.indices {
                    planes.push((ex.points[i as usize], n, d));
                }
            }
            let edges = ex
                .edges
                .iter()
                .map(|e| ex.points[e.index as usize])
                .collect();
            ViewTerms {
                t_cam_target,
                planes,
                edges,
            }
        })
        .collect();

    // 1. planes only, no initial guess
    let plane_terms = |weight: f64| {
        let mut terms = PoseTerms::new();
        for view in &views {
            let (r, t) = (
                view.t_cam_target.rotation(),
                view.t_cam_target.translation(),
            );
            for (p, n, d) in &view.planes {
                let n_c = r.act(n);
                terms.add_point_to_plane(p, &n_c, d - n_c.dot(t), weight);
            }
        }
        terms
    };
    let mut terms = plane_terms(1.0 / (SIGMA * SIGMA));
    let sdp = solve_pose_sdp(&terms).expect("the SDP solves");
    assert_eq!(
        sdp.certificate.status,
        CertificateStatus::CertifiedGlobalOptimum,
        "{}",
        sdp.certificate
    );
    let planes_only = SE3::from_parts(SO3::from_rotation(&sdp.rotation), sdp.translation);
    let (rot0, trans0) = errors(&planes_only, &t_cam_lidar);

    // 2. edge points paired with the nearest box edge under the planes-only estimate
    let mut line_count = 0;
    let mut lines: Vec<EdgeTerm> = vec![];
    for (v, view) in views.iter().enumerate() {
        let model = box_edges(&SE3::identity(), &TARGET_SIZE);
        for p in &view.edges {
            let q_t = view.t_cam_target.inverse_act(&planes_only.act(p));
            let (best, dist) = model
                .iter()
                .enumerate()
                .map(|(k, (a, b))| (k, segment_distance(&q_t, a, b)))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .expect("12 edges");
            if dist < 0.08 {
                let (a, b) = model[best];
                lines.push((v as u32, *p, a, b - a));
                let (r, t) = (
                    view.t_cam_target.rotation(),
                    view.t_cam_target.translation(),
                );
                terms.add_point_to_line(
                    p,
                    &(r.act(&a) + t),
                    &r.act(&(b - a)),
                    1.0 / (SIGMA_EDGE * SIGMA_EDGE),
                );
                line_count += 1;
            }
        }
    }
    assert!(line_count >= 100, "{line_count} edge terms");
    let sdp = solve_pose_sdp(&terms).expect("the SDP solves");
    assert_eq!(
        sdp.certificate.status,
        CertificateStatus::CertifiedGlobalOptimum,
        "{}",
        sdp.certificate
    );
    let init = SE3::from_parts(SO3::from_rotation(&sdp.rotation), sdp.translation);

    // 3. LM over the factors, from the SDP and from a start 3° and 10 cm off
    let mut factors: Vec<(Box<dyn Factor>, f64)> = vec![];
    for (v, view) in views.iter().enumerate() {
        for (p, n, d) in &view.planes {
            let chain = LidarToTarget::via_reference(Some("lidar"), v as u32);
            factors.push((
                Box::new(PointToPlaneFactor::new(*p, *n, *d, chain).expect("valid")),
                SIGMA,
            ));
        }
    }
    for (v, p, c, u) in &lines {
        let chain = LidarToTarget::via_reference(Some("lidar"), *v);
        factors.push((
            Box::new(PointToLineFactor::new(*p, *c, *u, chain).expect("valid")),
            SIGMA_EDGE,
        ));
    }
    let mut values = Values::new();
    for (v, view) in views.iter().enumerate() {
        values.insert(Key::TargetPose(v as u32), view.t_cam_target);
    }
    let start_far = init.retract(&[0.1, -0.05, 0.05, 0.03, -0.03, 0.03]);
    let mut results = vec![];
    for start in [init, start_far] {
        values.insert(Key::extrinsic("lidar"), start);
        let (cost, h, iterations) = refine(&factors, &mut values);
        let est = *values
            .get::<SE3>(&Key::extrinsic("lidar"))
            .expect("set above");
        results.push((est, cost, h, iterations));
    }
    let (est, cost, h, iterations) = results[0];
    let (rot, trans) = errors(&est, &t_cam_lidar);
    // the factors and PoseTerms are the same cost: LM from the SDP stays at its optimum
    let (rot_sdp, trans_sdp) = errors(&init, &est);
    eprintln!(
        "planes only: {rot0:.4}° {:.2} mm; SDP planes+edges → LM ({iterations} it): {rot:.4}° {:.2} mm, cost {cost:.1} ({} terms); SDP vs LM {rot_sdp:.2e}° {:.2e} m",
        trans0 * 1e3,
        trans * 1e3,
        factors.len(),
        trans_sdp
    );
    assert!(
        (cost - sdp.cost).abs() <= 1e-6 * sdp.cost,
        "LM cost {cost} vs SDP cost {}",
        sdp.cost
    );
    assert!(
        rot_sdp < 1e-4 && trans_sdp < 1e-6,
        "LM moved off the certified optimum"
    );
    // from 3° and 12 cm off, LM reaches the same optimum
    let (far, far_cost, _, far_it) = results[1];
    let (rot_far, trans_far) = errors(&far, &est);
    assert!(
        rot_far < 1e-5 && trans_far < 1e-7,
        "from the far start: {rot_far}° {trans_far} m after {far_it} iterations"
    );
    assert!((far_cost - cost).abs() <= 1e-9 * cost);

    // error against the truth within the Cramér–Rao bound (H⁻¹ with weights 1/σ²; range noise
    // along the ray is at most σ across a face, so H understates the information):
    // χ²₆ at 99.9 % is 22.5
    let e = est.local(&t_cam_lidar);
    let e = Vector6::from_column_slice(e.as_slice());
    let mahalanobis = (e.transpose() * h * e)[0];
    let cov = h.try_inverse().expect("information is positive definite");
    let sigma_t = (cov[(0, 0)] + cov[(1, 1)] + cov[(2, 2)]).sqrt();
    let sigma_r = (cov[(3, 3)] + cov[(4, 4)] + cov[(5, 5)])
        .sqrt()
        .to_degrees();
    eprintln!(
        "error² in information units {mahalanobis:.2}; CRB σ: {sigma_r:.4}°, {:.3} mm",
        sigma_t * 1e3
    );
    assert!(
        mahalanobis < 22.5,
        "error {e:?} is {mahalanobis:.1} in χ² units"
    );
    assert!(
        rot < 3.0 * sigma_r && trans < 3.0 * sigma_t,
        "{rot}° {trans} m"
    );
}
