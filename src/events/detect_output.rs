//! What `rigcal detect` writes per window: the lines as JSON and an overlay PNG (accumulated
//! events, lines drawn and numbered). A library function, so the CLI stays thin.

use std::path::{Path, PathBuf};

use serde::Serialize;

use crate::events::detected_line::{DetectedLine, WindowLines};
use crate::events::overlay::render_overlay;
use crate::events::raster::Raster;
use crate::sources::EventChunk;

/// A line as written to JSON: everything but (optionally) the support events.
#[derive(Serialize)]
struct LineRecord<'a> {
    index: usize,
    track_id: Option<u64>,
    start: &'a crate::events::ImageLine,
    end: &'a crate::events::ImageLine,
    plane: &'a crate::events::detected_line::SpacetimePlane,
    support_count: usize,
    #[serde(skip_serializing_if = "Option::is_none")]
    support: Option<&'a [crate::events::SupportEvent]>,
}

#[derive(Serialize)]
struct WindowRecord<'a> {
    window: usize,
    t_start_ns: i64,
    t_end_ns: i64,
    events_in: usize,
    hot_pixel_events: usize,
    noise_events: usize,
    time_scale_px_per_s: f64,
    outcome: &'a crate::events::WindowOutcome,
    lines: Vec<LineRecord<'a>>,
}

fn record<'a>(
    w: &'a WindowLines,
    include_support: bool,
    support_counts: Option<&[usize]>,
) -> WindowRecord<'a> {
    let line = |l: &'a DetectedLine| LineRecord {
        index: l.index,
        track_id: l.track_id,
        start: &l.start,
        end: &l.end,
        plane: &l.plane,
        support_count: support_counts
            .and_then(|c| c.get(l.index).copied())
            .unwrap_or(l.support.len()),
        support: include_support.then_some(&l.support[..]),
    };
    WindowRecord {
        window: w.window,
        t_start_ns: w.t_start_ns,
        t_end_ns: w.t_end_ns,
        events_in: w.events_in,
        hot_pixel_events: w.hot_pixel_events,
        noise_events: w.noise_events,
        time_scale_px_per_s: w.time_scale_px_per_s,
        outcome: &w.outcome,
        lines: w.lines.iter().map(line).collect(),
    }
}

/// The JSON document of one window (pretty-printed): its statistics, outcome and lines
/// (`start`, `end`, `plane`, `support_count`, and the support events when
/// `include_support`). `support_counts`, when given, replaces each line's support count (by
/// line index): for callers that dropped the support events to save memory.
pub fn window_json(
    w: &WindowLines,
    include_support: bool,
    support_counts: Option<&[usize]>,
) -> String {
    serde_json::to_string_pretty(&record(w, include_support, support_counts))
        .expect("invariant: the window record holds only numbers, strings and enums")
}

/// Writes `<stem>_w<NNNN>.json` and `<stem>_w<NNNN>.png` for each window into `dir` and
/// returns the paths written. The PNG accumulates the window's events of `chunk` (those in
/// `[t_start, t_end)`, found by binary search on the time-ordered chunk).
pub fn write_detections(
    dir: &Path,
    stem: &str,
    chunk: &EventChunk,
    windows: &[WindowLines],
    width: u32,
    height: u32,
    include_support: bool,
) -> std::io::Result<Vec<PathBuf>> {
    std::fs::create_dir_all(dir)?;
    let mut written = Vec::new();
    for w in windows {
        let base = dir.join(format!("{stem}_w{:04}", w.window));
        let json = base.with_extension("json");
        let text = serde_json::to_string_pretty(&record(w, include_support, None))
            .map_err(std::io::Error::other)?;
        std::fs::write(&json, text)?;
        written.push(json);
        let a = chunk.t_ns.partition_point(|&t| t < w.t_start_ns);
        let b = chunk.t_ns.partition_point(|&t| t < w.t_end_ns);
        let acc = Raster::accumulate(
            width as usize,
            height as usize,
            &chunk.x[a..b],
            &chunk.y[a..b],
        );
        let png = base.with_extension("png");
        render_overlay(&acc, w).write_png(&png)?;
        written.push(png);
    }
    Ok(written)
}
