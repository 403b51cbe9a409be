//! A ROS 2 launch file (XML) that publishes every sensor's extrinsic as a static transform:
//! one `tf2_ros static_transform_publisher` per sensor other than the reference, parent frame
//! the reference, child frame the sensor (`T_reference_sensor`).

use std::fmt::Write;

use super::{ExportError, pose_of, yaml_float};
use crate::report::CalibFile;

/// The launch XML.
pub fn launch_xml(calib: &CalibFile) -> Result<String, ExportError> {
    let mut out = String::from("<?xml version=\"1.0\"?>\n<launch>\n");
    let _ = writeln!(
        out,
        "  <!-- rigcal calibration of rig `{}`: T_{}_<sensor> -->",
        xml_escape(&calib.rig),
        xml_escape(&calib.reference)
    );
    let sensors = calib
        .cameras
        .iter()
        .map(|c| c.name.as_str())
        .chain(calib.lidars.iter().map(|l| l.name.as_str()));
    for sensor in sensors.filter(|s| *s != calib.reference) {
        let pose = pose_of(calib, sensor)?;
        let t = pose.translation();
        let q = pose.rotation().quaternion();
        let s = if q.w < 0.0 { -1.0 } else { 1.0 };
        let _ = writeln!(
            out,
            "  <node pkg=\"tf2_ros\" exec=\"static_transform_publisher\" name=\"rigcal_tf_{}\" \
             args=\"--x {} --y {} --z {} --qx {} --qy {} --qz {} --qw {} --frame-id {} \
             --child-frame-id {}\"/>",
            xml_escape(sensor),
            yaml_float(t.x),
            yaml_float(t.y),
            yaml_float(t.z),
            yaml_float(s * q.i),
            yaml_float(s * q.j),
            yaml_float(s * q.k),
            yaml_float(s * q.w),
            xml_escape(&calib.reference),
            xml_escape(sensor)
        );
    }
    out.push_str("</launch>\n");
    Ok(out)
}

use crate::report::html::markup::escape as xml_escape;
