//! rigcal: calibrate multi-sensor rigs — event cameras, stereo event pairs, lidars and frame
//! cameras — from a declarative TOML rig file.
//!
//! The crate follows the data path of `DESIGN.md`:
//!
//! ```text
//! rig.toml ─► config ─► plan ─► sources ─► extract ─► init ─► graph ─► solve ─► report
//! ```
//!
//! Each room is a module; each arrow is a plain function call on plain data.
//!
//! Conventions used everywhere (tests depend on them):
//! - `T_a_b` maps points from frame b into frame a: `p_a = T_a_b * p_b`.
//! - SI units inside (metres, radians, seconds as `f64`); timestamps are `i64` nanoseconds.
//! - Pixels follow OpenCV: the centre of the top-left pixel is (0, 0).
//! - SE3 perturbations are on the right: `T ⊕ ξ = T · exp(ξ)`, `ξ = [ρ; φ]`.

pub mod config;
pub mod events;
pub mod geometry;
pub mod graph;
pub mod init;
pub mod lidar;
pub mod pipeline;
pub mod plan;
pub mod report;
pub mod rng;
pub mod sim;
pub mod solve;
pub mod sources;
#[doc(hidden)]
pub mod testing;
