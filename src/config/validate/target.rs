//! `[target]`: the keys its kind needs (and no others), positive sizes, and line sets with
//! enough lines that are planar exactly when the kind says so.

use super::*;
use crate::config::target::ONE_DIRECTION_DEG;

/// Whether all points lie in one plane (relative tolerance 1e-9 of the extent).
pub(super) fn coplanar(points: &[[f64; 3]]) -> bool {
    let sub = |a: [f64; 3], b: [f64; 3]| [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
    let cross = |a: [f64; 3], b: [f64; 3]| {
        [
            a[1] * b[2] - a[2] * b[1],
            a[2] * b[0] - a[0] * b[2],
            a[0] * b[1] - a[1] * b[0],
        ]
    };
    let dot = |a: [f64; 3], b: [f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
    let p0 = points[0];
    let extent = points
        .iter()
        .map(|p| dot(sub(*p, p0), sub(*p, p0)).sqrt())
        .fold(0.0, f64::max);
    if extent == 0.0 {
        return true;
    }
    // Find the best-conditioned normal from p0 and pairs of other points.
    let mut best = [0.0; 3];
    let mut best_norm = 0.0;
    for (i, a) in points.iter().enumerate() {
        for b in &points[i + 1..] {
            let n = cross(sub(*a, p0), sub(*b, p0));
            let norm = dot(n, n).sqrt();
            if norm > best_norm {
                best_norm = norm;
                best = n;
            }
        }
    }
    if best_norm <= 1e-12 * extent * extent {
        return true; // all collinear
    }
    let n = [
        best[0] / best_norm,
        best[1] / best_norm,
        best[2] / best_norm,
    ];
    points
        .iter()
        .all(|p| dot(sub(*p, p0), n).abs() <= 1e-9 * extent)
}

/// Whether every line's direction is within [`ONE_DIRECTION_DEG`] of the first's (either
/// sense). Zero-length lines are skipped.
pub(super) fn one_direction(lines: impl IntoIterator<Item = [[f64; 3]; 2]>) -> bool {
    let cos_max = ONE_DIRECTION_DEG.to_radians().cos();
    let mut first: Option<[f64; 3]> = None;
    for [a, b] in lines {
        let d = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
        let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
        if n.is_nan() || n <= 0.0 {
            continue;
        }
        let d = [d[0] / n, d[1] / n, d[2] / n];
        match first {
            None => first = Some(d),
            Some(f) => {
                if (f[0] * d[0] + f[1] * d[1] + f[2] * d[2]).abs() < cos_max {
                    return false;
                }
            }
        }
    }
    true
}

pub(super) fn check_target(c: &mut Checker<'_>, t: &Target) {
    let kind = *t.kind;
    let k = kind.key();
    let needs: &[&str] = match kind {
        TargetKind::Box => &["size_m"],
        TargetKind::Checkerboard => &["inner_corners", "square_m"],
        TargetKind::PlanarLines | TargetKind::Lines => &["lines"],
    };
    let present: [(&str, Option<Range<usize>>); 4] = [
        ("size_m", t.size_m.as_ref().map(|v| v.span())),
        ("inner_corners", t.inner_corners.as_ref().map(|v| v.span())),
        ("square_m", t.square_m.as_ref().map(|v| v.span())),
        (
            "lines",
            t.lines.as_ref().and_then(|l| l.first()).map(|v| v.span()),
        ),
    ];
    for (key, span) in &present {
        let given = span.is_some() || (*key == "lines" && t.lines.is_some());
        if needs.contains(key) && !given {
            c.at(&t.kind, format!("a `{k}` target needs `{key}`"));
        } else if !needs.contains(key) && given {
            let span = span.clone().or(Some(t.kind.span()));
            c.error(span, format!("`{key}` does not apply to a `{k}` target"))
                .hint(format!("a `{k}` target takes {}", one_of(needs)));
        }
    }
    if let (TargetKind::Box, Some(s)) = (kind, &t.size_m)
        && s.iter().any(|v| !(*v > 0.0 && v.is_finite()))
    {
        c.at(
            s,
            format!("box size_m must be positive, found {}", fmt_arr(&**s)),
        );
    }
    if kind == TargetKind::Checkerboard {
        if let Some(ic) = &t.inner_corners
            && (ic[0] < 2 || ic[1] < 2)
        {
            c.at(
                ic,
                format!(
                    "checkerboard inner_corners must be at least [2, 2], found {}",
                    fmt_arr(&**ic)
                ),
            )
            .hint("count the inner corners (where four squares meet), not the squares");
        }
        if let Some(s) = &t.square_m {
            c.positive(s, "checkerboard square_m");
        }
    }
    if let (TargetKind::PlanarLines | TargetKind::Lines, Some(lines)) = (kind, &t.lines) {
        let min = if kind == TargetKind::PlanarLines {
            4
        } else {
            6
        };
        if lines.len() < min {
            let span = lines.first().map(|l| l.span()).unwrap_or(t.kind.span());
            c.error(
                Some(span),
                format!(
                    "a `{k}` target needs at least {min} lines, found {}",
                    lines.len()
                ),
            )
            .hint(
                "the DLT initialisation needs 4 planar or 6 non-planar lines; 8 or more are robust",
            );
        }
        let mut usable = true;
        for l in lines {
            let [a, b] = **l;
            if a.iter().chain(b.iter()).any(|v| !v.is_finite()) {
                c.at(l, "line endpoints must be finite numbers");
                usable = false;
            } else if a == b {
                c.at(l, "line has zero length: both endpoints are the same point");
                usable = false;
            }
        }
        if usable && lines.len() >= 2 && one_direction(lines.iter().map(|l| **l)) {
            c.at(
                &lines[0],
                format!(
                    "all {} lines of the `{k}` target run in one direction (within {ONE_DIRECTION_DEG}°): \
                     lines of one direction leave fx, fy, cx, cy and the distortion \
                     unobservable, and the matcher needs two directions",
                    lines.len()
                ),
            )
            .hint("add lines in a second direction (e.g. the board's border or crossing lines)");
        }
        if usable && lines.len() >= 3 {
            let points: Vec<[f64; 3]> = lines.iter().flat_map(|l| [l[0], l[1]]).collect();
            let planar = coplanar(&points);
            if kind == TargetKind::PlanarLines && !planar {
                c.at(
                    &t.kind,
                    "the lines of a `planar_lines` target are not in one plane",
                )
                .hint("use `kind = \"lines\"` for non-planar line sets");
            }
            if kind == TargetKind::Lines && planar {
                c.at(
                    &t.kind,
                    "the lines of a `lines` target all lie in one plane",
                )
                .hint("use `kind = \"planar_lines\"`: a non-planar DLT cannot use them");
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::{coplanar, one_direction};

    #[test]
    fn parallel_line_sets_are_one_direction() {
        let stripe = |y: f64| [[-0.25, y, 0.0], [0.25, y, 0.0]];
        let stripes: Vec<_> = [-0.1, 0.0, 0.1, 0.2].map(stripe).to_vec();
        assert!(one_direction(stripes.iter().copied()));
        // opposite senses and a 2° tilt are still one direction
        let mut tilted = stripes.clone();
        tilted.push([
            [0.25, 0.3, 0.0],
            [-0.25, 0.3 + 0.5 * 2f64.to_radians().tan(), 0.0],
        ]);
        assert!(one_direction(tilted.iter().copied()));
        // a 5° line is a second direction, so is a crossing line
        let mut five = stripes.clone();
        five.push([[0.0, 0.0, 0.0], [0.5, 0.5 * 5f64.to_radians().tan(), 0.0]]);
        assert!(!one_direction(five.iter().copied()));
        let mut cross = stripes;
        cross.push([[0.0, -0.2, 0.0], [0.0, 0.2, 0.0]]);
        assert!(!one_direction(cross.iter().copied()));
    }

    #[test]
    fn coplanarity_of_points() {
        let square = [
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
        ];
        assert!(coplanar(&square));
        let mut cube = square.to_vec();
        cube.push([0.0, 0.0, 1.0]);
        assert!(!coplanar(&cube));
        // A tilted plane: z = x + 2y.
        let tilted: Vec<[f64; 3]> = [[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [3.0, 5.0]]
            .iter()
            .map(|[x, y]| [*x, *y, x + 2.0 * y])
            .collect();
        assert!(coplanar(&tilted));
    }
}
