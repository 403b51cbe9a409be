//! Where each sensor's data is: the files a rig's sources name, or the simulator's cached
//! recording for `source = { simulate = … }`, opened through the `sources` readers only.
//!
//! Time convention: capture spans (`span_s`) are seconds on the recording's own clock — the
//! event timestamps and the lidar's per-point times as the files store them (the simulator
//! starts both at 0).

use std::path::{Path, PathBuf};

use rayon::prelude::*;

use crate::config::{LoadedRig, SourceKind, SourceKindName};
use crate::events::hysteresis::RunSelection;
use crate::sources::pointcloud::PointCloud;
use crate::sources::{EventChunk, EventStream, SourceError};

use super::PipelineError;

/// One sensor's data.
#[derive(Clone, Debug, PartialEq)]
pub enum SensorInput {
    /// An event recording: a file (`.raw`, `.dat`, AEDAT4, ECD text) or a bag's topic.
    Events {
        /// The source kind.
        kind: SourceKindName,
        /// The file or bag.
        path: PathBuf,
        /// The topic, for bags.
        topic: Option<String>,
    },
    /// A folder of `.pcd` scans, one per revolution, in file-name order.
    PcdDir(PathBuf),
    /// A folder of KITTI `.bin` scans.
    KittiDir(PathBuf),
    /// A frame camera's images: a folder or glob of stamped PNG/JPEG files
    /// (`sources::image_sequence`), e.g. the simulator's `<camera>/` folder.
    Images(PathBuf),
    /// A frame camera's `sensor_msgs/msg/Image` topic in an MCAP or rosbag2 recording.
    ImageTopic {
        /// The bag.
        path: PathBuf,
        /// The topic.
        topic: String,
    },
    /// Something this pipeline cannot read yet (named in the error when it is needed).
    Unsupported(String),
}

/// The data of every sensor, plus the simulator's truth when the rig is simulated.
#[derive(Clone, Debug, Default)]
pub struct Inputs {
    /// `(sensor name, input)`, in rig-file order.
    pub sensors: Vec<(String, SensorInput)>,
    /// `truth.calib.toml` of a simulated recording.
    pub truth_calib: Option<PathBuf>,
    /// `truth.toml` of a simulated recording (trajectories included).
    pub truth: Option<PathBuf>,
    /// Names of the sensors whose data the simulator produced.
    pub simulated: Vec<String>,
}

impl Inputs {
    /// The input of `sensor`.
    pub fn get(&self, sensor: &str) -> Option<&SensorInput> {
        self.sensors
            .iter()
            .find(|(n, _)| n == sensor)
            .map(|(_, i)| i)
    }

    /// `(sensor, file or folder, simulated)` of every input, for provenance.
    pub fn provenance_paths(&self) -> Vec<(String, PathBuf, bool)> {
        self.sensors
            .iter()
            .filter_map(|(n, i)| {
                let p = match i {
                    SensorInput::Events { path, .. }
                    | SensorInput::PcdDir(path)
                    | SensorInput::KittiDir(path)
                    | SensorInput::Images(path)
                    | SensorInput::ImageTopic { path, .. } => path,
                    SensorInput::Unsupported(_) => return None,
                };
                Some((n.clone(), p.clone(), self.simulated.contains(n)))
            })
            .collect()
    }
}

/// Resolves every sensor's source. Simulated sensors are simulated (or found in the cache)
/// first; `progress` receives a line when that happens.
pub fn resolve_inputs(
    loaded: &LoadedRig,
    progress: &dyn Fn(&str),
) -> Result<Inputs, PipelineError> {
    let rig = &loaded.rig;
    let mut inputs = Inputs::default();
    let simulated = rig
        .sensors()
        .iter()
        .any(|s| matches!(s.source.kind(), Some(SourceKind::Simulate(_))));
    let sim_files = if simulated {
        Some(
            crate::sim::cache::simulated_recording(&loaded.rig, &loaded.path, progress)
                .map_err(|e| PipelineError::Simulation(e.to_string()))?,
        )
    } else {
        None
    };
    for s in rig.sensors() {
        let name = s.name.to_string();
        let input = match s.source.kind() {
            Some(SourceKind::Simulate(_)) => {
                inputs.simulated.push(name.clone());
                let files = sim_files
                    .as_ref()
                    .expect("simulated sensors imply a simulated recording");
                match files.sensors.get(&name) {
                    Some(p) if s.kind == crate::config::SensorKind::EventCamera => {
                        SensorInput::Events {
                            kind: SourceKindName::Raw,
                            path: p.clone(),
                            topic: None,
                        }
                    }
                    Some(p) if s.kind == crate::config::SensorKind::FrameCamera => {
                        SensorInput::Images(p.clone())
                    }
                    Some(p) => SensorInput::PcdDir(p.clone()),
                    None => SensorInput::Unsupported(format!(
                        "the simulator wrote no data for `{name}`"
                    )),
                }
            }
            Some(SourceKind::Path { kind, path, topic }) => {
                let p = loaded.resolve(path.as_str());
                match (kind, topic) {
                    (
                        SourceKindName::Raw
                        | SourceKindName::Dat
                        | SourceKindName::Aedat4
                        | SourceKindName::Text
                        | SourceKindName::Mcap
                        | SourceKindName::Rosbag2,
                        _,
                    ) if s.kind == crate::config::SensorKind::EventCamera => SensorInput::Events {
                        kind,
                        path: p,
                        topic: topic.map(|t| t.to_string()),
                    },
                    (SourceKindName::Images, _)
                        if s.kind == crate::config::SensorKind::FrameCamera =>
                    {
                        SensorInput::Images(p)
                    }
                    (SourceKindName::Mcap | SourceKindName::Rosbag2, Some(t))
                        if s.kind == crate::config::SensorKind::FrameCamera =>
                    {
                        SensorInput::ImageTopic {
                            path: p,
                            topic: t.to_string(),
                        }
                    }
                    (SourceKindName::PcdDir, _) => SensorInput::PcdDir(p),
                    (SourceKindName::KittiDir, _) => SensorInput::KittiDir(p),
                    (k, _) => SensorInput::Unsupported(format!(
                        "`{}` sources of a {} are not read by `solve` yet",
                        k.key(),
                        s.kind.key()
                    )),
                }
            }
            None => SensorInput::Unsupported("no source".into()),
        };
        inputs.sensors.push((name, input));
    }
    inputs.truth_calib = sim_files.as_ref().map(|f| f.truth_calib.clone());
    inputs.truth = sim_files.map(|f| f.truth.clone());
    Ok(inputs)
}

/// Opens an event input as a stream.
pub fn open_events(input: &SensorInput) -> Result<Box<dyn EventStream>, PipelineError> {
    match input {
        SensorInput::Events { kind, path, topic } => Ok(
            crate::sources::event_source::open_event_source(*kind, path, topic.as_deref())?,
        ),
        SensorInput::Unsupported(why) => Err(PipelineError::Input(why.clone())),
        other => Err(PipelineError::Input(format!(
            "{other:?} is not an event source"
        ))),
    }
}

/// Reads the events with `t0_ns ≤ t < t1_ns` of each span (sorted, non-overlapping), one
/// sequential pass with forward seeks: one chunk per span.
pub fn read_event_spans(
    stream: &mut dyn EventStream,
    spans: &[(i64, i64)],
) -> Result<Vec<EventChunk>, SourceError> {
    let mut out = Vec::with_capacity(spans.len());
    let mut chunk = EventChunk::default();
    let mut pending = EventChunk::default();
    for &(t0, t1) in spans {
        let mut span = EventChunk::default();
        // events left over from the previous read that fall into this span
        append_range(&mut span, &pending, t0, t1);
        let pending_end = pending.t_ns.last().copied().unwrap_or(i64::MIN);
        if pending_end < t1 {
            if pending_end < t0 {
                stream.seek(t0)?;
            }
            pending.clear();
            while stream.read_chunk(&mut chunk)? {
                append_range(&mut span, &chunk, t0, t1);
                if chunk.t_ns.last().is_some_and(|&t| t >= t1) {
                    pending = std::mem::take(&mut chunk);
                    break;
                }
            }
        }
        out.push(span);
    }
    Ok(out)
}

/// Like [`read_event_spans`], keeping the events of each pixel's runs of same-polarity events
/// that `selection` chooses (see [`crate::events::hysteresis`]): the whole stream up to the
/// last span is read (no seeks), so that every pixel's last polarity before a span is known,
/// and each span's runs are completed from
/// [`RUN_LOOKAHEAD_NS`](crate::events::hysteresis::RUN_LOOKAHEAD_NS) of events after it (and
/// before it, for run middles); `resolution` sizes that history.
pub fn read_event_spans_by_runs(
    stream: &mut dyn EventStream,
    spans: &[(i64, i64)],
    resolution: [u32; 2],
    selection: RunSelection,
) -> Result<Vec<EventChunk>, SourceError> {
    use crate::events::hysteresis::{PolarityHistory, RUN_LOOKAHEAD_NS};
    let mut order: Vec<usize> = (0..spans.len()).collect();
    order.sort_by_key(|&i| spans[i]);
    let end = spans.iter().map(|s| s.1).max().unwrap_or(i64::MIN);
    let stop = end.saturating_add(RUN_LOOKAHEAD_NS);
    // Decoding (this thread) and the per-pixel history with the split into spans (a scoped
    // thread) run side by side, chunks passed through a short queue and recycled: the pass
    // over the whole stream is the one sequential step of reading a camera's windows.
    let (full_tx, full_rx) = std::sync::mpsc::sync_channel::<EventChunk>(2);
    let (empty_tx, empty_rx) = std::sync::mpsc::channel::<EventChunk>();
    // late run ends depend only on the events after them; run middles also on those before
    let before = selection.read_before_ns();
    let read = std::thread::scope(|scope| {
        let order = &order;
        let history_and_split = scope.spawn(move || {
            // per span: its events and their margins either side, with the after-opposite flags
            let mut read: Vec<(EventChunk, Vec<bool>)> = vec![Default::default(); spans.len()];
            let mut history = PolarityHistory::new(resolution[0], resolution[1]);
            let mut first = 0;
            'stream: for chunk in full_rx.iter() {
                for i in 0..chunk.len() {
                    let t = chunk.t_ns[i];
                    if t >= stop {
                        break 'stream;
                    }
                    let after = history.observe(chunk.x[i], chunk.y[i], chunk.polarity[i]);
                    while first < order.len()
                        && spans[order[first]].1.saturating_add(RUN_LOOKAHEAD_NS) <= t
                    {
                        first += 1;
                    }
                    for &s in &order[first..] {
                        let (t0, t1) = spans[s];
                        if t0.saturating_sub(before) > t {
                            break;
                        }
                        if t < t1.saturating_add(RUN_LOOKAHEAD_NS) {
                            read[s].0.push(chunk.x[i], chunk.y[i], t, chunk.polarity[i]);
                            read[s].1.push(after);
                        }
                    }
                }
                // the decoder may have stopped already
                let _ = empty_tx.send(chunk);
            }
            read
        });
        let mut decoded = Ok(());
        loop {
            let mut chunk = empty_rx.try_recv().unwrap_or_default();
            match stream.read_chunk(&mut chunk) {
                Ok(true) => {
                    // nothing after the first chunk that reaches `stop` is read, as before
                    let last = chunk.t_ns.iter().any(|&t| t >= stop);
                    if full_tx.send(chunk).is_err() || last {
                        break;
                    }
                }
                Ok(false) => break,
                Err(e) => {
                    decoded = Err(e);
                    break;
                }
            }
        }
        drop(full_tx);
        let read = history_and_split
            .join()
            .expect("the span split indexes only within its own vectors");
        decoded.map(|()| read)
    })?;
    Ok(read
        .into_par_iter()
        .zip(spans.par_iter())
        .map(|((events, after), &(t0, t1))| {
            let [w, h] = resolution;
            let keep = selection.keep(&events, &after, w, h);
            let mut span = EventChunk::default();
            for (i, &keep) in keep.iter().enumerate() {
                let t = events.t_ns[i];
                if t >= t0 && t < t1 && keep {
                    span.push(events.x[i], events.y[i], t, events.polarity[i]);
                }
            }
            span
        })
        .collect())
}

/// Appends the events of `src` with `t0 ≤ t < t1` (a filter, not a bisection: readers may
/// deliver slightly out-of-order timestamps, which the line detector reports on its own).
fn append_range(dst: &mut EventChunk, src: &EventChunk, t0: i64, t1: i64) {
    for i in 0..src.len() {
        let t = src.t_ns[i];
        if t >= t0 && t < t1 {
            dst.push(src.x[i], src.y[i], t, src.polarity[i]);
        }
    }
}

/// The scans of a lidar input, each with its file, in order.
pub fn lidar_scans(input: &SensorInput) -> Result<Vec<PathBuf>, PipelineError> {
    let (dir, ext) = match input {
        SensorInput::PcdDir(d) => (d, "pcd"),
        SensorInput::KittiDir(d) => (d, "bin"),
        SensorInput::Unsupported(why) => return Err(PipelineError::Input(why.clone())),
        other => {
            return Err(PipelineError::Input(format!(
                "{other:?} is not a lidar source"
            )));
        }
    };
    let entries = std::fs::read_dir(dir).map_err(|e| SourceError::io(dir, e))?;
    let mut files: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|e| e.eq_ignore_ascii_case(ext)))
        .collect();
    files.sort();
    Ok(files)
}

/// Reads one scan.
pub fn read_scan(path: &Path) -> Result<PointCloud, SourceError> {
    if path
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("bin"))
    {
        crate::sources::kitti_bin::read_kitti_bin(path)
    } else {
        crate::sources::pcd::read_pcd(path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sources::{EventFormat, Resolution};

    /// Events in memory, two per chunk; reading past `fail_at` events is an error.
    struct Memory {
        events: Vec<(u16, u16, i64, bool)>,
        next: usize,
        fail_at: usize,
    }

    impl EventStream for Memory {
        fn format(&self) -> EventFormat {
            EventFormat::Dat
        }
        fn resolution(&self) -> Option<Resolution> {
            None
        }
        fn next_chunk(&mut self) -> Result<Option<EventChunk>, SourceError> {
            if self.next >= self.fail_at {
                return Err(SourceError::Corrupt {
                    path: "memory".into(),
                    offset: self.next as u64,
                    what: "a bad block".into(),
                });
            }
            if self.next >= self.events.len() {
                return Ok(None);
            }
            let mut c = EventChunk::default();
            for &(x, y, t, p) in self.events.iter().skip(self.next).take(2) {
                c.push(x, y, t, p);
            }
            self.next += c.len();
            Ok(Some(c))
        }
        fn seek(&mut self, t_ns: i64) -> Result<(), SourceError> {
            self.next = self.events.partition_point(|e| e.2 < t_ns);
            Ok(())
        }
    }

    #[test]
    fn run_middles_use_the_history_and_the_events_around_the_span() {
        const MS: i64 = 1_000_000;
        let events = vec![
            (0, 0, MS, false),       // pixel (0, 0) goes OFF long before the span
            (0, 0, 100 * MS, true),  // … then an ON run of three inside it: its middle is kept
            (0, 0, 101 * MS, true),  //
            (0, 0, 102 * MS, true),  //
            (1, 0, 96 * MS, true),   // pixel (1, 0): a run of three whose middle is before
            (1, 0, 97 * MS, true),   // the span: nothing of it is returned (without the
            (1, 0, 100 * MS, true),  // margin, the event at 100 ms would look like a run of one)
            (2, 0, 50 * MS, true),   // pixel (2, 0): ON before, an OFF run going on past the
            (2, 0, 103 * MS, false), // span's end: its middle is the event at 108 ms
            (2, 0, 108 * MS, false), //
            (2, 0, 111 * MS, false), // (in the margin, not returned)
            (3, 0, 60 * MS, false),  // pixel (3, 0): a lone ON after an OFF fired late: dropped
            (3, 0, 104 * MS, true),
        ];
        let mut sorted = events.clone();
        sorted.sort_by_key(|e| e.2);
        let stream = |events: &[(u16, u16, i64, bool)]| Memory {
            events: events.to_vec(),
            next: 0,
            fail_at: usize::MAX,
        };
        let spans = [(99 * MS, 110 * MS)];
        let out =
            read_event_spans_by_runs(&mut stream(&sorted), &spans, [4, 1], RunSelection::Middles)
                .expect("reads");
        let kept: Vec<(u16, i64)> = (0..out[0].len())
            .map(|i| (out[0].x[i], out[0].t_ns[i]))
            .collect();
        assert_eq!(kept, [(0, 101 * MS), (2, 108 * MS)]);
        // without each late run's last event instead: (0, 0)'s ON run loses 102 ms; (1, 0)
        // has no history; (2, 0)'s OFF run ends in the margin; (3, 0)'s lone ON is dropped
        let out = read_event_spans_by_runs(
            &mut stream(&sorted),
            &spans,
            [4, 1],
            RunSelection::WithoutLateEnds,
        )
        .expect("reads");
        let kept: Vec<(u16, i64)> = (0..out[0].len())
            .map(|i| (out[0].x[i], out[0].t_ns[i]))
            .collect();
        assert_eq!(
            kept,
            [
                (0, 100 * MS),
                (1, 100 * MS),
                (0, 101 * MS),
                (2, 103 * MS),
                (2, 108 * MS)
            ]
        );
        // every event of the span without the selection
        let all = read_event_spans(&mut stream(&sorted), &spans).expect("reads");
        assert_eq!(all[0].len(), 7);
    }

    /// The whole-stream pass (decoding on one thread, history and split on another) hands a
    /// read error back, and reads nothing after the chunk that reaches the last span's
    /// look-ahead: data beyond it, even bad data, is never touched.
    #[test]
    fn the_whole_stream_pass_reports_errors_and_stops_at_the_last_span() {
        const MS: i64 = 1_000_000;
        // three pixels, one polarity each, every pixel firing every 18 ms (longer than
        // RUN_GAP_NS): every event is a run of its own and is kept
        const STEP: i64 = 6 * MS;
        const { assert!(3 * STEP > crate::events::hysteresis::RUN_GAP_NS) };
        let events: Vec<(u16, u16, i64, bool)> = (0..400)
            .map(|i| ((i % 3) as u16, 0, i * STEP, i % 3 == 0))
            .collect();
        let spans = [(60 * MS, 180 * MS), (600 * MS, 720 * MS)];
        // stop = 720 ms + the margin; the stream fails well after it
        let stop = 720 * MS + crate::events::hysteresis::RUN_LOOKAHEAD_NS;
        let first_beyond = events
            .iter()
            .position(|e| e.2 >= stop)
            .expect("events past stop");
        let mut ok = Memory {
            events: events.clone(),
            next: 0,
            fail_at: first_beyond + 2,
        };
        let out = read_event_spans_by_runs(&mut ok, &spans, [3, 1], RunSelection::Middles)
            .expect("reads");
        assert_eq!(out.len(), 2);
        assert!(ok.next <= first_beyond + 2, "read {} events", ok.next);
        for (chunk, &(t0, t1)) in out.iter().zip(&spans) {
            let want: Vec<i64> = (t0 / STEP..t1 / STEP).map(|i| i * STEP).collect();
            assert_eq!(chunk.t_ns, want);
        }
        // an error before the last span is returned, not swallowed
        let mut bad = Memory {
            events,
            next: 0,
            fail_at: 110,
        };
        let err = read_event_spans_by_runs(&mut bad, &spans, [3, 1], RunSelection::Middles);
        assert!(
            matches!(err, Err(SourceError::Corrupt { offset: 110, .. })),
            "{err:?}"
        );
    }
}
