//! Frame (intensity) camera simulation: grayscale images at given times.
//!
//! Images are few, so each pixel is ray cast: `supersample²` rays through sub-pixel positions
//! (unprojected through the camera model, so the image carries the model's distortion),
//! averaged (pixel-area integration), then a separable Gaussian optical blur of
//! `blur_sigma_px`, the exposure gain, additive Gaussian read noise of `noise_sigma` (in
//! units of full scale) and quantisation to 8 bits: `v = round(255 · clamp(g · I + n, 0, 1))`.
//! The exposure is instantaneous (no motion blur). Rows run in parallel with one random stream
//! per (image, row), so images are identical for any thread count.

use nalgebra::{Isometry3, Point3, Vector2};
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;

use super::camera_model::CameraProjection;
use super::scene::Scene;
use super::seeding::{Purpose, stream};
use super::trajectory::Trajectory;

/// Settings of a simulated frame camera.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct FrameCameraConfig {
    /// Rays per pixel along each axis (default 3).
    pub supersample: u32,
    /// Optical blur σ, pixels (default 0.7; 0 disables).
    pub blur_sigma_px: f64,
    /// Exposure gain from radiance to full scale (default 1.0).
    pub gain: f64,
    /// Read noise σ in units of full scale (default 0.01).
    pub noise_sigma: f64,
    /// Random seed.
    pub seed: u64,
}

impl Default for FrameCameraConfig {
    fn default() -> Self {
        FrameCameraConfig {
            supersample: 3,
            blur_sigma_px: 0.7,
            gain: 1.0,
            noise_sigma: 0.01,
            seed: 0,
        }
    }
}

/// An 8-bit grayscale image, row-major.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct GrayImage {
    /// Columns.
    pub width: u32,
    /// Rows.
    pub height: u32,
    /// `width · height` values, row 0 first.
    pub data: Vec<u8>,
}

impl GrayImage {
    /// The value at `(x, y)`.
    pub fn at(&self, x: u32, y: u32) -> u8 {
        self.data[(y * self.width + x) as usize]
    }

    /// Writes an 8-bit grayscale PNG.
    pub fn write_png(&self, path: &std::path::Path) -> std::io::Result<()> {
        let file = std::fs::File::create(path)?;
        let mut enc = png::Encoder::new(std::io::BufWriter::new(file), self.width, self.height);
        enc.set_color(png::ColorType::Grayscale);
        enc.set_depth(png::BitDepth::Eight);
        let mut w = enc.write_header().map_err(std::io::Error::other)?;
        w.write_image_data(&self.data)
            .map_err(std::io::Error::other)?;
        w.finish().map_err(std::io::Error::other)
    }
}

/// A frame camera on a rig.
pub struct FrameCameraSim<'a> {
    /// Projection model (with distortion).
    pub camera: &'a dyn CameraProjection,
    /// `T_rig_cam`.
    pub t_rig_cam: Isometry3<f64>,
    /// Settings.
    pub config: FrameCameraConfig,
    /// Index in the rig (separates random streams).
    pub index: u64,
}

impl FrameCameraSim<'_> {
    /// Linear radiance image (before blur, gain and noise) at `t_s`.
    pub fn radiance(&self, scene: &Scene, rig: &Trajectory, t_s: f64) -> Vec<f64> {
        let [w, h] = self.camera.resolution();
        let posed = scene.at(t_s);
        let t_world_cam = rig.pose(t_s) * self.t_rig_cam;
        let o = Point3::from(t_world_cam.translation.vector);
        let s = self.config.supersample.max(1);
        let mut img = vec![0.0; (w * h) as usize];
        img.par_chunks_mut(w as usize)
            .enumerate()
            .for_each(|(y, row)| {
                for (x, v) in row.iter_mut().enumerate() {
                    let mut sum = 0.0;
                    for j in 0..s {
                        for i in 0..s {
                            let px = Vector2::new(
                                x as f64 - 0.5 + (i as f64 + 0.5) / s as f64,
                                y as f64 - 0.5 + (j as f64 + 0.5) / s as f64,
                            );
                            sum += match self.camera.unproject(&px) {
                                Some(r) => posed.radiance_along(&o, &(t_world_cam.rotation * r)),
                                None => scene.background_radiance,
                            };
                        }
                    }
                    *v = sum / (s * s) as f64;
                }
            });
        img
    }

    /// The image at `t_s`; `frame` numbers the image (separates noise streams).
    pub fn render(&self, scene: &Scene, rig: &Trajectory, t_s: f64, frame: u64) -> GrayImage {
        let [w, h] = self.camera.resolution();
        let c = &self.config;
        let img = gaussian_blur(
            &self.radiance(scene, rig, t_s),
            w as usize,
            h as usize,
            c.blur_sigma_px,
        );
        let noise = Normal::new(0.0, c.noise_sigma.max(0.0))
            .expect("a non-negative, finite σ is a valid normal distribution");
        let mut data = vec![0u8; (w * h) as usize];
        data.par_chunks_mut(w as usize)
            .enumerate()
            .for_each(|(y, row)| {
                let mut rng = stream(c.seed, Purpose::ImageNoise, &[self.index, frame, y as u64]);
                for (x, v) in row.iter_mut().enumerate() {
                    let n = if c.noise_sigma > 0.0 {
                        noise.sample(&mut rng)
                    } else {
                        0.0
                    };
                    let val = (c.gain * img[y * w as usize + x] + n).clamp(0.0, 1.0);
                    *v = (255.0 * val).round() as u8;
                }
            });
        GrayImage {
            width: w,
            height: h,
            data,
        }
    }
}

/// Separable Gaussian blur (kernel radius ⌈3σ⌉, edges clamped).
fn gaussian_blur(img: &[f64], w: usize, h: usize, sigma: f64) -> Vec<f64> {
    if sigma <= 0.0 || w == 0 || h == 0 {
        return img.to_vec();
    }
    let r = (3.0 * sigma).ceil() as i64;
    let k: Vec<f64> = (-r..=r)
        .map(|i| (-(i * i) as f64 / (2.0 * sigma * sigma)).exp())
        .collect();
    let norm: f64 = k.iter().sum();
    let k: Vec<f64> = k.iter().map(|v| v / norm).collect();
    let mut tmp = vec![0.0; w * h];
    tmp.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        for (x, v) in row.iter_mut().enumerate() {
            *v = (-r..=r)
                .map(|i| {
                    k[(i + r) as usize]
                        * img[y * w + (x as i64 + i).clamp(0, w as i64 - 1) as usize]
                })
                .sum();
        }
    });
    let mut out = vec![0.0; w * h];
    out.par_chunks_mut(w).enumerate().for_each(|(y, row)| {
        for (x, v) in row.iter_mut().enumerate() {
            *v = (-r..=r)
                .map(|i| {
                    k[(i + r) as usize]
                        * tmp[(y as i64 + i).clamp(0, h as i64 - 1) as usize * w + x]
                })
                .sum();
        }
    });
    out
}

#[cfg(test)]
mod tests {
    use nalgebra::{Matrix3, Rotation3, Translation3, Unit, UnitQuaternion, Vector3};

    use super::super::camera_model::Pinhole;
    use super::super::material::Material;
    use super::super::scene::{Body, Surface};
    use super::super::texture::Texture;
    use super::*;

    fn setup() -> (Scene, Trajectory) {
        let mut s = Scene::new();
        s.add_surface(Surface {
            body: Body::World,
            origin: Point3::new(3.0, -20.0, -20.0),
            u_axis: Unit::new_normalize(Vector3::y()),
            v_axis: Unit::new_normalize(Vector3::z()),
            size: [40.0, 40.0],
            material: Material::textured(Texture::Stripes {
                period_m: 100.0,
                stripe_width_m: 50.0,
                offset_m: 20.1, // edge at world y = 0.1
                along_u: false,
                background: 0.2,
                stripe: 0.8,
            }),
        });
        let r = Matrix3::from_columns(&[-Vector3::y(), -Vector3::z(), Vector3::x()]);
        let pose = Isometry3::from_parts(
            Translation3::new(0.0, 0.0, 0.0),
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(r)),
        );
        (s, Trajectory::fixed(pose))
    }

    #[test]
    fn edge_appears_where_it_projects() {
        let (scene, rig) = setup();
        let cam = Pinhole::centred(200.0, [80, 40]);
        let sim = FrameCameraSim {
            camera: &cam,
            t_rig_cam: Isometry3::identity(),
            config: FrameCameraConfig {
                noise_sigma: 0.0,
                ..FrameCameraConfig::default()
            },
            index: 0,
        };
        let img = sim.render(&scene, &rig, 0.0, 0);
        // World y = 0.1 at depth 3 images at x = cx − f · 0.1 / 3; bright (y > 0.1) on the left.
        let edge_x = cam.cx - 200.0 * 0.1 / 3.0;
        let row: Vec<f64> = (0..80).map(|x| img.at(x, 20) as f64).collect();
        let (hi, lo) = (row[0], row[79]);
        assert!(hi > lo + 50.0);
        let mid = 0.5 * (hi + lo);
        let k = (0..79)
            .find(|&x| row[x] >= mid && row[x + 1] < mid)
            .expect("one crossing");
        let x_half = k as f64 + (row[k] - mid) / (row[k] - row[k + 1]);
        assert!(
            (x_half - edge_x).abs() < 0.15,
            "edge at {x_half}, expected {edge_x}"
        );
    }

    #[test]
    fn noise_has_its_sigma_and_is_deterministic() {
        let (scene, rig) = setup();
        let cam = Pinhole::centred(200.0, [60, 50]);
        let cfg = FrameCameraConfig {
            noise_sigma: 0.02,
            seed: 4,
            ..FrameCameraConfig::default()
        };
        let sim = FrameCameraSim {
            camera: &cam,
            t_rig_cam: Isometry3::identity(),
            config: cfg.clone(),
            index: 0,
        };
        let clean = FrameCameraSim {
            config: FrameCameraConfig {
                noise_sigma: 0.0,
                ..cfg
            },
            ..sim
        };
        let a = sim.render(&scene, &rig, 0.0, 3);
        let b = sim.render(&scene, &rig, 0.0, 3);
        assert_eq!(a, b);
        let c = clean.render(&scene, &rig, 0.0, 3);
        let d: Vec<f64> = a
            .data
            .iter()
            .zip(&c.data)
            .map(|(x, y)| *x as f64 - *y as f64)
            .collect();
        let sd = (d.iter().map(|v| v * v).sum::<f64>() / d.len() as f64).sqrt() / 255.0;
        assert!((sd - 0.02).abs() < 0.003, "noise σ {sd}");
    }
}
