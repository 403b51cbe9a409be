//! Factors: one residual kind per file, each with its measurement struct, the residual formula,
//! analytic Jacobians and a finite-difference test.

pub mod lidar_target_chain;
pub mod point_to_line;
pub mod point_to_plane;

pub use lidar_target_chain::LidarToTarget;
pub use point_to_line::PointToLineFactor;
pub use point_to_plane::PointToPlaneFactor;
