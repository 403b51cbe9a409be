//! Event Camera Dataset rotation slices (`shared/data/ecd_rotation_slices_tubrip`): loading,
//! radtan undistortion and the rotation-agreement measure used by `tests/lines_ecd_rotation.rs`
//! and `examples/line_accuracy.rs`. See the test's module docs for the method.
#![allow(dead_code)]

use rigcal::events::overlay::render_overlay;
use rigcal::events::raster::Raster;
use rigcal::events::window::{Window, split_windows};
use rigcal::events::{LineParams, WindowLines, Windowing, detect_lines};
use rigcal::sources::EventChunk;

/// One ECD slice: events, intrinsics, distortion, angular velocity.
pub struct Slice {
    pub chunk: EventChunk,
    pub k: [f64; 4],
    pub dist: [f64; 5],
    pub omega: [f64; 3],
}

fn numbers(text: &str) -> Vec<f64> {
    text.split_whitespace()
        .map(|w| w.parse::<f64>().expect("reference data: numeric field"))
        .collect()
}

pub fn load(name: &str) -> Option<Slice> {
    let dir = rigcal::testing::data_file(&format!("ecd_rotation_slices_tubrip/{name}"))?;
    let mut reader = rigcal::sources::ecd_text::EcdTextReader::open(dir.join("events.txt"))
        .expect("reference data: events.txt opens");
    let chunk = rigcal::sources::read_all(&mut reader).expect("reference data: events.txt parses");
    let c = numbers(&std::fs::read_to_string(dir.join("calib.txt")).expect("calib.txt"));
    let m = numbers(&std::fs::read_to_string(dir.join("motion.txt")).expect("motion.txt"));
    Some(Slice {
        chunk,
        k: [c[0], c[1], c[2], c[3]],
        dist: [c[4], c[5], c[6], c[7], c[8]],
        omega: [m[0], m[1], m[2]],
    })
}

/// OpenCV radtan undistortion of a raw pixel to an undistorted pixel (same K), by fixed point.
pub fn undistort(s: &Slice, p: [f64; 2]) -> Option<[f64; 2]> {
    let [fx, fy, cx, cy] = s.k;
    let [k1, k2, p1, p2, k3] = s.dist;
    let (xd, yd) = ((p[0] - cx) / fx, (p[1] - cy) / fy);
    let (mut x, mut y) = (xd, yd);
    for _ in 0..30 {
        let r2 = x * x + y * y;
        let rad = 1.0 + k1 * r2 + k2 * r2 * r2 + k3 * r2 * r2 * r2;
        let dx = 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
        let dy = p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
        x = (xd - dx) / rad;
        y = (yd - dy) / rad;
    }
    (x.is_finite() && y.is_finite()).then_some([fx * x + cx, fy * y + cy])
}

pub fn rotation(omega: [f64; 3], dt: f64) -> nalgebra::Matrix3<f64> {
    let v = nalgebra::Vector3::new(-omega[0], -omega[1], -omega[2]) * dt;
    *nalgebra::Rotation3::new(v).matrix()
}

/// Agreement of end lines with rotated start lines over a slice.
pub struct Agreement {
    pub lines: usize,
    pub rms_px: f64,
    pub rms_if_static_px: f64,
    pub worst_px: f64,
}

pub fn evaluate(
    name: &str,
    window_ns: Option<i64>,
    verbose: bool,
) -> Option<(Agreement, Vec<WindowLines>)> {
    let s = load(name)?;
    let n = s.chunk.len();
    let params = LineParams::for_sensor(240, 180);
    let windows = match window_ns {
        Some(ns) => split_windows(&s.chunk, Windowing::Duration { ns }).expect("windows"),
        None => vec![Window {
            range: 0..n,
            t_start_ns: s.chunk.t_ns[0],
            t_end_ns: s.chunk.t_ns[n - 1],
        }],
    };
    let [fx, fy, cx, cy] = s.k;
    let k = nalgebra::Matrix3::new(fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0);
    let (mut s2, mut s2_static, mut cnt, mut worst, mut lines) = (0.0, 0.0, 0, 0f64, 0);
    let mut outs = Vec::new();
    for (wi, w) in windows.iter().enumerate() {
        let out = detect_lines(&s.chunk, w, wi, &params).expect("detect");
        let dt = (w.t_end_ns - w.t_start_ns) as f64 * 1e-9;
        let h = k * rotation(s.omega, dt) * k.try_inverse().unwrap();
        let h_inv_t = h.try_inverse().unwrap().transpose();
        for l in &out.lines {
            let Some((l0, l1)) = l.undistorted(&params, |p| undistort(&s, p)) else {
                continue;
            };
            let pred = h_inv_t * nalgebra::Vector3::from(l0.coeffs);
            let pred = pred / pred[0].hypot(pred[1]);
            let (mut e2, mut e2s) = (0.0, 0.0);
            for j in 0..=10 {
                let f = j as f64 / 10.0;
                let [a, b] = l1.endpoints;
                let p = [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])];
                e2 += (pred[0] * p[0] + pred[1] * p[1] + pred[2]).powi(2);
                e2s += l0.distance(p).powi(2);
            }
            if verbose {
                eprintln!(
                    "  window {wi} line {:2}: n={:5} len={:5.1} rms_fit={:.2} agree={:.3} static={:.3}",
                    l.index,
                    l.support.len(),
                    l.start.length(),
                    l.plane.rms,
                    (e2 / 11.0).sqrt(),
                    (e2s / 11.0).sqrt()
                );
            }
            worst = worst.max((e2 / 11.0).sqrt());
            s2 += e2;
            s2_static += e2s;
            cnt += 11;
            lines += 1;
        }
        if let Some(dir) = std::env::var_os("RIGCAL_OVERLAY_DIR") {
            let r = w.range.clone();
            let acc = Raster::accumulate(240, 180, &s.chunk.x[r.clone()], &s.chunk.y[r]);
            render_overlay(&acc, &out)
                .write_png(&std::path::Path::new(&dir).join(format!("{name}_{wi}.png")))
                .expect("write overlay");
        }
        outs.push(out);
    }
    let a = Agreement {
        lines,
        rms_px: (s2 / cnt.max(1) as f64).sqrt(),
        rms_if_static_px: (s2_static / cnt.max(1) as f64).sqrt(),
        worst_px: worst,
    };
    eprintln!(
        "{name}: {} events, {} windows, {} lines, end-vs-rotated-start RMS {:.3} px (worst line \
         {:.3}), end-vs-unmoved-start RMS {:.3} px",
        n,
        windows.len(),
        a.lines,
        a.rms_px,
        a.worst_px,
        a.rms_if_static_px
    );
    Some((a, outs))
}
