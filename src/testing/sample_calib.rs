//! A complete sample calibration (two event cameras in a stereo pair, one lidar, every
//! optional part present) for tests of the calib file, exports and diff.

use crate::geometry::SE3;
use crate::report::calib_file::*;
use crate::report::named_values::NamedValues;

/// A two-camera, one-lidar calibration with every optional part present.
pub fn sample() -> CalibFile {
    let mut calib = CalibFile::new(
        "car-07",
        "evk4_left",
        Provenance {
            rigcal_version: "0.1.0".into(),
            rig_file: "car-07.toml".into(),
            rig_sha256: "ab".repeat(32),
            truth: false,
            inputs: vec![InputFile {
                path: "drive.mcap".into(),
                sha256: "cd".repeat(32),
                bytes: 12345,
            }],
            captures: vec![CaptureSpan {
                name: "sweep".into(),
                span_s: [2.0, 30.0],
            }],
        },
    );
    let cam = |name: &str, pose: SE3| CameraCalib {
        name: name.into(),
        kind: CameraKind::Event,
        model: "pinhole-radtan".into(),
        resolution: [1280, 720],
        topic: Some(format!("/{name}/events")),
        intrinsics: NamedValues::from_pairs(
            &INTRINSIC_NAMES,
            &[
                1650.2134567891234,
                1649.87654321,
                639.123456789,
                359.987654321,
            ],
        ),
        intrinsics_sigma: Some(NamedValues::from_pairs(
            &INTRINSIC_NAMES,
            &[0.21234567, 0.2087654, 0.3123456, 0.29876543],
        )),
        distortion: NamedValues::from_pairs(
            &["k1", "k2", "p1", "p2", "k3"],
            &[-0.1012345678901, 0.0123456789, 0.0001234, -0.0002345, 0.0],
        ),
        distortion_sigma: Some(NamedValues::from_pairs(
            &["k1", "k2", "p1", "p2", "k3"],
            &[0.0011, 0.0021, 0.00001, 0.00001, 0.0],
        )),
        extrinsic: Extrinsic::from_pose(&pose, Some([1e-4, 1e-4, 2e-4, 1e-4, 2e-4, 1e-4])),
    };
    calib.cameras.push(cam("evk4_left", SE3::IDENTITY));
    calib.cameras.push(cam(
        "evk4_right",
        SE3::from_xyz_rpy_deg([0.12, 0.001, -0.002], [0.3, -0.2, 0.5]),
    ));
    calib.lidars.push(LidarCalib {
        name: "os1".into(),
        topic: Some("/ouster/points".into()),
        extrinsic: Extrinsic::from_pose(
            &SE3::from_xyz_rpy_deg([0.05, -0.2, 0.1], [-90.0, 0.0, -90.0]),
            None,
        ),
    });
    calib.stereo.push(StereoPair {
        left: "evk4_left".into(),
        right: "evk4_right".into(),
    });
    calib.residuals.push(ResidualStats {
        sensor: "evk4_left".into(),
        factor: "line reprojection".into(),
        unit: "px".into(),
        count: 10000,
        rms: 0.2512345,
        median_abs: 0.17,
        max_abs: 1.9,
        outliers: 12,
    });
    calib.solver = Some(SolverStats {
        termination: "function tolerance reached".into(),
        iterations: 9,
        initial_cost: 123456.789,
        final_cost: 3456.123,
    });
    calib
}
