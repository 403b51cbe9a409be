//! Surface materials: a visible albedo pattern plus a lidar reflectivity.

use super::texture::Texture;

/// What a surface looks like to the cameras and to the lidar.
///
/// The lidar reflectivity at a point is `reflectivity × albedo(u, v)`: the near-infrared
/// reflectance follows the visible pattern, scaled per material (retro-reflective tape has a
/// high `reflectivity`, matte paint a low one). This correlation is what lidar–camera mutual
/// information exploits.
#[derive(Clone, Debug, PartialEq)]
pub struct Material {
    /// The albedo pattern.
    pub texture: Texture,
    /// Lidar reflectivity scale in [0, 1] (default 0.5).
    pub reflectivity: f64,
}

impl Material {
    /// A material with one albedo and reflectivity 0.5.
    pub fn uniform(albedo: f64) -> Self {
        Material {
            texture: Texture::Uniform { albedo },
            reflectivity: 0.5,
        }
    }

    /// A material with the given texture and reflectivity 0.5.
    pub fn textured(texture: Texture) -> Self {
        Material {
            texture,
            reflectivity: 0.5,
        }
    }

    /// The same material with another lidar reflectivity.
    pub fn with_reflectivity(mut self, reflectivity: f64) -> Self {
        self.reflectivity = reflectivity;
        self
    }
}
