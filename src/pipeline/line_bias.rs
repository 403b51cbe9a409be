//! For simulated rigs: are the detected lines offset from the true edges, and which way?
//!
//! A focal length that comes out too long in every camera and every run is a scale error:
//! the target looks bigger (or smaller) than it is. That happens when the detected lines sit
//! systematically outside (or inside) the target's true edges — a detection bias no solver
//! can see, because a slightly bigger target fits the lines just as well. This measures it
//! directly: every observed point of every matched line, undistorted with the true camera,
//! against the true model line at the view instant (true intrinsics, true extrinsic, true
//! target pose, up to the target's symmetries), signed positive *away* from the target's
//! centre in the image.

use std::collections::BTreeMap;

use nalgebra::{Vector2, Vector3};

use super::rig_graph::RigGraph;
use crate::geometry::SE3;
use crate::geometry::camera::CameraModel;
use crate::sim::truth::Truth;

/// Per camera: how its matched lines sit against the true edges.
#[derive(Clone, Debug, PartialEq)]
pub struct LineBias {
    /// Camera name.
    pub camera: String,
    /// Lines measured.
    pub lines: usize,
    /// Mean signed offset of the points, outward positive, px (undistorted pixels).
    pub mean_outward_px: f64,
    /// RMS of the points' distances, px.
    pub rms_px: f64,
    /// Median over lines of the line's mean outward offset, px.
    pub median_line_outward_px: f64,
    /// Least-squares slope of the lines' mean offset along their true image motion against
    /// that motion's speed, seconds: a time lag (> 0: the lines trail the edges).
    pub lag_s: f64,
    /// The lines' mean offsets, worst first: `(view, t s, offset px (outward), normal speed
    /// px/s, length px)`.
    pub worst: Vec<(u32, f64, f64, f64, f64)>,
}

impl LineBias {
    /// One line for `-v`.
    pub fn describe(&self) -> String {
        format!(
            "line bias vs truth: camera `{}`: {} lines, points {:+.3} px outward on average \
             (median line {:+.3} px), RMS {:.3} px from the true edges; lag {:+.3} ms; worst \
             lines (view, t, px, px/s, length px): {}",
            self.camera,
            self.lines,
            self.mean_outward_px,
            self.median_line_outward_px,
            self.rms_px,
            self.lag_s * 1e3,
            self.worst
                .iter()
                .take(8)
                .map(|(v, t, o, s, l)| format!("({v}, {t:.3} s, {o:+.2}, {s:.0}, {l:.0})"))
                .collect::<Vec<_>>()
                .join(" ")
        )
    }
}

/// The bias of every camera's lines in `graph` (kept lines, `skip` marks rejected ones).
/// `instants_ns` maps views to their instants; `symmetries` are the target's.
pub fn line_bias(
    truth: &Truth,
    graph: &RigGraph,
    skip: &[bool],
    instants_ns: &BTreeMap<u32, i64>,
    symmetries: &[SE3],
) -> Vec<LineBias> {
    let mut out = Vec::new();
    for (ci, c) in graph.cameras.iter().enumerate() {
        let Some(st) = truth.sensor(&c.name) else {
            continue;
        };
        let Some(ct) = &st.camera else {
            continue;
        };
        let Ok(cam) = c.kind.build(&ct.intrinsics) else {
            continue;
        };
        let t_cam_ref = SE3::from_isometry(&st.t_ref_sensor.inverse());
        let t_rig_cam = c.t_rig_cam.unwrap_or(SE3::IDENTITY);
        let (mut sum, mut sum2, mut n) = (0.0, 0.0, 0usize);
        let mut per_line = Vec::new();
        let mut worst = Vec::new();
        let (mut sxy, mut sxx) = (0.0, 0.0);
        for (i, o) in graph.lines.iter().enumerate() {
            if o.camera != ci || skip.get(i).copied().unwrap_or(false) {
                continue;
            }
            let (Some(t_ns), Some(est_rig)) =
                (instants_ns.get(&o.view), graph.target_poses.get(&o.view))
            else {
                continue;
            };
            let tru = t_cam_ref.compose(&SE3::from_isometry(
                &truth.t_ref_target(*t_ns as f64 * 1e-9),
            ));
            let est = t_rig_cam.inverse().compose(est_rig);
            // the symmetry that brings the estimate onto the truth: est · s ≈ tru
            let Some(s) = symmetries.iter().min_by(|a, b| {
                let da = tru.inverse().compose(&est.compose(a));
                let db = tru.inverse().compose(&est.compose(b));
                (da.rotation().angle() + da.translation().norm())
                    .total_cmp(&(db.rotation().angle() + db.translation().norm()))
            }) else {
                continue;
            };
            // model point X seen at the estimate is est·X = tru·s⁻¹·X
            let to_cam = tru.compose(&s.inverse());
            let t_s = *t_ns as f64 * 1e-9;
            let tru_later = t_cam_ref.compose(&SE3::from_isometry(&truth.t_ref_target(t_s + 1e-3)));
            let later = tru_later.compose(&s.inverse());
            let k = cam.pinhole();
            let pix = |p: Vector3<f64>| -> Option<Vector2<f64>> {
                (p.z > 1e-6).then(|| k.to_pixel(&Vector2::new(p.x / p.z, p.y / p.z)))
            };
            let (Some(a), Some(b), Some(centre)) = (
                pix(to_cam.act(&o.model[0])),
                pix(to_cam.act(&o.model[1])),
                pix(to_cam.act(&Vector3::zeros())),
            ) else {
                continue;
            };
            let d = b - a;
            if d.norm() < 1e-9 {
                continue;
            }
            let mut normal = Vector2::new(-d.y, d.x) / d.norm();
            if normal.dot(&(centre - a)) > 0.0 {
                normal = -normal;
            }
            let (mut ls, mut ln) = (0.0, 0usize);
            for p in &o.points {
                let Ok(u) = cam.undistort_pixel(p) else {
                    continue;
                };
                let off = normal.dot(&(u - a));
                sum += off;
                sum2 += off * off;
                n += 1;
                ls += off;
                ln += 1;
            }
            if ln > 0 {
                let m = ls / ln as f64;
                per_line.push(m);
                // the true line's normal image speed (its midpoint 1 ms later)
                let mid_later = pix(later.act(&(0.5 * (o.model[0] + o.model[1]))));
                let speed = mid_later.map_or(0.0, |q| normal.dot(&(q - 0.5 * (a + b))) / 1e-3);
                // trailing the motion: offset opposite to the speed
                sxy += -m * speed;
                sxx += speed * speed;
                let len = (o.points[o.points.len() - 1] - o.points[0]).norm();
                worst.push((o.view, t_s, m, speed, len));
            }
        }
        if n == 0 {
            continue;
        }
        per_line.sort_by(f64::total_cmp);
        worst.sort_by(|a, b| b.2.abs().total_cmp(&a.2.abs()));
        out.push(LineBias {
            camera: c.name.clone(),
            lines: per_line.len(),
            mean_outward_px: sum / n as f64,
            rms_px: (sum2 / n as f64).sqrt(),
            median_line_outward_px: per_line[per_line.len() / 2],
            lag_s: if sxx > 0.0 { sxy / sxx } else { 0.0 },
            worst,
        });
    }
    out
}
