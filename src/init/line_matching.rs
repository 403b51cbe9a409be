//! Automatic matching of detected image lines to the target's model lines — no clicking.
//!
//! A detected segment with endpoints `a`, `b` (pixels, undistorted with the current guess
//! `K`) spans the image line `l = ã × b̃`, and with `K` known the *interpretation plane*
//! through the optical centre and the segment has the unit normal `n ∝ Kᵀ l` (camera frame).
//! A model line with point `P` and direction `D` (target frame) is seen on that segment under
//! `T_cam_target = (R, t)` exactly when
//!
//! $$ n^\top R D = 0 \qquad\text{and}\qquad n^\top (R P + t) = 0, $$
//!
//! so the rotation can be found from directions alone and, with `R` fixed, every line/model
//! pair gives one *linear* equation in `t`. [`match_view`] is a RANSAC over the small
//! assignment space this opens up:
//!
//! 1. **Rotation.** Two detections assumed parallel (one model direction group `g`) meet in
//!    their vanishing direction `v = n_i × n_j`; a third detection assumed in another group `h`
//!    gives `w` with `wᵀn_k = 0` and `wᵀv = D_gᵀD_h` (two solutions, four with the sign of
//!    `v`). `(D_g, D_h) ↦ (v, w)` fixes `R`. Each `R` is scored by how many detections point at
//!    one of its vanishing points `K R D_g` (angle at the segment midpoint within
//!    [`MatchOptions::direction_tolerance_deg`], weighted by length), refined on those
//!    detections by Gauss–Newton on `Σ (nᵀ R D_g)²`. Rotations pointing at the same vanishing
//!    points form one *direction frame*; the [`MatchOptions::rotations_kept`] best frames are
//!    kept, each with all its labellings (which model group is which vanishing point: six for a
//!    box, two for a board) up to the model's symmetries ([`TargetModel::symmetries`]). The
//!    score is one per detection, not per pixel of length: room and texture lines are often
//!    long, and among many of them a wrong rotation can explain as many directions as the
//!    true one — only the translation stage tells them apart, so many frames are kept.
//! 2. **Translation.** For each kept `R`, three detections (not all of one group) and one model
//!    line from each one's group give `t` from a 3×3 linear system (its matrix depends only on
//!    the detections, so it is inverted once per triple and reused for every assignment).
//!    Each `(R, t)` is scored by projecting the model *segments*: a detection is an inlier of
//!    model line `j` when both its endpoints lie within [`MatchOptions::ransac_px`] of the
//!    projected line and it overlaps the projected segment (endpoints at most
//!    [`MatchOptions::overlap_margin_px`] beyond it). Score: `Σ length · (1 − d²/τ²)` over
//!    inliers (MSAC). Edges hidden behind a solid target ([`TargetModel::line_faces`]: a box
//!    edge shows only when one of its two faces faces the camera) are not projected, so a pose
//!    cannot claim detections with its back edges.
//! 3. **Refinement.** The best hypotheses are refined by Gauss–Newton (Huber) on the
//!    endpoint-to-projected-line distances of their inliers, re-associated with the final
//!    tolerance [`MatchOptions::inlier_px`], refined again, and the best refined pose wins.
//!
//! **Tolerances.** The guess `K` may be ~3 % off in focal length and distortion is ignored
//! until calibration (k1 ≈ −0.08 on an EVK4 moves the image corners by several pixels), so the
//! defaults accept a few pixels (5 px after refinement, 10 px before): the refined pose absorbs
//! most of a focal error (it trades focal length for depth), and spurious segments rarely lie
//! along a projected model *segment* at the same time.
//!
//! **Bounded cost.** At most [`MatchOptions::max_rotation_samples`] rotation samples, each
//! giving at most `4 · groups · (groups − 1)` rotations; at most
//! [`MatchOptions::max_translation_samples`] triples for each labelling (at most 24) of each
//! of at most [`MatchOptions::rotations_kept`] frames, each triple with at most `m³`
//! assignments (`m` the largest direction group: 64 for a box, 512 for an 8-column board); at
//! most
//! [`MatchOptions::refine_candidates`] refinements of [`REFINE_ITERATIONS`] steps. Sampling
//! uses a seeded [`SplitMix64`], so the result is deterministic.
//!
//! **Symmetric poses.** A box with three distinct sides looks the same after a 180° turn about
//! any of its axes (and a centred board after a turn about its normal or a flip): the image of
//! every model line is unchanged, only which model index lands on which detection differs.
//! Lines cannot tell these poses apart, and within one view they do not need to — any of them
//! is a valid target pose, and the bundle adjustment estimates the same camera from each. Across
//! views the choice matters only for carrying identities, which [`match_windows`] does through
//! tracks, choosing among the symmetric poses the one that agrees with the identities already
//! assigned.
//!
//! [`match_windows`] matches a sequence: the richest window from scratch, then neighbours from
//! the previous pose (cheap local association), re-matching from scratch when that fails.

use std::collections::BTreeMap;

use nalgebra::{Matrix3, Matrix6, Vector2, Vector3, Vector6};

use super::target_model::TargetModel;
use crate::geometry::{SE3, SO3, hat};
use crate::rng::SplitMix64;

/// Gauss–Newton steps per refinement round (each round re-associates first).
pub const REFINE_ITERATIONS: usize = 10;
/// Refinement rounds: associate, refine, repeat.
pub const REFINE_ROUNDS: usize = 3;

/// One detected segment of one view.
#[derive(Clone, Debug, PartialEq)]
pub struct ObservedLine {
    /// The caller's identifier (returned in [`TargetMatch::pairs`] and `unmatched`).
    pub id: usize,
    /// First endpoint, pixels, undistorted with the current intrinsics guess.
    pub a: Vector2<f64>,
    /// Second endpoint, pixels.
    pub b: Vector2<f64>,
    /// How many events (or edge pixels) support the segment; informational.
    pub support: usize,
    /// The track the detection belongs to across windows (`events::tracking`), if any;
    /// [`match_windows`] carries model identities along it.
    pub track: Option<u64>,
}

impl ObservedLine {
    /// Length in pixels.
    pub fn length(&self) -> f64 {
        (self.b - self.a).norm()
    }
}

/// Options of [`match_view`] and [`match_windows`] (defaults in `[brackets]`).
#[derive(Clone, Debug, PartialEq)]
pub struct MatchOptions {
    /// Final inlier test: both endpoints of a detection within this distance of the projected
    /// model line, pixels. \[5.0: tolerates a 3 % focal error and uncorrected distortion of a
    /// few pixels\]
    pub inlier_px: f64,
    /// The same test while scoring unrefined RANSAC hypotheses. \[10.0\]
    pub ransac_px: f64,
    /// How far a detection's endpoint may reach beyond the projected model segment, pixels.
    /// \[15.0\]
    pub overlap_margin_px: f64,
    /// A detection points at a vanishing point when the angle between the segment and the
    /// line from its midpoint to the vanishing point is below this, degrees. \[3.0\]
    pub direction_tolerance_deg: f64,
    /// Shorter detections are ignored (their direction is too uncertain), pixels. \[15.0\]
    pub min_length_px: f64,
    /// Fewest inlier detections for a match. \[5\]
    pub min_lines: usize,
    /// Rotation samples (detection triples) drawn. \[400\]
    pub max_rotation_samples: usize,
    /// Direction frames (rotations up to relabelling the model's direction groups) kept for
    /// the translation stage; each is tried with every labelling (six for a box, two for a
    /// board). \[150: in a room, floor, wall and door edges share a few vanishing points, and
    /// dozens of wrong rotations explain more detections' directions than the target's own
    /// (on the demo sweep the true frame often ranked below the 40th: 28 of 78 views were
    /// matched right with 40, 60 with 150, at ~2.5x the time per view); only the translation
    /// stage tells them apart\]
    pub rotations_kept: usize,
    /// Detection triples drawn per labelling in the translation stage. \[12\]
    pub max_translation_samples: usize,
    /// RANSAC hypotheses refined by Gauss–Newton. \[8\]
    pub refine_candidates: usize,
    /// Association distance from a prior pose (the previous window's), pixels. \[30.0\]
    pub prior_search_px: f64,
    /// Seed of the deterministic sampler. \[0x5EED\]
    pub seed: u64,
}

impl Default for MatchOptions {
    fn default() -> Self {
        MatchOptions {
            inlier_px: 5.0,
            ransac_px: 10.0,
            overlap_margin_px: 15.0,
            direction_tolerance_deg: 3.0,
            min_length_px: 15.0,
            min_lines: 5,
            max_rotation_samples: 400,
            rotations_kept: 150,
            max_translation_samples: 12,
            refine_candidates: 8,
            prior_search_px: 30.0,
            seed: 0x5EED,
        }
    }
}

/// The target found in one view.
#[derive(Clone, Debug, PartialEq)]
pub struct TargetMatch {
    /// The target pose, `p_cam = T_cam_target · p_target`.
    pub t_cam_target: SE3,
    /// `(observed id, model line index)` for every inlier detection, in input order.
    pub pairs: Vec<(usize, usize)>,
    /// RMS endpoint-to-projected-line distance of the pairs, pixels.
    pub rms_px: f64,
    /// Ids of detections not matched (spurious, too short, or off the model).
    pub unmatched: Vec<usize>,
}

/// Why a view could not be matched.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum MatchError {
    /// Not enough detections to determine a pose.
    #[error(
        "too few lines to match the target: found {found} segments of at least \
         {min_length_px} px, need {needed}"
    )]
    TooFewLines {
        /// Usable detections.
        found: usize,
        /// [`MatchOptions::min_lines`].
        needed: usize,
        /// [`MatchOptions::min_length_px`].
        min_length_px: f64,
    },
    /// The rotation search needs two parallel model lines and a second direction.
    #[error(
        "the target model has no two parallel lines and a second direction (found {groups} \
         direction groups, largest {largest}); the matcher needs both"
    )]
    ModelWithoutParallelLines {
        /// Direction groups of the model.
        groups: usize,
        /// Size of the largest.
        largest: usize,
    },
    /// Every usable detection runs one way in the image: no pose can be told from lines of one
    /// direction (and the search, which samples line triples, would only spin).
    #[error(
        "the {usable} usable lines all run within {spread_deg:.1}° of one image direction; a \
         target pose needs lines in two directions"
    )]
    OneImageDirection {
        /// Usable detections.
        usable: usize,
        /// Largest angle of a detection from the first one's direction, degrees.
        spread_deg: f64,
    },
    /// The intrinsics guess cannot be inverted.
    #[error("the intrinsics guess K is not invertible")]
    SingularIntrinsics,
    /// No hypothesis explained enough detections.
    #[error(
        "no target pose explains {needed} of the {usable} usable lines in at least two \
         directions within {inlier_px} px (best: {best} lines in {best_directions} \
         direction(s), after {hypotheses} pose hypotheses)"
    )]
    NoConsistentPose {
        /// Usable detections.
        usable: usize,
        /// Inliers of the best pose.
        best: usize,
        /// Model direction groups among those inliers (one: e.g. only parallel stripes).
        best_directions: usize,
        /// [`MatchOptions::min_lines`].
        needed: usize,
        /// [`MatchOptions::inlier_px`].
        inlier_px: f64,
        /// Pose hypotheses scored.
        hypotheses: usize,
    },
}

/// A detection prepared for matching.
#[derive(Clone, Debug)]
struct Prepared {
    /// Index into the caller's slice.
    index: usize,
    a: Vector2<f64>,
    b: Vector2<f64>,
    /// Unit interpretation-plane normal, camera frame.
    n: Vector3<f64>,
    mid: Vector2<f64>,
    dir: Vector2<f64>,
    len: f64,
}

/// The camera and model, fixed for one view.
struct View<'a> {
    k: Matrix3<f64>,
    model: &'a TargetModel,
    obs: Vec<Prepared>,
}

/// A projected model segment.
#[derive(Clone, Copy)]
struct ImageSegment {
    p: Vector2<f64>,
    q: Vector2<f64>,
    /// The image line `(a, b, c)`, `a² + b² = 1`.
    line: Vector3<f64>,
}

/// A scored pose.
#[derive(Clone, Debug)]
struct Candidate {
    pose: SE3,
    score: f64,
    /// `(prepared index, model line, max endpoint distance)`.
    pairs: Vec<(usize, usize, f64)>,
}

impl View<'_> {
    fn new<'m>(
        obs: &[ObservedLine],
        model: &'m TargetModel,
        k: &Matrix3<f64>,
        opts: &MatchOptions,
    ) -> Result<View<'m>, MatchError> {
        if k.try_inverse().is_none() || !k.iter().all(|v| v.is_finite()) {
            return Err(MatchError::SingularIntrinsics);
        }
        let kt = k.transpose();
        let prepared = obs
            .iter()
            .enumerate()
            .filter_map(|(index, o)| {
                let len = o.length();
                if !len.is_finite() || len < opts.min_length_px {
                    return None;
                }
                let l = Vector3::new(o.a.x, o.a.y, 1.0).cross(&Vector3::new(o.b.x, o.b.y, 1.0));
                let n = (kt * l).try_normalize(1e-300)?;
                Some(Prepared {
                    index,
                    a: o.a,
                    b: o.b,
                    n,
                    mid: (o.a + o.b) * 0.5,
                    dir: (o.b - o.a) / len,
                    len,
                })
            })
            .collect();
        Ok(View {
            k: *k,
            model,
            obs: prepared,
        })
    }

    fn project(&self, p: &Vector3<f64>) -> Option<Vector2<f64>> {
        if p.z <= 1e-6 {
            return None;
        }
        let h = self.k * p;
        Some(Vector2::new(h.x / h.z, h.y / h.z))
    }

    /// Every model segment projected under `pose` (`None` where it reaches behind the camera).
    /// Lines hidden behind a solid target ([`TargetModel::line_faces`]) are `None` too.
    fn project_model(&self, pose: &SE3) -> Vec<Option<ImageSegment>> {
        let eye = pose.inverse_act(&Vector3::zeros());
        self.model
            .lines
            .iter()
            .enumerate()
            .map(|(j, [a, b])| {
                if !self.model.line_visible_from(j, &eye) {
                    return None;
                }
                let p = self.project(&pose.act(a))?;
                let q = self.project(&pose.act(b))?;
                let l = Vector3::new(p.x, p.y, 1.0).cross(&Vector3::new(q.x, q.y, 1.0));
                let s = l.xy().norm();
                (s > 1e-9).then(|| ImageSegment { p, q, line: l / s })
            })
            .collect()
    }

    /// The best model line for each detection within `tol` px (with overlap), as
    /// `(prepared index, model line, max endpoint distance)`, and the MSAC score.
    fn associate(
        &self,
        segments: &[Option<ImageSegment>],
        tol: f64,
        margin: f64,
    ) -> (f64, Vec<(usize, usize, f64)>) {
        let mut score = 0.0;
        let mut pairs = Vec::new();
        for (i, o) in self.obs.iter().enumerate() {
            let mut best: Option<(usize, f64)> = None;
            for (j, seg) in segments.iter().enumerate() {
                let Some(seg) = seg else { continue };
                let d = distance(seg, &o.a).max(distance(seg, &o.b));
                if d >= tol || best.is_some_and(|(_, bd)| bd <= d) || !overlaps(seg, o, margin) {
                    continue;
                }
                best = Some((j, d));
            }
            if let Some((j, d)) = best {
                score += 1.0 - (d / tol).powi(2);
                pairs.push((i, j, d));
            }
        }
        (score, pairs)
    }

    /// The MSAC score of `(R, t)` (`rp` the model endpoints rotated by `R`) over the labelled
    /// detections, each compared with its own group's lines only; `None` when the target is not
    /// wholly in front of the camera. `segments` is scratch space.
    fn score_labelled(
        &self,
        r: &Matrix3<f64>,
        rp: &[[Vector3<f64>; 2]],
        t: &Vector3<f64>,
        labels: &[Option<usize>],
        opts: &MatchOptions,
        segments: &mut Vec<Option<ImageSegment>>,
    ) -> Option<f64> {
        segments.clear();
        // the camera centre in the target frame, for the hidden-edge test
        let eye_target = r.transpose() * (-t);
        for (j, [a, b]) in rp.iter().enumerate() {
            if !self.model.line_visible_from(j, &eye_target) {
                segments.push(None);
                continue;
            }
            let (pa, pb) = (a + t, b + t);
            if pa.z <= 0.05 || pb.z <= 0.05 {
                return None;
            }
            let p = self.project(&pa)?;
            let q = self.project(&pb)?;
            let l = Vector3::new(p.x, p.y, 1.0).cross(&Vector3::new(q.x, q.y, 1.0));
            let s = l.xy().norm();
            segments.push((s > 1e-9).then(|| ImageSegment { p, q, line: l / s }));
        }
        let tol = opts.ransac_px;
        let mut score = 0.0;
        for (o, label) in self.obs.iter().zip(labels) {
            let Some(g) = label else { continue };
            let mut best = tol;
            for &j in &self.model.direction_groups[*g].lines {
                let Some(seg) = &segments[j] else { continue };
                let d = distance(seg, &o.a).max(distance(seg, &o.b));
                if d < best && overlaps(seg, o, opts.overlap_margin_px) {
                    best = d;
                }
            }
            if best < tol {
                score += 1.0 - (best / tol).powi(2);
            }
        }
        Some(score)
    }

    /// Rotation consensus: each detection's best group under `r` (or `None`) and the MSAC
    /// score `Σ (1 − sin²/tol²)` (one per detection: long spurious segments must not outweigh
    /// short true ones).
    fn rotation_consensus(&self, r: &Matrix3<f64>, tol_sin: f64) -> (f64, Vec<Option<usize>>) {
        let vps: Vec<Vector3<f64>> = self
            .model
            .direction_groups
            .iter()
            .map(|g| self.k * (r * g.direction))
            .collect();
        let mut score = 0.0;
        let labels = self
            .obs
            .iter()
            .map(|o| {
                let mut best: Option<(usize, f64)> = None;
                for (g, vp) in vps.iter().enumerate() {
                    let to_vp = vp.xy() - o.mid * vp.z;
                    let norm = to_vp.norm();
                    if norm <= 1e-12 {
                        continue;
                    }
                    let sin = (to_vp.x * o.dir.y - to_vp.y * o.dir.x).abs() / norm;
                    if sin < tol_sin && best.is_none_or(|(_, s)| sin < s) {
                        best = Some((g, sin));
                    }
                }
                best.map(|(g, sin)| {
                    score += 1.0 - (sin / tol_sin).powi(2);
                    g
                })
            })
            .collect();
        (score, labels)
    }

    /// Gauss–Newton on `Σ len · (nᵀ R D_g)²` over the labelled detections (right
    /// perturbation `R ← R exp(φ)`).
    fn refine_rotation(&self, r: &Matrix3<f64>, labels: &[Option<usize>]) -> Matrix3<f64> {
        let mut r = *r;
        for _ in 0..5 {
            let mut h = Matrix3::zeros();
            let mut g = Vector3::zeros();
            for (o, label) in self.obs.iter().zip(labels) {
                let Some(label) = label else { continue };
                let d = self.model.direction_groups[*label].direction;
                let res = o.n.dot(&(r * d));
                // ∂(nᵀ R exp(φ) D)/∂φ = −nᵀ R [D]×
                let j = -(o.n.transpose() * r * hat(&d)).transpose();
                h += j * j.transpose() * o.len;
                g += j * res * o.len;
            }
            let Some(step) = (h + Matrix3::identity() * 1e-9 * h.trace().max(1e-12))
                .cholesky()
                .map(|c| c.solve(&(-g)))
            else {
                break;
            };
            r *= SO3::exp(&step).matrix();
            if step.norm() < 1e-10 {
                break;
            }
        }
        r
    }

    /// Levenberg–Marquardt (Huber at `tol`) of `pose` on the endpoint distances of `pairs`:
    /// a step is kept only when it lowers the robust cost, so a poor start cannot diverge.
    fn refine_pose(&self, pose: &SE3, pairs: &[(usize, usize, f64)], tol: f64) -> SE3 {
        let huber = |r: f64| {
            if r.abs() <= tol {
                0.5 * r * r
            } else {
                tol * (r.abs() - 0.5 * tol)
            }
        };
        let cost = |pose: &SE3| -> f64 {
            pairs
                .iter()
                .map(|&(i, j, _)| {
                    self.pair_residuals(pose, i, j)
                        .map_or(0.5 * tol * tol * 4.0, |r| huber(r.x) + huber(r.y))
                })
                .sum()
        };
        let mut pose = *pose;
        let mut current = cost(&pose);
        let mut lambda = 1e-4;
        for _ in 0..REFINE_ITERATIONS {
            let mut h = Matrix6::zeros();
            let mut g = Vector6::zeros();
            for &(i, j, _) in pairs {
                let Some(r0) = self.pair_residuals(&pose, i, j) else {
                    continue;
                };
                let mut jac = nalgebra::Matrix2x6::zeros();
                let mut ok = true;
                for c in 0..6 {
                    let mut e = Vector6::zeros();
                    e[c] = 1e-6;
                    let (Some(rp), Some(rm)) = (
                        self.pair_residuals(&(pose * SE3::exp(&e)), i, j),
                        self.pair_residuals(&(pose * SE3::exp(&-e)), i, j),
                    ) else {
                        ok = false;
                        break;
                    };
                    jac.set_column(c, &((rp - rm) / 2e-6));
                }
                if !ok {
                    continue;
                }
                for k in 0..2 {
                    let w = if r0[k].abs() <= tol {
                        1.0
                    } else {
                        tol / r0[k].abs()
                    };
                    let row = jac.row(k).transpose();
                    h += row * row.transpose() * w;
                    g += row * r0[k] * w;
                }
            }
            let mut improved = false;
            for _ in 0..8 {
                let mut damped = h;
                for d in 0..6 {
                    damped[(d, d)] += lambda * h[(d, d)].max(1e-12);
                }
                let Some(step) = damped.cholesky().map(|c| c.solve(&(-g))) else {
                    lambda *= 10.0;
                    continue;
                };
                if !step.iter().all(|v| v.is_finite()) {
                    lambda *= 10.0;
                    continue;
                }
                let next = pose * SE3::exp(&step);
                let next_cost = cost(&next);
                if next_cost < current {
                    let converged = current - next_cost <= 1e-12 * current.max(1e-300);
                    pose = next;
                    current = next_cost;
                    lambda = (lambda / 3.0).max(1e-9);
                    improved = !converged;
                    break;
                }
                lambda *= 10.0;
            }
            if !improved {
                break;
            }
        }
        pose
    }

    /// Signed distances of detection `i`'s endpoints to the projected model line `j`.
    fn pair_residuals(&self, pose: &SE3, i: usize, j: usize) -> Option<Vector2<f64>> {
        let [a, b] = &self.model.lines[j];
        let p = self.project(&pose.act(a))?;
        let q = self.project(&pose.act(b))?;
        let l = Vector3::new(p.x, p.y, 1.0).cross(&Vector3::new(q.x, q.y, 1.0));
        let s = l.xy().norm();
        if s <= 1e-9 {
            return None;
        }
        let o = &self.obs[i];
        let d = |e: &Vector2<f64>| (l.x * e.x + l.y * e.y + l.z) / s;
        Some(Vector2::new(d(&o.a), d(&o.b)))
    }

    /// Associate at each tolerance in turn and refine; the final association at `inlier_px`.
    fn polish(&self, pose: &SE3, tolerances: &[f64], opts: &MatchOptions) -> Candidate {
        let mut pose = *pose;
        for &tol in tolerances {
            let (_, pairs) =
                self.associate(&self.project_model(&pose), tol, opts.overlap_margin_px);
            if pairs.len() < 3 {
                break;
            }
            pose = self.refine_pose(&pose, &pairs, tol.min(opts.inlier_px));
        }
        let (score, pairs) = self.associate(
            &self.project_model(&pose),
            opts.inlier_px,
            opts.overlap_margin_px,
        );
        Candidate { pose, score, pairs }
    }

    /// Whether `candidate` has enough inliers, in at least two directions.
    fn acceptable(&self, c: &Candidate, opts: &MatchOptions) -> bool {
        if c.pairs.len() < opts.min_lines.max(3) {
            return false;
        }
        let first = self.model.group_of(c.pairs[0].1);
        c.pairs
            .iter()
            .any(|&(_, j, _)| self.model.group_of(j) != first)
    }

    fn to_match(&self, c: &Candidate, obs: &[ObservedLine]) -> TargetMatch {
        let mut matched = vec![None; obs.len()];
        let mut sum_sq = 0.0;
        let mut count = 0usize;
        for &(i, j, _) in &c.pairs {
            matched[self.obs[i].index] = Some(j);
            if let Some(r) = self.pair_residuals(&c.pose, i, j) {
                sum_sq += r.norm_squared();
                count += 2;
            }
        }
        TargetMatch {
            t_cam_target: c.pose,
            pairs: matched
                .iter()
                .zip(obs)
                .filter_map(|(m, o)| m.map(|j| (o.id, j)))
                .collect(),
            rms_px: if count > 0 {
                (sum_sq / count as f64).sqrt()
            } else {
                0.0
            },
            unmatched: matched
                .iter()
                .zip(obs)
                .filter(|(m, _)| m.is_none())
                .map(|(_, o)| o.id)
                .collect(),
        }
    }

    /// Whether two rotations differ by a model symmetry (within 2°).
    fn same_up_to_symmetry(&self, r1: &Matrix3<f64>, r2: &Matrix3<f64>) -> bool {
        let cos_tol = 2f64.to_radians().cos();
        let rel = r1.transpose() * r2;
        self.model.symmetries.iter().any(|s| {
            // angle of relᵀ... via trace(Sᵀ rel) = 1 + 2 cos θ
            ((s.rotation.transpose() * rel).trace() - 1.0) * 0.5 >= cos_tol
        })
    }
}

/// Distance of `e` to the projected segment's line, pixels.
fn distance(seg: &ImageSegment, e: &Vector2<f64>) -> f64 {
    (seg.line.x * e.x + seg.line.y * e.y + seg.line.z).abs()
}

/// Whether the detection's endpoints lie along the projected segment (each at most `margin`
/// px beyond its ends).
fn overlaps(seg: &ImageSegment, o: &Prepared, margin: f64) -> bool {
    let d = seg.q - seg.p;
    let len = d.norm();
    if len <= 1e-9 {
        return false;
    }
    let u = d / len;
    let s = |e: &Vector2<f64>| (e - seg.p).dot(&u);
    let (sa, sb) = (s(&o.a), s(&o.b));
    sa.min(sb) >= -margin && sa.max(sb) <= len + margin
}

/// The rotation taking the orthonormal frame of `(d1, d2)` to that of `(c1, c2)`.
fn align(
    d1: &Vector3<f64>,
    d2: &Vector3<f64>,
    c1: &Vector3<f64>,
    c2: &Vector3<f64>,
) -> Option<Matrix3<f64>> {
    let frame = |x: &Vector3<f64>, y: &Vector3<f64>| -> Option<Matrix3<f64>> {
        let e1 = x.try_normalize(1e-12)?;
        let e2 = (y - e1 * e1.dot(y)).try_normalize(1e-9)?;
        Some(Matrix3::from_columns(&[e1, e2, e1.cross(&e2)]))
    };
    Some(frame(c1, c2)? * frame(d1, d2)?.transpose())
}

/// Match one view's detections to the model. With a `prior` (`T_cam_target` guess) the
/// detections are first associated locally around it; when that fails, or without a prior,
/// the full search of the module docs runs.
pub fn match_view(
    obs: &[ObservedLine],
    model: &TargetModel,
    k: &Matrix3<f64>,
    prior: Option<&SE3>,
    opts: &MatchOptions,
) -> Result<TargetMatch, MatchError> {
    let view = View::new(obs, model, k, opts)?;
    if let Some(prior) = prior
        && let Some(c) = match_local(&view, prior, &BTreeMap::new(), opts)
    {
        return Ok(view.to_match(&c, obs));
    }
    let c = match_from_scratch(&view, opts)?;
    Ok(view.to_match(&c, obs))
}

/// Match one view's detections to the model around a prior pose only (no search from
/// scratch): `None` when the detections do not fit the model near `prior`. For re-matching a
/// view whose own match disagreed with its neighbours in time.
pub fn match_near(
    obs: &[ObservedLine],
    model: &TargetModel,
    k: &Matrix3<f64>,
    prior: &SE3,
    opts: &MatchOptions,
) -> Option<TargetMatch> {
    let view = View::new(obs, model, k, opts).ok()?;
    let c = match_local(&view, prior, &BTreeMap::new(), opts)?;
    Some(view.to_match(&c, obs))
}

/// Local association around a prior pose, with forced `(prepared index → model line)` pairs.
fn match_local(
    view: &View,
    prior: &SE3,
    forced: &BTreeMap<usize, usize>,
    opts: &MatchOptions,
) -> Option<Candidate> {
    if view.obs.len() < opts.min_lines {
        return None;
    }
    let mut pose = *prior;
    let wide = opts.prior_search_px.max(opts.inlier_px);
    for tol in [wide, 0.5 * (wide + opts.inlier_px), opts.inlier_px] {
        let segments = view.project_model(&pose);
        let (_, mut pairs) = view.associate(&segments, tol, opts.overlap_margin_px);
        // Track identities override the nearest line when still plausible.
        for p in pairs.iter_mut() {
            if let Some(&j) = forced.get(&p.0)
                && let Some(seg) = &segments[j]
            {
                let o = &view.obs[p.0];
                let d = distance(seg, &o.a).max(distance(seg, &o.b));
                if d < wide {
                    *p = (p.0, j, d);
                }
            }
        }
        if pairs.len() < 3 {
            return None;
        }
        pose = view.refine_pose(&pose, &pairs, tol.min(opts.inlier_px * 2.0));
    }
    let c = view.polish(&pose, &[opts.inlier_px], opts);
    view.acceptable(&c, opts).then_some(c)
}

/// The full RANSAC search of the module docs.
fn match_from_scratch(view: &View, opts: &MatchOptions) -> Result<Candidate, MatchError> {
    let usable = view.obs.len();
    let needed = opts.min_lines.max(3);
    if usable < needed {
        return Err(MatchError::TooFewLines {
            found: usable,
            needed,
            min_length_px: opts.min_length_px,
        });
    }
    let groups = &view.model.direction_groups;
    let largest = groups.first().map_or(0, |g| g.lines.len());
    if groups.len() < 2 || largest < 2 {
        return Err(MatchError::ModelWithoutParallelLines {
            groups: groups.len(),
            largest,
        });
    }
    let first = view.obs[0].dir;
    let spread_deg = view
        .obs
        .iter()
        .map(|o| o.dir.perp(&first).abs().min(1.0).asin().to_degrees())
        .fold(0.0, f64::max);
    if spread_deg <= opts.direction_tolerance_deg {
        return Err(MatchError::OneImageDirection { usable, spread_deg });
    }
    let mut rng = SplitMix64(opts.seed);
    let tol_sin = opts.direction_tolerance_deg.to_radians().sin();
    let n = usable;

    // 1. Rotations, grouped into direction frames.
    let mut frames: Vec<Frame> = Vec::new();
    for _ in 0..opts.max_rotation_samples {
        let i = rng.below(n);
        let j = rng.below(n);
        let k = rng.below(n);
        if i == j || j == k || i == k {
            continue;
        }
        let (ni, nj, nk) = (&view.obs[i].n, &view.obs[j].n, &view.obs[k].n);
        let Some(v) = ni.cross(nj).try_normalize(1e-6) else {
            continue; // the same image line twice
        };
        let Some(e1) = (v - nk * nk.dot(&v)).try_normalize(1e-6) else {
            continue; // k itself points at the vanishing point
        };
        let e2 = nk.cross(&e1);
        for (g, group_g) in groups.iter().enumerate() {
            if group_g.lines.len() < 2 {
                continue;
            }
            for (h, group_h) in groups.iter().enumerate() {
                if h == g {
                    continue;
                }
                let (dg, dh) = (&group_g.direction, &group_h.direction);
                let cos = dg.dot(dh);
                if cos.abs() > 0.999 {
                    continue;
                }
                for sv in [1.0, -1.0] {
                    let vs = v * sv;
                    // w = α e1 + β e2 with wᵀ vs = cos
                    let alpha = cos / e1.dot(&vs);
                    if !alpha.is_finite() || alpha.abs() > 1.0 {
                        continue;
                    }
                    let beta = (1.0 - alpha * alpha).sqrt();
                    for sb in [1.0, -1.0] {
                        let w = e1 * alpha + e2 * (beta * sb);
                        let Some(r) = align(dg, dh, &vs, &w) else {
                            continue;
                        };
                        let (score, labels) = view.rotation_consensus(&r, tol_sin);
                        let worst_kept = if frames.len() >= opts.rotations_kept {
                            frames.last().map_or(0.0, |f| f.score)
                        } else {
                            0.0
                        };
                        if score <= worst_kept || labels.iter().flatten().count() < 3 {
                            continue;
                        }
                        let r = view.refine_rotation(&r, &labels);
                        let (score, labels) = view.rotation_consensus(&r, tol_sin);
                        insert_rotation(view, &mut frames, score, r, labels, opts.rotations_kept);
                    }
                }
            }
        }
    }

    // 2. Translations.
    let mut candidates: Vec<Candidate> = Vec::new();
    let mut hypotheses = 0usize;
    let mut segments: Vec<Option<ImageSegment>> = Vec::with_capacity(view.model.lines.len());
    for (r, labels) in frames.iter().flat_map(|f| f.labellings.iter()) {
        let labelled: Vec<usize> = (0..n).filter(|&i| labels[i].is_some()).collect();
        if labelled.len() < 3 {
            continue;
        }
        let rp: Vec<[Vector3<f64>; 2]> = view
            .model
            .lines
            .iter()
            .map(|[a, b]| [r * a, r * b])
            .collect();
        let Some(rot) = SO3::from_matrix(r) else {
            continue;
        };
        let mut best: Option<(f64, Vector3<f64>)> = None;
        let mut drawn = 0;
        let mut attempts = 0;
        while drawn < opts.max_translation_samples && attempts < 4 * opts.max_translation_samples {
            attempts += 1;
            let pick = [
                labelled[rng.below(labelled.len())],
                labelled[rng.below(labelled.len())],
                labelled[rng.below(labelled.len())],
            ];
            if pick[0] == pick[1] || pick[1] == pick[2] || pick[0] == pick[2] {
                continue;
            }
            let g: Vec<usize> = pick.iter().map(|&i| labels[i].unwrap_or(0)).collect();
            if g[0] == g[1] && g[1] == g[2] {
                continue;
            }
            let a = Matrix3::from_rows(&[
                view.obs[pick[0]].n.transpose(),
                view.obs[pick[1]].n.transpose(),
                view.obs[pick[2]].n.transpose(),
            ]);
            if a.determinant().abs() < 1e-4 {
                continue;
            }
            let Some(a_inv) = a.try_inverse() else {
                continue;
            };
            drawn += 1;
            for &j0 in &groups[g[0]].lines {
                for &j1 in &groups[g[1]].lines {
                    if j1 == j0 {
                        continue;
                    }
                    for &j2 in &groups[g[2]].lines {
                        if j2 == j0 || j2 == j1 {
                            continue;
                        }
                        let b = -Vector3::new(
                            view.obs[pick[0]].n.dot(&rp[j0][0]),
                            view.obs[pick[1]].n.dot(&rp[j1][0]),
                            view.obs[pick[2]].n.dot(&rp[j2][0]),
                        );
                        let t = a_inv * b;
                        hypotheses += 1;
                        let Some(score) =
                            view.score_labelled(r, &rp, &t, labels, opts, &mut segments)
                        else {
                            continue;
                        };
                        if best.is_none_or(|(s, _)| score > s) {
                            best = Some((score, t));
                        }
                    }
                }
            }
        }
        if let Some((score, t)) = best {
            candidates.push(Candidate {
                pose: SE3::from_parts(rot, t),
                score,
                pairs: Vec::new(),
            });
        }
    }

    // 3. Refinement of the best hypotheses.
    candidates.sort_by(|a, b| b.score.total_cmp(&a.score));
    candidates.truncate(opts.refine_candidates);
    let mut best: Option<Candidate> = None;
    for c in candidates {
        let refined = view.polish(&c.pose, &[opts.ransac_px, opts.inlier_px], opts);
        if best.as_ref().is_none_or(|b| refined.score > b.score) {
            best = Some(refined);
        }
    }
    match best {
        Some(c) if view.acceptable(&c, opts) => Ok(c),
        other => Err(MatchError::NoConsistentPose {
            usable,
            best: other.as_ref().map_or(0, |c| c.pairs.len()),
            best_directions: other.as_ref().map_or(0, |c| {
                let mut groups: Vec<Option<usize>> = c
                    .pairs
                    .iter()
                    .map(|&(_, j, _)| view.model.group_of(j))
                    .collect();
                groups.sort();
                groups.dedup();
                groups.len()
            }),
            needed,
            inlier_px: opts.inlier_px,
            hypotheses,
        }),
    }
}

/// Rotation hypotheses that point at the same vanishing points (one direction frame), each
/// relabelling of the model groups onto them kept once up to the model's symmetries.
struct Frame {
    /// The best consensus of its labellings.
    score: f64,
    /// `(R, labels)` per distinct labelling.
    labellings: Vec<(Matrix3<f64>, Vec<Option<usize>>)>,
}

/// Insert a rotation hypothesis into its frame (or a new frame), keeping the frames sorted by
/// score (stable) and at most `cap` of them.
fn insert_rotation(
    view: &View,
    frames: &mut Vec<Frame>,
    score: f64,
    r: Matrix3<f64>,
    labels: Vec<Option<usize>>,
    cap: usize,
) {
    let cos_tol = 2f64.to_radians().cos();
    let directions = &view.model.direction_groups;
    let same_frame = |r1: &Matrix3<f64>| {
        directions.iter().all(|g| {
            let d = r1 * g.direction;
            directions
                .iter()
                .any(|h| (r * h.direction).dot(&d).abs() >= cos_tol)
        })
    };
    let mut frame = match frames.iter().position(|f| same_frame(&f.labellings[0].0)) {
        Some(pos) => frames.remove(pos),
        None => Frame {
            score,
            labellings: Vec::new(),
        },
    };
    frame.score = frame.score.max(score);
    match frame
        .labellings
        .iter()
        .position(|(r1, _)| view.same_up_to_symmetry(r1, &r))
    {
        Some(_) => {}
        None => frame.labellings.push((r, labels)),
    }
    let at = frames.partition_point(|f| f.score >= frame.score);
    frames.insert(at, frame);
    frames.truncate(cap);
}

/// Options of [`match_windows`] beyond the per-view ones (defaults in `[brackets]`).
#[derive(Clone, Debug, PartialEq)]
pub struct SequenceOptions {
    /// Per-view matching.
    pub view: MatchOptions,
    /// Windows tried from scratch (richest first) to seed the propagation. \[3\]
    pub max_seed_windows: usize,
}

impl Default for SequenceOptions {
    fn default() -> Self {
        SequenceOptions {
            view: MatchOptions::default(),
            max_seed_windows: 3,
        }
    }
}

/// Match a sequence of windows (each a view; detections carry track ids).
///
/// The richest window (largest total length of usable detections) is matched from scratch
/// (up to [`SequenceOptions::max_seed_windows`] of them until one succeeds). From it the
/// match propagates forwards and then backwards: each window is associated locally around the
/// last matched pose, and a detection whose track was matched to model line `j` before keeps
/// `j` when it is still within [`MatchOptions::prior_search_px`]. When local association
/// fails the window is matched from scratch, and the symmetric pose (see the module docs) that
/// agrees best with the identities already assigned is chosen. Windows that cannot be
/// matched are `None`. Deterministic: windows are processed in a fixed order.
pub fn match_windows(
    windows: &[Vec<ObservedLine>],
    model: &TargetModel,
    k: &Matrix3<f64>,
    opts: &SequenceOptions,
) -> Vec<Option<TargetMatch>> {
    let mut out: Vec<Option<TargetMatch>> = vec![None; windows.len()];
    let richness = |w: &Vec<ObservedLine>| -> f64 {
        w.iter()
            .map(ObservedLine::length)
            .filter(|l| l.is_finite() && *l >= opts.view.min_length_px)
            .sum()
    };
    let mut order: Vec<usize> = (0..windows.len()).collect();
    order.sort_by(|&a, &b| richness(&windows[b]).total_cmp(&richness(&windows[a])));
    let mut seed = None;
    for &w in order.iter().take(opts.max_seed_windows) {
        if let Ok(m) = match_view(&windows[w], model, k, None, &opts.view) {
            seed = Some((w, m));
            break;
        }
    }
    let Some((seed, seed_match)) = seed else {
        return out;
    };
    let mut seed_tracks = BTreeMap::new();
    record_tracks(&mut seed_tracks, &windows[seed], &seed_match);
    let seed_pose = seed_match.t_cam_target;
    out[seed] = Some(seed_match);
    let forward: Vec<usize> = (seed + 1..windows.len()).collect();
    let backward: Vec<usize> = (0..seed).rev().collect();
    for pass in [forward, backward] {
        let mut pose = seed_pose;
        let mut tracks = seed_tracks.clone();
        for w in pass {
            let obs = &windows[w];
            let Ok(view) = View::new(obs, model, k, &opts.view) else {
                continue;
            };
            let forced: BTreeMap<usize, usize> = view
                .obs
                .iter()
                .enumerate()
                .filter_map(|(i, o)| Some((i, *tracks.get(&obs[o.index].track?)?)))
                .collect();
            let found = match_local(&view, &pose, &forced, &opts.view).or_else(|| {
                match_from_scratch(&view, &opts.view)
                    .ok()
                    .map(|c| agree_with_tracks(&view, c, &forced))
            });
            if let Some(c) = found {
                let m = view.to_match(&c, obs);
                record_tracks(&mut tracks, obs, &m);
                pose = m.t_cam_target;
                out[w] = Some(m);
            }
        }
    }
    out
}

/// Remember the model line of every matched detection's track.
fn record_tracks(tracks: &mut BTreeMap<u64, usize>, obs: &[ObservedLine], m: &TargetMatch) {
    let by_id: BTreeMap<usize, Option<u64>> = obs.iter().map(|o| (o.id, o.track)).collect();
    for &(id, j) in &m.pairs {
        if let Some(Some(track)) = by_id.get(&id) {
            tracks.insert(*track, j);
        }
    }
}

/// Among the symmetric equivalents `T · S` of a candidate, the one whose model indices agree
/// with most of the `forced` identities (the identity on ties).
fn agree_with_tracks(view: &View, c: Candidate, forced: &BTreeMap<usize, usize>) -> Candidate {
    if forced.is_empty() {
        return c;
    }
    let mut best: Option<(usize, usize)> = None; // (agreements, symmetry)
    for (s, sym) in view.model.symmetries.iter().enumerate() {
        // Under T·S, the detection matched to line j under T is line S⁻¹(j): the line that S
        // maps onto j.
        let agree = c
            .pairs
            .iter()
            .filter(|&&(i, j, _)| {
                forced
                    .get(&i)
                    .is_some_and(|&f| sym.permutation.get(f) == Some(&j))
            })
            .count();
        if best.is_none_or(|(a, _)| agree > a) {
            best = Some((agree, s));
        }
    }
    let Some((_, s)) = best else { return c };
    let sym = &view.model.symmetries[s];
    let Some(rot) = SO3::from_matrix(&sym.rotation) else {
        return c;
    };
    let pose = c.pose * SE3::from_parts(rot, Vector3::zeros());
    let mut inverse = vec![0; sym.permutation.len()];
    for (j, &sj) in sym.permutation.iter().enumerate() {
        inverse[sj] = j;
    }
    Candidate {
        pose,
        score: c.score,
        pairs: c
            .pairs
            .iter()
            .map(|&(i, j, d)| (i, inverse[j], d))
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::TargetShape;
    use crate::rng::SplitMix64;
    use crate::testing::line_matching::{
        Accuracy, FOCAL_PX, ViewSpec, assignment_accuracy, k_with_focal, synthetic_view, true_k,
    };

    fn box_model() -> TargetModel {
        TargetModel::from_shape(&TargetShape::Box {
            size_m: [0.6, 0.4, 0.3],
        })
    }

    /// Matches `views` random views; returns (matched views, summed accuracy, worst errors).
    fn run(
        model: &TargetModel,
        spec: &ViewSpec,
        guess: &Matrix3<f64>,
        views: usize,
        seed: u64,
    ) -> (usize, usize, usize, f64, f64, usize) {
        let mut rng = SplitMix64(seed);
        let (mut matched, mut correct, mut pairs) = (0, 0, 0);
        let (mut worst_rot, mut worst_trans) = (0.0f64, 0.0f64);
        let mut attempted = 0;
        for _ in 0..views {
            let view = synthetic_view(model, spec, &mut rng);
            if view.truth.iter().flatten().count() < 5 {
                continue; // not enough of the target visible to require a match
            }
            attempted += 1;
            let m = match match_view(&view.observed, model, guess, None, &MatchOptions::default()) {
                Ok(m) => m,
                Err(e) => {
                    eprintln!(
                        "view {attempted}: {e} ({} true lines of {})",
                        view.truth.iter().flatten().count(),
                        view.truth.len()
                    );
                    continue;
                }
            };
            let acc: Accuracy = assignment_accuracy(model, &view, &m, guess);
            matched += 1;
            correct += acc.correct_pairs;
            pairs += acc.pairs;
            worst_rot = worst_rot.max(acc.rotation_deg);
            worst_trans = worst_trans.max(acc.translation_rel);
        }
        (matched, correct, pairs, worst_rot, worst_trans, attempted)
    }

    fn rate(correct: usize, pairs: usize) -> f64 {
        correct as f64 / pairs.max(1) as f64
    }

    #[test]
    fn box_with_thirty_percent_spurious_lines_is_matched_correctly() {
        let model = box_model();
        let spec = ViewSpec::default();
        let (matched, correct, pairs, rot, trans, attempted) = run(&model, &spec, &true_k(), 12, 1);
        assert!(attempted >= 10, "{attempted}");
        assert_eq!(matched, attempted);
        assert!(rate(correct, pairs) >= 0.95, "{correct}/{pairs}");
        assert!(rot < 1.0, "rotation error {rot}°");
        assert!(trans < 0.02, "translation error {trans}");
    }

    #[test]
    fn box_with_half_spurious_and_three_occluded_edges_is_matched_correctly() {
        let model = box_model();
        let spec = ViewSpec {
            spurious_fraction: 0.5,
            occluded_lines: 3,
            ..ViewSpec::default()
        };
        let (matched, correct, pairs, rot, trans, attempted) = run(&model, &spec, &true_k(), 12, 2);
        assert!(attempted >= 6, "{attempted}");
        assert!(
            matched as f64 >= 0.9 * attempted as f64,
            "{matched}/{attempted}"
        );
        assert!(rate(correct, pairs) >= 0.95, "{correct}/{pairs}");
        assert!(rot < 1.5, "rotation error {rot}°");
        assert!(trans < 0.03, "translation error {trans}");
    }

    #[test]
    fn box_among_room_edges_is_matched_correctly() {
        // 25 room edges sharing three vanishing points: many wrong rotations explain more
        // detections' directions than the box's own (measured: 13 of 13 views matched, 102 of
        // 102 pairs right; with 40 frames kept instead of 150, 9 of 13 and 57 of 66, worst
        // rotation 94° off)
        let model = box_model();
        let spec = ViewSpec {
            spurious_fraction: 0.0,
            room_lines: 25,
            ..ViewSpec::default()
        };
        let (matched, correct, pairs, rot, trans, attempted) = run(&model, &spec, &true_k(), 16, 5);
        assert!(attempted >= 10, "{attempted}");
        assert!(matched + 1 >= attempted, "{matched}/{attempted}");
        assert!(rate(correct, pairs) >= 0.95, "{correct}/{pairs}");
        assert!(rot < 1.0, "rotation error {rot}°");
        assert!(trans < 0.02, "translation error {trans}");
    }

    #[test]
    fn focal_guess_three_percent_off_still_matches() {
        let model = box_model();
        let guess = k_with_focal(FOCAL_PX * 1.03);
        let (matched, correct, pairs, rot, trans, attempted) =
            run(&model, &ViewSpec::default(), &guess, 12, 3);
        assert_eq!(matched, attempted);
        assert!(rate(correct, pairs) >= 0.95, "{correct}/{pairs}");
        // the pose absorbs the focal error mostly as depth: ~3 % translation
        assert!(rot < 2.0, "rotation error {rot}°");
        assert!(trans < 0.06, "translation error {trans}");
    }

    #[test]
    fn checkerboard_grid_is_matched_correctly() {
        let model = TargetModel::from_shape(&TargetShape::Checkerboard {
            inner_corners: [7, 5],
            square_m: 0.08,
        });
        let spec = ViewSpec {
            distance_m: [1.0, 2.5],
            ..ViewSpec::default()
        };
        let (matched, correct, pairs, rot, trans, attempted) = run(&model, &spec, &true_k(), 8, 4);
        assert!(attempted >= 6, "{attempted}");
        assert!(
            matched as f64 >= 0.85 * attempted as f64,
            "{matched}/{attempted}"
        );
        assert!(rate(correct, pairs) >= 0.95, "{correct}/{pairs}");
        assert!(rot < 1.5, "rotation error {rot}°");
        assert!(trans < 0.03, "translation error {trans}");
    }

    #[test]
    fn too_few_lines_is_an_error_with_found_and_needed() {
        let model = box_model();
        let obs: Vec<ObservedLine> = (0..3)
            .map(|i| ObservedLine {
                id: i,
                a: Vector2::new(100.0 + 50.0 * i as f64, 100.0),
                b: Vector2::new(120.0 + 50.0 * i as f64, 400.0),
                support: 10,
                track: None,
            })
            .chain(std::iter::once(ObservedLine {
                id: 3,
                a: Vector2::new(10.0, 10.0),
                b: Vector2::new(14.0, 12.0), // 4.5 px: too short to count
                support: 3,
                track: None,
            }))
            .collect();
        let err = match_view(&obs, &model, &true_k(), None, &MatchOptions::default())
            .expect_err("three lines cannot fix a pose robustly");
        assert_eq!(
            err,
            MatchError::TooFewLines {
                found: 3,
                needed: 5,
                min_length_px: 15.0
            }
        );
        let text = err.to_string();
        assert!(
            text.contains("found 3") && text.contains("need 5"),
            "{text}"
        );
    }

    #[test]
    fn lines_of_one_image_direction_are_refused_before_the_search() {
        let model = box_model();
        // six near-vertical stripes, drawn either way round, within 1.2° of each other
        let obs: Vec<ObservedLine> = (0..6)
            .map(|i| {
                let (x, tilt) = (
                    100.0 + 150.0 * i as f64,
                    [0.0, 3.0, -2.0, 6.0, -6.0, 1.0][i],
                );
                let (a, b) = (Vector2::new(x, 100.0), Vector2::new(x + tilt, 400.0));
                ObservedLine {
                    id: i,
                    a: if i % 2 == 0 { a } else { b },
                    b: if i % 2 == 0 { b } else { a },
                    support: 10,
                    track: None,
                }
            })
            .collect();
        let err = match_view(&obs, &model, &true_k(), None, &MatchOptions::default())
            .expect_err("one direction cannot fix a pose");
        let MatchError::OneImageDirection { usable, spread_deg } = err else {
            panic!("{err:?}");
        };
        assert_eq!(usable, 6);
        // the widest is 6 px over 300 px from the first (0°): 1.15°
        assert!((spread_deg - 1.146).abs() < 0.01, "{spread_deg}");
        // a crossing line lets the search run (and fail on its own terms)
        let mut crossing = obs.clone();
        crossing.push(ObservedLine {
            id: 6,
            a: Vector2::new(100.0, 500.0),
            b: Vector2::new(700.0, 520.0),
            support: 10,
            track: None,
        });
        let r = match_view(&crossing, &model, &true_k(), None, &MatchOptions::default());
        assert!(
            !matches!(r, Err(MatchError::OneImageDirection { .. })),
            "{r:?}"
        );
    }

    #[test]
    fn only_spurious_lines_give_no_match() {
        let model = box_model();
        let mut rng = SplitMix64(9);
        let obs: Vec<ObservedLine> = (0..15)
            .map(|id| {
                let a = Vector2::new(rng.uniform(0.0, 1279.0), rng.uniform(0.0, 719.0));
                let ang = rng.uniform(0.0, std::f64::consts::PI);
                let b = a + Vector2::new(ang.cos(), ang.sin()) * rng.uniform(40.0, 300.0);
                ObservedLine {
                    id,
                    a,
                    b,
                    support: 10,
                    track: None,
                }
            })
            .collect();
        let r = match_view(&obs, &model, &true_k(), None, &MatchOptions::default());
        assert!(
            matches!(r, Err(MatchError::NoConsistentPose { .. })),
            "random segments matched: {r:?}"
        );
    }

    #[test]
    fn prior_pose_is_refined_locally_and_result_is_deterministic() {
        let model = box_model();
        let mut rng = SplitMix64(5);
        let view =
            std::iter::repeat_with(|| synthetic_view(&model, &ViewSpec::default(), &mut rng))
                .find(|v| v.truth.iter().flatten().count() >= 7)
                .expect("some view shows 7 edges");
        // a prior 2° and 3 cm off
        let prior =
            view.t_cam_target * SE3::exp(&Vector6::new(0.03, -0.02, 0.01, 0.02, -0.03, 0.01));
        let opts = MatchOptions::default();
        let m = match_view(&view.observed, &model, &true_k(), Some(&prior), &opts)
            .expect("local match");
        let acc = assignment_accuracy(&model, &view, &m, &true_k());
        assert_eq!(acc.correct_pairs, acc.pairs);
        assert!(acc.pairs >= acc.true_lines - 1, "{acc:?}");
        assert!(
            acc.rotation_deg < 0.5 && acc.translation_rel < 0.01,
            "{acc:?}"
        );
        assert!(m.rms_px < 1.5, "{}", m.rms_px);
        assert_eq!(
            m.pairs.len() + m.unmatched.len(),
            view.observed.len(),
            "every detection is paired or unmatched"
        );
        let again = match_view(&view.observed, &model, &true_k(), Some(&prior), &opts)
            .expect("local match");
        assert_eq!(m, again);
        let scratch_a = match_view(&view.observed, &model, &true_k(), None, &opts);
        let scratch_b = match_view(&view.observed, &model, &true_k(), None, &opts);
        assert_eq!(scratch_a, scratch_b);
    }

    /// A target moving slowly in front of the camera: its lines keep one track id per model
    /// line across windows; spurious lines get fresh ids.
    fn sequence(
        model: &TargetModel,
        windows: usize,
        rng: &mut SplitMix64,
    ) -> (Vec<Vec<ObservedLine>>, Vec<SE3>) {
        let start = crate::testing::line_matching::random_pose(rng, [1.5, 2.0]);
        let step = Vector6::new(0.004, 0.002, -0.003, 0.01, 0.006, -0.008);
        let k = true_k();
        let mut out = Vec::new();
        let mut poses = Vec::new();
        let mut next_spurious = 1000u64;
        for w in 0..windows {
            let pose = start * SE3::exp(&(step * w as f64));
            let eye = pose.inverse_act(&Vector3::zeros());
            let mut obs = Vec::new();
            for (j, [a, b]) in model.lines.iter().enumerate() {
                // front edges only: some face through the edge faces the eye
                let mid = (a + b) * 0.5;
                let front = (0..3).any(|ax| {
                    let ext = [0.3, 0.2, 0.15][ax];
                    (mid[ax].abs() - ext).abs() < 1e-9
                        && (eye[ax] - mid[ax]) * mid[ax].signum() > 0.0
                });
                if !front {
                    continue;
                }
                let (pa, pb) = (pose.act(a), pose.act(b));
                let (ha, hb) = (k * pa, k * pb);
                let noise = |rng: &mut SplitMix64| Vector2::new(rng.normal(), rng.normal()) * 0.5;
                obs.push(ObservedLine {
                    id: obs.len(),
                    a: Vector2::new(ha.x / ha.z, ha.y / ha.z) + noise(rng),
                    b: Vector2::new(hb.x / hb.z, hb.y / hb.z) + noise(rng),
                    support: 50,
                    track: Some(j as u64),
                });
            }
            for _ in 0..4 {
                let a = Vector2::new(rng.uniform(0.0, 1279.0), rng.uniform(0.0, 719.0));
                let ang = rng.uniform(0.0, std::f64::consts::PI);
                let b = a + Vector2::new(ang.cos(), ang.sin()) * rng.uniform(40.0, 300.0);
                obs.push(ObservedLine {
                    id: obs.len(),
                    a,
                    b,
                    support: 10,
                    track: Some(next_spurious),
                });
                next_spurious += 1;
            }
            out.push(obs);
            poses.push(pose);
        }
        (out, poses)
    }

    #[test]
    fn sequence_propagates_poses_and_keeps_track_identities() {
        let model = box_model();
        let mut rng = SplitMix64(11);
        let (windows, poses) = sequence(&model, 8, &mut rng);
        let opts = SequenceOptions::default();
        let matches = match_windows(&windows, &model, &true_k(), &opts);
        assert_eq!(matches.len(), 8);
        let mut identity: BTreeMap<u64, usize> = BTreeMap::new();
        for (w, m) in matches.iter().enumerate() {
            let m = m.as_ref().unwrap_or_else(|| panic!("window {w} unmatched"));
            let err = poses[w]
                .rotation()
                .inverse()
                .compose(m.t_cam_target.rotation());
            let truth_sym = model.symmetries.iter().any(|s| {
                let sr = SO3::from_matrix(&s.rotation).expect("a rotation");
                err.compose(&sr).angle().to_degrees() < 1.0
                    || sr.compose(&err).angle().to_degrees() < 1.0
            });
            assert!(
                truth_sym,
                "window {w}: pose off by {:.2}°",
                err.angle().to_degrees()
            );
            for &(id, j) in &m.pairs {
                let track = windows[w][id]
                    .track
                    .expect("all synthetic lines are tracked");
                assert!(track < 1000, "window {w}: spurious line {id} matched");
                // one model line per track over the whole sequence
                assert_eq!(
                    *identity.entry(track).or_insert(j),
                    j,
                    "track {track} relabelled"
                );
            }
        }
        assert_eq!(matches, match_windows(&windows, &model, &true_k(), &opts));
    }
}
