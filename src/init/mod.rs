//! Initialisers: closed-form and convex estimates that need no initial guess.
//!
//! Each initialiser has a bounded cost (no open-ended iteration) and reports how much it can be
//! trusted — the lidar–camera SDP returns a certificate of global optimality.

pub mod lidar_camera_sdp;
pub mod line_matching;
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
pub use target_model::{DirectionGroup, ModelSymmetry, TargetModel};
