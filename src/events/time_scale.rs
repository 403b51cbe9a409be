//! Step A: choosing the time scale `c_z` of a window from its own events.
//!
//! The cloud `(x, y, c_z·t)` works best when the planes of moving edges are neither much
//! steeper nor much flatter than 45° (see [`crate::events::params`]), i.e. `c_z` close to the
//! edges' normal speed. The speed is read off the surface of active events: when an edge
//! reaches a pixel, the pixels it crossed just before fired `≈ 1/v` (direct neighbours) to
//! `√2/v` (diagonal) seconds earlier. Per event, the largest such delay among its 8 neighbours
//! that fired within `max_delay` gives `v ≈ 1.2 / delay`; the median over the window is the
//! typical normal speed. One pass, O(N), one `f64` per pixel.

/// The median normal edge speed (px/s) of time-ordered events `idx`, or `None` when fewer than
/// 32 events have a recently fired neighbour.
pub fn median_normal_speed(
    width: u32,
    height: u32,
    x: &[u16],
    y: &[u16],
    t_ns: &[i64],
    idx: &[usize],
    max_delay_ns: i64,
) -> Option<f64> {
    let (w, h) = (width as usize, height as usize);
    let mut last = vec![i64::MIN; w * h];
    let mut speeds: Vec<f64> = Vec::with_capacity(idx.len() / 2 + 1);
    for &i in idx {
        let (xi, yi, ti) = (x[i] as usize, y[i] as usize, t_ns[i]);
        let mut delay = 0i64;
        for dy in -1i64..=1 {
            for dx in -1i64..=1 {
                if dx == 0 && dy == 0 {
                    continue;
                }
                let (nx, ny) = (xi as i64 + dx, yi as i64 + dy);
                if nx < 0 || ny < 0 || nx >= w as i64 || ny >= h as i64 {
                    continue;
                }
                let tn = last[ny as usize * w + nx as usize];
                if tn == i64::MIN {
                    continue;
                }
                let d = ti - tn;
                if d > 0 && d <= max_delay_ns {
                    delay = delay.max(d);
                }
            }
        }
        if delay > 0 {
            speeds.push(1.2e9 / delay as f64);
        }
        last[yi * w + xi] = ti;
    }
    if speeds.len() < 32 {
        return None;
    }
    let mid = speeds.len() / 2;
    speeds.select_nth_unstable_by(mid, f64::total_cmp);
    Some(speeds[mid])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_vertical_edge_at_known_speed_is_measured() {
        // Edge x = 10 + v·t sweeping right at 500 px/s over a 100-row sensor.
        let v = 500.0;
        let (mut x, mut y, mut t) = (vec![], vec![], vec![]);
        for col in 10..40u16 {
            for row in 0..100u16 {
                x.push(col);
                y.push(row);
                t.push(((col - 10) as f64 / v * 1e9) as i64 + row as i64);
            }
        }
        let idx: Vec<usize> = (0..x.len()).collect();
        let s = median_normal_speed(64, 100, &x, &y, &t, &idx, 20_000_000).unwrap();
        assert!((s / v - 1.2).abs() < 0.05, "speed {s}");
    }
}
