//! The pixel's hysteresis, and which events of a crossing mark where the edge is.
//!
//! An event pixel keeps the log intensity of its last event as its reference. After a run of
//! OFF events the reference sits up to one threshold above the current level, so the next ON
//! crossing fires its first event one threshold late, and every event of that run trails the
//! moving edge (and likewise with ON and OFF swapped). In a back-and-forth sweep most
//! crossings follow a run of the other polarity: lines fitted to all their events sit behind
//! the edge, by 0.27 px on the simulator's step edge (`tests/sim_events.rs`), an offset that
//! depends on the edge and its direction of motion and biases the principal point.
//!
//! Two ways to select the events that mark the edge, both from the pixel's *runs* (its
//! same-polarity events in a row):
//! - [`late_run_ends`] (`line_detection.drop_late_runs`): drop the last event of every run
//!   that follows the other polarity. The run's events are the crossing's threshold levels shifted by one, so without the last
//!   one they are centred again — on a high-contrast edge (0.007 px on the step edge). On a
//!   low-contrast edge (2–3 events per crossing) the pixel's reference does not sit a whole
//!   threshold away, the run's events are already centred, and dropping the last one moves
//!   the rest *ahead* of the edge: 0.3–0.6 px on the demo box's dim silhouettes.
//! - [`run_middles`] (`line_detection.run_middles`): keep only the middle of each
//!   run (the middle event, or the two middle ones of an even run). A run's events spread
//!   symmetrically about the moment its levels are centred on, so where the levels are
//!   centred (the demo box) the middle is too: its lines sit 0.05–0.06 px behind the edges
//!   for long runs and short ones alike. Where the levels are a whole threshold late (one
//!   edge swept back and forth over the same pixels) the middle trails by 0.07–0.25 px and
//!   dropping the late ends is better (`tests/sim_events.rs::run_middles_…` measures both).
//!   A run of one event after the other polarity fired late and is dropped. One or two
//!   events per crossing are left (a quarter of the events of a high-contrast step edge):
//!   line detection gets faster too (3× on the demo). Why the box's dim silhouettes have
//!   centred levels is not established. Here a run is split where its pixel is silent for
//!   longer than [`RUN_GAP_NS`] (two crossings of the same polarity, not one).
//!
//! Both need each pixel's polarity before the window ([`PolarityHistory`], fed the whole
//! stream) and the events around it ([`RUN_LOOKAHEAD_NS`] either side).

use crate::sources::EventChunk;

/// Which events of each pixel's runs line detection keeps.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RunSelection {
    /// Every event but the last of each run that follows the other polarity
    /// ([`late_run_ends`], `line_detection.drop_late_runs`).
    WithoutLateEnds,
    /// The middle of each run ([`run_middles`], `line_detection.run_middles`).
    Middles,
}

impl RunSelection {
    /// How far before a span its events are read to complete the span's runs, ns: run middles
    /// need where each run started ([`RUN_LOOKAHEAD_NS`]), late run ends only the events after
    /// them (0). Every selection reads [`RUN_LOOKAHEAD_NS`] after a span.
    pub fn read_before_ns(self) -> i64 {
        match self {
            RunSelection::Middles => RUN_LOOKAHEAD_NS,
            RunSelection::WithoutLateEnds => 0,
        }
    }

    /// Which of `events` this selection keeps; `after_opposite` flags each event whose run
    /// followed the other polarity ([`PolarityHistory::observe`]). The runs are split at
    /// gaps of [`RUN_GAP_NS`].
    pub fn keep(
        self,
        events: &EventChunk,
        after_opposite: &[bool],
        width: u32,
        height: u32,
    ) -> Vec<bool> {
        match self {
            RunSelection::Middles => run_middles(events, after_opposite, width, height, RUN_GAP_NS),
            RunSelection::WithoutLateEnds => late_run_ends(events, after_opposite, width, height)
                .into_iter()
                .map(|late| !late)
                .collect(),
        }
    }
}

/// How far before and after a window its events are read to find where their runs start and
/// end, ns (twice [`RUN_GAP_NS`]: a crossing's events span a few blur time scales, up to
/// ≈ 18 ms for a slow edge on the simulator, whose blur time scale is capped at 2 ms).
pub const RUN_LOOKAHEAD_NS: i64 = 2 * RUN_GAP_NS;

/// A pixel silent for longer than this ends its run, ns: the gaps between the events of one
/// crossing are at most a few blur time scales (≈ 5 ms on the slowest simulated edges), the
/// gap between two crossings of one pixel is usually longer. 5 ms split slow crossings and
/// left 0.3–0.45 px trailing lines on the demo; 10, 15 and 25 ms gave the same lines.
pub const RUN_GAP_NS: i64 = 15_000_000;

/// The polarity of each pixel's last event, fed in time order.
#[derive(Clone, Debug)]
pub struct PolarityHistory {
    width: usize,
    height: usize,
    /// Per pixel, bits 0–1: the last polarity (0 no event yet, 1 ON, 2 OFF); bit 2: whether
    /// the current run followed an event of the other polarity. One byte per pixel, so that
    /// the whole-stream pass touches one cache line per event.
    state: Vec<u8>,
}

const AFTER_OPPOSITE: u8 = 4;

impl PolarityHistory {
    /// An empty history for a `width × height` sensor.
    pub fn new(width: u32, height: u32) -> Self {
        let n = width as usize * height as usize;
        PolarityHistory {
            width: width as usize,
            height: height as usize,
            state: vec![0; n],
        }
    }

    /// Feeds one event; returns whether its run (the same-polarity events of its pixel in a
    /// row, this one included) follows an event of the other polarity. Events outside the
    /// sensor have no history: `false`.
    pub fn observe(&mut self, x: u16, y: u16, on: bool) -> bool {
        let (x, y) = (x as usize, y as usize);
        if x >= self.width || y >= self.height {
            return false;
        }
        let state = &mut self.state[y * self.width + x];
        let pol = if on { 1 } else { 2 };
        let last = *state & 3;
        if last != pol {
            *state = pol | if last != 0 { AFTER_OPPOSITE } else { 0 };
        }
        *state & AFTER_OPPOSITE != 0
    }
}

/// Which of `events` (time order) end a run that followed the other polarity: flagged in
/// `after_opposite` (from [`PolarityHistory::observe`]) and the pixel's next event in
/// `events` has the other polarity, or there is none. `width × height` is the sensor; events
/// outside it have no history and are never late.
pub fn late_run_ends(
    events: &EventChunk,
    after_opposite: &[bool],
    width: u32,
    height: u32,
) -> Vec<bool> {
    let n = events.len().min(after_opposite.len());
    let (width, height) = (width as usize, height as usize);
    let mut late = vec![false; n];
    // the polarity of each pixel's next event: 0 none, 1 ON, 2 OFF
    let mut next = vec![0u8; width * height];
    for i in (0..n).rev() {
        let (x, y) = (events.x[i] as usize, events.y[i] as usize);
        if x >= width || y >= height {
            continue;
        }
        let k = y * width + x;
        let pol = if events.polarity[i] { 1 } else { 2 };
        late[i] = next[k] != pol && after_opposite[i];
        next[k] = pol;
    }
    late
}

/// Which of `events` (time order) are the middle of their run, see the module docs. Per
/// pixel, a run is its same-polarity events in a row with gaps of at most `max_gap_ns`; an
/// odd run keeps its middle event, an even run its two middle ones, and a run of one event
/// is kept unless it follows an event of the other polarity (then it fired one threshold
/// late). `after_opposite` comes from [`PolarityHistory::observe`] and only decides for the
/// first event of each pixel in `events`: later ones see the pixel's previous event here.
/// `width × height` is the sensor; events outside it have no pixel and are never kept.
/// Runs cut by the ends of `events` count only their events inside it: read a margin of
/// [`RUN_LOOKAHEAD_NS`] around the span you want.
pub fn run_middles(
    events: &EventChunk,
    after_opposite: &[bool],
    width: u32,
    height: u32,
    max_gap_ns: i64,
) -> Vec<bool> {
    let n = events.len().min(after_opposite.len());
    // Per-pixel state lives in dense slots, one per pixel that has events here: a window
    // touches a fraction of a megapixel sensor, and state arrays of the whole sensor per
    // window cost more than the passes themselves. `slot[i]` is event i's, NONE off-sensor.
    const NONE: u32 = u32::MAX;
    let (w, h) = (width as usize, height as usize);
    let mut dense = vec![0u32; w * h]; // 0: no slot yet, else slot + 1
    let mut slot = vec![NONE; n];
    let mut slots = 0u32;
    for (i, s) in slot.iter_mut().enumerate() {
        let (x, y) = (events.x[i] as usize, events.y[i] as usize);
        if x < w && y < h {
            let d = &mut dense[y * w + x];
            if *d == 0 {
                slots += 1;
                *d = slots;
            }
            *s = *d - 1;
        }
    }
    drop(dense);
    // Forward: each event's 1-based position in its run, and whether the run follows the
    // other polarity. Per slot: last polarity (0 none yet, 1 ON, 2 OFF), time, position, flag.
    let mut position = vec![0u32; n];
    let mut late_start = vec![false; n];
    let mut last: Vec<(u8, i64, u32, bool)> = vec![(0, 0, 0, false); slots as usize];
    for i in 0..n {
        if slot[i] == NONE {
            continue;
        }
        let k = slot[i] as usize;
        let pol = if events.polarity[i] { 1 } else { 2 };
        let t = events.t_ns[i];
        let (lp, lt, lpos, lflag) = last[k];
        last[k] = if lp == pol && t - lt <= max_gap_ns {
            (pol, t, lpos + 1, lflag)
        } else {
            let flag = if lp == 0 {
                after_opposite[i]
            } else {
                lp != pol
            };
            (pol, t, 1, flag)
        };
        position[i] = last[k].2;
        late_start[i] = last[k].3;
    }
    drop(last);
    // Backward: each event's run length (the position of its run's last event).
    let mut keep = vec![false; n];
    let mut next: Vec<(u8, i64, u32)> = vec![(0, 0, 0); slots as usize];
    for i in (0..n).rev() {
        if slot[i] == NONE {
            continue;
        }
        let k = slot[i] as usize;
        let pol = if events.polarity[i] { 1 } else { 2 };
        let t = events.t_ns[i];
        let (np, nt, nlen) = next[k];
        let len = if np == pol && nt - t <= max_gap_ns {
            nlen
        } else {
            position[i]
        };
        next[k] = (pol, t, len);
        let p = position[i];
        keep[i] = match len {
            1 => !late_start[i],
            _ if len % 2 == 1 => p == len / 2 + 1,
            _ => p == len / 2 || p == len / 2 + 1,
        };
    }
    keep
}

#[cfg(test)]
mod tests {
    use super::*;

    fn chunk(ev: &[(u16, u16, i64, bool)]) -> EventChunk {
        let mut c = EventChunk::default();
        for &(x, y, t, p) in ev {
            c.push(x, y, t, p);
        }
        c
    }

    #[test]
    fn only_the_last_event_of_a_run_after_the_other_polarity_is_late() {
        // pixel (0, 0): OFF OFF | ON ON ON | ON; pixel (1, 0): ON ON (no history before)
        let ev = chunk(&[
            (0, 0, 1, false),
            (0, 0, 2, false),
            (1, 0, 3, true),
            (0, 0, 4, true),
            (0, 0, 5, true),
            (1, 0, 6, true),
            (0, 0, 7, true),
        ]);
        let mut h = PolarityHistory::new(2, 1);
        let after: Vec<bool> = (0..ev.len())
            .map(|i| h.observe(ev.x[i], ev.y[i], ev.polarity[i]))
            .collect();
        assert_eq!(after, [false, false, false, true, true, false, true]);
        assert_eq!(
            late_run_ends(&ev, &after, 2, 1),
            [false, false, false, false, false, false, true]
        );
        // an event outside the sensor is never late and does not end another pixel's run
        let mut outside = ev.clone();
        outside.push(9, 9, 8, false);
        let after_outside: Vec<bool> = after.iter().copied().chain([true]).collect();
        assert_eq!(
            late_run_ends(&outside, &after_outside, 2, 1),
            [false, false, false, false, false, false, true, false]
        );
        // a following OFF run after the ON run is late too, and ends the ON run's history
        assert!(h.observe(0, 0, false));
        // events off the sensor have no history and never count as late
        assert!(!h.observe(5, 5, true));
    }

    #[test]
    fn run_middles_keep_the_middle_of_each_run() {
        const MS: i64 = 1_000_000;
        // pixel (0, 0): OFF (history) | ON ON ON | OFF OFF OFF OFF | ON (alone, late) |
        //               a 20 ms pause, then ON ON (a second run: the gap split it)
        // pixel (1, 0): ON alone with no history before it (kept)
        let ev = chunk(&[
            (0, 0, 0, false),
            (0, 0, MS, true),
            (1, 0, MS, true),
            (0, 0, 2 * MS, true),
            (0, 0, 3 * MS, true),
            (0, 0, 4 * MS, false),
            (0, 0, 5 * MS, false),
            (0, 0, 6 * MS, false),
            (0, 0, 7 * MS, false),
            (0, 0, 8 * MS, true),
            (0, 0, 28 * MS, true),
            (0, 0, 29 * MS, true),
            (9, 9, 30 * MS, true),
        ]);
        let mut h = PolarityHistory::new(2, 1);
        let after: Vec<bool> = (0..ev.len())
            .map(|i| h.observe(ev.x[i], ev.y[i], ev.polarity[i]))
            .collect();
        let keep = run_middles(&ev, &after, 2, 1, 15 * MS);
        let kept: Vec<(u16, i64)> = (0..ev.len())
            .filter(|&i| keep[i])
            .map(|i| (ev.x[i], ev.t_ns[i] / MS))
            .collect();
        // the first OFF is a run of one with no history: kept; ON×3 → its 2nd; OFF×4 → its
        // 2nd and 3rd; the lone late ON dropped; ON ON after the pause → both; (9, 9) is off
        // the sensor
        assert_eq!(
            kept,
            [(0, 0), (1, 1), (0, 2), (0, 5), (0, 6), (0, 28), (0, 29)]
        );
        // with a history that says the first OFF followed an ON, it is late and dropped
        let mut flagged = after.clone();
        flagged[0] = true;
        assert!(!run_middles(&ev, &flagged, 2, 1, 15 * MS)[0]);
        // a gap shorter than the pause joins the last runs: ON (8 ms) + ON ON → the middle
        let joined = run_middles(&ev, &after, 2, 1, 25 * MS);
        assert_eq!((joined[9], joined[10], joined[11]), (false, true, false));
    }
}
