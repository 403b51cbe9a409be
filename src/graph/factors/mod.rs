//! Factors: one residual type per file, each with its measurement, its residual formula, its
//! analytic Jacobians and a finite-difference test.

#![warn(missing_docs)]

pub mod lidar_target_chain;
pub mod line_reprojection;
pub mod mutual_information;
pub mod mutual_information_channels;
pub mod mutual_information_cost;
pub mod point_to_line;
pub mod point_to_plane;
pub mod rendered_mi;
pub mod rendered_ncc;

pub use lidar_target_chain::LidarToTarget;
pub use line_reprojection::{LineFactorError, LineReprojectionFactor};
pub use mutual_information_cost::MutualInformationCost;
pub use point_to_line::PointToLineFactor;
pub use point_to_plane::PointToPlaneFactor;
