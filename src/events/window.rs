//! Step A: cutting a time-ordered event chunk into windows, by duration or by event count.

use std::ops::Range;

use crate::events::LineError;
use crate::sources::EventChunk;

/// How to cut events into windows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Windowing {
    /// Consecutive windows of this duration (ns), aligned to the first event's time. Empty
    /// windows are skipped.
    Duration {
        /// Window length in nanoseconds (> 0).
        ns: i64,
    },
    /// Consecutive windows of this many events (> 0); the last may be shorter.
    Count {
        /// Events per window.
        events: usize,
    },
}

/// One window: the index range into the chunk and its time span `[t_start, t_end]`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Window {
    /// Events `chunk[range]`.
    pub range: Range<usize>,
    /// Start time (ns): the window's nominal start (duration windows) or its first event.
    pub t_start_ns: i64,
    /// End time (ns): the window's nominal end (duration windows) or its last event.
    pub t_end_ns: i64,
}

/// Checks that the chunk's fields have equal lengths and its timestamps never decrease.
pub fn check_chunk(chunk: &EventChunk) -> Result<(), LineError> {
    let n = chunk.t_ns.len();
    if chunk.x.len() != n || chunk.y.len() != n || chunk.polarity.len() != n {
        return Err(LineError::RaggedChunk {
            x: chunk.x.len(),
            y: chunk.y.len(),
            t: n,
            p: chunk.polarity.len(),
        });
    }
    if let Some(i) = chunk.t_ns.windows(2).position(|w| w[1] < w[0]) {
        return Err(LineError::TimestampsOutOfOrder {
            index: i + 1,
            t_ns: chunk.t_ns[i + 1],
            prev_ns: chunk.t_ns[i],
        });
    }
    Ok(())
}

/// Cuts `chunk` into windows. Errors on out-of-order timestamps or a zero window size.
pub fn split_windows(chunk: &EventChunk, windowing: Windowing) -> Result<Vec<Window>, LineError> {
    check_chunk(chunk)?;
    let t = &chunk.t_ns;
    let mut out = Vec::new();
    if t.is_empty() {
        return Ok(out);
    }
    match windowing {
        Windowing::Duration { ns } => {
            if ns <= 0 {
                return Err(LineError::InvalidParameter {
                    name: "window duration",
                    what: format!("{ns} ns: expected > 0"),
                });
            }
            let t0 = t[0];
            let mut start = 0usize;
            while start < t.len() {
                let k = (t[start] - t0) / ns;
                let w_start = t0.saturating_add(k.saturating_mul(ns));
                let w_end = w_start.saturating_add(ns);
                let end = start + t[start..].partition_point(|&ti| ti < w_end);
                out.push(Window {
                    range: start..end,
                    t_start_ns: w_start,
                    t_end_ns: w_end,
                });
                start = end;
            }
        }
        Windowing::Count { events } => {
            if events == 0 {
                return Err(LineError::InvalidParameter {
                    name: "window event count",
                    what: "0: expected > 0".into(),
                });
            }
            let mut start = 0usize;
            while start < t.len() {
                let end = (start + events).min(t.len());
                out.push(Window {
                    range: start..end,
                    t_start_ns: t[start],
                    t_end_ns: t[end - 1],
                });
                start = end;
            }
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn chunk(ts: &[i64]) -> EventChunk {
        let mut c = EventChunk::default();
        for &t in ts {
            c.push(0, 0, t, true);
        }
        c
    }

    #[test]
    fn duration_windows_skip_gaps_and_cover_all_events() {
        let c = chunk(&[0, 5, 9, 10, 35, 39]);
        let w = split_windows(&c, Windowing::Duration { ns: 10 }).unwrap();
        let ranges: Vec<_> = w.iter().map(|w| w.range.clone()).collect();
        assert_eq!(ranges, vec![0..3, 3..4, 4..6]);
        assert_eq!((w[2].t_start_ns, w[2].t_end_ns), (30, 40));
    }

    #[test]
    fn count_windows_and_bad_input() {
        let c = chunk(&[0, 1, 2, 3, 4]);
        let w = split_windows(&c, Windowing::Count { events: 2 }).unwrap();
        assert_eq!(w.len(), 3);
        assert_eq!(w[2].range, 4..5);
        let e = split_windows(&chunk(&[0, 5, 3]), Windowing::Count { events: 2 }).unwrap_err();
        assert_eq!(
            e,
            LineError::TimestampsOutOfOrder {
                index: 2,
                t_ns: 3,
                prev_ns: 5
            }
        );
        assert!(split_windows(&c, Windowing::Duration { ns: 0 }).is_err());
        assert!(
            split_windows(&chunk(&[]), Windowing::Count { events: 3 })
                .unwrap()
                .is_empty()
        );
    }
}
