//! A minimal synthetic event generator for line-extraction tests: the edges of translating
//! polygons, with spatial jitter, duplicate events and uniform background noise. Not a
//! simulator (that lives in `rigcal::sim`): just enough ground truth to bound the detector.
#![allow(dead_code)]

pub mod ecd;
pub mod sim_lines;

use rigcal::sources::EventChunk;

/// Deterministic random numbers (splitmix64).
pub struct Rng(u64);

impl Rng {
    pub fn new(seed: u64) -> Self {
        Rng(seed)
    }
    pub fn u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    pub fn f64(&mut self) -> f64 {
        (self.u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    /// Standard normal (Box–Muller).
    pub fn normal(&mut self) -> f64 {
        let u1 = self.f64().max(1e-300);
        let u2 = self.f64();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
}

/// A polygon translating at constant velocity: vertices at time 0 (px) and velocity (px/s).
#[derive(Clone, Debug)]
pub struct MovingPolygon {
    pub vertices: Vec<[f64; 2]>,
    pub velocity: [f64; 2],
}

/// One true edge at one time.
#[derive(Clone, Copy, Debug)]
pub struct TrueEdge {
    pub a: [f64; 2],
    pub b: [f64; 2],
}

impl TrueEdge {
    pub fn length(&self) -> f64 {
        (self.b[0] - self.a[0]).hypot(self.b[1] - self.a[1])
    }
}

impl MovingPolygon {
    /// Edges at time `t` (s).
    pub fn edges_at(&self, t: f64) -> Vec<TrueEdge> {
        let n = self.vertices.len();
        let p = |i: usize| {
            let v = self.vertices[i % n];
            [v[0] + self.velocity[0] * t, v[1] + self.velocity[1] * t]
        };
        (0..n)
            .map(|i| TrueEdge {
                a: p(i),
                b: p(i + 1),
            })
            .collect()
    }
}

/// Noise of the generator.
#[derive(Clone, Copy, Debug)]
pub struct Noise {
    /// σ of the spatial jitter of an edge crossing (px).
    pub jitter_px: f64,
    /// Background events per pixel per second.
    pub background_rate: f64,
    /// Probability that a crossing fires a second event.
    pub double_prob: f64,
}

impl Noise {
    pub fn default_level() -> Self {
        Noise {
            jitter_px: 0.25,
            background_rate: 0.5,
            double_prob: 0.5,
        }
    }
    pub fn scaled(self, k: f64) -> Self {
        Noise {
            jitter_px: self.jitter_px * k,
            background_rate: self.background_rate * k,
            double_prob: self.double_prob,
        }
    }
}

/// Events of `polygons` over `[0, duration_s]` on a `width × height` sensor, time-sorted,
/// timestamps in ns starting at `t0_ns`. Each pixel fires when an edge crosses its centre.
pub fn generate(
    polygons: &[MovingPolygon],
    width: u32,
    height: u32,
    duration_s: f64,
    t0_ns: i64,
    noise: Noise,
    seed: u64,
) -> EventChunk {
    let mut rng = Rng::new(seed);
    let mut ev: Vec<(i64, u16, u16, bool)> = Vec::new();
    for poly in polygons {
        for (ei, e0) in poly.edges_at(0.0).iter().enumerate() {
            let d = [e0.b[0] - e0.a[0], e0.b[1] - e0.a[1]];
            let len = d[0].hypot(d[1]);
            let u = [d[0] / len, d[1] / len];
            let n = [-u[1], u[0]];
            let nv = n[0] * poly.velocity[0] + n[1] * poly.velocity[1];
            if nv.abs() < 1e-6 {
                continue;
            }
            let e1 = poly.edges_at(duration_s)[ei];
            let xs = [e0.a[0], e0.b[0], e1.a[0], e1.b[0]];
            let ys = [e0.a[1], e0.b[1], e1.a[1], e1.b[1]];
            let min = |v: &[f64; 4]| v.iter().copied().fold(f64::INFINITY, f64::min);
            let max = |v: &[f64; 4]| v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            let x0 = (min(&xs).floor() as i64 - 2).max(0);
            let x1 = (max(&xs).ceil() as i64 + 2).min(width as i64 - 1);
            let y0 = (min(&ys).floor() as i64 - 2).max(0);
            let y1 = (max(&ys).ceil() as i64 + 2).min(height as i64 - 1);
            let pol = nv > 0.0;
            for py in y0..=y1 {
                for px in x0..=x1 {
                    let rel = [px as f64 - e0.a[0], py as f64 - e0.a[1]];
                    let fires = 1 + (rng.f64() < noise.double_prob) as usize;
                    for _ in 0..fires {
                        let d0 = rel[0] * n[0] + rel[1] * n[1] + noise.jitter_px * rng.normal();
                        let tc = d0 / nv;
                        if !(0.0..duration_s).contains(&tc) {
                            continue;
                        }
                        let s = rel[0] * u[0] + rel[1] * u[1]
                            - (poly.velocity[0] * u[0] + poly.velocity[1] * u[1]) * tc;
                        if !(0.0..=len).contains(&s) {
                            continue;
                        }
                        ev.push((t0_ns + (tc * 1e9) as i64, px as u16, py as u16, pol));
                    }
                }
            }
        }
    }
    let n_bg = (noise.background_rate * width as f64 * height as f64 * duration_s) as usize;
    for _ in 0..n_bg {
        let x = (rng.f64() * width as f64) as u16;
        let y = (rng.f64() * height as f64) as u16;
        let t = t0_ns + (rng.f64() * duration_s * 1e9) as i64;
        ev.push((t, x, y, rng.f64() < 0.5));
    }
    ev.sort_unstable();
    let mut c = EventChunk::with_capacity(ev.len());
    for (t, x, y, p) in ev {
        c.push(x, y, t, p);
    }
    c
}

/// A scene of two polygons (a rectangle and a triangle) on an EVK4-sized sensor: 7 edges,
/// 60–400 px long, moving a few tens of pixels during 50 ms.
pub fn evk4_scene() -> Vec<MovingPolygon> {
    vec![
        MovingPolygon {
            vertices: vec![
                [200.0, 150.0],
                [600.0, 170.0],
                [585.0, 470.0],
                [185.0, 450.0],
            ],
            velocity: [420.0, 260.0],
        },
        MovingPolygon {
            vertices: vec![[800.0, 200.0], [1100.0, 320.0], [870.0, 560.0]],
            velocity: [-300.0, 380.0],
        },
    ]
}

/// Comparison of detected lines against true edges at one time.
#[derive(Debug)]
pub struct Score {
    pub true_edges: usize,
    pub matched_edges: usize,
    pub detections: usize,
    pub correct_detections: usize,
    /// RMS over matched edges of the perpendicular distance, sampled along the true segment.
    pub rms_px: f64,
    /// Largest angle error over matched edges (deg).
    pub max_angle_deg: f64,
    /// Largest per-edge RMS distance (px).
    pub max_edge_rms_px: f64,
}

/// Distance statistics of `line` (`a x + b y + c = 0`, normalised) to a true edge: (RMS of the
/// perpendicular distance over 21 samples of the edge, angle error in degrees).
pub fn edge_error(line: [f64; 3], e: &TrueEdge) -> (f64, f64) {
    let mut s2 = 0.0;
    for k in 0..=20 {
        let f = k as f64 / 20.0;
        let p = [
            e.a[0] + f * (e.b[0] - e.a[0]),
            e.a[1] + f * (e.b[1] - e.a[1]),
        ];
        s2 += (line[0] * p[0] + line[1] * p[1] + line[2]).powi(2);
    }
    let d = [e.b[0] - e.a[0], e.b[1] - e.a[1]];
    let cross = (line[0] * d[0] + line[1] * d[1]) / e.length();
    (
        (s2 / 21.0).sqrt(),
        cross.abs().clamp(0.0, 1.0).asin().to_degrees(),
    )
}

/// Each detected line at `t_ns` (normalised) with the midpoint of its start and end segments:
/// what [`score`] takes.
pub fn lines_at(lines: &[rigcal::events::DetectedLine], t_ns: i64) -> Vec<([f64; 3], [f64; 2])> {
    lines
        .iter()
        .map(|l| {
            let (m0, m1) = (l.start.midpoint(), l.end.midpoint());
            (
                l.plane
                    .line_at(t_ns)
                    .expect("a detected line has an image line at every time"),
                [(m0[0] + m1[0]) / 2.0, (m0[1] + m1[1]) / 2.0],
            )
        })
        .collect()
}

/// Scores `lines` (each a normalised line at time `t`, with its segment midpoint) against the
/// true edges at `t` longer than `min_len`. A detection matches an edge when its angle error is
/// < 2°, its RMS distance < 2 px and its midpoint projects inside the edge.
pub fn score(lines: &[([f64; 3], [f64; 2])], edges: &[TrueEdge], min_len: f64) -> Score {
    let matches = |l: &([f64; 3], [f64; 2]), e: &TrueEdge| {
        let (rms, ang) = edge_error(l.0, e);
        let d = [e.b[0] - e.a[0], e.b[1] - e.a[1]];
        let s = ((l.1[0] - e.a[0]) * d[0] + (l.1[1] - e.a[1]) * d[1]) / e.length().powi(2);
        (ang < 2.0 && rms < 2.0 && (0.0..=1.0).contains(&s)).then_some((rms, ang))
    };
    let long: Vec<&TrueEdge> = edges.iter().filter(|e| e.length() >= min_len).collect();
    let mut matched = 0;
    let mut s2 = 0.0;
    let mut max_ang: f64 = 0.0;
    let mut max_rms: f64 = 0.0;
    for e in &long {
        // Best detection for this edge.
        let best = lines
            .iter()
            .filter_map(|l| matches(l, e))
            .min_by(|a, b| a.0.total_cmp(&b.0));
        if let Some((rms, ang)) = best {
            matched += 1;
            s2 += rms * rms;
            max_ang = max_ang.max(ang);
            max_rms = max_rms.max(rms);
        }
    }
    let correct = lines
        .iter()
        .filter(|l| edges.iter().any(|e| matches(l, e).is_some()))
        .count();
    Score {
        true_edges: long.len(),
        matched_edges: matched,
        detections: lines.len(),
        correct_detections: correct,
        rms_px: if matched > 0 {
            (s2 / matched as f64).sqrt()
        } else {
            f64::NAN
        },
        max_angle_deg: max_ang,
        max_edge_rms_px: max_rms,
    }
}

/// A dense EVK4 scene for throughput: a 4×3 grid of 150×100 px rectangles moving fast
/// (≈ 500 000 events in 50 ms with the default noise).
pub fn dense_evk4_scene() -> Vec<MovingPolygon> {
    let mut v = Vec::new();
    for gy in 0..3 {
        for gx in 0..4 {
            let (x0, y0) = (60.0 + gx as f64 * 300.0, 60.0 + gy as f64 * 220.0);
            v.push(MovingPolygon {
                vertices: vec![
                    [x0, y0],
                    [x0 + 150.0, y0 + 8.0],
                    [x0 + 144.0, y0 + 108.0],
                    [x0 - 6.0, y0 + 100.0],
                ],
                velocity: [1500.0, 1100.0],
            });
        }
    }
    v
}
