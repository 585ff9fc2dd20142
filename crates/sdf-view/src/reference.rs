//! Reference mode: evaluate the procedural pattern at every hit instead of the baked texture.
//!
//! The pattern comes from a texture-state file written by `sdf-bake`
//! ([`sdf_surface::SurfaceTexture::load_state`]) and is evaluated at the world-space hit point
//! ([`sdf_surface::SurfaceTexture::evaluate_point`]), so the render needs no UVs at all and
//! shows exactly what the bake tried to capture.

use std::path::Path;

use glam::Vec3;
use sdf_surface::SurfaceTexture;

use crate::accel::{Scene, SurfaceInteraction};
use crate::error::{Result, ViewError};
use crate::integrator::{Albedo, Shade};

/// [`Albedo`] from the procedural pattern.
pub struct ReferenceAlbedo {
    /// The texture rebuilt from the state file.
    pub texture: SurfaceTexture,
}

impl ReferenceAlbedo {
    /// The pattern of an already built texture.
    pub fn new(texture: SurfaceTexture) -> Self {
        ReferenceAlbedo { texture }
    }

    /// Loads a texture-state file (`.sdfstate`) and rebuilds its texture.
    pub fn load(path: &Path) -> Result<Self> {
        if !path.exists() {
            return Err(ViewError::NotFound(path.to_path_buf()));
        }
        let texture = SurfaceTexture::load_state(path)
            .map_err(|e| ViewError::Reference(format!("{}: {e}", path.display())))?;
        Ok(ReferenceAlbedo { texture })
    }

    /// Checks that the state was made for this scene's model ([`SurfaceTexture::fit`], the
    /// plugin's check too).
    pub fn check_fits(&self, scene: &Scene, path: &Path) -> Result<()> {
        let corners: Vec<[glam::Vec3; 3]> = scene.model.triangles.iter().map(|t| t.p).collect();
        match self.texture.fit(&corners) {
            Some(fit) if !fit.fits() => Err(ViewError::Reference(format!(
                "{}: made for another model ({fit})",
                path.display()
            ))),
            _ => Ok(()),
        }
    }
}

impl Albedo for ReferenceAlbedo {
    /// The pattern's linear colour, replacing `factor × texture`; where the pattern is
    /// undefined (`None`), the material's base colour factor.
    fn base_colour(&self, scene: &Scene, si: &SurfaceInteraction) -> Vec3 {
        match self.texture.evaluate_point(si.p) {
            Some(s) => Vec3::from_array(s.colour),
            None => scene.model.material(si.material).base_colour.truncate(),
        }
    }

    /// The pattern's full material, analytically: colour, roughness and metallic from the
    /// field, and the normal tilted by the height's gradient (`depth × ∇h`, times the
    /// material's `normalTexture.scale` if it has one), which is what a bake's normal map
    /// encodes per texel ([`sdf_model::tangent::tangent_space_normal`]). Where the pattern
    /// is undefined, the material's own shading.
    fn shade(&self, scene: &Scene, si: &SurfaceInteraction) -> Shade {
        let Some((s, gradient)) = self.texture.evaluate_point_with_gradient(si.p) else {
            let base = scene.model.material(si.material).base_colour.truncate();
            return crate::integrator::textured_shade(scene, si, base);
        };
        let m = scene.model.material(si.material);
        let scale = if m.normal_texture.is_some() {
            m.normal_scale
        } else {
            1.0
        };
        let slope = gradient * (self.texture.texture().params().maps.depth * scale);
        // As the normal map: tilt the file's side of the surface, then turn with it.
        let n = sdf_model::tangent::tilted_normal(si.n * si.side, slope) * si.side;
        Shade {
            base: Vec3::from_array(s.colour),
            metallic: s.metallic,
            roughness: s.roughness,
            n,
            ggx: true,
        }
    }
}
