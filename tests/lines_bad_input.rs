//! Bad input to line extraction: a clear outcome or a typed error, never a panic.

mod common;

use rigcal::events::window::Window;
use rigcal::events::{
    LineError, LineParams, WindowOutcome, Windowing, detect_lines, detect_lines_in_windows,
};
use rigcal::sources::EventChunk;

fn whole(c: &EventChunk) -> Window {
    Window {
        range: 0..c.len(),
        t_start_ns: c.t_ns.first().copied().unwrap_or(0),
        t_end_ns: c.t_ns.last().copied().unwrap_or(0) + 1,
    }
}

#[test]
fn too_few_events_is_an_empty_result_with_the_reason() {
    let mut c = EventChunk::default();
    for i in 0..10 {
        c.push(i, i, i as i64 * 1000, true);
    }
    let out = detect_lines(&c, &whole(&c), 0, &LineParams::for_sensor(64, 64)).unwrap();
    assert!(out.lines.is_empty());
    assert_eq!(
        out.outcome,
        WindowOutcome::TooFewEvents {
            found: 10,
            needed: 64
        }
    );
}

#[test]
fn all_events_on_one_pixel_are_hot_or_degenerate() {
    let mut c = EventChunk::default();
    for i in 0..5000 {
        c.push(7, 9, i * 1000, i % 2 == 0);
    }
    let out = detect_lines(&c, &whole(&c), 0, &LineParams::for_sensor(64, 64)).unwrap();
    assert!(out.lines.is_empty());
    assert!(
        matches!(
            out.outcome,
            WindowOutcome::TooFewEvents { .. } | WindowOutcome::DegenerateSupport { .. }
        ),
        "{:?}",
        out.outcome
    );
    // With hot-pixel suppression off the pixel is kept, and still gives a clear outcome.
    let mut p = LineParams::for_sensor(64, 64);
    p.hot_pixel_min_events = u32::MAX;
    let out = detect_lines(&c, &whole(&c), 0, &p).unwrap();
    assert_eq!(
        out.outcome,
        WindowOutcome::DegenerateSupport { distinct_pixels: 1 }
    );
}

#[test]
fn pure_noise_gives_no_lines() {
    let mut rng = common::Rng::new(5);
    let mut ev: Vec<(i64, u16, u16)> = (0..20_000)
        .map(|_| {
            (
                (rng.f64() * 5e7) as i64,
                (rng.f64() * 320.0) as u16,
                (rng.f64() * 240.0) as u16,
            )
        })
        .collect();
    ev.sort_unstable();
    let mut c = EventChunk::default();
    for (t, x, y) in ev {
        c.push(x, y, t, true);
    }
    let out = detect_lines(&c, &whole(&c), 0, &LineParams::for_sensor(320, 240)).unwrap();
    assert!(out.lines.is_empty(), "{} lines from noise", out.lines.len());
    assert_eq!(out.outcome, WindowOutcome::NoLines);
}

#[test]
fn out_of_order_timestamps_and_out_of_bounds_pixels_are_errors() {
    let mut c = EventChunk::default();
    c.push(1, 1, 100, true);
    c.push(2, 2, 50, true);
    let p = LineParams::for_sensor(64, 64);
    let e = detect_lines_in_windows(&c, Windowing::Count { events: 10 }, &p).unwrap_err();
    assert!(
        matches!(e, LineError::TimestampsOutOfOrder { index: 1, .. }),
        "{e}"
    );
    assert!(e.to_string().contains("event 1"));
    let mut c = EventChunk::default();
    c.push(64, 1, 100, true);
    let e = detect_lines(&c, &whole(&c), 0, &p).unwrap_err();
    assert!(
        matches!(
            e,
            LineError::EventOutOfBounds {
                index: 0,
                x: 64,
                ..
            }
        ),
        "{e}"
    );
    let mut ragged = EventChunk::default();
    ragged.x.push(1);
    assert!(matches!(
        detect_lines_in_windows(&ragged, Windowing::Count { events: 1 }, &p),
        Err(LineError::RaggedChunk { .. })
    ));
}

#[test]
fn empty_chunks_and_bad_windows_do_not_panic() {
    let p = LineParams::for_sensor(64, 64);
    let c = EventChunk::default();
    assert!(
        detect_lines_in_windows(&c, Windowing::Duration { ns: 1000 }, &p)
            .unwrap()
            .is_empty()
    );
    let w = Window {
        range: 0..5,
        t_start_ns: 0,
        t_end_ns: 1,
    };
    assert!(detect_lines(&c, &w, 0, &p).is_err());
    // All events at one instant: a flat slab in the cloud, no moving line.
    let mut c = EventChunk::default();
    for i in 0..2000u32 {
        c.push((i % 60) as u16, (i / 60) as u16, 1000, true);
    }
    let out = detect_lines(&c, &whole(&c), 0, &p).unwrap();
    assert!(out.lines.is_empty(), "{:?}", out.lines.len());
}

#[test]
fn parallel_windows_are_deterministic_and_in_order() {
    let scene = common::evk4_scene();
    let mut c = EventChunk::default();
    for k in 0..3 {
        let part = common::generate(
            &scene,
            1280,
            720,
            0.02,
            k * 20_000_000,
            common::Noise::default_level(),
            k as u64,
        );
        for i in 0..part.len() {
            c.push(part.x[i], part.y[i], part.t_ns[i], part.polarity[i]);
        }
    }
    let p = LineParams::for_sensor(1280, 720);
    let a = detect_lines_in_windows(&c, Windowing::Duration { ns: 20_000_000 }, &p).unwrap();
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let b = pool
        .install(|| detect_lines_in_windows(&c, Windowing::Duration { ns: 20_000_000 }, &p))
        .unwrap();
    assert_eq!(a.len(), 3);
    assert_eq!(a, b);
    assert!(
        a.iter()
            .enumerate()
            .all(|(i, w)| w.window == i && !w.lines.is_empty())
    );
}
