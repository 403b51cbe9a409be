//! Diagnostic (no library change): which channel pairs carry mutual information about the
//! rotation on OpenCalib's real sample (shared/data/opencalib_lidar2cam), and which search
//! finds the reference's basin from a 3° start. What `examples/mi_opencalib`'s second table
//! (local-contrast intensity, fixed view, grid multi-start) was chosen from.
//!
//! ```sh
//! RIGCAL_DATA=../shared/data cargo run --release --example mi_opencalib_probe -- GROUPS
//! ```
//!
//! `GROUPS` is a string of letters, each adding a set of channel pairs:
//! `a` intensity / image (all, ground only) and ring edges / gradient (the existing pairs);
//! `b` range jumps along and across rings (foreground point or silhouette midpoint) /
//! gradient magnitude or directional gradients; `c` the same with only the jump's
//! neighbourhood (edge point and two off-edge points); `d` intensity and edges on fixed
//! pixel boxes; `e` local contrast normalisation of the image and/or the lidar intensity
//! (`LCN_SIGMA`, `LCN_HALF`); `f`, `g` LCN variants (pooled with edges, salient points only);
//! `h`, `i` intensity / LCN image for several σ, bins and boxes; `j` the same from five ±3°
//! starts (`SIGMAS=30,45`, `MARGINS=210`); `k` the sum of the σ = 30, 45, 60 MIs; `s` sums
//! of intensity and edge MIs. Then what to run on each: 1-D sweeps through the reference
//! (±4°, 0.1° steps, blur 0/2/4/8 px; skipped with `q`), `p` two pipelines from the start
//! (rotation grid + ascent, ascent alone), `m` a 5×5×5 grid multi-start of the fine ascent
//! (the four best local maxima and the rank of the one nearest the reference), `r` the
//! ascent from the reference itself (is it a local maximum?), `o` PNG overlays of the jump
//! points at the reference and 1.2° off in pitch (/tmp/oc_edges_*.png). `CONT=1` keeps only
//! jumps continued by a neighbouring jump; `GH=0.4` is the height above the RANSAC ground
//! plane below which points count as ground.

use nalgebra::Vector3;
use rigcal::geometry::SE3;
use rigcal::geometry::camera::CameraModel;
use rigcal::graph::factors::mutual_information::{MiScene, MutualInformation};
use rigcal::graph::factors::mutual_information_channels::gradient_magnitude;
use rigcal::init::mi_refine::level_objective;
use rigcal::lidar::ransac_plane::{RansacOptions, ransac_plane};
use rigcal::lidar::ring_edges::{RingEdgeOptions, jump_edges};
use rigcal::sources::image_file::GrayImage;
use rigcal::testing::opencalib::{Lidar2CamSample, MiChannels};

fn p99_normalise(mut g: GrayImage) -> GrayImage {
    let mut s = g.data.clone();
    let k = ((s.len() - 1) as f64 * 0.99).round() as usize;
    let p = *s.select_nth_unstable_by(k, f32::total_cmp).1;
    if p > 0.0 {
        for v in &mut g.data {
            *v = (*v / p).min(1.0);
        }
    }
    g
}

/// |∂x| and |∂y| of the blurred image (Sobel), each p99-normalised.
fn directional(image: &GrayImage, sigma: f64) -> (GrayImage, GrayImage) {
    let g = image.gaussian_blur(sigma);
    let (w, h) = (g.width, g.height);
    let at = |x: isize, y: isize| {
        g.data[(y.clamp(0, h as isize - 1) as usize) * w + x.clamp(0, w as isize - 1) as usize]
    };
    let mut gx = GrayImage::new(w, h);
    let mut gy = GrayImage::new(w, h);
    for y in 0..h as isize {
        for x in 0..w as isize {
            let dx = (at(x + 1, y - 1) + 2.0 * at(x + 1, y) + at(x + 1, y + 1))
                - (at(x - 1, y - 1) + 2.0 * at(x - 1, y) + at(x - 1, y + 1));
            let dy = (at(x - 1, y + 1) + 2.0 * at(x, y + 1) + at(x + 1, y + 1))
                - (at(x - 1, y - 1) + 2.0 * at(x, y - 1) + at(x + 1, y - 1));
            gx.data[y as usize * w + x as usize] = 0.125 * dx.abs();
            gy.data[y as usize * w + x as usize] = 0.125 * dy.abs();
        }
    }
    (p99_normalise(gx), p99_normalise(gy))
}

/// Vertical (cross-ring) jump edges: for adjacent rings (by mean elevation), each point's
/// nearest-azimuth partner on the next ring; a range jump marks the nearer point, unless both
/// are ground.
fn vertical_edges(
    points: &[Vector3<f64>],
    rings: &[u16],
    ground: &[bool],
) -> (Vec<f64>, Vec<(usize, usize)>) {
    let opts = RingEdgeOptions::default();
    let mut by_ring: std::collections::BTreeMap<u16, Vec<(f64, u32)>> = Default::default();
    for (i, p) in points.iter().enumerate() {
        by_ring
            .entry(rings[i])
            .or_default()
            .push((p.y.atan2(p.x), i as u32));
    }
    let mut order: Vec<(f64, u16)> = by_ring
        .iter()
        .map(|(r, v)| {
            let e = v
                .iter()
                .map(|&(_, i)| {
                    let p = points[i as usize];
                    p.z.atan2((p.x * p.x + p.y * p.y).sqrt())
                })
                .sum::<f64>()
                / v.len() as f64;
            (e, *r)
        })
        .collect();
    order.sort_by(|a, b| a.0.total_cmp(&b.0));
    for v in by_ring.values_mut() {
        v.sort_by(|a, b| a.0.total_cmp(&b.0));
    }
    let mut out = vec![0.0; points.len()];
    let mut pairs = vec![];
    for w in order.windows(2) {
        let (lo, hi) = (&by_ring[&w[0].1], &by_ring[&w[1].1]);
        if hi.len() < 2 {
            continue;
        }
        let step = 2.0 * std::f64::consts::TAU / hi.len() as f64;
        for &(az, i) in lo {
            let k = hi.partition_point(|x| x.0 < az);
            let mut best = None;
            for c in [k.saturating_sub(1), k.min(hi.len() - 1)] {
                let d = (hi[c].0 - az).abs();
                if d < step && best.is_none_or(|(bd, _)| d < bd) {
                    best = Some((d, hi[c].1));
                }
            }
            let Some((_, j)) = best else { continue };
            let (a, b) = (i as usize, j as usize);
            if ground[a] && ground[b] {
                continue;
            }
            let (ra, rb) = (points[a].norm(), points[b].norm());
            let thr = opts.min_jump_m.max(opts.relative_jump * ra.min(rb));
            if (ra - rb).abs() > thr {
                out[if ra < rb { a } else { b }] = 1.0;
                pairs.push(if ra < rb { (a, b) } else { (b, a) });
            }
        }
    }
    (out, pairs)
}

/// Edge scene: one virtual point per jump (foreground, background) at the foreground range,
/// halfway in direction between the two (the silhouette), value 1; every point that is not a
/// foreground point, value 0.
/// Local edge scene: per jump the silhouette point (value 1) and, at `spread` times their
/// distance from it on either side, two off-edge points (value 0), all at the foreground
/// range.
fn local_edge_scene(
    points: &[Vector3<f64>],
    pairs: &[(usize, usize)],
    keep: &dyn Fn(usize) -> bool,
    spread: f64,
    map: &GrayImage,
) -> MiScene {
    let mut pts = vec![];
    let mut vals = vec![];
    for &(a, b) in pairs {
        if !keep(a) {
            continue;
        }
        let (da, db) = (points[a].normalize(), points[b].normalize());
        let r = points[a].norm();
        let mid = (da + db).normalize();
        pts.push(mid * r);
        vals.push(1.0);
        for d in [da, db] {
            pts.push((mid + (d - mid) * spread).normalize() * r);
            vals.push(0.0);
        }
    }
    MiScene {
        points: pts,
        intensities: vals,
        map: map.clone(),
    }
}

fn edge_scene(
    points: &[Vector3<f64>],
    pairs: &[(usize, usize)],
    keep: &dyn Fn(usize) -> bool,
    midpoint: bool,
    map: &GrayImage,
) -> MiScene {
    let mut fg = vec![false; points.len()];
    let mut pts = vec![];
    let mut vals = vec![];
    for &(a, b) in pairs {
        if !keep(a) {
            continue;
        }
        fg[a] = true;
        let (pa, pb) = (points[a], points[b]);
        let p = if midpoint {
            (pa / pa.norm() + pb / pb.norm()).normalize() * pa.norm()
        } else {
            pa
        };
        pts.push(p);
        vals.push(1.0);
    }
    for (i, p) in points.iter().enumerate() {
        if keep(i) && !fg[i] {
            pts.push(*p);
            vals.push(0.0);
        }
    }
    MiScene {
        points: pts,
        intensities: vals,
        map: map.clone(),
    }
}

/// Keeps the jumps that continue: another jump whose foreground point is within 0.6° in
/// direction (vertically for horizontal jumps, `vertical_continuation`, horizontally for
/// vertical ones) and within 10 % in range.
fn continuous(
    points: &[Vector3<f64>],
    pairs: &[(usize, usize)],
    vertical_continuation: bool,
) -> Vec<(usize, usize)> {
    let dir = |p: &Vector3<f64>| {
        let az = p.y.atan2(p.x);
        let el = p.z.atan2((p.x * p.x + p.y * p.y).sqrt());
        (az, el)
    };
    let info: Vec<(f64, f64, f64)> = pairs
        .iter()
        .map(|&(a, _)| {
            let (az, el) = dir(&points[a]);
            (az, el, points[a].norm())
        })
        .collect();
    let lim = 0.6f64.to_radians();
    let mut keep = vec![];
    for (k, &(az, el, r)) in info.iter().enumerate() {
        let ok = info.iter().enumerate().any(|(j, &(az2, el2, r2))| {
            if j == k || (r - r2).abs() > 0.1 * r.min(r2) {
                return false;
            }
            let (daz, del) = ((az - az2).abs(), (el - el2).abs());
            if vertical_continuation {
                del > 0.01f64.to_radians() && del < lim && daz < 0.5 * lim
            } else {
                daz > 0.0 && daz < lim && del < 0.5 * lim
            }
        });
        if ok {
            keep.push(pairs[k]);
        }
    }
    keep
}

/// `o` with only the points that project inside `[x0, x1] × [y0, y1]` at `pose`.
fn boxed(
    o: &MutualInformation,
    pose: &SE3,
    x0: f64,
    x1: f64,
    y0: f64,
    y1: f64,
) -> MutualInformation {
    let mut o = o.clone();
    for sc in &mut o.scenes {
        let keep: Vec<usize> = (0..sc.points.len())
            .filter(|&i| {
                let pc = pose.act(&sc.points[i]);
                pc.z > 0.5
                    && o.camera
                        .project(&pc)
                        .is_some_and(|q| q.x >= x0 && q.x <= x1 && q.y >= y0 && q.y <= y1)
            })
            .collect();
        sc.points = keep.iter().map(|&i| sc.points[i]).collect();
        sc.intensities = keep.iter().map(|&i| sc.intensities[i]).collect();
    }
    o
}

/// Local contrast normalisation: `½ + ½ tanh((I − μ_σ) / (2 s_σ + ε))` with the Gaussian
/// local mean and standard deviation at scale `sigma`.
fn lcn_image(image: &GrayImage, sigma: f64) -> GrayImage {
    let mu = image.gaussian_blur(sigma);
    let mut sq = image.clone();
    for v in &mut sq.data {
        *v *= *v;
    }
    let m2 = sq.gaussian_blur(sigma);
    let mut out = image.clone();
    for k in 0..out.data.len() {
        let var = (m2.data[k] - mu.data[k] * mu.data[k]).max(0.0);
        let z = (image.data[k] - mu.data[k]) / (2.0 * var.sqrt() + 0.01);
        out.data[k] = 0.5 + 0.5 * z.tanh();
    }
    out
}

/// The same along each ring: mean and standard deviation over `±half` azimuth neighbours.
fn lcn_lidar(points: &[Vector3<f64>], rings: &[u16], values: &[f64], half: usize) -> Vec<f64> {
    let mut by_ring: std::collections::BTreeMap<u16, Vec<(f64, usize)>> = Default::default();
    for (i, p) in points.iter().enumerate() {
        by_ring
            .entry(rings[i])
            .or_default()
            .push((p.y.atan2(p.x), i));
    }
    let mut out = vec![0.5; points.len()];
    for v in by_ring.values_mut() {
        v.sort_by(|a, b| a.0.total_cmp(&b.0));
        let n = v.len();
        for k in 0..n {
            let lo = k.saturating_sub(half);
            let hi = (k + half + 1).min(n);
            let w: Vec<f64> = v[lo..hi].iter().map(|&(_, i)| values[i]).collect();
            let m = w.iter().sum::<f64>() / w.len() as f64;
            let var = w.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / w.len() as f64;
            let z = (values[v[k].1] - m) / (2.0 * var.sqrt() + 0.01);
            out[v[k].1] = 0.5 + 0.5 * z.tanh();
        }
    }
    out
}

fn errors(t_ref: &SE3, t: &SE3) -> ([f64; 3], f64) {
    let d = t_ref.inverse().compose(t);
    let (_, rpy) = d.to_xyz_rpy_deg();
    (rpy, d.rotation().angle().to_degrees())
}

fn pipelines(name: &str, o: &MutualInformation, t_ref: &SE3, start: &SE3) {
    use rigcal::init::mi_refine::{MiRefineOptions, refine_mi, rotation_grid_search};
    for (tag, grid) in [("grid b4 + refine 4,2,1", true), ("refine 16..1", false)] {
        let t0 = std::time::Instant::now();
        let r = if grid {
            let options = MiRefineOptions {
                rotation_only: true,
                blur_px: vec![4.0, 2.0, 1.0],
                ..MiRefineOptions::default()
            };
            rotation_grid_search(o, start, 4.5, 1.5, 4.0)
                .and_then(|(p, _)| rotation_grid_search(o, &p, 1.0, 0.25, 2.0))
                .and_then(|(p, _)| refine_mi(o, &p, &options))
        } else {
            let options = MiRefineOptions {
                rotation_only: true,
                blur_px: vec![16.0, 8.0, 4.0, 2.0, 1.0],
                ..MiRefineOptions::default()
            };
            refine_mi(o, start, &options)
        };
        match r {
            Ok(r) => {
                let (e, a) = errors(t_ref, &r.t_cam_lidar);
                println!(
                    "  PIPE {name:36} {tag:24}: end r/p/y {:+.3} {:+.3} {:+.3}  angle {a:.3}  {:.1} s",
                    e[0],
                    e[1],
                    e[2],
                    t0.elapsed().as_secs_f64()
                );
            }
            Err(e) => println!("  PIPE {name} {tag}: {e}"),
        }
    }
}

/// The points within `±half` ring neighbours of a point whose value is outside `[lo, hi]`.
fn near_salient(
    points: &[Vector3<f64>],
    rings: &[u16],
    values: &[f64],
    lo: f64,
    hi: f64,
    half: usize,
) -> Vec<bool> {
    let mut by_ring: std::collections::BTreeMap<u16, Vec<(f64, usize)>> = Default::default();
    for (i, p) in points.iter().enumerate() {
        by_ring
            .entry(rings[i])
            .or_default()
            .push((p.y.atan2(p.x), i));
    }
    let mut out = vec![false; points.len()];
    for v in by_ring.values_mut() {
        v.sort_by(|a, b| a.0.total_cmp(&b.0));
        let n = v.len();
        for k in 0..n {
            let x = values[v[k].1];
            if x < lo || x > hi {
                for j in k.saturating_sub(half)..(k + half + 1).min(n) {
                    out[v[j].1] = true;
                }
            }
        }
    }
    out
}

/// Σ wₖ MIₖ and its derivatives.
fn eval_sum(
    objs: &[(f64, MutualInformation)],
    pose: &SE3,
) -> Option<(f64, nalgebra::Vector6<f64>, nalgebra::Matrix6<f64>)> {
    let mut mi = 0.0;
    let mut g = nalgebra::Vector6::zeros();
    let mut h = nalgebra::Matrix6::zeros();
    for (w, o) in objs {
        let e = o.evaluate(pose, true).ok()?;
        mi += w * e.mi;
        g += e.gradient * *w;
        h += e.hessian * *w;
    }
    Some((mi, g, h))
}

/// Damped Newton ascent of the rotation on Σ wₖ MIₖ, coarse to fine.
fn ascend_sum(objs: &[(f64, MutualInformation)], start: &SE3, blurs: &[f64]) -> Option<(SE3, f64)> {
    let mut pose = *start;
    let mut last = 0.0;
    for (l, &b) in blurs.iter().enumerate() {
        let stride = if l + 1 < blurs.len() { 4 } else { 1 };
        let lv: Vec<(f64, MutualInformation)> = objs
            .iter()
            .map(|(w, o)| (*w, level_objective(o, b, stride, true)))
            .collect();
        let (mut mi, mut g, mut h) = eval_sum(&lv, &pose)?;
        let mut lambda = 1e-3;
        let mut rejections = 0;
        let mut it = 0;
        while it < 30 && rejections < 10 {
            let h3 = h.fixed_view::<3, 3>(3, 3).into_owned();
            let g3 = g.fixed_rows::<3>(3).into_owned();
            let d = nalgebra::Matrix3::from_diagonal(&h3.diagonal().map(|v| v.max(1e-12)));
            let Some(step) = (h3 + d * lambda).cholesky().map(|c| c.solve(&g3)) else {
                lambda *= 4.0;
                rejections += 1;
                continue;
            };
            let mut xi = nalgebra::Vector6::zeros();
            xi.fixed_rows_mut::<3>(3).copy_from(&step);
            let cand = pose.compose(&SE3::exp(&xi));
            match eval_sum(&lv, &cand) {
                Some((m2, g2, h2)) if m2 > mi => {
                    let gain = m2 - mi;
                    pose = cand;
                    (mi, g, h) = (m2, g2, h2);
                    lambda = (lambda / 3.0).max(1e-9);
                    rejections = 0;
                    it += 1;
                    if step.norm() < 1e-6 || gain < 1e-9 * mi.abs() {
                        break;
                    }
                }
                _ => {
                    lambda *= 4.0;
                    rejections += 1;
                }
            }
        }
        last = mi;
    }
    Some((pose, last))
}

fn multi_sum(name: &str, objs: &[(f64, MutualInformation)], t_ref: &SE3, start: &SE3) {
    let t0 = std::time::Instant::now();
    let mut results = vec![];
    for i in -2..=2 {
        for j in -2..=2 {
            for k in -2..=2 {
                let rpy = [i as f64 * 1.5, j as f64 * 1.5, k as f64 * 1.5];
                let p0 = start.compose(&SE3::from_xyz_rpy_deg([0.0; 3], rpy));
                if let Some((p, mi)) = ascend_sum(objs, &p0, &[2.0, 1.0]) {
                    let (e, a) = errors(t_ref, &p);
                    results.push((mi, a, e));
                }
            }
        }
    }
    results.sort_by(|a, b| b.0.total_cmp(&a.0));
    for (rank, (mi, a, e)) in results.iter().enumerate().take(4) {
        println!(
            "  SUM {name:36} #{rank} mi {mi:.4}: r/p/y {:+.2} {:+.2} {:+.2} angle {a:.2}",
            e[0], e[1], e[2]
        );
    }
    let near = results
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.1.total_cmp(&b.1.1))
        .unwrap();
    println!(
        "  SUM {name:36} nearest: rank {} mi {:.4} angle {:.2}; {:.1} s",
        near.0,
        near.1.0,
        near.1.1,
        t0.elapsed().as_secs_f64()
    );
}

fn sweep(name: &str, base: &MutualInformation, t_ref: &SE3) {
    for blur in [0.0, 2.0, 4.0, 8.0] {
        let o = level_objective(base, blur, 1, true);
        let mut peaks = [0.0; 3];
        let mut prof = String::new();
        for (axis, peak) in peaks.iter_mut().enumerate() {
            let mut best = (f64::NEG_INFINITY, 0.0);
            let mut at0 = 0.0;
            for k in -40..=40 {
                let mut rpy = [0.0; 3];
                rpy[axis] = k as f64 * 0.1;
                let pose = t_ref.compose(&SE3::from_xyz_rpy_deg([0.0; 3], rpy));
                if let Ok(e) = o.evaluate(&pose, false) {
                    if k == 0 {
                        at0 = e.mi;
                    }
                    if e.mi > best.0 {
                        best = (e.mi, rpy[axis]);
                    }
                }
            }
            *peak = best.1;
            prof += &format!(" {:.4}/{:.4}", at0, best.0);
        }
        println!(
            "{name:40} blur {blur:>4}: peaks r/p/y {:+.1} {:+.1} {:+.1}   mi(ref)/mi(peak){prof}",
            peaks[0], peaks[1], peaks[2]
        );
    }
}

fn main() {
    let Some(dir) = rigcal::testing::data_file("opencalib_lidar2cam") else {
        return;
    };
    let s = Lidar2CamSample::load(&dir).unwrap();
    let t_ref = s.t_ref;
    let start = t_ref.compose(&SE3::from_xyz_rpy_deg([0.0; 3], [3.0, 3.0, 3.0]));
    let n = s.points.len();
    let ground_height: f64 = std::env::var("GH")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0.4);
    // Ground: RANSAC plane among points within 40 m below the sensor.
    let cand: Vec<u32> = (0..n as u32)
        .filter(|&i| {
            let p = s.points[i as usize];
            p.z < 0.0 && p.norm() < 40.0
        })
        .collect();
    let plane = ransac_plane(
        &s.points,
        &cand,
        &RansacOptions {
            distance_threshold_m: 0.15,
            ..RansacOptions::default()
        },
    )
    .unwrap();
    let ground: Vec<bool> = s
        .points
        .iter()
        .map(|p| plane.fit.plane.signed_distance(p) < ground_height)
        .collect();
    println!(
        "ground plane n {:?} d {:.3}: {} ground points of {n}",
        plane.fit.plane.normal.as_slice(),
        plane.fit.plane.d,
        ground.iter().filter(|g| **g).count()
    );
    let opts = RingEdgeOptions::default();
    let mut hedge = vec![0.0f64; n];
    for e in jump_edges(&s.points, &s.rings, &opts) {
        hedge[e.foreground as usize] = 1.0;
    }
    let (vedge, vpairs) = vertical_edges(&s.points, &s.rings, &ground);
    let hpairs: Vec<(usize, usize)> = jump_edges(&s.points, &s.rings, &opts)
        .iter()
        .map(|e| (e.foreground as usize, e.background as usize))
        .collect();
    let hpairs: Vec<(usize, usize)> = hpairs.into_iter().filter(|&(a, _)| !ground[a]).collect();
    let (hpairs, vpairs) = if std::env::var_os("CONT").is_some() {
        (
            continuous(&s.points, &hpairs, true),
            continuous(&s.points, &vpairs, false),
        )
    } else {
        (hpairs, vpairs)
    };
    println!("{} h pairs, {} v pairs", hpairs.len(), vpairs.len());
    let allpairs: Vec<(usize, usize)> = hpairs.iter().chain(&vpairs).copied().collect();
    let in_view = |i: usize| {
        let pc = t_ref.act(&s.points[i]);
        pc.z > 1.0
            && s.camera
                .project(&pc)
                .is_some_and(|q| q.x >= 0.0 && q.y >= 0.0 && q.x < 1920.0 && q.y < 1200.0)
    };
    let count = |f: &dyn Fn(usize) -> bool| (0..n).filter(|&i| in_view(i) && f(i)).count();
    println!(
        "in view at ref: {} points, {} ground, {} h-edges, {} v-edges",
        count(&|_| true),
        count(&|i| ground[i]),
        count(&|i| hedge[i] > 0.0),
        count(&|i| vedge[i] > 0.0)
    );
    let grad = gradient_magnitude(&s.image, 1.0);
    let (gx, gy) = directional(&s.image, 1.0);
    let make = |sel: &dyn Fn(usize) -> bool, vals: &[f64], map: &GrayImage| MiScene {
        points: (0..n).filter(|&i| sel(i)).map(|i| s.points[i]).collect(),
        intensities: (0..n).filter(|&i| sel(i)).map(|i| vals[i]).collect(),
        map: map.clone(),
    };
    let front = |i: usize| t_ref.act(&s.points[i]).z > 1.0;
    let hv: Vec<f64> = (0..n).map(|i| hedge[i].max(vedge[i])).collect();
    let which = std::env::args().nth(1).unwrap_or_default();
    let margin: f64 = std::env::args()
        .nth(2)
        .and_then(|v| v.parse().ok())
        .unwrap_or(0.25);
    let objective = |scenes: Vec<MiScene>| {
        MutualInformation::new(s.camera, scenes)
            .unwrap()
            .restricted_to_view(&start, margin)
    };
    let grad3 = gradient_magnitude(&s.image, 3.0);
    let mut variants: Vec<(&str, MutualInformation)> = vec![];
    if which.contains('a') {
        variants.push((
            "intensity/gray (existing)",
            objective(vec![s.scene(MiChannels::Intensity, 0.0)]),
        ));
        variants.push((
            "intensity/gray ground only",
            objective(vec![make(
                &|i| front(i) && ground[i],
                &s.intensities,
                &s.image,
            )]),
        ));
        variants.push((
            "ring edges+steps/grad (existing)",
            objective(vec![s.scene(MiChannels::Edges, 1.0)]),
        ));
    }
    if which.contains('b') {
        variants.push((
            "h+v jumps fg/grad",
            objective(vec![edge_scene(&s.points, &allpairs, &front, false, &grad)]),
        ));
        variants.push((
            "h+v jumps mid/grad",
            objective(vec![edge_scene(&s.points, &allpairs, &front, true, &grad)]),
        ));
        variants.push((
            "h+v jumps mid/grad3",
            objective(vec![edge_scene(&s.points, &allpairs, &front, true, &grad3)]),
        ));
        variants.push((
            "h mid/|gx| + v mid/|gy|",
            objective(vec![
                edge_scene(&s.points, &hpairs, &front, true, &gx),
                edge_scene(&s.points, &vpairs, &front, true, &gy),
            ]),
        ));
    }
    if which.contains('c') {
        for (name, spread, map) in [
            ("local h+v spread 1 /grad", 1.0, &grad),
            ("local h+v spread 2 /grad", 2.0, &grad),
            ("local h+v spread 2 /grad3", 2.0, &grad3),
        ] {
            variants.push((
                name,
                objective(vec![local_edge_scene(
                    &s.points, &allpairs, &front, spread, map,
                )]),
            ));
        }
        variants.push((
            "local h/|gx| + v/|gy| spread 2",
            objective(vec![
                local_edge_scene(&s.points, &hpairs, &front, 2.0, &gx),
                local_edge_scene(&s.points, &vpairs, &front, 2.0, &gy),
            ]),
        ));
        variants.push((
            "local h only spread 2 /grad",
            objective(vec![local_edge_scene(
                &s.points, &hpairs, &front, 2.0, &grad,
            )]),
        ));
        variants.push((
            "local v only spread 2 /grad",
            objective(vec![local_edge_scene(
                &s.points, &vpairs, &front, 2.0, &grad,
            )]),
        ));
    }
    if which.contains('d') {
        let all = objective(vec![s.scene(MiChannels::Intensity, 0.0)]);
        let gr = objective(vec![make(
            &|i| front(i) && ground[i],
            &s.intensities,
            &s.image,
        )]);
        let ng = objective(vec![make(
            &|i| front(i) && !ground[i],
            &s.intensities,
            &s.image,
        )]);
        let ed = objective(vec![s.scene(MiChannels::Edges, 1.0)]);
        for (tag, o) in [
            ("all", &all),
            ("ground", &gr),
            ("nonground", &ng),
            ("edges", &ed),
        ] {
            for (bx, x0, x1, y0, y1) in [
                ("x150", 150.0, 1770.0, -1e9, 1e9),
                ("x150 y150", 150.0, 1770.0, 150.0, 1050.0),
                ("x250 y150", 250.0, 1670.0, 150.0, 1050.0),
            ] {
                let name: &'static str = Box::leak(format!("{tag} box {bx}").into_boxed_str());
                variants.push((name, boxed(o, &start, x0, x1, y0, y1)));
            }
        }
    }
    if which.contains('f') {
        let img = lcn_image(&s.image, 15.0);
        let lid = lcn_lidar(&s.points, &s.rings, &s.intensities, 10);
        variants.push(("lcn/lcn m.25", objective(vec![make(&front, &lid, &img)])));
        variants.push((
            "lcn/lcn + edges pooled m.25",
            objective(vec![
                make(&front, &lid, &img),
                s.scene(MiChannels::Edges, 1.0),
            ]),
        ));
        let o = objective(vec![make(&front, &s.intensities, &img)]);
        variants.push((
            "raw/lcn box",
            boxed(&o, &start, 150.0, 1770.0, 150.0, 1050.0),
        ));
    }
    if which.contains('g') {
        let img = lcn_image(&s.image, 15.0);
        let lid = lcn_lidar(&s.points, &s.rings, &s.intensities, 10);
        for (thr, half) in [(0.85, 3usize), (0.9, 2), (0.75, 3)] {
            let sal = near_salient(&s.points, &s.rings, &lid, 1.0 - thr, thr, half);
            let o = objective(vec![make(&|i| front(i) && sal[i], &lid, &img)]);
            let name: &'static str =
                Box::leak(format!("salient {thr} ±{half} lcn/lcn m.25").into_boxed_str());
            variants.push((name, o.clone()));
            let name: &'static str =
                Box::leak(format!("salient {thr} ±{half} lcn/lcn box").into_boxed_str());
            variants.push((name, boxed(&o, &start, 150.0, 1770.0, 150.0, 1050.0)));
        }
    }
    if which.contains('h') {
        for sig in [8.0, 15.0, 30.0] {
            let img = lcn_image(&s.image, sig);
            for bins in [32usize, 16] {
                let mut o = objective(vec![make(&front, &s.intensities, &img)]);
                o.bins = bins;
                let name: &'static str =
                    Box::leak(format!("raw/lcn{sig} bins {bins} box").into_boxed_str());
                variants.push((name, boxed(&o, &start, 150.0, 1770.0, 150.0, 1050.0)));
            }
        }
    }
    if which.contains('s') {
        let bx = |o: &MutualInformation| boxed(o, &start, 150.0, 1770.0, 150.0, 1050.0);
        let img30 = lcn_image(&s.image, 30.0);
        let int = bx(&objective(vec![make(&front, &s.intensities, &img30)]));
        let edges = bx(&objective(vec![s.scene(MiChannels::Edges, 1.0)]));
        let ground_int = bx(&objective(vec![make(
            &|i| front(i) && ground[i],
            &s.intensities,
            &img30,
        )]));
        let jumps = bx(&objective(vec![edge_scene(
            &s.points, &allpairs, &front, true, &grad,
        )]));
        multi_sum("int30", &[(1.0, int.clone())], &t_ref, &start);
        multi_sum(
            "int30 + edges",
            &[(1.0, int.clone()), (1.0, edges.clone())],
            &t_ref,
            &start,
        );
        multi_sum(
            "int30 + jumps",
            &[(1.0, int.clone()), (1.0, jumps.clone())],
            &t_ref,
            &start,
        );
        multi_sum(
            "int30 + ground int30",
            &[(1.0, int.clone()), (1.0, ground_int.clone())],
            &t_ref,
            &start,
        );
        multi_sum(
            "int30 + edges + jumps",
            &[(1.0, int), (1.0, edges), (1.0, jumps)],
            &t_ref,
            &start,
        );
    }
    if which.contains('i') {
        for sig in [30.0, 45.0] {
            let img = lcn_image(&s.image, sig);
            let o = objective(vec![make(&front, &s.intensities, &img)]);
            for (bx, x0, x1, y0, y1) in [
                ("m.25", -1e9, 1e9, -1e9, 1e9),
                ("x150 y150", 150.0, 1770.0, 150.0, 1050.0),
                ("x250 y200", 250.0, 1670.0, 200.0, 1000.0),
                ("x150 y50", 150.0, 1770.0, 50.0, 1150.0),
            ] {
                let name: &'static str = Box::leak(format!("raw/lcn{sig} {bx}").into_boxed_str());
                multi_sum(
                    name,
                    &[(1.0, boxed(&o, &start, x0, x1, y0, y1))],
                    &t_ref,
                    &start,
                );
            }
        }
    }
    if which.contains('j') {
        let margins: Vec<f64> = std::env::var("MARGINS")
            .ok()
            .map(|v| v.split(',').filter_map(|x| x.parse().ok()).collect())
            .unwrap_or_else(|| vec![210.0]);
        let sigmas: Vec<f64> = std::env::var("SIGMAS")
            .ok()
            .map(|v| v.split(',').filter_map(|x| x.parse().ok()).collect())
            .unwrap_or_else(|| vec![30.0, 45.0]);
        for sig in sigmas {
            let img = lcn_image(&s.image, sig);
            let o =
                MutualInformation::new(s.camera, vec![make(&front, &s.intensities, &img)]).unwrap();
            for pert in [
                [3.0, 3.0, 3.0],
                [-3.0, -3.0, -3.0],
                [3.0, -3.0, 3.0],
                [-3.0, 3.0, 3.0],
                [3.0, 3.0, -3.0],
            ] {
                let st = t_ref.compose(&SE3::from_xyz_rpy_deg([0.0; 3], pert));
                for &m in &margins {
                    let name: &'static str =
                        Box::leak(format!("raw/lcn{sig} m{m} start {pert:?}").into_boxed_str());
                    multi_sum(
                        name,
                        &[(1.0, boxed(&o, &st, m, 1920.0 - m, m, 1200.0 - m))],
                        &t_ref,
                        &st,
                    );
                }
            }
        }
    }
    if which.contains('k') {
        let margins: Vec<f64> = std::env::var("MARGINS")
            .ok()
            .map(|v| v.split(',').filter_map(|x| x.parse().ok()).collect())
            .unwrap_or_else(|| vec![210.0]);
        let objs: Vec<MutualInformation> = [30.0, 45.0, 60.0]
            .iter()
            .map(|&sig| {
                let img = lcn_image(&s.image, sig);
                MutualInformation::new(s.camera, vec![make(&front, &s.intensities, &img)]).unwrap()
            })
            .collect();
        for pert in [
            [3.0, 3.0, 3.0],
            [-3.0, -3.0, -3.0],
            [3.0, -3.0, 3.0],
            [-3.0, 3.0, 3.0],
            [3.0, 3.0, -3.0],
        ] {
            let st = t_ref.compose(&SE3::from_xyz_rpy_deg([0.0; 3], pert));
            for &m in &margins {
                let name: &'static str =
                    Box::leak(format!("lcn30+45+60 m{m} start {pert:?}").into_boxed_str());
                let sum: Vec<(f64, MutualInformation)> = objs
                    .iter()
                    .map(|o| (1.0, boxed(o, &st, m, 1920.0 - m, m, 1200.0 - m)))
                    .collect();
                multi_sum(name, &sum, &t_ref, &st);
            }
        }
    }
    if which.contains('e') {
        let sig: f64 = std::env::var("LCN_SIGMA")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(15.0);
        let half: usize = std::env::var("LCN_HALF")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(10);
        let img = lcn_image(&s.image, sig);
        let lid = lcn_lidar(&s.points, &s.rings, &s.intensities, half);
        let raw_lid = &s.intensities;
        for (tag, vals, map) in [
            ("lcn/lcn", &lid, &img),
            ("raw/lcn", raw_lid, &img),
            ("lcn/raw", &lid, &s.image),
        ] {
            let o = objective(vec![make(&front, vals, map)]);
            let og = objective(vec![make(&|i| front(i) && ground[i], vals, map)]);
            let on = objective(vec![make(&|i| front(i) && !ground[i], vals, map)]);
            let name: &'static str = Box::leak(format!("{tag} m.25").into_boxed_str());
            variants.push((name, o.clone()));
            let name: &'static str = Box::leak(format!("{tag} box").into_boxed_str());
            variants.push((name, boxed(&o, &start, 150.0, 1770.0, 150.0, 1050.0)));
            let name: &'static str = Box::leak(format!("{tag} G box").into_boxed_str());
            variants.push((name, boxed(&og, &start, 150.0, 1770.0, 150.0, 1050.0)));
            let name: &'static str = Box::leak(format!("{tag} NG box").into_boxed_str());
            variants.push((name, boxed(&on, &start, 150.0, 1770.0, 150.0, 1050.0)));
        }
    }
    let _ = (&hv, &vedge);
    if which.contains('o') {
        for (name, pitch) in [("ref", 0.0), ("p12", 1.2)] {
            let t = t_ref.compose(&SE3::from_xyz_rpy_deg([0.0; 3], [0.0, pitch, 0.0]));
            let (w, h) = (1920usize, 1200usize);
            let mut rgb = vec![0u8; w * h * 3];
            for (k, v) in grad.data.iter().enumerate() {
                let g = (v * 200.0) as u8;
                rgb[3 * k..3 * k + 3].copy_from_slice(&[g, g, g]);
            }
            let mut put = |p: &Vector3<f64>, c: [u8; 3]| {
                if let Some(q) = s.camera.project(&t.act(p)) {
                    for dy in -1..=1 {
                        for dx in -1..=1 {
                            let (x, y) = (q.x as isize + dx, q.y as isize + dy);
                            if x >= 0 && y >= 0 && (x as usize) < w && (y as usize) < h {
                                let i = (y as usize * w + x as usize) * 3;
                                rgb[i..i + 3].copy_from_slice(&c);
                            }
                        }
                    }
                }
            };
            for (list, c) in [(&hpairs, [255, 0, 0]), (&vpairs, [0, 128, 255])] {
                for &(a, b) in list.iter() {
                    if !front(a) {
                        continue;
                    }
                    let (pa, pb) = (s.points[a], s.points[b]);
                    put(
                        &((pa / pa.norm() + pb / pb.norm()).normalize() * pa.norm()),
                        c,
                    );
                }
            }
            let f = std::fs::File::create(format!("/tmp/oc_edges_{name}.png")).unwrap();
            let mut enc = png::Encoder::new(std::io::BufWriter::new(f), w as u32, h as u32);
            enc.set_color(png::ColorType::Rgb);
            enc.set_depth(png::BitDepth::Eight);
            enc.write_header().unwrap().write_image_data(&rgb).unwrap();
        }
    }
    for (name, o) in &variants {
        let pts: usize = o.scenes.iter().map(|s| s.points.len()).sum();
        println!("{name}: {pts} points in the start view");
        if !which.contains('q') {
            sweep(name, o, &t_ref);
        }
        if which.contains('p') {
            pipelines(name, o, &t_ref, &start);
        }
        if which.contains('m') {
            use rigcal::init::mi_refine::{MiRefineOptions, refine_mi};
            let t0 = std::time::Instant::now();
            let options = MiRefineOptions {
                rotation_only: true,
                blur_px: vec![2.0, 1.0],
                max_iterations: 30,
                ..MiRefineOptions::default()
            };
            let mut results = vec![];
            for i in -2..=2 {
                for j in -2..=2 {
                    for k in -2..=2 {
                        let rpy = [i as f64 * 1.5, j as f64 * 1.5, k as f64 * 1.5];
                        let p0 = start.compose(&SE3::from_xyz_rpy_deg([0.0; 3], rpy));
                        if let Ok(r) = refine_mi(o, &p0, &options) {
                            let (e, a) = errors(&t_ref, &r.t_cam_lidar);
                            results.push((r.mi, a, e));
                        }
                    }
                }
            }
            results.sort_by(|a, b| b.0.total_cmp(&a.0));
            for (rank, (mi, a, e)) in results.iter().enumerate().take(4) {
                println!(
                    "  MULTI {name:36} #{rank} mi {mi:.4}: r/p/y {:+.2} {:+.2} {:+.2} angle {a:.2}",
                    e[0], e[1], e[2]
                );
            }
            let near = results
                .iter()
                .enumerate()
                .min_by(|a, b| a.1.1.total_cmp(&b.1.1))
                .unwrap();
            println!(
                "  MULTI {name:36} nearest: rank {} mi {:.4} angle {:.2}; {:.1} s",
                near.0,
                near.1.0,
                near.1.1,
                t0.elapsed().as_secs_f64()
            );
        }
        if which.contains('r') {
            use rigcal::init::mi_refine::{MiRefineOptions, refine_mi};
            for blur in [vec![2.0, 1.0], vec![8.0, 4.0, 2.0, 1.0]] {
                let options = MiRefineOptions {
                    rotation_only: true,
                    blur_px: blur.clone(),
                    ..MiRefineOptions::default()
                };
                if let Ok(r) = refine_mi(o, &t_ref, &options) {
                    let (e, a) = errors(&t_ref, &r.t_cam_lidar);
                    println!(
                        "  FROM-REF {name:36} {blur:?}: end r/p/y {:+.3} {:+.3} {:+.3}  angle {a:.3}",
                        e[0], e[1], e[2]
                    );
                }
            }
        }
    }
}
