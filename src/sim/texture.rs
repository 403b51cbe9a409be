//! Piecewise-constant albedo patterns painted on planar surfaces.
//!
//! Every texture is constant between sharp, straight boundaries, so that the simulator knows the
//! exact location of every visual edge: the event camera renders events from these boundaries
//! (see `event_camera`), and tests can compare events against them. A texture lives in the
//! surface's own 2-D coordinates `(u, v)` in metres, `u ∈ [0, width]`, `v ∈ [0, height]`.

/// A straight boundary between two albedo regions, in surface coordinates (metres).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TextureEdge {
    /// Start `(u, v)`.
    pub a: [f64; 2],
    /// End `(u, v)`.
    pub b: [f64; 2],
}

/// One thick painted line of a [`Texture::Lines`] pattern.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PaintedLine {
    /// Centre-line start `(u, v)` in metres.
    pub a: [f64; 2],
    /// Centre-line end `(u, v)` in metres.
    pub b: [f64; 2],
    /// Full width of the painted band, metres.
    pub width_m: f64,
}

/// A piecewise-constant albedo pattern (albedo ∈ [0, 1], the diffuse reflectance).
#[derive(Clone, Debug, PartialEq)]
pub enum Texture {
    /// One albedo everywhere: no interior edges.
    Uniform {
        /// Albedo.
        albedo: f64,
    },
    /// A checkerboard aligned with the surface axes, the square at the origin `dark`.
    Checker {
        /// Square side, metres.
        square_m: f64,
        /// Albedo of the square containing the origin.
        dark: f64,
        /// Albedo of the other squares.
        light: f64,
    },
    /// Parallel stripes: a stripe of width `stripe_width_m` every `period_m`, starting at
    /// `offset_m`, running along `v` (so boundaries are lines `u = const`) unless `along_u`.
    Stripes {
        /// Distance between the starts of two stripes, metres.
        period_m: f64,
        /// Width of one stripe, metres (< `period_m`).
        stripe_width_m: f64,
        /// Position of the first stripe's start, metres.
        offset_m: f64,
        /// `true`: stripes run along `u` (boundaries are `v = const`).
        along_u: bool,
        /// Albedo between stripes.
        background: f64,
        /// Albedo of the stripes.
        stripe: f64,
    },
    /// Thick straight lines (rectangles) of albedo `ink` on a `background` (a planar line set,
    /// or background lines on a wall).
    Lines {
        /// Albedo outside every line.
        background: f64,
        /// Albedo inside a line.
        ink: f64,
        /// The lines.
        lines: Vec<PaintedLine>,
    },
}

impl Texture {
    /// The albedo at surface coordinates `(u, v)`.
    pub fn albedo(&self, u: f64, v: f64) -> f64 {
        match self {
            Texture::Uniform { albedo } => *albedo,
            Texture::Checker {
                square_m,
                dark,
                light,
            } => {
                let i = (u / square_m).floor() as i64 + (v / square_m).floor() as i64;
                if i.rem_euclid(2) == 0 { *dark } else { *light }
            }
            Texture::Stripes {
                period_m,
                stripe_width_m,
                offset_m,
                along_u,
                background,
                stripe,
            } => {
                let c = if *along_u { v } else { u };
                let phase = (c - offset_m).rem_euclid(*period_m);
                if phase < *stripe_width_m {
                    *stripe
                } else {
                    *background
                }
            }
            Texture::Lines {
                background,
                ink,
                lines,
            } => {
                for l in lines {
                    if inside_painted_line(l, u, v) {
                        return *ink;
                    }
                }
                *background
            }
        }
    }

    /// Every interior albedo boundary clipped to the rectangle `[0, w] × [0, h]`.
    ///
    /// Boundaries lying on the rectangle's border are left out (the surface outline is an edge
    /// of its own). Checker boundaries are split per square so each piece separates one fixed
    /// pair of albedos.
    pub fn edges(&self, w: f64, h: f64) -> Vec<TextureEdge> {
        const EPS: f64 = 1e-9;
        let mut out = Vec::new();
        match self {
            Texture::Uniform { .. } => {}
            Texture::Checker { square_m, .. } => {
                let s = *square_m;
                let nu = (w / s - EPS).ceil().max(0.0) as usize;
                let nv = (h / s - EPS).ceil().max(0.0) as usize;
                for i in 1..nu {
                    let u = i as f64 * s;
                    for j in 0..nv {
                        let v0 = j as f64 * s;
                        let v1 = ((j + 1) as f64 * s).min(h);
                        out.push(TextureEdge {
                            a: [u, v0],
                            b: [u, v1],
                        });
                    }
                }
                for j in 1..nv {
                    let v = j as f64 * s;
                    for i in 0..nu {
                        let u0 = i as f64 * s;
                        let u1 = ((i + 1) as f64 * s).min(w);
                        out.push(TextureEdge {
                            a: [u0, v],
                            b: [u1, v],
                        });
                    }
                }
            }
            Texture::Stripes {
                period_m,
                stripe_width_m,
                offset_m,
                along_u,
                ..
            } => {
                let (extent, span) = if *along_u { (h, w) } else { (w, h) };
                let k0 = ((0.0 - offset_m) / period_m).floor() as i64 - 1;
                let k1 = ((extent - offset_m) / period_m).ceil() as i64 + 1;
                for k in k0..=k1 {
                    let start = offset_m + k as f64 * period_m;
                    for c in [start, start + stripe_width_m] {
                        if c > EPS && c < extent - EPS {
                            let e = if *along_u {
                                TextureEdge {
                                    a: [0.0, c],
                                    b: [span, c],
                                }
                            } else {
                                TextureEdge {
                                    a: [c, 0.0],
                                    b: [c, span],
                                }
                            };
                            out.push(e);
                        }
                    }
                }
            }
            Texture::Lines { lines, .. } => {
                for l in lines {
                    let c = painted_line_corners(l);
                    for k in 0..4 {
                        out.push(TextureEdge {
                            a: c[k],
                            b: c[(k + 1) % 4],
                        });
                    }
                }
            }
        }
        out
    }
}

fn inside_painted_line(l: &PaintedLine, u: f64, v: f64) -> bool {
    let d = [l.b[0] - l.a[0], l.b[1] - l.a[1]];
    let len2 = d[0] * d[0] + d[1] * d[1];
    if len2 <= 0.0 {
        return false;
    }
    let p = [u - l.a[0], v - l.a[1]];
    let along = (p[0] * d[0] + p[1] * d[1]) / len2;
    let perp = (p[0] * d[1] - p[1] * d[0]).abs() / len2.sqrt();
    (0.0..=1.0).contains(&along) && perp <= 0.5 * l.width_m
}

/// The four corners of a painted line's rectangle, in order around it.
fn painted_line_corners(l: &PaintedLine) -> [[f64; 2]; 4] {
    let d = [l.b[0] - l.a[0], l.b[1] - l.a[1]];
    let len = (d[0] * d[0] + d[1] * d[1]).sqrt().max(1e-12);
    let n = [-d[1] / len * 0.5 * l.width_m, d[0] / len * 0.5 * l.width_m];
    [
        [l.a[0] + n[0], l.a[1] + n[1]],
        [l.b[0] + n[0], l.b[1] + n[1]],
        [l.b[0] - n[0], l.b[1] - n[1]],
        [l.a[0] - n[0], l.a[1] - n[1]],
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn checker_albedo_alternates_and_edges_separate_the_two_albedos() {
        let t = Texture::Checker {
            square_m: 0.1,
            dark: 0.1,
            light: 0.9,
        };
        assert_eq!(t.albedo(0.05, 0.05), 0.1);
        assert_eq!(t.albedo(0.15, 0.05), 0.9);
        assert_eq!(t.albedo(0.15, 0.15), 0.1);
        // 4 x 3 squares: 3 interior vertical lines x 3 rows + 2 horizontal lines x 4 columns.
        let e = t.edges(0.4, 0.3);
        assert_eq!(e.len(), 3 * 3 + 2 * 4);
        for edge in &e {
            let m = [(edge.a[0] + edge.b[0]) / 2.0, (edge.a[1] + edge.b[1]) / 2.0];
            let vertical = (edge.a[0] - edge.b[0]).abs() < 1e-12;
            let (p, q) = if vertical {
                ([m[0] - 1e-4, m[1]], [m[0] + 1e-4, m[1]])
            } else {
                ([m[0], m[1] - 1e-4], [m[0], m[1] + 1e-4])
            };
            assert_ne!(t.albedo(p[0], p[1]), t.albedo(q[0], q[1]));
        }
    }

    #[test]
    fn stripes_edges_are_at_stripe_boundaries() {
        let t = Texture::Stripes {
            period_m: 0.5,
            stripe_width_m: 0.1,
            offset_m: 0.2,
            along_u: false,
            background: 0.3,
            stripe: 0.8,
        };
        assert_eq!(t.albedo(0.25, 1.0), 0.8);
        assert_eq!(t.albedo(0.35, 1.0), 0.3);
        let us: Vec<f64> = t.edges(1.0, 2.0).iter().map(|e| e.a[0]).collect();
        let expect = [0.2, 0.3, 0.7, 0.8];
        assert_eq!(us.len(), expect.len());
        for (u, x) in us.iter().zip(expect) {
            assert!((u - x).abs() < 1e-12, "{us:?}");
        }
    }

    #[test]
    fn painted_line_inside_and_outline() {
        let t = Texture::Lines {
            background: 0.7,
            ink: 0.05,
            lines: vec![PaintedLine {
                a: [0.1, 0.5],
                b: [0.9, 0.5],
                width_m: 0.02,
            }],
        };
        assert_eq!(t.albedo(0.5, 0.505), 0.05);
        assert_eq!(t.albedo(0.5, 0.515), 0.7);
        assert_eq!(t.edges(1.0, 1.0).len(), 4);
    }
}
