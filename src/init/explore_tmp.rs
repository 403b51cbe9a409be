use nalgebra::{DVector, Matrix3, Vector2, Vector3};
use super::*;
use crate::geometry::camera::CameraModelKind;
use crate::geometry::{SE3, SO3};
use crate::rng::SplitMix64;
use crate::solve::{observability, ObservabilityOptions};

fn views_of(model: &[[Vector3<f64>; 2]], k: &Matrix3<f64>, poses: &[SE3], sigma: f64, rng: &mut SplitMix64) -> Vec<Vec<LineObservation>> {
    poses.iter().map(|t| model.iter().map(|m| {
        let pts = (0..10).map(|i| {
            let s = i as f64 / 9.0;
            let x = m[0] * (1.0 - s) + m[1] * s;
            let p = k * t.act(&x);
            p.xy() / p.z + Vector2::new(rng.normal(), rng.normal()) * sigma
        }).collect();
        LineObservation::new(m[0], m[1], pts)
    }).collect()).collect()
}

#[test]
fn explore_parallel() {
    let mut rng = SplitMix64(21);
    let k = Matrix3::new(900.0, 0.0, 645.0, 0.0, 905.0, 352.0, 0.0, 0.0, 1.0);
    // Vertical stripes: lines along target y at various x and z.
    let par: Vec<[Vector3<f64>; 2]> = (0..8).map(|i| {
        let x = -0.35 + 0.1 * i as f64;
        let z = 0.05 * (i % 3) as f64;
        [Vector3::new(x, -0.3, z), Vector3::new(x, 0.3, z)]
    }).collect();
    let mut general = par.clone();
    for i in 0..4 { let y = -0.3 + 0.2 * i as f64; general.push([Vector3::new(-0.35, y, 0.0), Vector3::new(0.35, y, 0.0)]); }
    let poses: Vec<SE3> = (0..5).map(|_| SE3::from_parts(
        SO3::exp(&Vector3::new(rng.uniform(-0.4, 0.4), rng.uniform(-0.4, 0.4), rng.uniform(-0.1, 0.1))),
        Vector3::new(rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), rng.uniform(1.2, 2.0)))).collect();
    for (name, model) in [("parallel", &par), ("general", &general)] {
        let views = views_of(model, &k, &poses, 0.5, &mut rng);
        let kind = CameraModelKind::PinholeNone;
        let init = CameraInit { params: DVector::from_vec(vec![918.0, 890.0, 650.0, 345.0]), poses: poses.iter().map(|p| Some(*p)).collect(),
            report: CameraInitReport { method: IntrinsicsMethod::DltMedian { views: 0, max_abs_skew: 0.0 }, views: vec![] } };
        let r = refine_camera(&views, kind, &init, &RefineOptions { sigma_px: 0.5, ..Default::default() }).unwrap();
        eprintln!("{name}: params {:?} term {} iters {}", r.params.as_slice(), r.summary.termination, r.summary.iterations.len());
        match &r.covariance { Ok(c) => eprintln!("  sigma {:?}", (0..4).map(|i| c[(i,i)].sqrt()).collect::<Vec<_>>()), Err(e) => eprintln!("  cov err {e}") }
        eprintln!("  warnings {:?}", r.warnings);
        let c = r.covariance.as_ref().unwrap();
        let s: Vec<f64> = (0..4).map(|i| c[(i,i)].sqrt()).collect();
        let mut corr = c.clone(); for i in 0..4 { for j in 0..4 { corr[(i,j)] /= s[i]*s[j]; } }
        eprintln!("  corr {corr}");
        let _ = (observability as fn(_, _) -> _, ObservabilityOptions::default());
    }
}
