//! Line extraction on simulator recordings (issue 6, accuracy item 1): an EVK4 with a radtan
//! lens moving in front of a box, the simulator's default noise, 50 ms windows; detections
//! undistorted with the true intrinsics and compared at mid-window with the box edges
//! projected through the pinhole (see tests/common/sim_lines.rs for the truth and matching).
//! The full table, also at 3× noise, is printed by `examples/line_accuracy.rs`.

mod common;

use common::sim_lines::{SimScore, score_window, setup};

#[test]
fn simulated_box_edges_are_found_and_accurate() {
    let s = setup();
    let mut total = SimScore::default();
    for (i, t0) in [0.6, 1.4].into_iter().enumerate() {
        total.add(&score_window(&s, 1.0, i as u64, t0, t0 + 0.05, 50.0));
    }
    eprintln!(
        "recall {:.3} precision {:.3} rms {:.3} px worst angle {:.3}°: {total:?}",
        total.recall(),
        total.precision(),
        total.rms_px(),
        total.worst_angle_deg
    );
    assert!(total.edges >= 10, "{total:?}");
    assert!(
        total.recall() >= 0.95,
        "recall {:.3}: {total:?}",
        total.recall()
    );
    assert!(
        total.precision() >= 0.9,
        "precision {:.3}: {total:?}",
        total.precision()
    );
    assert!(
        total.rms_px() <= 0.3,
        "rms {:.3} px: {total:?}",
        total.rms_px()
    );
    // The bound: angle error ≤ 0.2° for every matched edge ≥ 50 px.
    assert!(
        total.worst_angle_deg <= 0.2,
        "angle {:.3}°: {total:?}",
        total.worst_angle_deg
    );
}
