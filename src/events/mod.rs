//! Event-stream feature extraction: windows, spatio-temporal plane segmentation, line detection
//! and tracking (LECalib steps A–D). Knows events, not lidar.
