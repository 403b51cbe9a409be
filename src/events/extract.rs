//! Steps A–D for one window, and for many windows in parallel.
//!
//! Windows are independent, so [`detect_lines_in_windows`] runs them on rayon's pool and
//! collects them in window order: the output does not depend on the thread count. Inside a
//! window only the k-NN/normal stage is parallel (per-point, so also order-independent).

use rayon::prelude::*;

use crate::events::backprojection::fit_line;
use crate::events::cloud::SpacetimeCloud;
use crate::events::detected_line::{DetectedLine, SupportEvent, WindowLines, WindowOutcome};
use crate::events::grid_knn::GridKnn;
use crate::events::hot_pixels::PixelCounts;
use crate::events::line_merging::{Candidate, drop_shadows, merge_fragments};
use crate::events::normals::local_planes;
use crate::events::plane_frame::split_at_gaps;
use crate::events::segmentation::segment_planes;
use crate::events::support_growth::{GrowthContext, grow_support};
use crate::events::thinning::ThinnedCloud;
use crate::events::time_scale::median_normal_speed;
use crate::events::window::{Window, check_chunk, split_windows};
use crate::events::{LineError, LineParams, Windowing};
use crate::sources::EventChunk;

/// Detects the lines of the events `chunk[window.range]`.
///
/// Errors only on unusable input (out-of-order timestamps, events outside the sensor, invalid
/// parameters); a window without lines is an `Ok` with an empty list and the reason in
/// [`WindowLines::outcome`].
pub fn detect_lines(
    chunk: &EventChunk,
    window: &Window,
    window_index: usize,
    params: &LineParams,
) -> Result<WindowLines, LineError> {
    params.validate()?;
    let r = window.range.clone();
    if r.end > chunk.len() || r.start > r.end {
        return Err(LineError::InvalidParameter {
            name: "window range",
            what: format!("{r:?} for a chunk of {} events", chunk.len()),
        });
    }
    let (xs, ys, ts) = (
        &chunk.x[r.clone()],
        &chunk.y[r.clone()],
        &chunk.t_ns[r.clone()],
    );
    if let Some(i) = ts.windows(2).position(|w| w[1] < w[0]) {
        return Err(LineError::TimestampsOutOfOrder {
            index: r.start + i + 1,
            t_ns: ts[i + 1],
            prev_ns: ts[i],
        });
    }
    for (i, (&x, &y)) in xs.iter().zip(ys).enumerate() {
        if x as u32 >= params.width || y as u32 >= params.height {
            return Err(LineError::EventOutOfBounds {
                index: r.start + i,
                x,
                y,
                width: params.width,
                height: params.height,
            });
        }
    }
    let mut out = WindowLines {
        window: window_index,
        t_start_ns: window.t_start_ns,
        t_end_ns: window.t_end_ns,
        events_in: xs.len(),
        hot_pixel_events: 0,
        noise_events: 0,
        time_scale_px_per_s: params
            .time_scale_px_per_s
            .unwrap_or(params.fallback_time_scale()),
        outcome: WindowOutcome::NoLines,
        lines: Vec::new(),
    };

    // A: hot pixels, cloud.
    let counts = PixelCounts::new(params.width, params.height, xs, ys);
    let hot = counts.hot_threshold(params.hot_pixel_factor, params.hot_pixel_min_events);
    let keep: Vec<usize> = (0..xs.len())
        .filter(|&i| counts.count(xs[i], ys[i]) <= hot)
        .collect();
    out.hot_pixel_events = xs.len() - keep.len();
    // Distinct pixels of the kept events, from the counts (no sort).
    let distinct = counts.pixels_with_counts_up_to(hot);
    if keep.len() < params.min_window_events {
        out.outcome = WindowOutcome::TooFewEvents {
            found: keep.len(),
            needed: params.min_window_events,
        };
        return Ok(out);
    }
    if distinct < 3 {
        out.outcome = WindowOutcome::DegenerateSupport {
            distinct_pixels: distinct,
        };
        return Ok(out);
    }
    let t_ref = window.t_start_ns + (window.t_end_ns - window.t_start_ns) / 2;
    let cz = match params.time_scale_px_per_s {
        Some(cz) => cz,
        None => {
            let max_delay = ((window.t_end_ns - window.t_start_ns) / 4).max(1);
            median_normal_speed(params.width, params.height, xs, ys, ts, &keep, max_delay)
                .map(|v| {
                    (v * params.auto_time_scale_factor).clamp(
                        0.02 * params.fallback_time_scale(),
                        50.0 * params.fallback_time_scale(),
                    )
                })
                .unwrap_or_else(|| params.fallback_time_scale())
        }
    };
    out.time_scale_px_per_s = cz;
    let cloud = SpacetimeCloud::new(xs, ys, ts, keep.iter().copied(), t_ref, cz);

    // B: normals, segmentation; on a sample of a dense window (see events::thinning).
    let thinned = ThinnedCloud::of(&cloud.points, params.segmentation_max_events);
    let (seg_points, denoise, min_members) = match &thinned {
        Some(t) => (
            &t.points,
            params.denoise.as_ref().map(|d| t.denoise(d)),
            t.scaled_count(params.min_support),
        ),
        None => (&cloud.points, params.denoise.clone(), params.min_support),
    };
    let Some(lp) = local_planes(
        seg_points,
        params.k_neighbours,
        params.neighbour_radius_px,
        denoise.as_ref(),
    ) else {
        out.outcome = WindowOutcome::DegenerateSupport {
            distinct_pixels: distinct,
        };
        return Ok(out);
    };
    out.noise_events = lp.noise.iter().filter(|&&n| n).count();
    let regions = segment_planes(seg_points, &lp, params, min_members);
    let (regions, grid) = match &thinned {
        Some(t) => {
            let regions = t.carry_back(
                &regions,
                &lp.grid,
                &cloud.points,
                params.thickness_px as f32,
                params.min_support,
            );
            let Some(grid) = GridKnn::new(&cloud.points) else {
                out.outcome = WindowOutcome::DegenerateSupport {
                    distinct_pixels: distinct,
                };
                return Ok(out);
            };
            (regions, grid)
        }
        None => (regions, lp.grid),
    };

    // C + D: plane frame, split collinear pieces, back-project; then merge fragments.
    let mut cands: Vec<Candidate> = Vec::new();
    for region in &regions {
        let pts: Vec<[f64; 3]> = region
            .members
            .iter()
            .map(|&m| {
                let p = cloud.points[m as usize];
                [p[0] as f64, p[1] as f64, p[2] as f64]
            })
            .collect();
        let evs: Vec<usize> = region
            .members
            .iter()
            .map(|&m| r.start + cloud.event_index[m as usize] as usize)
            .collect();
        let Some(fit) = fit_line(&pts, t_ref, window.t_start_ns, window.t_end_ns, cz, params)
        else {
            continue;
        };
        let whole = Candidate::from_fit(&pts, &evs, fit);
        let dir = whole.fit.start.direction();
        let along: Vec<f64> = whole
            .points
            .iter()
            .map(|p| dir[0] * p[0] + dir[1] * p[1])
            .collect();
        let groups = split_at_gaps(&along, params.max_gap_px);
        if groups.len() == 1 {
            cands.push(whole);
            continue;
        }
        for group in groups {
            if group.len() < params.min_support {
                continue;
            }
            let gp: Vec<[f64; 3]> = group.iter().map(|&i| whole.points[i]).collect();
            let ge: Vec<usize> = group.iter().map(|&i| whole.events[i]).collect();
            if let Some(f) = fit_line(&gp, t_ref, window.t_start_ns, window.t_end_ns, cz, params) {
                cands.push(Candidate::from_fit(&gp, &ge, f));
            }
        }
    }
    // Guided growth: each fragment collects the window's events along its moving line.
    let event_of = |it: u32| r.start + cloud.event_index[it as usize] as usize;
    let zs_of = |t: i64| (t - t_ref) as f64 * cz * 1e-9;
    let ctx = GrowthContext {
        points: &cloud.points,
        grid: &grid,
        event_of: &event_of,
        z_range: [zs_of(window.t_start_ns), zs_of(window.t_end_ns)],
        size: [params.width, params.height],
        t_ref_ns: t_ref,
        t_start_ns: window.t_start_ns,
        t_end_ns: window.t_end_ns,
        time_scale_px_per_s: cz,
    };
    let cands: Vec<Candidate> = cands
        .into_iter()
        .map(|c| match grow_support(&c, &ctx, params) {
            Some(g) if g.fit.plane.rms <= 1.25 * c.fit.plane.rms.max(0.2) => g,
            _ => c,
        })
        .collect();
    let cands = merge_fragments(cands, t_ref, window.t_start_ns, window.t_end_ns, cz, params);
    let cands = drop_shadows(cands, params);
    let mut lines: Vec<DetectedLine> = Vec::new();
    for mut c in cands {
        // Support in event (time) order.
        c.events.sort_unstable();
        let f = &c.fit;
        let length = f.start.length().max(f.end.length());
        // Too rough, too short, or only swept out by a moving point (a corner's track: long
        // over the window but short at every instant, see `LineFit::instant_length_px`).
        if f.plane.rms > params.max_rms_px
            || length < params.min_length_px
            || f.instant_length_px < params.min_length_px
        {
            continue;
        }
        let support = c
            .events
            .iter()
            .map(|&e| SupportEvent {
                x: chunk.x[e],
                y: chunk.y[e],
                t_ns: chunk.t_ns[e],
            })
            .collect();
        lines.push(DetectedLine {
            index: 0,
            track_id: None,
            t_start_ns: window.t_start_ns,
            t_end_ns: window.t_end_ns,
            start: f.start,
            end: f.end,
            plane: f.plane,
            support,
        });
    }
    lines.sort_by(|a, b| {
        b.start
            .length()
            .total_cmp(&a.start.length())
            .then(a.start.coeffs[2].total_cmp(&b.start.coeffs[2]))
    });
    for (i, l) in lines.iter_mut().enumerate() {
        l.index = i;
    }
    out.outcome = if lines.is_empty() {
        WindowOutcome::NoLines
    } else {
        WindowOutcome::Lines
    };
    out.lines = lines;
    Ok(out)
}

/// Cuts `chunk` into windows and detects the lines of each, windows in parallel, output in
/// window order (deterministic whatever the thread count).
pub fn detect_lines_in_windows(
    chunk: &EventChunk,
    windowing: Windowing,
    params: &LineParams,
) -> Result<Vec<WindowLines>, LineError> {
    params.validate()?;
    check_chunk(chunk)?;
    let windows = split_windows(chunk, windowing)?;
    windows
        .par_iter()
        .enumerate()
        .map(|(i, w)| detect_lines(chunk, w, i, params))
        .collect()
}
