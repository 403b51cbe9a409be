//! Line detections of a frame camera's grey image, in the form the target matcher takes
//! ([`ObservedLine`]): frame cameras are calibrated from lines like the event cameras
//! (issue 7, "the 2-D line detector runs on the image; the checkerboard target contributes
//! the lines of its square grid" — [`super::TargetModel::from_shape`] gives those lines).
//!
//! The detector is [`detect_segments`] (LSD-like, sub-pixel) on the image's 8-bit values.
//! On a checkerboard every grid line is cut at each inner corner into pieces of alternating
//! edge polarity, one detection per square side; the matcher assigns each piece to its
//! model line. Endpoints are the detector's pixels as measured (distorted): undistort them
//! with the current intrinsics guess before matching, as [`ObservedLine`] expects.

use nalgebra::Vector2;

use super::{LineInitError, ObservedLine};
use crate::events::line_detector::{SegmentParams, detect_segments};
use crate::events::raster::Raster;

/// The line segments of the `width × height` grey image `gray` (row-major, row 0 first),
/// longest first, numbered `id = 0, 1, …` in that order; `support` is the detector's pixel
/// count. Errors when `gray` does not hold `width · height` values.
pub fn camera_lines_from_image(
    width: usize,
    height: usize,
    gray: &[u8],
    params: &SegmentParams,
) -> Result<Vec<ObservedLine>, LineInitError> {
    let raster = Raster::from_gray8(width, height, gray).ok_or(LineInitError::BadImage {
        width,
        height,
        expected: width.saturating_mul(height),
        got: gray.len(),
    })?;
    Ok(detect_segments(&raster, params)
        .into_iter()
        .enumerate()
        .map(|(id, s)| {
            let [a, b] = s.endpoints;
            ObservedLine {
                id,
                a: Vector2::new(a[0], a[1]),
                b: Vector2::new(b[0], b[1]),
                support: s.support,
                track: None,
            }
        })
        .collect())
}

#[cfg(test)]
mod tests {
    use nalgebra::{Isometry3, Point3, Translation3, Unit, UnitQuaternion, Vector3};

    use super::*;
    use crate::config::TargetShape;
    use crate::geometry::plucker::{image_line_through, signed_distance};
    use crate::init::TargetModel;
    use crate::sim::{
        Body, FrameCameraConfig, FrameCameraSim, Material, Pinhole, Scene, Surface, Texture,
        Trajectory,
    };

    #[test]
    fn checkerboard_image_lines_lie_on_the_projected_grid_lines() {
        // 8×6 squares of 5 cm (7×5 inner corners), 1 m ahead, tilted 20° about x and 10°
        // about y; the camera is the world frame.
        let (c, r, s) = (7u32, 5u32, 0.05);
        let (w_m, h_m) = ((c + 1) as f64 * s, (r + 1) as f64 * s);
        let t_cam_target = Isometry3::from_parts(
            Translation3::new(0.02, -0.01, 1.0),
            UnitQuaternion::from_scaled_axis(Vector3::new(0.35, 0.17, 0.05)),
        );
        let mut scene = Scene::new();
        scene.add_surface(Surface {
            body: Body::World,
            origin: t_cam_target * Point3::new(-w_m / 2.0, -h_m / 2.0, 0.0),
            u_axis: Unit::new_normalize(t_cam_target.rotation * Vector3::x()),
            v_axis: Unit::new_normalize(t_cam_target.rotation * Vector3::y()),
            size: [w_m, h_m],
            material: Material::textured(Texture::Checker {
                square_m: s,
                dark: 0.1,
                light: 0.9,
            }),
        });
        let cam = Pinhole::centred(600.0, [640, 480]);
        let sim = FrameCameraSim {
            camera: &cam,
            t_rig_cam: Isometry3::identity(),
            config: FrameCameraConfig::default(),
            index: 0,
        };
        let img = sim.render(&scene, &Trajectory::fixed(Isometry3::identity()), 0.0, 0);
        let lines = camera_lines_from_image(
            img.width as usize,
            img.height as usize,
            &img.data,
            &SegmentParams::default(),
        )
        .expect("a full buffer");
        assert!(matches!(
            camera_lines_from_image(10, 10, &img.data[..50], &SegmentParams::default()),
            Err(LineInitError::BadImage { got: 50, .. })
        ));

        // Projected model lines (the inner grid) and the board's outline.
        let project = |p: Vector3<f64>| {
            let q = t_cam_target * Point3::from(p);
            Vector2::new(cam.fx * q.x / q.z + cam.cx, cam.fy * q.y / q.z + cam.cy)
        };
        let model = TargetModel::from_shape(&TargetShape::Checkerboard {
            inner_corners: [c, r],
            square_m: s,
        });
        assert_eq!(model.lines.len(), 12);
        let grid: Vec<_> = model
            .lines
            .iter()
            .map(|[a, b]| image_line_through(&project(*a), &project(*b)))
            .collect();
        let corners = [[-1.0, -1.0], [1.0, -1.0], [1.0, 1.0], [-1.0, 1.0]]
            .map(|[x, y]| project(Vector3::new(x * w_m / 2.0, y * h_m / 2.0, 0.0)));
        let outline: Vec<_> = (0..4)
            .map(|i| image_line_through(&corners[i], &corners[(i + 1) % 4]))
            .collect();
        let on = |l: &nalgebra::Vector3<f64>, o: &ObservedLine| {
            signed_distance(l, &o.a)
                .abs()
                .max(signed_distance(l, &o.b).abs())
        };
        let mut covered = vec![0usize; grid.len()];
        let (mut sum, mut n, mut stray) = (0.0, 0usize, 0usize);
        for o in lines.iter().filter(|o| o.length() >= 20.0) {
            let (j, d) = grid
                .iter()
                .enumerate()
                .map(|(j, l)| (j, on(l, o)))
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .expect("12 grid lines");
            if d < 1.5 {
                covered[j] += 1;
                sum += signed_distance(&grid[j], &o.a).powi(2)
                    + signed_distance(&grid[j], &o.b).powi(2);
                n += 2;
            } else if !outline.iter().any(|l| on(l, o) < 1.5) {
                stray += 1;
            }
        }
        let rms = (sum / n.max(1) as f64).sqrt();
        eprintln!(
            "{} detections, {} on grid lines (per line {covered:?}), {stray} stray, endpoint RMS {rms:.3} px",
            lines.len(),
            n / 2
        );
        // Every grid line is found, in pieces (one per square side: 6 per vertical line, 8
        // per horizontal one), and nothing is detected off the board's lines.
        assert!(covered.iter().all(|&k| k >= 3), "{covered:?}");
        assert_eq!(stray, 0);
        assert!(rms < 0.3, "endpoint RMS {rms} px");
    }
}
