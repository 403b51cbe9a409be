//! View instants: the moments at which every camera's lines (and a lidar's target faces) are
//! taken as one observation of the target pose `T_reference_target(view)`.
//!
//! A view is one instant, shared by all sensors, so a stereo pair (and a lidar) observe the
//! same target pose and the graph links them through it. In a `lines` capture that a lidar
//! also uses for `planes`, up to half of the instants are the lidar's target sweeps (the
//! cameras' lines are sampled then) and the rest are spread evenly over the capture (the
//! lidar sees the target in bursts; the cameras need the whole sweep); otherwise all are
//! spread evenly. Either way at most `max_views` per capture, and never closer than one event
//! window (windows must not overlap: each event belongs to one view). The choice is made in
//! `pipeline::calibrate` with [`pick_instants`].

use serde::Serialize;

/// One view instant.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ViewInstant {
    /// Index of the view (its `Key::TargetPose` number).
    pub view: u32,
    /// The instant, ns on the recording's clock.
    pub t_ns: i64,
    /// Index of the capture it belongs to.
    pub capture: usize,
    /// The lidar target view (index into that lidar's list) taken at this instant, if any.
    pub lidar_view: Option<usize>,
}

/// Picks at most `max_views` instants in `[t0, t1)` (ns), at least `min_gap_ns` apart and at
/// least `margin_ns` inside the span, from `candidates` (sorted instants, e.g. lidar sweeps;
/// their index is returned with each pick) — or, when `candidates` is `None`, evenly spaced.
pub fn pick_instants(
    span_ns: (i64, i64),
    candidates: Option<&[i64]>,
    max_views: usize,
    min_gap_ns: i64,
    margin_ns: i64,
) -> Vec<(i64, Option<usize>)> {
    let (t0, t1) = (span_ns.0 + margin_ns, span_ns.1 - margin_ns);
    if t1 <= t0 || max_views == 0 {
        return Vec::new();
    }
    match candidates {
        None => {
            let n = max_views as i64;
            let step = (t1 - t0) / n;
            let n = if step < min_gap_ns.max(1) {
                ((t1 - t0) / min_gap_ns.max(1)).max(1)
            } else {
                n
            };
            let step = (t1 - t0) / n;
            (0..n).map(|k| (t0 + step / 2 + k * step, None)).collect()
        }
        Some(c) => {
            let inside: Vec<(usize, i64)> = c
                .iter()
                .copied()
                .enumerate()
                .filter(|&(_, t)| t >= t0 && t < t1)
                .collect();
            if inside.is_empty() {
                return Vec::new();
            }
            // evenly by rank, then enforce the gap
            let n = inside.len().min(max_views);
            let mut out: Vec<(i64, Option<usize>)> = Vec::with_capacity(n);
            for k in 0..n {
                let idx = if n == 1 {
                    inside.len() / 2
                } else {
                    k * (inside.len() - 1) / (n - 1)
                };
                let (i, t) = inside[idx];
                if out.last().is_none_or(|&(last, _)| t - last >= min_gap_ns) {
                    out.push((t, Some(i)));
                }
            }
            out
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn even_instants_stay_inside_the_span_and_apart() {
        let v = pick_instants((0, 1_000_000_000), None, 10, 50_000_000, 25_000_000);
        assert_eq!(v.len(), 10);
        assert!(v[0].0 >= 25_000_000 && v[9].0 < 975_000_000);
        assert!(v.windows(2).all(|w| w[1].0 - w[0].0 >= 50_000_000));
        // asking for more than fit: as many as the gap allows
        let v = pick_instants((0, 1_000_000_000), None, 100, 100_000_000, 0);
        assert_eq!(v.len(), 10);
        assert!(pick_instants((0, 10), None, 5, 1, 10).is_empty());
    }

    #[test]
    fn candidate_instants_are_subsampled_by_rank_with_their_index() {
        let c: Vec<i64> = (0..100).map(|k| k * 100_000_000).collect();
        let v = pick_instants((1_000_000_000, 9_000_000_000), Some(&c), 5, 50_000_000, 0);
        assert_eq!(v.len(), 5);
        assert_eq!(v[0], (1_000_000_000, Some(10)));
        assert_eq!(v[4], (8_900_000_000, Some(89)));
        let close: Vec<i64> = vec![0, 10, 20, 30];
        assert_eq!(pick_instants((0, 100), Some(&close), 4, 15, 0).len(), 2);
    }
}
