//! Synthetic views for the line matcher ([`crate::init::line_matching`]): a target at a random
//! pose 1–3 m in front of a 1280×720 camera, its visible model segments projected, clipped to
//! the image, shortened at random (partial occlusion), some model lines dropped entirely
//! (occlusion), endpoint noise, and uniformly random spurious segments mixed in.
//!
//! Used by the matcher's tests, the `line_matching` example and bench; not a calibration
//! feature. [`assignment_accuracy`] scores a match against the truth up to the target's
//! symmetry: it compares *projected lines*, not model indices.

use nalgebra::{Matrix3, Vector2, Vector3};

use super::rng::SplitMix64;
use crate::geometry::{SE3, SO3};
use crate::init::line_matching::{ObservedLine, TargetMatch};
use crate::init::target_model::TargetModel;

/// Image size `[width, height]`, pixels.
pub const RESOLUTION: [f64; 2] = [1280.0, 720.0];
/// Focal length of the true camera, pixels.
pub const FOCAL_PX: f64 = 1650.0;
/// Shortest segment kept after clipping, pixels.
pub const MIN_SEGMENT_PX: f64 = 25.0;

/// How to make a view.
#[derive(Clone, Debug, PartialEq)]
pub struct ViewSpec {
    /// Fraction of the detections that are spurious (0 ≤ f < 1).
    pub spurious_fraction: f64,
    /// Visible model lines dropped entirely.
    pub occluded_lines: usize,
    /// Endpoint noise σ, pixels.
    pub noise_px: f64,
    /// Target distance range, metres.
    pub distance_m: [f64; 2],
    /// Spurious detections that are edges of a room: 3-D segments 0.5–2.5 m long along the
    /// three axes of one frame turned at random against the target, 2–6 m away, so that they
    /// share three vanishing points as floor, wall and door edges do (on top of
    /// `spurious_fraction`'s random segments).
    pub room_lines: usize,
}

impl Default for ViewSpec {
    fn default() -> Self {
        ViewSpec {
            spurious_fraction: 0.3,
            occluded_lines: 0,
            noise_px: 0.5,
            distance_m: [1.0, 3.0],
            room_lines: 0,
        }
    }
}

/// A synthetic view with its truth.
#[derive(Clone, Debug)]
pub struct SyntheticView {
    /// The true `T_cam_target`.
    pub t_cam_target: SE3,
    /// The detections (true and spurious, shuffled; `id` = position).
    pub observed: Vec<ObservedLine>,
    /// For each detection, the model line it images (`None`: spurious).
    pub truth: Vec<Option<usize>>,
}

/// The true intrinsics: `f = FOCAL_PX`, principal point at the image centre.
pub fn true_k() -> Matrix3<f64> {
    k_with_focal(FOCAL_PX)
}

/// Intrinsics with focal length `f` and the principal point at the image centre.
pub fn k_with_focal(f: f64) -> Matrix3<f64> {
    Matrix3::new(
        f,
        0.0,
        0.5 * (RESOLUTION[0] - 1.0),
        0.0,
        f,
        0.5 * (RESOLUTION[1] - 1.0),
        0.0,
        0.0,
        1.0,
    )
}

/// A random target pose: any orientation, the centre `distance_m` away within ±8° of the
/// optical axis.
pub fn random_pose(rng: &mut SplitMix64, distance_m: [f64; 2]) -> SE3 {
    let rotation = SO3::from_quaternion(rng.rotation(std::f64::consts::PI));
    let dist = rng.uniform(distance_m[0], distance_m[1]);
    let off = 8f64.to_radians();
    let dir = Vector3::new(rng.uniform(-off, off), rng.uniform(-off, off), 1.0).normalize();
    SE3::from_parts(rotation, dir * dist)
}

/// Project `p` (camera frame) with `k`.
fn project(k: &Matrix3<f64>, p: &Vector3<f64>) -> Option<Vector2<f64>> {
    (p.z > 1e-3).then(|| {
        let h = k * p;
        Vector2::new(h.x / h.z, h.y / h.z)
    })
}

/// Clip segment `p–q` to the image (Liang–Barsky).
fn clip(p: Vector2<f64>, q: Vector2<f64>) -> Option<(Vector2<f64>, Vector2<f64>)> {
    let d = q - p;
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    let bounds = [
        (-d.x, p.x),
        (d.x, RESOLUTION[0] - 1.0 - p.x),
        (-d.y, p.y),
        (d.y, RESOLUTION[1] - 1.0 - p.y),
    ];
    for (pk, qk) in bounds {
        if pk == 0.0 {
            if qk < 0.0 {
                return None;
            }
        } else {
            let r = qk / pk;
            if pk < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
        }
    }
    (t0 < t1).then(|| (p + d * t0, p + d * t1))
}

/// Make one view of `model` as the true camera ([`true_k`]) sees it.
pub fn synthetic_view(model: &TargetModel, spec: &ViewSpec, rng: &mut SplitMix64) -> SyntheticView {
    let k = true_k();
    let pose = random_pose(rng, spec.distance_m);
    let eye = pose.inverse_act(&Vector3::zeros());
    let mut lines: Vec<(usize, Vector2<f64>, Vector2<f64>)> = Vec::new();
    for (j, line) in model.lines.iter().enumerate() {
        if !model.line_visible_from(j, &eye) {
            continue;
        }
        let (Some(p), Some(q)) = (
            project(&k, &pose.act(&line[0])),
            project(&k, &pose.act(&line[1])),
        ) else {
            continue;
        };
        let Some((p, q)) = clip(p, q) else { continue };
        // partial occlusion / detection: keep a random sub-interval of ≥ 60 %
        let keep = rng.uniform(0.6, 1.0);
        let start = rng.uniform(0.0, 1.0 - keep);
        let (p, q) = (p + (q - p) * start, p + (q - p) * (start + keep));
        if (q - p).norm() >= MIN_SEGMENT_PX {
            lines.push((j, p, q));
        }
    }
    for _ in 0..spec.occluded_lines.min(lines.len()) {
        lines.remove(rng.below(lines.len()));
    }
    let true_count = lines.len();
    let spurious = if spec.spurious_fraction > 0.0 && spec.spurious_fraction < 1.0 {
        (true_count as f64 * spec.spurious_fraction / (1.0 - spec.spurious_fraction)).round()
            as usize
    } else {
        0
    };
    let mut all: Vec<(Option<usize>, Vector2<f64>, Vector2<f64>)> =
        lines.into_iter().map(|(j, p, q)| (Some(j), p, q)).collect();
    while all.len() < true_count + spurious {
        let p = Vector2::new(
            rng.uniform(0.0, RESOLUTION[0] - 1.0),
            rng.uniform(0.0, RESOLUTION[1] - 1.0),
        );
        let angle = rng.uniform(0.0, std::f64::consts::PI);
        let len = rng.uniform(30.0, 400.0);
        let q = p + Vector2::new(angle.cos(), angle.sin()) * len;
        if let Some((p, q)) = clip(p, q)
            && (q - p).norm() >= MIN_SEGMENT_PX
        {
            all.push((None, p, q));
        }
    }
    // (no draw without room lines: the other specs keep their random streams)
    let room = if spec.room_lines > 0 {
        SO3::from_quaternion(rng.rotation(std::f64::consts::PI))
    } else {
        SO3::IDENTITY
    };
    let mut tries = 0;
    let wanted = all.len() + spec.room_lines;
    while all.len() < wanted && tries < 100 * spec.room_lines {
        tries += 1;
        let centre = Vector3::new(
            rng.uniform(-2.0, 2.0),
            rng.uniform(-1.5, 1.5),
            rng.uniform(2.0, 6.0),
        );
        let axis = [Vector3::x(), Vector3::y(), Vector3::z()][rng.below(3)];
        let half = room.act(&axis) * (0.5 * rng.uniform(0.5, 2.5));
        let (Some(p), Some(q)) = (project(&k, &(centre - half)), project(&k, &(centre + half)))
        else {
            continue;
        };
        if let Some((p, q)) = clip(p, q)
            && (q - p).norm() >= MIN_SEGMENT_PX
        {
            all.push((None, p, q));
        }
    }
    // shuffle (Fisher–Yates) so that true lines are not first
    for i in (1..all.len()).rev() {
        all.swap(i, rng.below(i + 1));
    }
    let mut noisy = || Vector2::new(rng.normal(), rng.normal()) * spec.noise_px;
    let observed = all
        .iter()
        .enumerate()
        .map(|(id, (_, p, q))| ObservedLine {
            id,
            a: p + noisy(),
            b: q + noisy(),
            support: 100,
            track: None,
        })
        .collect();
    SyntheticView {
        t_cam_target: pose,
        observed,
        truth: all.iter().map(|(j, _, _)| *j).collect(),
    }
}

/// How well a match agrees with the truth.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Accuracy {
    /// Pairs whose model line, projected with the estimated pose and guess `K`, lies on the
    /// true model line's image (both true endpoints within 5 px of it and the images overlap).
    pub correct_pairs: usize,
    /// All pairs.
    pub pairs: usize,
    /// True (non-spurious) detections.
    pub true_lines: usize,
    /// Rotation error up to the model symmetry, degrees.
    pub rotation_deg: f64,
    /// Translation error (same symmetry) relative to the true distance.
    pub translation_rel: f64,
}

/// Score `m` against the truth of `view`, comparing projected lines (so any symmetric pose of
/// the target is as good as the true one).
pub fn assignment_accuracy(
    model: &TargetModel,
    view: &SyntheticView,
    m: &TargetMatch,
    guess_k: &Matrix3<f64>,
) -> Accuracy {
    let k = true_k();
    let mut correct = 0;
    for &(id, j) in &m.pairs {
        let Some(Some(tj)) = view.truth.get(id) else {
            continue; // a spurious detection matched: not correct
        };
        let img = |k: &Matrix3<f64>, pose: &SE3, line: usize| {
            let [a, b] = model.lines[line];
            Some((project(k, &pose.act(&a))?, project(k, &pose.act(&b))?))
        };
        let (Some((p, q)), Some((tp, tq))) = (
            img(guess_k, &m.t_cam_target, j),
            img(&k, &view.t_cam_target, *tj),
        ) else {
            continue;
        };
        let d = (q - p).normalize();
        let off = |e: &Vector2<f64>| {
            let r = e - p;
            (r.x * d.y - r.y * d.x).abs()
        };
        let along = |e: &Vector2<f64>| (e - p).dot(&d);
        let len = (q - p).norm();
        let (s0, s1) = (along(&tp).min(along(&tq)), along(&tp).max(along(&tq)));
        if off(&tp) < 5.0 && off(&tq) < 5.0 && s1 > 0.0 && s0 < len {
            correct += 1;
        }
    }
    let truth = view.t_cam_target;
    let (mut rotation_deg, mut translation_rel) = (f64::INFINITY, f64::INFINITY);
    for s in &model.symmetries {
        let Some(sr) = SO3::from_matrix(&s.rotation) else {
            continue;
        };
        let est = m.t_cam_target * SE3::from_parts(sr, Vector3::zeros());
        let dr = truth
            .rotation()
            .inverse()
            .compose(est.rotation())
            .angle()
            .to_degrees();
        if dr < rotation_deg {
            rotation_deg = dr;
            translation_rel =
                (est.translation() - truth.translation()).norm() / truth.translation().norm();
        }
    }
    Accuracy {
        correct_pairs: correct,
        pairs: m.pairs.len(),
        true_lines: view.truth.iter().flatten().count(),
        rotation_deg,
        translation_rel,
    }
}
