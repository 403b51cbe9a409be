//! The line reprojection factor (LECalib's bundle adjustment residual, exact under distortion).
//!
//! **Measurement.** The observed support points `o₁ … o_k` of one detected image line
//! (*distorted* pixels, e.g. its endpoints or samples along it), the model line as two 3-D
//! points `A`, `B` in the target frame, and the camera model kind.
//!
//! **Variables** (keys in this order; the extrinsic may be absent):
//! - `Key::Intrinsics(cam)`: a `DVector<f64>` `[fx, fy, cx, cy, distortion…]`;
//! - `Key::Extrinsic(cam)`: an [`SE3`] `T_rig_cam`, the camera's pose in the rig (reference)
//!   frame — the quantity rigcal outputs. Absent for a single camera: `T_rig_cam = I`;
//! - `Key::TargetPose(view)`: an [`SE3`] `T_rig_target` at that view.
//!
//! The chain is `T_cam_target = T_rig_cam⁻¹ · T_rig_target`, the model line in the camera frame
//! is `A_c + s D_c` with `A_c = T_cam_target A`, `D_c = R_cam_target (B − A)`, and its image is
//! the curve `q(s) = π(A_c + s D_c)` through the camera with distortion.
//!
//! **Residual** (one per observed point, pixels): the signed distance of `o_i` to that curve,
//!
//! $$ r_i = n_i^\top \big(o_i - q(s_i^*)\big), \qquad s_i^* = \arg\min_s \|o_i - q(s)\|^2 $$
//!
//! with `n_i` the unit normal of the curve at the foot (see
//! [`crate::geometry::line_image`]). Sign: without distortion `r_i = l·õ_i / √(a² + b²)`
//! exactly, with `l = (a, b, c) = K_L (A_c × D_c)` the Plücker image of the line oriented
//! `A → B` (tested); distortion keeps that orientation. This is the seed's `l·p / √(a²+b²)` generalised to a
//! distorted image: where the seed measures the distance of the distorted point to a straight
//! reprojected line, here the reprojected line is distorted too, so the residual is exactly the
//! pixel distance in the image where the noise lives, and is zero iff the observation lies on
//! the image of the model line — for any distortion. (Undistorting the observation instead
//! would measure distances in the ideal pinhole image, stretching the noise near the edges.)
//!
//! **Jacobians** (envelope theorem, `∂r/∂θ = −nᵀ ∂q/∂θ` at fixed `s*`), with
//! `P_t = A + s*(B − A)` (target frame), `P_c = T_cam_target P_t`, `J_p = ∂π/∂P_c`:
//!
//! $$ \frac{\partial r}{\partial k} = -n^\top \frac{\partial \pi}{\partial k},\quad
//!    \frac{\partial r}{\partial \xi_{target}} = -n^\top J_p\, R_{cam,target}\,[\,I,\; -P_t^\wedge\,],\quad
//!    \frac{\partial r}{\partial \xi_{cam}} = -n^\top J_p\,[\,-I,\; P_c^\wedge\,] $$
//!
//! for right perturbations `T ⊕ ξ = T·exp(ξ)`, `ξ = [ρ; φ]`. The evaluation allocates nothing.

use nalgebra::{DMatrix, DVector, Matrix3, Matrix3x6, Vector2, Vector3};

use crate::geometry::camera::CameraModelKind;
use crate::geometry::line_image::closest_point_on_line_image;
use crate::geometry::{SE3, hat};
use crate::graph::{Factor, FactorError, Key, Values};

/// Why a line reprojection factor could not be built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LineFactorError {
    /// The two model points coincide or are not finite.
    #[error("model line endpoints {a:?} and {b:?} do not define a line")]
    DegenerateModelLine {
        /// First endpoint, target frame (m).
        a: [f64; 3],
        /// Second endpoint, target frame (m).
        b: [f64; 3],
    },
    /// There are no observed points.
    #[error("a line observation needs at least one observed point, got none")]
    NoObservations,
    /// An observed point is not finite.
    #[error("observed point {index} is not finite: ({u}, {v})")]
    NonFiniteObservation {
        /// Its index.
        index: usize,
        /// Its u coordinate.
        u: f64,
        /// Its v coordinate.
        v: f64,
    },
}

/// Residuals of the observed points of one image line against the image of one model line.
/// See the module docs for the formulas.
#[derive(Clone, Debug)]
pub struct LineReprojectionFactor {
    model: CameraModelKind,
    keys: Vec<Key>,
    has_extrinsic: bool,
    a: Vector3<f64>,
    b: Vector3<f64>,
    observed: Vec<Vector2<f64>>,
}

impl LineReprojectionFactor {
    /// A factor for `observed` (distorted pixels) of the model line `line_target = [A, B]`
    /// (target frame, metres), seen by a camera of kind `model` whose intrinsics are the
    /// variable `intrinsics`, mounted at `extrinsic` (`T_rig_cam`; `None` for a single camera,
    /// meaning identity), at the target pose `target_pose` (`T_rig_target`).
    pub fn new(
        model: CameraModelKind,
        intrinsics: Key,
        extrinsic: Option<Key>,
        target_pose: Key,
        line_target: [Vector3<f64>; 2],
        observed: Vec<Vector2<f64>>,
    ) -> Result<Self, LineFactorError> {
        let [a, b] = line_target;
        let len = (b - a).norm();
        if !(len.is_finite() && len > 0.0 && a.iter().all(|v| v.is_finite())) {
            return Err(LineFactorError::DegenerateModelLine {
                a: a.into(),
                b: b.into(),
            });
        }
        if observed.is_empty() {
            return Err(LineFactorError::NoObservations);
        }
        if let Some((index, o)) = observed
            .iter()
            .enumerate()
            .find(|(_, o)| !(o.x.is_finite() && o.y.is_finite()))
        {
            return Err(LineFactorError::NonFiniteObservation {
                index,
                u: o.x,
                v: o.y,
            });
        }
        let has_extrinsic = extrinsic.is_some();
        let mut keys = vec![intrinsics];
        keys.extend(extrinsic);
        keys.push(target_pose);
        Ok(LineReprojectionFactor {
            model,
            keys,
            has_extrinsic,
            a,
            b,
            observed,
        })
    }

    /// The camera model kind the intrinsics vector is interpreted with.
    pub fn camera_model(&self) -> CameraModelKind {
        self.model
    }

    /// The model line `[A, B]`, target frame.
    pub fn model_line(&self) -> [Vector3<f64>; 2] {
        [self.a, self.b]
    }

    /// The observed points (distorted pixels).
    pub fn observed(&self) -> &[Vector2<f64>] {
        &self.observed
    }

    /// The intrinsics key.
    pub fn intrinsics_key(&self) -> &Key {
        &self.keys[0]
    }

    /// The extrinsic key (`T_rig_cam`), when the camera is not the rig frame.
    pub fn extrinsic_key(&self) -> Option<&Key> {
        self.has_extrinsic.then(|| &self.keys[1])
    }

    /// The target pose key (`T_rig_target`).
    pub fn target_pose_key(&self) -> &Key {
        &self.keys[self.keys.len() - 1]
    }
}

impl Factor for LineReprojectionFactor {
    fn keys(&self) -> &[Key] {
        &self.keys
    }

    fn residual_dim(&self) -> usize {
        self.observed.len()
    }

    fn evaluate(
        &self,
        values: &Values,
        residual: &mut [f64],
        jacobians: Option<&mut [DMatrix<f64>]>,
    ) -> Result<(), FactorError> {
        let intrinsics = values.get::<DVector<f64>>(self.intrinsics_key())?;
        let camera = self
            .model
            .build(intrinsics.as_slice())
            .map_err(|e| FactorError::Undefined(format!("{}: {e}", self.intrinsics_key())))?;
        let t_rig_cam = match self.extrinsic_key() {
            Some(k) => *values.get::<SE3>(k)?,
            None => SE3::IDENTITY,
        };
        let t_rig_target = values.get::<SE3>(self.target_pose_key())?;
        let t_cam_target = t_rig_cam.inverse().compose(t_rig_target);
        let r_ct = t_cam_target.rotation().matrix();
        let a_c = t_cam_target.act(&self.a);
        let dir_t = self.b - self.a;
        let d_c = r_ct * dir_t;

        let n_intr = self.model.num_params();
        debug_assert_eq!(
            residual.len(),
            self.observed.len(),
            "residual sized by residual_dim"
        );
        let mut jacobians = jacobians;
        if let Some(jac) = jacobians.as_deref() {
            debug_assert_eq!(jac.len(), self.keys.len(), "one Jacobian block per key");
            debug_assert!(
                jac[0].ncols() == n_intr && jac.iter().all(|j| j.nrows() == residual.len())
            );
        }
        for (i, o) in self.observed.iter().enumerate() {
            let foot = closest_point_on_line_image(&camera, &a_c, &d_c, o).map_err(|e| {
                FactorError::Undefined(format!(
                    "line reprojection ({}, observed point {i} at ({}, {})): {e}",
                    self.target_pose_key(),
                    o.x,
                    o.y
                ))
            })?;
            residual[i] = foot.distance;
            let Some(jac) = jacobians.as_deref_mut() else {
                continue;
            };
            // −nᵀ ∂π/∂P_c (1×3) and −nᵀ ∂π/∂k (1×N).
            let neg_n = -foot.normal.transpose();
            let g_point = neg_n * foot.projection.d_point;
            let g_intr = neg_n * foot.projection.d_intrinsics;
            for c in 0..n_intr {
                jac[0][(i, c)] = g_intr[c];
            }
            let p_t = self.a + dir_t * foot.s;
            let mut d_target = Matrix3x6::zeros();
            d_target.fixed_view_mut::<3, 3>(0, 0).copy_from(&r_ct);
            d_target
                .fixed_view_mut::<3, 3>(0, 3)
                .copy_from(&(-r_ct * hat(&p_t)));
            let g_target = g_point * d_target;
            let last = jac.len() - 1;
            for c in 0..6 {
                jac[last][(i, c)] = g_target[c];
            }
            if self.has_extrinsic {
                let mut d_cam = Matrix3x6::zeros();
                d_cam
                    .fixed_view_mut::<3, 3>(0, 0)
                    .copy_from(&(-Matrix3::identity()));
                d_cam
                    .fixed_view_mut::<3, 3>(0, 3)
                    .copy_from(&hat(&foot.point));
                let g_cam = g_point * d_cam;
                for c in 0..6 {
                    jac[1][(i, c)] = g_cam[c];
                }
            }
        }
        Ok(())
    }

    fn kind(&self) -> &'static str {
        "line reprojection"
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::camera::CameraModel;
    use crate::geometry::camera::camera_tests::SplitMix;
    use nalgebra::Vector6;

    struct Setup {
        values: Values,
        factor: LineReprojectionFactor,
    }

    fn intrinsics_for(kind: CameraModelKind) -> Vec<f64> {
        match kind {
            CameraModelKind::PinholeRadtan => {
                vec![
                    1650.0, 1645.0, 640.3, 359.2, -0.12, 0.05, 1e-3, -5e-4, -0.01,
                ]
            }
            CameraModelKind::PinholeEqui => {
                vec![900.0, 901.0, 640.5, 360.2, -0.02, 0.005, -0.004, 0.001]
            }
            CameraModelKind::PinholeNone => vec![1650.0, 1640.0, 639.5, 359.5],
        }
    }

    /// A random but well-posed configuration: the target about 2–4 m in front of the camera,
    /// observations on the distorted image of the model line plus up to ±2 px of offset.
    fn random_setup(rng: &mut SplitMix, kind: CameraModelKind, with_extrinsic: bool) -> Setup {
        let t_rig_cam = if with_extrinsic {
            SE3::exp(&Vector6::from_fn(|i, _| {
                if i < 3 {
                    rng.uniform(-0.3, 0.3)
                } else {
                    rng.uniform(-0.4, 0.4)
                }
            }))
        } else {
            SE3::IDENTITY
        };
        // Target pose: in front of the camera, rotated.
        let t_cam_target = SE3::from_parts(
            SE3::exp(&Vector6::new(
                0.0,
                0.0,
                0.0,
                rng.uniform(-0.5, 0.5),
                rng.uniform(-0.5, 0.5),
                rng.uniform(-3.0, 3.0),
            ))
            .rotation()
            .to_owned(),
            Vector3::new(
                rng.uniform(-0.3, 0.3),
                rng.uniform(-0.2, 0.2),
                rng.uniform(2.0, 4.0),
            ),
        );
        let t_rig_target = t_rig_cam.compose(&t_cam_target);
        let a = Vector3::new(
            rng.uniform(-0.4, 0.4),
            rng.uniform(-0.3, 0.3),
            rng.uniform(-0.2, 0.2),
        );
        let b = Vector3::new(
            rng.uniform(-0.4, 0.4),
            rng.uniform(-0.3, 0.3),
            rng.uniform(-0.2, 0.2),
        );
        let params = intrinsics_for(kind);
        let camera = kind.build(&params).expect("valid");
        let observed: Vec<Vector2<f64>> = (0..4)
            .map(|_| {
                let s = rng.uniform(-0.2, 1.2);
                let p = t_cam_target.act(&(a + (b - a) * s));
                camera.project(&p).expect("front")
                    + Vector2::new(rng.uniform(-2.0, 2.0), rng.uniform(-2.0, 2.0))
            })
            .collect();
        let mut values = Values::new();
        let cam_key = Key::intrinsics("cam0");
        values.insert(cam_key.clone(), DVector::from_vec(params));
        let extrinsic = with_extrinsic.then(|| {
            values.insert(Key::extrinsic("cam0"), t_rig_cam);
            Key::extrinsic("cam0")
        });
        values.insert(Key::TargetPose(3), t_rig_target);
        let factor = LineReprojectionFactor::new(
            kind,
            cam_key,
            extrinsic,
            Key::TargetPose(3),
            [a, b],
            observed,
        )
        .expect("valid factor");
        Setup { values, factor }
    }

    fn evaluate(
        f: &LineReprojectionFactor,
        values: &Values,
        jac: bool,
    ) -> (DVector<f64>, Vec<DMatrix<f64>>) {
        let mut r = DVector::zeros(f.residual_dim());
        let mut js: Vec<DMatrix<f64>> = f
            .keys()
            .iter()
            .map(|k| {
                DMatrix::from_element(
                    f.residual_dim(),
                    values.get_dyn(k).expect("present").tangent_dim(),
                    f64::NAN,
                )
            })
            .collect();
        f.evaluate(values, r.as_mut_slice(), jac.then_some(js.as_mut_slice()))
            .expect("defined");
        (r, js)
    }

    #[test]
    fn jacobians_match_central_differences() {
        let mut rng = SplitMix(0xFAC7);
        for kind in CameraModelKind::ALL {
            for with_extrinsic in [true, false] {
                for _ in 0..15 {
                    let s = random_setup(&mut rng, kind, with_extrinsic);
                    let (r0, js) = evaluate(&s.factor, &s.values, true);
                    let (r_plain, _) = evaluate(&s.factor, &s.values, false);
                    assert_eq!(r0, r_plain);
                    for (ki, key) in s.factor.keys().iter().enumerate() {
                        let dim = s.values.get_dyn(key).expect("present").tangent_dim();
                        for c in 0..dim {
                            let h = 1e-6
                                * if matches!(key, Key::Intrinsics(_)) {
                                    s.values.get::<DVector<f64>>(key).expect("vector")[c]
                                        .abs()
                                        .max(1.0)
                                } else {
                                    1.0
                                };
                            let mut delta = vec![0.0; dim];
                            delta[c] = h;
                            let mut vp = s.values.clone();
                            vp.retract_in_place(key, &delta);
                            delta[c] = -h;
                            let mut vm = s.values.clone();
                            vm.retract_in_place(key, &delta);
                            let (rp, _) = evaluate(&s.factor, &vp, false);
                            let (rm, _) = evaluate(&s.factor, &vm, false);
                            let num = (rp - rm) / (2.0 * h);
                            let ana = js[ki].column(c);
                            let err = (&num - ana).abs().max();
                            let tol = 1e-5 * ana.abs().max().max(1.0);
                            assert!(
                                err < tol,
                                "{kind} {key} column {c}: analytic {ana} numeric {num}"
                            );
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn residual_is_zero_on_the_distorted_line_image_and_signed() {
        let mut rng = SplitMix(99);
        let s = random_setup(&mut rng, CameraModelKind::PinholeRadtan, true);
        let [a, b] = s.factor.model_line();
        let cam = CameraModelKind::PinholeRadtan
            .build(
                s.values
                    .get::<DVector<f64>>(s.factor.intrinsics_key())
                    .expect("vector")
                    .as_slice(),
            )
            .expect("valid");
        let t_ct = s
            .values
            .get::<SE3>(&Key::extrinsic("cam0"))
            .expect("pose")
            .inverse()
            .compose(s.values.get::<SE3>(&Key::TargetPose(3)).expect("pose"));
        // Observations exactly on the curve, including beyond the endpoints.
        let on: Vec<Vector2<f64>> = [-0.5, 0.0, 0.5, 1.0, 1.5]
            .iter()
            .map(|&t| cam.project(&t_ct.act(&(a + (b - a) * t))).expect("front"))
            .collect();
        // And the same points pushed 1.5 px along the normal, to both sides.
        let mid = cam.project(&t_ct.act(&(a + (b - a) * 0.5))).expect("front");
        let ahead = cam
            .project(&t_ct.act(&(a + (b - a) * 0.5001)))
            .expect("front");
        let tangent = (ahead - mid).normalize();
        let normal = Vector2::new(-tangent.y, tangent.x);
        let mut obs = on.clone();
        obs.push(mid + normal * 1.5);
        obs.push(mid - normal * 1.5);
        let f = LineReprojectionFactor::new(
            CameraModelKind::PinholeRadtan,
            Key::intrinsics("cam0"),
            Some(Key::extrinsic("cam0")),
            Key::TargetPose(3),
            [a, b],
            obs,
        )
        .expect("valid");
        let (r, _) = evaluate(&f, &s.values, false);
        for i in 0..on.len() {
            assert!(r[i].abs() < 1e-8, "on-curve residual {i} = {}", r[i]);
        }
        assert!((r[5] - 1.5).abs() < 1e-5, "{}", r[5]);
        assert!((r[6] + 1.5).abs() < 1e-5, "{}", r[6]);
    }

    /// Without distortion the residual is the seed's `l·p / √(a² + b²)` with the Plücker
    /// image line `l = K_L m` — an independent formula for the same quantity.
    #[test]
    fn without_distortion_the_residual_is_the_plucker_line_distance() {
        use crate::geometry::plucker::{PluckerLine, project_line, signed_distance};
        let mut rng = SplitMix(21);
        for _ in 0..20 {
            let s = random_setup(&mut rng, CameraModelKind::PinholeNone, true);
            let (r, _) = evaluate(&s.factor, &s.values, false);
            let cam = CameraModelKind::PinholeNone
                .build(
                    s.values
                        .get::<DVector<f64>>(s.factor.intrinsics_key())
                        .expect("vector")
                        .as_slice(),
                )
                .expect("valid");
            let t_ct = s
                .values
                .get::<SE3>(&Key::extrinsic("cam0"))
                .expect("pose")
                .inverse()
                .compose(s.values.get::<SE3>(&Key::TargetPose(3)).expect("pose"));
            let [a, b] = s.factor.model_line();
            let line = PluckerLine::from_points(&a, &b)
                .expect("distinct")
                .transform(&t_ct);
            let l = project_line(cam.pinhole(), &line);
            for (i, o) in s.factor.observed().iter().enumerate() {
                let d = signed_distance(&l, o);
                // Same value and sign: n = (a, b)/√(a² + b²) for the line oriented A → B.
                assert!((r[i] - d).abs() < 1e-9, "{} vs {d}", r[i]);
            }
        }
    }

    /// The factor is enough to calibrate: a dense Gauss–Newton (with a tiny Levenberg term) over
    /// intrinsics + distortion and 8 target poses, on the 12 edges of a 0.6×0.4×0.3 m box seen
    /// noise-free by one 1280x720 camera, recovers every parameter from a start 5 % off in
    /// focal length, without distortion, and 3° / 3 cm off in pose (views 2.6–2.7 m away).
    #[test]
    fn gauss_newton_on_box_edges_recovers_the_camera() {
        use crate::geometry::LieGroup;
        let kind = CameraModelKind::PinholeRadtan;
        let truth = intrinsics_for(kind);
        let camera = kind.build(&truth).expect("valid");
        let (x, y, z) = (0.6, 0.4, 0.3);
        let c = |i: u8| {
            Vector3::new(
                if i & 1 == 0 { -x / 2.0 } else { x / 2.0 },
                if i & 2 == 0 { -y / 2.0 } else { y / 2.0 },
                if i & 4 == 0 { 0.0 } else { z },
            )
        };
        let edges: Vec<[Vector3<f64>; 2]> = (0u8..8)
            .flat_map(|i| [1u8, 2, 4].map(move |bit| (i, i | bit)))
            .filter(|(i, j)| i != j)
            .map(|(i, j)| [c(i), c(j)])
            .collect();
        assert_eq!(edges.len(), 12);
        let views: Vec<SE3> = (0..8)
            .map(|v| {
                let a = f64::from(v);
                // T_cam_target: ~2 m in front, seen from different directions.
                SE3::from_xyz_rpy_deg(
                    [
                        0.1 * (a - 3.5) / 3.5,
                        0.05 * (a % 3.0 - 1.0),
                        2.6 + 0.1 * (a % 2.0),
                    ],
                    [
                        180.0 + 25.0 * (a * 0.7).sin(),
                        25.0 * (a * 1.3).cos(),
                        40.0 * a,
                    ],
                )
            })
            .collect();
        let mut factors = Vec::new();
        for (v, t_ct) in views.iter().enumerate() {
            for edge in &edges {
                let obs: Vec<Vector2<f64>> = [0.1, 0.4, 0.6, 0.9]
                    .iter()
                    .map(|&s| {
                        camera
                            .project(&t_ct.act(&(edge[0] + (edge[1] - edge[0]) * s)))
                            .expect("front")
                    })
                    .collect();
                assert!(
                    obs.iter()
                        .all(|o| (0.0..1280.0).contains(&o.x) && (0.0..720.0).contains(&o.y)),
                    "view {v} sees the box"
                );
                factors.push(
                    LineReprojectionFactor::new(
                        kind,
                        Key::intrinsics("cam0"),
                        None,
                        Key::TargetPose(v as u32),
                        *edge,
                        obs,
                    )
                    .expect("valid"),
                );
            }
        }
        // Perturbed start.
        let mut values = Values::new();
        let mut start = truth.clone();
        start[0] *= 1.05;
        start[1] *= 1.05;
        start[4..].iter_mut().for_each(|k| *k = 0.0);
        values.insert(Key::intrinsics("cam0"), DVector::from_vec(start));
        for (v, t) in views.iter().enumerate() {
            let nudge = Vector6::new(0.03, -0.02, 0.03, 0.05, -0.04, 0.03);
            values.insert(Key::TargetPose(v as u32), t.plus(&nudge));
        }
        let keys: Vec<Key> = values.keys().cloned().collect();
        let offsets: Vec<usize> = keys
            .iter()
            .scan(0, |acc, k| {
                let o = *acc;
                *acc += values.get_dyn(k).expect("present").tangent_dim();
                Some(o)
            })
            .collect();
        let n = 9 + 6 * views.len();
        let m: usize = factors.iter().map(|f| f.residual_dim()).sum();
        let mut cost = f64::INFINITY;
        for _ in 0..30 {
            let mut jac = DMatrix::zeros(m, n);
            let mut res = DVector::zeros(m);
            let mut row = 0;
            for f in &factors {
                let (r, js) = evaluate(f, &values, true);
                res.rows_mut(row, r.len()).copy_from(&r);
                for (k, j) in f.keys().iter().zip(&js) {
                    let col = offsets[keys.iter().position(|x| x == k).expect("known key")];
                    jac.view_mut((row, col), (j.nrows(), j.ncols()))
                        .copy_from(j);
                }
                row += r.len();
            }
            cost = 0.5 * res.norm_squared();
            if cost < 1e-20 {
                break;
            }
            let jtj = jac.transpose() * &jac;
            let mut damped = jtj.clone();
            for i in 0..n {
                damped[(i, i)] += 1e-9 * jtj[(i, i)];
            }
            let step = damped
                .cholesky()
                .expect("positive definite")
                .solve(&(-(jac.transpose() * &res)));
            for (k, &o) in keys.iter().zip(&offsets) {
                let d = values.get_dyn(k).expect("present").tangent_dim();
                values.retract_in_place(k, &step.as_slice()[o..o + d]);
            }
        }
        let est = values
            .get::<DVector<f64>>(&Key::intrinsics("cam0"))
            .expect("vector");
        assert!(cost < 1e-16, "final cost {cost:e}");
        for (i, name) in kind.param_names().iter().enumerate() {
            let tol = if i < 4 { 1e-6 * truth[i].abs() } else { 1e-6 };
            assert!(
                (est[i] - truth[i]).abs() < tol,
                "{name}: {} vs {}",
                est[i],
                truth[i]
            );
        }
        for (v, t) in views.iter().enumerate() {
            let e = values
                .get::<SE3>(&Key::TargetPose(v as u32))
                .expect("pose")
                .minus(t)
                .norm();
            assert!(e < 1e-8, "view {v} pose error {e:e}");
        }
    }

    #[test]
    fn mono_factor_has_two_keys_and_invalid_inputs_are_rejected() {
        let mut rng = SplitMix(5);
        let s = random_setup(&mut rng, CameraModelKind::PinholeNone, false);
        assert_eq!(s.factor.keys().len(), 2);
        assert!(s.factor.extrinsic_key().is_none());
        assert_eq!(s.factor.target_pose_key(), &Key::TargetPose(3));
        let p = Vector3::new(1.0, 2.0, 3.0);
        let mk = |line: [Vector3<f64>; 2], obs: Vec<Vector2<f64>>| {
            LineReprojectionFactor::new(
                CameraModelKind::PinholeNone,
                Key::intrinsics("c"),
                None,
                Key::TargetPose(0),
                line,
                obs,
            )
        };
        assert!(matches!(
            mk([p, p], vec![Vector2::zeros()]),
            Err(LineFactorError::DegenerateModelLine { .. })
        ));
        assert_eq!(
            mk([p, p * 2.0], vec![]).unwrap_err(),
            LineFactorError::NoObservations
        );
        assert!(matches!(
            mk(
                [p, p * 2.0],
                vec![Vector2::zeros(), Vector2::new(f64::NAN, 1.0)]
            ),
            Err(LineFactorError::NonFiniteObservation { index: 1, .. })
        ));
    }

    #[test]
    fn undefined_configurations_are_errors_not_panics() {
        let mut rng = SplitMix(6);
        let mut s = random_setup(&mut rng, CameraModelKind::PinholeRadtan, false);
        let mut r = vec![0.0; s.factor.residual_dim()];
        // Target behind the camera.
        let flipped = SE3::from_xyz_rpy_deg([0.0, 0.0, -3.0], [0.0, 0.0, 0.0]);
        s.values.insert(Key::TargetPose(3), flipped);
        assert!(matches!(
            s.factor.evaluate(&s.values, &mut r, None),
            Err(FactorError::Undefined(_))
        ));
        // Invalid intrinsics (negative focal length after a bad step).
        s.values.insert(
            Key::intrinsics("cam0"),
            DVector::from_vec(vec![-1.0, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]),
        );
        let err = s.factor.evaluate(&s.values, &mut r, None).unwrap_err();
        assert!(err.to_string().contains("cam0/intrinsics"), "{err}");
        // Wrong type for the pose.
        s.values.insert(
            Key::intrinsics("cam0"),
            DVector::from_vec(intrinsics_for(CameraModelKind::PinholeRadtan)),
        );
        s.values
            .insert(Key::TargetPose(3), DVector::from_vec(vec![0.0; 6]));
        assert!(matches!(
            s.factor.evaluate(&s.values, &mut r, None),
            Err(FactorError::Values(_))
        ));
    }
}
