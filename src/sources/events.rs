//! The event-stream abstraction every event decoder produces.
//!
//! Events arrive in chunks, struct-of-arrays, so that later stages can vectorise over one
//! field at a time. Timestamps are `i64` nanoseconds; pixels follow the OpenCV convention.

/// One external-trigger event (Prophesee EXT_TRIGGER, DAVIS special events).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TriggerEvent {
    /// Time in nanoseconds.
    pub t_ns: i64,
    /// Trigger channel id.
    pub id: u8,
    /// Edge: `true` for rising.
    pub polarity: bool,
}

/// A chunk of change-detection events, struct-of-arrays, plus the triggers in the same span.
///
/// Invariant: `x`, `y`, `t_ns` and `polarity` have the same length.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct EventChunk {
    /// Column, 0 = left.
    pub x: Vec<u16>,
    /// Row, 0 = top.
    pub y: Vec<u16>,
    /// Time in nanoseconds.
    pub t_ns: Vec<i64>,
    /// `true` for ON (brightness increase), `false` for OFF.
    pub polarity: Vec<bool>,
    /// External-trigger events, in time order.
    pub triggers: Vec<TriggerEvent>,
}

impl EventChunk {
    /// An empty chunk with room for `n` events.
    pub fn with_capacity(n: usize) -> Self {
        EventChunk {
            x: Vec::with_capacity(n),
            y: Vec::with_capacity(n),
            t_ns: Vec::with_capacity(n),
            polarity: Vec::with_capacity(n),
            triggers: Vec::new(),
        }
    }

    /// Number of change-detection events.
    pub fn len(&self) -> usize {
        self.t_ns.len()
    }

    /// Whether the chunk holds no change-detection events.
    pub fn is_empty(&self) -> bool {
        self.t_ns.is_empty()
    }

    /// Appends one event.
    #[inline]
    pub fn push(&mut self, x: u16, y: u16, t_ns: i64, polarity: bool) {
        self.x.push(x);
        self.y.push(y);
        self.t_ns.push(t_ns);
        self.polarity.push(polarity);
    }

    /// Removes all events and triggers, keeping the allocations.
    pub fn clear(&mut self) {
        self.x.clear();
        self.y.clear();
        self.t_ns.clear();
        self.polarity.clear();
        self.triggers.clear();
    }
}
