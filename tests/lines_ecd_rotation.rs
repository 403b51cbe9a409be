//! Real data, no simulator: Event Camera Dataset slices under pure rotation (DAVIS240C).
//!
//! For each line detected over a slice, the undistorted line at the window's end must agree
//! with the undistorted line at its start moved by the rotation's homography `H = K·R·K⁻¹`,
//! `R = exp(−[ω]ₓ·Δt)` (the camera turns by ω, so static points turn by −ω in the camera
//! frame; this is the sign of the flow formula in PROVENANCE.txt). Lines map as `l₁ = H⁻ᵀ·l₀`.
//!
//! `shapes_rotation` spans 99 ms: it is cut into 25 ms windows, over which the rotation is
//! close to constant (over the whole slice the motion.txt rate, one IMU sample, and the
//! constant-velocity line model both break down: 4.3 px RMS measured with one 99 ms window).
//! `boxes_rotation` spans 13 ms and is one window. The figure compared is the RMS over all
//! detected lines (11 samples along each end segment) of the distance to the predicted line;
//! `end-vs-unmoved-start` (the same with `H = I`) shows the motion is well above the error.
//!
//! The ECD text reader (`t x y p`) is being written on another branch; until it lands this test
//! parses the four columns itself.

mod common;

use common::ecd::evaluate;

#[test]
fn shapes_rotation_lines_follow_the_rotation() {
    let Some((a, outs)) = evaluate("shapes_rotation", Some(25_000_000), true) else {
        return;
    };
    assert!(a.lines >= 20, "only {} lines", a.lines);
    assert!(a.rms_px <= 0.5, "RMS {} px", a.rms_px);
    assert!(a.rms_if_static_px >= 4.0 * a.rms_px);
    assert!(outs.iter().all(|w| !w.lines.is_empty()));
}

#[test]
fn boxes_rotation_lines_follow_the_rotation() {
    let Some((a, _)) = evaluate("boxes_rotation", None, true) else {
        return;
    };
    assert!(a.lines >= 8, "only {} lines", a.lines);
    assert!(a.rms_px <= 0.5, "RMS {} px", a.rms_px);
    assert!(a.rms_if_static_px >= 4.0 * a.rms_px);
}
