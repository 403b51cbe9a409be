//! `rigcal detect`: line detection of one event camera of a rig file over one capture, with
//! the rig's `line_detection` options, written per window as JSON and an overlay PNG so a user
//! sees what the calibrator will use.
//!
//! Memory stays bounded by a batch of windows, not by the capture: the first pass streams the
//! events, detects a batch of windows at a time (windows in parallel on rayon's pool, output in
//! window order) and keeps only the lines (support events dropped, their counts kept);
//! tracking then runs over the whole sequence (it drops short-lived lines, which needs every
//! window); a second pass streams the events again to accumulate each window's overlay image
//! and writes both files of the window atomically.
//!
//! Windows are `window_ms` long and aligned to the capture's start; capture spans are seconds
//! from the recording's first event. Without a capture the whole recording is used.
//!
//! With `line_detection.run_middles` or `drop_late_runs` the lines come from the events that
//! selection keeps, chosen as `rigcal solve` chooses them: the first pass then reads from the
//! recording's first event (each pixel's last polarity), and buffers the events within
//! [`RUN_LOOKAHEAD_NS`] around the windows to complete their runs. The overlays show every
//! event of the window.

use std::path::{Path, PathBuf};
use std::time::Instant;

use rayon::prelude::*;

use crate::config::{EventCamera, EventLineDetection, LoadedRig, SourceKind, nearest};
use crate::events::detect_output::window_json;
use crate::events::hysteresis::{PolarityHistory, RUN_LOOKAHEAD_NS, RunSelection};
use crate::events::overlay::render_overlay;
use crate::events::params::DenoiseParams;
use crate::events::raster::Raster;
use crate::events::tracking::{TrackingParams, track_lines};
use crate::events::window::Window;
use crate::events::{LineError, LineParams, WindowLines, WindowOutcome, detect_lines};
use crate::report::atomic_write::{WriteError, write_atomically};
use crate::sources::event_source::open_event_source;
use crate::sources::{EventChunk, EventStream, SourceError};

/// What to detect and where to write it.
#[derive(Clone, Debug, Default)]
pub struct DetectRequest {
    /// The event camera; default: the rig's first event camera.
    pub sensor: Option<String>,
    /// The capture; default: the first capture with `use = ["lines", …]` that includes the
    /// sensor, else the first that includes it, else the whole recording.
    pub capture: Option<String>,
    /// Output folder; default `<rig stem>.detect/` beside the rig file.
    pub out: Option<PathBuf>,
    /// Stop after this many windows; default: every window of the span.
    pub max_windows: Option<usize>,
}

/// Why `rigcal detect` could not run.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum DetectError {
    /// No event camera of that name.
    #[error("{rig}: no event camera `{name}`{}; event cameras: {}", suggestion_text(suggestion), available.join(", "))]
    UnknownSensor {
        /// The rig file.
        rig: PathBuf,
        /// The name asked for.
        name: String,
        /// The nearest event-camera name, if one is close.
        suggestion: Option<String>,
        /// Event cameras of the rig.
        available: Vec<String>,
    },
    /// The rig has no event camera.
    #[error("{rig}: no [[event_camera]]: `rigcal detect` finds lines in events")]
    NoEventCamera {
        /// The rig file.
        rig: PathBuf,
    },
    /// No capture of that name (or it does not include the sensor).
    #[error("{rig}: no capture `{name}` for `{sensor}`{}; captures: {}", suggestion_text(suggestion), available.join(", "))]
    UnknownCapture {
        /// The rig file.
        rig: PathBuf,
        /// The name asked for.
        name: String,
        /// The sensor.
        sensor: String,
        /// The nearest capture name, if one is close.
        suggestion: Option<String>,
        /// Captures that include the sensor.
        available: Vec<String>,
    },
    /// The span holds no events.
    #[error("{rig}: {what} holds no events of `{sensor}` (recording starts at {first_ns} ns{})", last_ns.map(|l| format!(", last event at {l} ns")).unwrap_or_default())]
    EmptySpan {
        /// The rig file.
        rig: PathBuf,
        /// The sensor.
        sensor: String,
        /// `capture `name` [a, b] s` or `the recording`.
        what: String,
        /// The recording's first event time.
        first_ns: i64,
        /// The last event read, when any.
        last_ns: Option<i64>,
    },
    /// The sensor's source is `simulate` and the simulator could not provide its recording.
    #[error("{rig}: `{sensor}` has a `simulate` source, but its recording is unavailable: {why}")]
    SimulatedSource {
        /// The rig file.
        rig: PathBuf,
        /// The sensor.
        sensor: String,
        /// Why.
        why: String,
    },
    /// The recording could not be read.
    #[error(transparent)]
    Source(#[from] SourceError),
    /// The events or the options are unusable for line detection.
    #[error("`{sensor}`: {source}")]
    Lines {
        /// The sensor.
        sensor: String,
        /// The problem.
        #[source]
        source: LineError,
    },
    /// An output could not be written.
    #[error(transparent)]
    Write(#[from] WriteError),
}

fn suggestion_text(s: &Option<String>) -> String {
    s.as_ref()
        .map(|s| format!(" (did you mean `{s}`?)"))
        .unwrap_or_default()
}

/// One window as reported by [`run_detect`].
#[derive(Clone, Debug, PartialEq)]
pub struct WindowReport {
    /// Window number (from 0 at the span's start).
    pub window: usize,
    /// Window start (ns).
    pub t_start_ns: i64,
    /// Events in the window.
    pub events: usize,
    /// Lines kept after tracking.
    pub lines: usize,
    /// What happened (its [`WindowOutcome::name`] is the JSON's).
    pub outcome: WindowOutcome,
    /// The two files written.
    pub files: [PathBuf; 2],
}

/// What [`run_detect`] did.
#[derive(Clone, Debug, PartialEq)]
pub struct DetectSummary {
    /// The event camera.
    pub sensor: String,
    /// The capture, or `None` for the whole recording.
    pub capture: Option<String>,
    /// The output folder.
    pub out_dir: PathBuf,
    /// The windows, in order.
    pub windows: Vec<WindowReport>,
    /// Events detected on.
    pub events: usize,
    /// Wall time of detection (first pass: decoding and line extraction), seconds.
    pub detect_seconds: f64,
}

impl DetectSummary {
    /// Events per second of the first pass (decoding and detection).
    pub fn events_per_second(&self) -> f64 {
        self.events as f64 / self.detect_seconds.max(1e-9)
    }

    /// Mean lines per window.
    pub fn mean_lines(&self) -> f64 {
        let n = self.windows.len().max(1) as f64;
        self.windows.iter().map(|w| w.lines as f64).sum::<f64>() / n
    }
}

impl LineParams {
    /// Parameters for a `width × height` camera with the rig file's `line_detection` options:
    /// keys given in the rig file override [`LineParams::for_sensor`]'s resolution-scaled
    /// defaults; keys left out keep them (in particular `c_z` is then measured per window).
    /// `denoise_radius_px` enables radius denoising with that radius (and widens the
    /// neighbour search to at least that radius).
    pub fn from_rig(width: u32, height: u32, opts: &EventLineDetection) -> Self {
        let mut p = LineParams::for_sensor(width, height);
        // The accessors carry the documented defaults, equal to `for_sensor`'s (tested).
        p.time_scale_px_per_s = opts.c_z_px_per_s();
        p.k_neighbours = opts.k_neighbours() as usize;
        p.segmentation_max_events = opts.segmentation_max_events();
        p.thickness_px = opts.plane_thickness_px();
        p.min_length_px = opts.min_length_px(width, height);
        let r = opts.denoise_radius_px();
        let d = p.denoise.take().unwrap_or_default();
        p.denoise = Some(DenoiseParams { radius_px: r, ..d });
        p.neighbour_radius_px = p.neighbour_radius_px.max(r);
        p
    }
}

/// The event camera and the `[start, end)` span (ns from the recording start, `None` = open)
/// that a request selects.
struct Selection<'a> {
    camera: &'a EventCamera,
    capture: Option<(String, [f64; 2])>,
}

fn select<'a>(loaded: &'a LoadedRig, req: &DetectRequest) -> Result<Selection<'a>, DetectError> {
    let rig = &loaded.rig;
    let cams: Vec<&str> = rig.event_camera.iter().map(|c| c.name.as_str()).collect();
    let camera = match &req.sensor {
        Some(name) => rig
            .event_camera
            .iter()
            .find(|c| c.name.as_str() == name)
            .ok_or_else(|| DetectError::UnknownSensor {
                rig: loaded.path.clone(),
                name: name.clone(),
                suggestion: nearest(name, cams.iter().copied()).map(str::to_string),
                available: cams.iter().map(|s| s.to_string()).collect(),
            })?,
        None => rig
            .event_camera
            .first()
            .ok_or_else(|| DetectError::NoEventCamera {
                rig: loaded.path.clone(),
            })?,
    };
    let sensor = camera.name.as_str();
    let includes = |c: &&crate::config::Capture| {
        c.sensors
            .as_ref()
            .is_none_or(|s| s.iter().any(|n| n.as_str() == sensor))
    };
    let mine: Vec<&crate::config::Capture> = rig.capture.iter().filter(includes).collect();
    let capture = match &req.capture {
        Some(name) => {
            let c = mine
                .iter()
                .find(|c| c.name.as_str() == name)
                .ok_or_else(|| {
                    let names: Vec<&str> = mine.iter().map(|c| c.name.as_str()).collect();
                    DetectError::UnknownCapture {
                        rig: loaded.path.clone(),
                        name: name.clone(),
                        sensor: sensor.to_string(),
                        suggestion: nearest(name, names.iter().copied()).map(str::to_string),
                        available: names.iter().map(|s| s.to_string()).collect(),
                    }
                })?;
            Some(*c)
        }
        None => mine
            .iter()
            .find(|c| {
                c.uses
                    .iter()
                    .any(|u| **u == crate::config::CaptureUse::Lines)
            })
            .or(mine.first())
            .copied(),
    };
    Ok(Selection {
        camera,
        capture: capture.map(|c| (c.name.as_str().to_string(), *c.span_s)),
    })
}

/// `<rig stem>.detect/` beside the rig file.
pub fn default_out_dir(rig_path: &Path) -> PathBuf {
    let stem = rig_path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "rig".into());
    rig_path
        .parent()
        .unwrap_or(Path::new(""))
        .join(format!("{stem}.detect"))
}

fn open(loaded: &LoadedRig, cam: &EventCamera) -> Result<Box<dyn EventStream>, DetectError> {
    match cam.source.kind() {
        Some(SourceKind::Path { kind, path, topic }) => Ok(open_event_source(
            kind,
            &loaded.resolve(path.as_str()),
            topic.map(|t| t.as_str()),
        )?),
        // the simulator's cached recording (simulated now when missing), as its `.raw`
        Some(SourceKind::Simulate(_)) => {
            let fail = |why: String| DetectError::SimulatedSource {
                rig: loaded.path.clone(),
                sensor: cam.name.as_str().to_string(),
                why,
            };
            let files = crate::sim::cache::simulated_recording(&loaded.rig, &loaded.path, &|m| {
                eprintln!("{m}")
            })
            .map_err(|e| fail(e.to_string()))?;
            let raw = files
                .sensors
                .get(cam.name.as_str())
                .ok_or_else(|| fail("the simulator wrote no events for it".into()))?;
            Ok(crate::sources::open_event_file(raw)?)
        }
        // `kind()` is `None` only for an invalid source, which loading rejects.
        None => Err(DetectError::SimulatedSource {
            rig: loaded.path.clone(),
            sensor: cam.name.as_str().to_string(),
            why: "no source".into(),
        }),
    }
}

/// The first event time of the stream (then seeks back to it), or `None` when empty.
fn first_event_ns(stream: &mut dyn EventStream) -> Result<Option<i64>, SourceError> {
    let mut chunk = EventChunk::default();
    while stream.read_chunk(&mut chunk)? {
        if let Some(&t) = chunk.t_ns.first() {
            return Ok(Some(t));
        }
    }
    Ok(None)
}

/// Streams the events of `[start, end)` chunk by chunk; `f` gets each non-empty piece and
/// returns whether to go on.
fn stream_span(
    stream: &mut dyn EventStream,
    start: i64,
    end: Option<i64>,
    mut f: impl FnMut(&EventChunk, std::ops::Range<usize>) -> Result<bool, DetectError>,
) -> Result<(), DetectError> {
    stream.seek(start)?;
    let mut chunk = EventChunk::default();
    while stream.read_chunk(&mut chunk)? {
        let a = chunk.t_ns.partition_point(|&t| t < start);
        let b = match end {
            Some(e) => chunk.t_ns.partition_point(|&t| t < e),
            None => chunk.len(),
        };
        if a < b && !f(&chunk, a..b)? {
            break;
        }
        if end.is_some_and(|e| chunk.t_ns.last().is_some_and(|&t| t >= e)) {
            break;
        }
    }
    Ok(())
}

/// The events of `buf[range]` that the run selection keeps (as `rigcal solve` does:
/// `crate::pipeline::inputs::read_event_spans_by_runs`), of those in `[a, b)`; `run_after`
/// flags each buffered event whose run followed the other polarity.
fn selected_events(
    buf: &EventChunk,
    run_after: &[bool],
    range: std::ops::Range<usize>,
    (a, b): (i64, i64),
    [width, height]: [u32; 2],
    selection: RunSelection,
) -> EventChunk {
    let mut around = EventChunk::default();
    for i in range.clone() {
        around.push(buf.x[i], buf.y[i], buf.t_ns[i], buf.polarity[i]);
    }
    let flags = &run_after[range];
    let keep = selection.keep(&around, flags, width, height);
    let mut kept = EventChunk::default();
    for (i, &k) in keep.iter().enumerate() {
        let t = around.t_ns[i];
        if k && t >= a && t < b {
            kept.push(around.x[i], around.y[i], t, around.polarity[i]);
        }
    }
    kept
}

/// Removes the first `n` events of `c`.
fn drain_front(c: &mut EventChunk, n: usize) {
    c.x.drain(..n);
    c.y.drain(..n);
    c.t_ns.drain(..n);
    c.polarity.drain(..n);
}

/// Runs detection for `req` on the rig `loaded` and writes `window_NNNN.json` /
/// `window_NNNN.png` per window. `progress` is called once per written window.
pub fn run_detect(
    loaded: &LoadedRig,
    req: &DetectRequest,
    mut progress: impl FnMut(&WindowReport),
) -> Result<DetectSummary, DetectError> {
    let sel = select(loaded, req)?;
    let cam = sel.camera;
    let sensor = cam.name.as_str().to_string();
    let [width, height] = *cam.resolution;
    let params = LineParams::from_rig(width, height, &cam.line_detection);
    let lines_err = |source| DetectError::Lines {
        sensor: sensor.clone(),
        source,
    };
    params.validate().map_err(lines_err)?;
    let window_ns = ((cam.line_detection.window_ms() * 1e6).round() as i64).max(1);
    let out_dir = req
        .out
        .clone()
        .unwrap_or_else(|| default_out_dir(&loaded.path));
    let max_windows = req.max_windows.unwrap_or(usize::MAX);

    let mut stream = open(loaded, cam)?;
    let started = Instant::now();
    let Some(t0) = first_event_ns(stream.as_mut())? else {
        return Err(DetectError::EmptySpan {
            rig: loaded.path.clone(),
            sensor,
            what: "the recording".into(),
            first_ns: 0,
            last_ns: None,
        });
    };
    let s_to_ns = |s: f64| t0.saturating_add((s * 1e9).round() as i64);
    let (start, end, what) = match &sel.capture {
        Some((name, [a, b])) => (
            s_to_ns(*a),
            Some(s_to_ns(*b)),
            format!("capture `{name}` [{a}, {b}] s"),
        ),
        None => (t0, None, "the recording".to_string()),
    };
    let window_of = |t: i64| ((t - start) / window_ns) as usize;
    let window_span = |k: usize| {
        let a = start.saturating_add(window_ns.saturating_mul(k as i64));
        let b = a.saturating_add(window_ns);
        (a, end.map_or(b, |e| b.min(e)))
    };

    // The run selection (`run_middles` / `drop_late_runs`) as `rigcal solve` applies it: every
    // pixel's last polarity is followed from the recording's first event, and each window's
    // runs are completed from the events around it (`before` ahead of it for run middles,
    // `after` behind it), which are buffered with it.
    let selection = cam.line_detection.run_selection();
    let (before, after) = selection.map_or((0, 0), |s| (s.read_before_ns(), RUN_LOOKAHEAD_NS));
    let mut history = selection.map(|_| PolarityHistory::new(width, height));
    let buffer_from = start.saturating_sub(before);

    // Pass 1: detect, a batch of windows at a time.
    let batch = (2 * rayon::current_num_threads()).max(2);
    let mut buf = EventChunk::default();
    // per buffered event, with a run selection: whether its run followed the other polarity
    let mut buf_after: Vec<bool> = Vec::new();
    let mut windows: Vec<WindowLines> = Vec::new();
    // Support counts per window, keyed by the start segment (tracking renumbers lines).
    let mut counts: Vec<Vec<(SegmentKey, usize)>> = Vec::new();
    let mut events = 0usize;
    let mut last_ns: Option<i64> = None;
    let flush = |buf: &mut EventChunk,
                 buf_after: &mut Vec<bool>,
                 upto: usize,
                 windows: &mut Vec<WindowLines>,
                 counts: &mut Vec<Vec<(SegmentKey, usize)>>|
     -> Result<(), DetectError> {
        let first = windows.len();
        let upto = upto.min(max_windows);
        if upto <= first {
            return Ok(());
        }
        let spans: Vec<(i64, i64)> = (first..upto).map(window_span).collect();
        let (events, flags): (&EventChunk, &[bool]) = (buf, buf_after);
        let at = |t: i64| events.t_ns.partition_point(|&s| s < t);
        let done: Vec<WindowLines> = spans
            .par_iter()
            .enumerate()
            .map(|(i, &(a, b))| match selection {
                None => {
                    let w = Window {
                        range: at(a)..at(b),
                        t_start_ns: a,
                        t_end_ns: b,
                    };
                    detect_lines(events, &w, first + i, &params)
                }
                Some(selection) => {
                    let kept = selected_events(
                        events,
                        flags,
                        at(a.saturating_sub(before))..at(b.saturating_add(after)),
                        (a, b),
                        [width, height],
                        selection,
                    );
                    let w = Window {
                        range: 0..kept.len(),
                        t_start_ns: a,
                        t_end_ns: b,
                    };
                    detect_lines(&kept, &w, first + i, &params)
                }
            })
            .collect::<Result<_, _>>()
            .map_err(lines_err)?;
        for mut w in done {
            counts.push(
                w.lines
                    .iter()
                    .map(|l| (segment_key(l), l.support.len()))
                    .collect(),
            );
            for l in &mut w.lines {
                l.support = Vec::new();
            }
            windows.push(w);
        }
        // the events the next windows need: from the next window's start (less `before`)
        let used = at(window_span(upto).0.saturating_sub(before));
        drain_front(buf, used);
        buf_after.drain(..used.min(buf_after.len()));
        Ok(())
    };
    // with a run selection the stream is read from its first event (the pixels' history) and
    // `after` past the end (the last windows' runs)
    let (read_from, read_to) = match selection {
        Some(_) => (t0, end.map(|e| e.saturating_add(after))),
        None => (start, end),
    };
    stream_span(stream.as_mut(), read_from, read_to, |chunk, r| {
        if windows.len() >= max_windows {
            return Ok(false);
        }
        match history.as_mut() {
            // no selection: the stream is read over [start, end) only, copied in bulk
            None => {
                if let Some(&t) = chunk.t_ns[r.clone()].last() {
                    last_ns = Some(t);
                }
                events += r.len();
                buf.x.extend_from_slice(&chunk.x[r.clone()]);
                buf.y.extend_from_slice(&chunk.y[r.clone()]);
                buf.t_ns.extend_from_slice(&chunk.t_ns[r.clone()]);
                buf.polarity.extend_from_slice(&chunk.polarity[r]);
            }
            Some(history) => {
                for i in r {
                    let t = chunk.t_ns[i];
                    let run_after = history.observe(chunk.x[i], chunk.y[i], chunk.polarity[i]);
                    if t < buffer_from {
                        continue;
                    }
                    if t >= start && end.is_none_or(|e| t < e) {
                        events += 1;
                        last_ns = Some(t);
                    }
                    buf.push(chunk.x[i], chunk.y[i], t, chunk.polarity[i]);
                    buf_after.push(run_after);
                }
            }
        }
        // Windows that end, with their margin, before the last buffered event are complete.
        let complete = buf
            .t_ns
            .last()
            .map_or(0, |&t| window_of(t.saturating_sub(after).max(start)));
        if complete >= windows.len() + batch {
            flush(
                &mut buf,
                &mut buf_after,
                complete,
                &mut windows,
                &mut counts,
            )?;
        }
        Ok(true)
    })?;
    if events == 0 {
        return Err(DetectError::EmptySpan {
            rig: loaded.path.clone(),
            sensor,
            what,
            first_ns: t0,
            last_ns,
        });
    }
    let n_windows = match end {
        Some(e) => window_of(e - 1) + 1,
        None => last_ns.map_or(windows.len(), |t| window_of(t) + 1),
    };
    flush(
        &mut buf,
        &mut buf_after,
        n_windows,
        &mut windows,
        &mut counts,
    )?;
    let events = windows.iter().map(|w| w.events_in).sum();
    let detect_seconds = started.elapsed().as_secs_f64();
    track_lines(&mut windows, &TrackingParams::default());

    // Pass 2: overlay images, and both files per window.
    std::fs::create_dir_all(&out_dir).map_err(|source| WriteError::Io {
        path: out_dir.clone(),
        source,
    })?;
    let inputs: Vec<PathBuf> = vec![loaded.path.clone()];
    let input_refs: Vec<&Path> = inputs.iter().map(PathBuf::as_path).collect();
    let mut reports = Vec::with_capacity(windows.len());
    let mut raster = Raster::zeros(width as usize, height as usize);
    let mut next = 0usize;
    let mut write_window = |k: usize, raster: &mut Raster| -> Result<(), DetectError> {
        let w = &windows[k];
        let by_index: Vec<usize> = w
            .lines
            .iter()
            .map(|l| {
                let key = segment_key(l);
                counts[k].iter().find(|(c, _)| *c == key).map_or(0, |c| c.1)
            })
            .collect();
        let json = window_json(w, false, Some(&by_index));
        let base = out_dir.join(format!("window_{:04}", w.window));
        let files = [base.with_extension("json"), base.with_extension("png")];
        write_atomically(&files[0], json.as_bytes(), &input_refs)?;
        let png = render_overlay(raster, w)
            .encode_png()
            .map_err(|source| WriteError::Io {
                path: files[1].clone(),
                source,
            })?;
        write_atomically(&files[1], &png, &input_refs)?;
        raster.data.iter_mut().for_each(|v| *v = 0.0);
        let r = WindowReport {
            window: w.window,
            t_start_ns: w.t_start_ns,
            events: w.events_in,
            lines: w.lines.len(),
            outcome: w.outcome.clone(),
            files,
        };
        progress(&r);
        reports.push(r);
        Ok(())
    };
    let last_end = windows.last().map(|w| w.t_end_ns);
    stream_span(stream.as_mut(), start, last_end, |chunk, r| {
        for i in r {
            let t = chunk.t_ns[i];
            while next < windows.len() && t >= windows[next].t_end_ns {
                write_window(next, &mut raster)?;
                next += 1;
            }
            if next >= windows.len() {
                return Ok(false);
            }
            let (x, y) = (chunk.x[i] as usize, chunk.y[i] as usize);
            if x < raster.width && y < raster.height {
                raster.data[y * raster.width + x] += 1.0;
            }
        }
        Ok(true)
    })?;
    while next < windows.len() {
        write_window(next, &mut raster)?;
        next += 1;
    }
    Ok(DetectSummary {
        sensor,
        capture: sel.capture.map(|c| c.0),
        out_dir,
        windows: reports,
        events,
        detect_seconds,
    })
}

/// A line's identity within its window: the bits of its start segment's endpoints.
type SegmentKey = [u64; 4];

fn segment_key(l: &crate::events::DetectedLine) -> SegmentKey {
    let [p, q] = l.start.endpoints;
    [
        p[0].to_bits(),
        p[1].to_bits(),
        q[0].to_bits(),
        q[1].to_bits(),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Spanned;

    #[test]
    fn rig_options_override_only_the_keys_given() {
        // The rig file's documented defaults are the events module's.
        for (w, h) in [(346, 260), (640, 480), (1280, 720)] {
            let d = LineParams::from_rig(w, h, &EventLineDetection::default());
            assert_eq!(d, LineParams::for_sensor(w, h), "{w}x{h}");
        }
        let none = LineParams::from_rig(1280, 720, &EventLineDetection::default());
        let opts = EventLineDetection {
            c_z_px_per_s: Some(Spanned::new(0..0, 4000.0)),
            k_neighbours: Some(Spanned::new(0..0, 24)),
            segmentation_max_events: Some(Spanned::new(0..0, 0)),
            denoise_radius_px: Some(Spanned::new(0..0, 7.0)),
            ..Default::default()
        };
        let p = LineParams::from_rig(1280, 720, &opts);
        assert_eq!(p.time_scale_px_per_s, Some(4000.0));
        assert_eq!(p.k_neighbours, 24);
        assert_eq!(p.segmentation_max_events, 0);
        assert_eq!(p.denoise.as_ref().map(|d| d.radius_px), Some(7.0));
        assert!(p.neighbour_radius_px >= 7.0 && p.validate().is_ok());
        assert_eq!(p.min_length_px, none.min_length_px);
    }

    #[test]
    fn default_output_is_beside_the_rig() {
        assert_eq!(
            default_out_dir(Path::new("rigs/car.toml")),
            PathBuf::from("rigs/car.detect")
        );
    }
}
