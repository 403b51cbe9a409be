//! Errors of line extraction. Windows that simply hold no lines are not errors: they come back
//! as an empty [`crate::events::WindowLines`] with a [`crate::events::WindowOutcome`] reason.

/// An input that line extraction cannot process.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum LineError {
    /// Event timestamps decrease somewhere; windows need time-ordered events.
    #[error(
        "event {index}: timestamp {t_ns} ns is earlier than the previous event's {prev_ns} ns; \
         expected events in non-decreasing time order"
    )]
    TimestampsOutOfOrder {
        /// Index of the first out-of-order event in the chunk.
        index: usize,
        /// Its timestamp.
        t_ns: i64,
        /// The previous event's timestamp.
        prev_ns: i64,
    },
    /// An event lies outside the sensor resolution given in the parameters.
    #[error("event {index}: pixel ({x}, {y}) is outside the {width}x{height} sensor")]
    EventOutOfBounds {
        /// Index of the event in the chunk.
        index: usize,
        /// Its column.
        x: u16,
        /// Its row.
        y: u16,
        /// Sensor width in pixels.
        width: u32,
        /// Sensor height in pixels.
        height: u32,
    },
    /// A parameter has a value the pipeline cannot use.
    #[error("invalid line-extraction parameter `{name}`: {what}")]
    InvalidParameter {
        /// The parameter's name as in [`crate::events::LineParams`].
        name: &'static str,
        /// What was found and what is expected.
        what: String,
    },
    /// The event chunk's field vectors have different lengths.
    #[error("event chunk has {x} x, {y} y, {t} t and {p} polarity values; expected equal lengths")]
    RaggedChunk {
        /// Length of `x`.
        x: usize,
        /// Length of `y`.
        y: usize,
        /// Length of `t_ns`.
        t: usize,
        /// Length of `polarity`.
        p: usize,
    },
}
