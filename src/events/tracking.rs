//! Line identities across consecutive windows, and dropping of short-lived (spurious) lines.
//!
//! A line of window `k` continues a track whose last line (window `j < k`, at most
//! `max_missed_windows` windows back) predicts it: the last line's spatio-temporal plane,
//! evaluated at window `k`'s start time, must be within `max_angle_deg` of the new start line,
//! both segment midpoints within `max_offset_px` of the other line, and the two segments must
//! overlap along the line. Matching is greedy on the normalised cost
//! `angle/max_angle + offset/max_offset`, ties broken by indices, so it is deterministic.
//! Tracks seen in fewer than `min_windows` windows are spurious: their lines are removed and
//! the remaining lines of each window renumbered.

use crate::events::detected_line::{DetectedLine, WindowLines, WindowOutcome};

/// Tracking parameters.
#[derive(Clone, Debug, PartialEq)]
pub struct TrackingParams {
    /// Largest angle between predicted and observed line. Default 3°.
    pub max_angle_deg: f64,
    /// Largest perpendicular offset between predicted and observed line at the segment
    /// midpoints. Default 3 px.
    pub max_offset_px: f64,
    /// A track may skip this many windows. Default 1.
    pub max_missed_windows: usize,
    /// Tracks in fewer windows are dropped. Default 2 (a line seen once is not kept).
    pub min_windows: usize,
}

impl Default for TrackingParams {
    fn default() -> Self {
        TrackingParams {
            max_angle_deg: 3.0,
            max_offset_px: 3.0,
            max_missed_windows: 1,
            min_windows: 2,
        }
    }
}

/// One track: its id and `(window position in the slice, line index)` of each member.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Track {
    /// Track id, numbered from 0 in order of first appearance.
    pub id: u64,
    /// Members in window order.
    pub members: Vec<(usize, usize)>,
}

/// Matching cost of `next` (at its start) against `prev` extrapolated, or `None`.
fn cost(prev: &DetectedLine, next: &DetectedLine, p: &TrackingParams) -> Option<f64> {
    let pred = prev.plane.line_at(next.t_start_ns)?;
    let obs = next.start.coeffs;
    let cross = (pred[0] * obs[1] - pred[1] * obs[0]).abs().min(1.0);
    let angle = cross.asin().to_degrees();
    if angle > p.max_angle_deg {
        return None;
    }
    let m_next = next.start.midpoint();
    let d1 = (pred[0] * m_next[0] + pred[1] * m_next[1] + pred[2]).abs();
    let m_prev = prev.end.midpoint();
    let d2 = next.start.distance(m_prev).abs();
    let offset = d1.max(d2);
    if offset > p.max_offset_px {
        return None;
    }
    let dir = next.start.direction();
    let along = |q: [f64; 2]| dir[0] * q[0] + dir[1] * q[1];
    let span = |e: [[f64; 2]; 2]| {
        let (a, b) = (along(e[0]), along(e[1]));
        (a.min(b), a.max(b))
    };
    let (a0, a1) = span(prev.end.endpoints);
    let (b0, b1) = span(next.start.endpoints);
    if a1.min(b1) <= a0.max(b0) {
        return None;
    }
    Some(angle / p.max_angle_deg + offset / p.max_offset_px)
}

/// Assigns track ids to the lines of `windows` (consecutive, in time order), removes the lines
/// of tracks shorter than `min_windows`, renumbers the rest, and returns the tracks.
pub fn track_lines(windows: &mut [WindowLines], params: &TrackingParams) -> Vec<Track> {
    // (track id, window position, line index) of each track's latest line.
    let mut active: Vec<(u64, usize, usize)> = Vec::new();
    let mut next_id = 0u64;
    let mut ids: Vec<Vec<u64>> = Vec::with_capacity(windows.len());
    for k in 0..windows.len() {
        let n = windows[k].lines.len();
        let mut assigned: Vec<Option<u64>> = vec![None; n];
        active.retain(|&(_, w, _)| k - w <= params.max_missed_windows + 1);
        let mut cands: Vec<(f64, usize, usize)> = Vec::new();
        for (ai, &(_, w, li)) in active.iter().enumerate() {
            let prev = &windows[w].lines[li];
            for (j, next) in windows[k].lines.iter().enumerate() {
                if let Some(c) = cost(prev, next, params) {
                    cands.push((c, ai, j));
                }
            }
        }
        cands.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)).then(a.2.cmp(&b.2)));
        let mut used = vec![false; active.len()];
        for &(_, ai, j) in &cands {
            if used[ai] || assigned[j].is_some() {
                continue;
            }
            used[ai] = true;
            assigned[j] = Some(active[ai].0);
            active[ai].1 = k;
            active[ai].2 = j;
        }
        let row: Vec<u64> = assigned
            .into_iter()
            .enumerate()
            .map(|(j, a)| {
                a.unwrap_or_else(|| {
                    let id = next_id;
                    next_id += 1;
                    active.push((id, k, j));
                    id
                })
            })
            .collect();
        ids.push(row);
    }
    let mut count = vec![0usize; next_id as usize];
    for row in &ids {
        for &id in row {
            count[id as usize] += 1;
        }
    }
    // Renumber kept tracks in order of first appearance.
    let mut renum: Vec<Option<u64>> = vec![None; next_id as usize];
    let mut tracks: Vec<Track> = Vec::new();
    for (k, (w, row)) in windows.iter_mut().zip(&ids).enumerate() {
        let lines = std::mem::take(&mut w.lines);
        let found = lines.len();
        for (l, &id) in lines.into_iter().zip(row) {
            if count[id as usize] < params.min_windows {
                continue;
            }
            let tid = *renum[id as usize].get_or_insert_with(|| {
                tracks.push(Track {
                    id: tracks.len() as u64,
                    members: Vec::new(),
                });
                tracks.len() as u64 - 1
            });
            let mut l = l;
            l.index = w.lines.len();
            l.track_id = Some(tid);
            tracks[tid as usize].members.push((k, l.index));
            w.lines.push(l);
        }
        if found > 0 && w.lines.is_empty() {
            w.outcome = WindowOutcome::ShortLived { dropped: found };
        }
    }
    tracks
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::events::detected_line::{ImageLine, SpacetimePlane};

    /// A vertical line x = x0 + v·t (t in s from 0), as seen in window [t0, t1] (ns).
    fn line(x0: f64, v: f64, t0: i64, t1: i64) -> DetectedLine {
        let cz = 100.0;
        // Plane: x − x0 − (v/cz)·z = 0 with z = cz·t.
        let n = [1.0, 0.0, -v / cz];
        let s = (1.0 + (v / cz).powi(2)).sqrt();
        let plane = SpacetimePlane {
            normal: [n[0] / s, n[1] / s, n[2] / s],
            offset: -x0 / s,
            t_ref_ns: 0,
            time_scale_px_per_s: cz,
            rms: 0.2,
        };
        let at = |t: i64| {
            let c = plane.line_at(t).unwrap();
            let x = -c[2];
            ImageLine {
                coeffs: c,
                endpoints: [[x, 10.0], [x, 90.0]],
                covariance: [[1e-6, 0.0], [0.0, 1e-2]],
            }
        };
        DetectedLine {
            index: 0,
            track_id: None,
            t_start_ns: t0,
            t_end_ns: t1,
            start: at(t0),
            end: at(t1),
            plane,
            support: vec![],
        }
    }

    fn window(k: usize, lines: Vec<DetectedLine>) -> WindowLines {
        let t0 = k as i64 * 10_000_000;
        WindowLines {
            window: k,
            t_start_ns: t0,
            t_end_ns: t0 + 10_000_000,
            events_in: 0,
            hot_pixel_events: 0,
            noise_events: 0,
            time_scale_px_per_s: 100.0,
            outcome: WindowOutcome::Lines,
            lines: lines
                .into_iter()
                .enumerate()
                .map(|(i, mut l)| {
                    l.index = i;
                    l
                })
                .collect(),
        }
    }

    #[test]
    fn moving_lines_keep_their_ids_and_a_flash_is_dropped() {
        let mut ws: Vec<WindowLines> = (0..4)
            .map(|k| {
                let (t0, t1) = (k as i64 * 10_000_000, (k as i64 + 1) * 10_000_000);
                let mut v = vec![line(50.0, 200.0, t0, t1), line(120.0, -100.0, t0, t1)];
                if k == 2 {
                    v.push(line(200.0, 0.0, t0, t1)); // seen once: spurious
                }
                if k == 1 {
                    v.reverse(); // order inside a window must not matter
                }
                window(k as usize, v)
            })
            .collect();
        let tracks = track_lines(&mut ws, &TrackingParams::default());
        assert_eq!(tracks.len(), 2);
        assert!(tracks.iter().all(|t| t.members.len() == 4));
        for w in &ws {
            assert_eq!(w.lines.len(), 2);
            for l in &w.lines {
                // Track 0 is the line starting at x = 50.
                let x = -l.plane.line_at(0).unwrap()[2];
                assert_eq!(
                    l.track_id,
                    Some(if (x - 50.0).abs() < 1e-6 { 0 } else { 1 })
                );
            }
        }
    }

    #[test]
    fn a_line_jumping_too_far_starts_a_new_track() {
        let mut ws = vec![
            window(0, vec![line(50.0, 0.0, 0, 10_000_000)]),
            window(1, vec![line(58.0, 0.0, 10_000_000, 20_000_000)]),
        ];
        let p = TrackingParams {
            min_windows: 1,
            ..TrackingParams::default()
        };
        let tracks = track_lines(&mut ws, &p);
        assert_eq!(tracks.len(), 2);
    }

    #[test]
    fn a_window_whose_lines_are_all_dropped_says_so() {
        // One window only (a recording shorter than a window): every line is seen once.
        let mut ws = vec![
            window(
                0,
                vec![
                    line(50.0, 200.0, 0, 10_000_000),
                    line(120.0, 0.0, 0, 10_000_000),
                ],
            ),
            window(1, vec![]),
        ];
        ws[1].outcome = WindowOutcome::NoLines;
        let tracks = track_lines(&mut ws, &TrackingParams::default());
        assert!(tracks.is_empty());
        assert_eq!(ws[0].outcome, WindowOutcome::ShortLived { dropped: 2 });
        assert_eq!(
            ws[1].outcome,
            WindowOutcome::NoLines,
            "nothing was dropped there"
        );
    }
}
