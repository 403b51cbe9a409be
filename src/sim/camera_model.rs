//! The projection interface the simulated cameras render through.
//!
//! The simulator only needs two operations of a camera model: project a camera-frame point to
//! a distorted pixel, and turn a pixel back into a viewing ray. `geometry::camera` owns the
//! production models (pinhole-radtan, pinhole-equi, pinhole-none); [`RigCamera`] wraps any of
//! them with its resolution, so the simulator renders through exactly the model the rig file
//! names. [`Pinhole`] (no distortion) is a minimal stand-alone implementation for tests.
//!
//! Camera frame: x right, y down, z forward. Pixels follow OpenCV (centre of the top-left pixel
//! at (0, 0)).

use nalgebra::{Vector2, Vector3};

use crate::geometry::camera::{Camera, CameraError, CameraModel};

/// Project / unproject, as used by the simulator.
pub trait CameraProjection: Send + Sync {
    /// `[width, height]` in pixels.
    fn resolution(&self) -> [u32; 2];
    /// Distorted pixel of a camera-frame point; `None` behind the camera or where the model is
    /// not valid.
    fn project(&self, p_cam: &Vector3<f64>) -> Option<Vector2<f64>>;
    /// Viewing ray (not necessarily unit, `z > 0`) of a distorted pixel.
    fn unproject(&self, px: &Vector2<f64>) -> Option<Vector3<f64>>;
}

/// An ideal pinhole camera without distortion (Kalibr `pinhole-none`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pinhole {
    /// Focal length along x, pixels.
    pub fx: f64,
    /// Focal length along y, pixels.
    pub fy: f64,
    /// Principal point x, pixels.
    pub cx: f64,
    /// Principal point y, pixels.
    pub cy: f64,
    /// `[width, height]`.
    pub resolution: [u32; 2],
}

impl Pinhole {
    /// A pinhole with focal length `f` and the principal point at the image centre.
    pub fn centred(f: f64, resolution: [u32; 2]) -> Self {
        Pinhole {
            fx: f,
            fy: f,
            cx: (resolution[0] as f64 - 1.0) / 2.0,
            cy: (resolution[1] as f64 - 1.0) / 2.0,
            resolution,
        }
    }
}

impl CameraProjection for Pinhole {
    fn resolution(&self) -> [u32; 2] {
        self.resolution
    }

    fn project(&self, p: &Vector3<f64>) -> Option<Vector2<f64>> {
        if p.z <= 1e-9 {
            return None;
        }
        Some(Vector2::new(
            self.fx * p.x / p.z + self.cx,
            self.fy * p.y / p.z + self.cy,
        ))
    }

    fn unproject(&self, px: &Vector2<f64>) -> Option<Vector3<f64>> {
        Some(Vector3::new(
            (px.x - self.cx) / self.fx,
            (px.y - self.cy) / self.fy,
            1.0,
        ))
    }
}

/// A production camera model (`geometry::camera`) with its image size.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RigCamera {
    /// The model and its intrinsics.
    pub model: Camera,
    /// `[width, height]`.
    pub resolution: [u32; 2],
}

impl RigCamera {
    /// From a Kalibr model name and `[fx, fy, cx, cy, distortion…]`.
    pub fn from_kalibr(
        model: &str,
        params: &[f64],
        resolution: [u32; 2],
    ) -> Result<Self, CameraError> {
        Ok(RigCamera {
            model: Camera::from_kalibr(model, params)?,
            resolution,
        })
    }
}

impl CameraProjection for RigCamera {
    fn resolution(&self) -> [u32; 2] {
        self.resolution
    }

    fn project(&self, p_cam: &Vector3<f64>) -> Option<Vector2<f64>> {
        self.model.project(p_cam)
    }

    fn unproject(&self, px: &Vector2<f64>) -> Option<Vector3<f64>> {
        self.model.unproject(px).ok()
    }
}

/// The field of view as bounds on `x/z` and `y/z`: `[x_min, x_max, y_min, y_max]`, found by
/// unprojecting points along the image border (valid for any model whose border rays bound
/// its image), widened by `margin` (a fraction of the range).
pub fn fov_tangents(cam: &dyn CameraProjection, margin: f64) -> Option<[f64; 4]> {
    let [w, h] = cam.resolution();
    let (w, h) = (w as f64 - 0.5, h as f64 - 0.5);
    let mut b = [
        f64::INFINITY,
        f64::NEG_INFINITY,
        f64::INFINITY,
        f64::NEG_INFINITY,
    ];
    let n = 32;
    for i in 0..=n {
        let s = i as f64 / n as f64;
        for px in [
            Vector2::new(-0.5 + s * (w + 0.5), -0.5),
            Vector2::new(-0.5 + s * (w + 0.5), h),
            Vector2::new(-0.5, -0.5 + s * (h + 0.5)),
            Vector2::new(w, -0.5 + s * (h + 0.5)),
        ] {
            let r = cam.unproject(&px)?;
            if r.z <= 0.0 {
                return None;
            }
            let (x, y) = (r.x / r.z, r.y / r.z);
            b = [b[0].min(x), b[1].max(x), b[2].min(y), b[3].max(y)];
        }
    }
    let mx = margin * (b[1] - b[0]);
    let my = margin * (b[3] - b[2]);
    Some([b[0] - mx, b[1] + mx, b[2] - my, b[3] + my])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pinhole_round_trip_and_fov() {
        let c = Pinhole::centred(500.0, [640, 480]);
        let p = Vector3::new(0.3, -0.2, 2.0);
        let px = c.project(&p).expect("in front");
        let r = c.unproject(&px).expect("pinhole unprojects everywhere");
        assert!((r * p.z - p).norm() < 1e-12);
        let f = fov_tangents(&c, 0.0).expect("valid border");
        assert!((f[1] - 320.0 / 500.0).abs() < 1e-12 && (f[2] + 240.0 / 500.0).abs() < 1e-12);
        assert!(c.project(&Vector3::new(0.0, 0.0, -1.0)).is_none());
    }

    #[test]
    fn rig_camera_delegates_to_the_geometry_model() {
        let params = [400.0, 410.0, 160.0, 120.0, -0.2, 0.05, 0.001, -0.001, 0.0];
        let c = RigCamera::from_kalibr("pinhole-radtan", &params, [320, 240]).expect("valid");
        let p = Vector3::new(0.3, -0.2, 1.0);
        let px = c.project(&p).expect("in front");
        // Barrel distortion pulls the point towards the centre.
        assert!((px.x - 160.0) < 400.0 * 0.3);
        let r = c.unproject(&px).expect("invertible here");
        assert!((r / r.z - p).norm() < 1e-9);
        let f = fov_tangents(&c, 0.0).expect("valid border");
        assert!(
            f[1] > 160.0 / 400.0,
            "barrel distortion widens the view: {f:?}"
        );
        assert!(RigCamera::from_kalibr("pinhole-radtan", &params[..4], [320, 240]).is_err());
    }
}
