//! The pixel's hysteresis, and which events it makes late.
//!
//! An event pixel keeps the log intensity of its last event as its reference. After a run of
//! OFF events the reference sits up to one threshold above the current level, so the next ON
//! crossing fires its first event one threshold late, and every event of that run trails the
//! moving edge (and likewise with ON and OFF swapped). In a back-and-forth sweep most
//! crossings follow a run of the other polarity: lines fitted to their events sit behind the
//! edge, by 0.27 px on the simulator's step edge (`tests/sim_events.rs`), an offset that
//! depends on the edge and its direction of motion and biases the principal point.
//!
//! The run's events are the crossing's threshold levels shifted by one; without the run's last
//! event, the rest lie on the edge again (0.007 px). So: feed every event in time order to a
//! [`PolarityHistory`] (which needs the whole stream before the window, not just the window),
//! mark the events whose run follows the other polarity, and drop those that end their run
//! ([`late_run_ends`]). A run of one such event is dropped whole: low-contrast edges lose
//! crossings.

use crate::sources::EventChunk;

/// How far past a window its events are read to find where their runs end, ns (a crossing's
/// events span a few blur time scales, well under this).
pub const RUN_LOOKAHEAD_NS: i64 = 5_000_000;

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
}
