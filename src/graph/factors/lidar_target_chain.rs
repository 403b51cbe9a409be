//! The chain of poses that carries a lidar point into the target frame, with its Jacobians.
//!
//! Lidar-to-target factors (point-to-plane, point-to-line) compare a lidar point `p` with the
//! target's geometry, so they need `q = T_target_lidar · p`. That transform is a product of
//! estimated poses, and which ones depends on the rig:
//!
//! - target pose in the reference frame ([`LidarToTarget::via_reference`]):
//!   `q = T_ref_target⁻¹ · T_ref_lidar · p`;
//! - target pose in a camera's frame, as the camera's own line factors estimate it
//!   ([`LidarToTarget::via_camera`]): `q = T_cam_target⁻¹ · T_ref_cam⁻¹ · T_ref_lidar · p`.
//!
//! A sensor that *is* the reference has no variable (its pose is the identity); pass `None`.
//!
//! # Jacobians (right perturbation, `T ⊕ ξ = T · exp(ξ)`, `ξ = [ρ; φ]`)
//! Write the chain as `q = A₁ A₂ ⋯ Aₙ p` with each `Aᵢ` a variable `Tᵢ` or its inverse, and
//! let `L = A₁⋯Aᵢ₋₁` (rotation `R_L`) and `pᵢ = Aᵢ₊₁⋯Aₙ p`.
//!
//! - `Aᵢ = Tᵢ`: `q(ξ) = L Tᵢ exp(ξ) pᵢ`, so `∂q/∂ξ = R_L Rᵢ [I₃ | −[pᵢ]×]`;
//! - `Aᵢ = Tᵢ⁻¹`: `(Tᵢ exp ξ)⁻¹ = exp(−ξ) Tᵢ⁻¹`, so with `w = Tᵢ⁻¹ pᵢ`,
//!   `∂q/∂ξ = R_L [−I₃ | [w]×]`.

use nalgebra::{Matrix3, Matrix3x6, Vector3};

use crate::geometry::{SE3, hat};
use crate::graph::{FactorError, Key, Values};

/// `q = T_target_lidar · p` as a product of pose variables (see the module documentation).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct LidarToTarget {
    /// `(key, inverted)` from left to right: `A₁ … Aₙ`.
    links: Vec<(Key, bool)>,
    /// The distinct keys, in the order of the Jacobian blocks.
    keys: Vec<Key>,
}

impl LidarToTarget {
    /// `q = T_ref_target(view)⁻¹ · T_ref_lidar · p`. `lidar` is the lidar's sensor name, or
    /// `None` when the lidar is the reference. Keys: `[Extrinsic(lidar)], TargetPose(view)`.
    pub fn via_reference(lidar: Option<&str>, view: u32) -> Self {
        let mut links = vec![(Key::TargetPose(view), true)];
        if let Some(l) = lidar {
            links.push((Key::extrinsic(l), false));
        }
        Self::from_links(links)
    }

    /// `q = T_cam_target(view)⁻¹ · T_ref_cam⁻¹ · T_ref_lidar · p`, for a target pose held in
    /// the frame of camera `cam`. `lidar` / `cam` are `None` when that sensor is the
    /// reference. Keys: `[Extrinsic(lidar)], [Extrinsic(cam)], TargetPose(view)`.
    pub fn via_camera(lidar: Option<&str>, cam: Option<&str>, view: u32) -> Self {
        let mut links = vec![(Key::TargetPose(view), true)];
        if let Some(c) = cam {
            links.push((Key::extrinsic(c), true));
        }
        if let Some(l) = lidar {
            links.push((Key::extrinsic(l), false));
        }
        Self::from_links(links)
    }

    fn from_links(links: Vec<(Key, bool)>) -> Self {
        let mut keys: Vec<Key> = vec![];
        // Jacobian block order: lidar, camera, target (the reverse of the product order).
        for (k, _) in links.iter().rev() {
            if !keys.contains(k) {
                keys.push(k.clone());
            }
        }
        LidarToTarget { links, keys }
    }

    /// The variables, in Jacobian-block order.
    pub fn keys(&self) -> &[Key] {
        &self.keys
    }

    /// `q` and, when asked, `∂q/∂ξ` for each key (3×6 each, in [`LidarToTarget::keys`]
    /// order).
    pub fn transform(
        &self,
        values: &Values,
        p: &Vector3<f64>,
        jacobians: Option<&mut Vec<Matrix3x6<f64>>>,
    ) -> Result<Vector3<f64>, FactorError> {
        let poses: Vec<&SE3> = self
            .links
            .iter()
            .map(|(k, _)| values.get::<SE3>(k))
            .collect::<Result<_, _>>()?;
        // right partial products pᵢ = Aᵢ₊₁⋯Aₙ p, from the right
        let n = self.links.len();
        let mut partial = vec![*p; n + 1];
        for i in (0..n).rev() {
            let (_, inv) = self.links[i];
            partial[i] = if inv {
                poses[i].inverse_act(&partial[i + 1])
            } else {
                poses[i].act(&partial[i + 1])
            };
        }
        if let Some(jac) = jacobians {
            jac.clear();
            jac.resize(self.keys.len(), Matrix3x6::zeros());
            let mut r_left = Matrix3::identity();
            for i in 0..n {
                let (ref key, inv) = self.links[i];
                let r_i = poses[i].rotation().matrix();
                let mut block = Matrix3x6::zeros();
                if inv {
                    let w = partial[i];
                    block.fixed_view_mut::<3, 3>(0, 0).copy_from(&(-r_left));
                    block
                        .fixed_view_mut::<3, 3>(0, 3)
                        .copy_from(&(r_left * hat(&w)));
                    r_left *= r_i.transpose();
                } else {
                    let rl_ri = r_left * r_i;
                    block.fixed_view_mut::<3, 3>(0, 0).copy_from(&rl_ri);
                    block
                        .fixed_view_mut::<3, 3>(0, 3)
                        .copy_from(&(-rl_ri * hat(&partial[i + 1])));
                    r_left = rl_ri;
                }
                let slot = self
                    .keys
                    .iter()
                    .position(|k| k == key)
                    .expect("every link's key is in keys by construction");
                jac[slot] += block;
            }
        }
        Ok(partial[0])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chains_have_the_documented_keys() {
        let c = LidarToTarget::via_camera(Some("lidar"), Some("cam"), 3);
        assert_eq!(
            c.keys(),
            &[
                Key::extrinsic("lidar"),
                Key::extrinsic("cam"),
                Key::TargetPose(3)
            ]
        );
        let r = LidarToTarget::via_reference(None, 0);
        assert_eq!(r.keys(), &[Key::TargetPose(0)]);
    }
}
