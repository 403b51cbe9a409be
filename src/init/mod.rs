//! Initialisers: closed-form and convex estimates that need no initial guess.
//!
//! Each initialiser has a bounded cost (no open-ended iteration) and reports how much it can be
//! trusted — the lidar–camera SDP returns a certificate of global optimality.

pub mod lidar_camera_sdp;
pub mod line_matching;
pub mod mi_firing;
pub mod mi_refine;
pub mod pose_terms;
pub mod target_model;

pub use lidar_camera_sdp::{
    Certificate, CertificateStatus, SdpInitError, SdpPose, local_pose_search, solve_pose_sdp,
};
pub use line_matching::{
    MatchError, MatchOptions, ObservedLine, SequenceOptions, TargetMatch, match_view, match_windows,
};
pub use pose_terms::PoseTerms;

pub mod camera_init;
pub mod camera_lines;
pub mod distortion_init;
mod dlt_support;
pub mod focal_sweep;
pub mod iac;
pub mod image_lines;
pub mod line_dlt;
pub mod line_homography;
pub mod line_init_error;
pub mod pose_from_lines;
pub mod refine_camera;
pub mod weak_intrinsics;

pub use camera_init::{
    CameraInit, CameraInitReport, DistortionInit, IntrinsicsMethod, ViewInit, init_camera,
};
pub use camera_lines::LineObservation;
pub use distortion_init::{radial_distortion_step, undistort_views};
pub use focal_sweep::{FocalSweep, focal_from_line_sweep};
pub use iac::{IacEstimate, IacModel, intrinsics_from_homographies};
pub use image_lines::camera_lines_from_image;
pub use line_dlt::{ProjectionInit, decompose_projection, projection_from_lines, rq_decomposition};
pub use line_homography::{homography_from_lines, pose_from_homography};
pub use line_init_error::LineInitError;
pub use pose_from_lines::{pose_from_lines, refine_pose};
pub use refine_camera::{CameraRefinement, RefineOptions, refine_camera};
pub use weak_intrinsics::{WeakDirection, WeakIntrinsics, WeakIntrinsicsOptions, weak_intrinsics};

pub use target_model::{DirectionGroup, ModelSymmetry, TargetModel};

#[cfg(test)]
mod degenerate_and_distortion_tests;
#[cfg(test)]
mod line_init_tests;
