//! Outputs: the calibrated rig file, exports to other tools (Kalibr, OpenCV, ROS), diffs
//! between calibrations, the HTML report. This module formats estimates; it never changes them.

pub mod atomic_write;
pub mod calib_file;
pub mod diff;
pub mod export;
pub mod html;
pub mod named_values;
pub mod number_format;

pub use calib_file::{CalibError, CalibFile, CameraCalib, Extrinsic, LidarCalib, StereoPair};
