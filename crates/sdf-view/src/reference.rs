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
use crate::integrator::Albedo;

/// [`Albedo`] from the procedural pattern.
pub struct ReferenceAlbedo {
    pub texture: SurfaceTexture,
}

impl ReferenceAlbedo {
    pub fn new(texture: SurfaceTexture) -> Self {
        ReferenceAlbedo { texture }
    }

    pub fn load(path: &Path) -> Result<Self> {
        if !path.exists() {
            return Err(ViewError::NotFound(path.to_path_buf()));
        }
        let texture = SurfaceTexture::load_state(path)
            .map_err(|e| ViewError::Reference(format!("{}: {e}", path.display())))?;
        Ok(ReferenceAlbedo { texture })
    }

    /// Checks that the state was made for this scene's model: the pattern is evaluated at the
    /// closest point of the state's own surface, so for another model every hit would get
    /// some colour, silently wrong. The median distance of up to 101 triangle centroids from
    /// that surface must be a small fraction of the scene's size.
    pub fn check_fits(&self, scene: &Scene, path: &Path) -> Result<()> {
        let triangles = &scene.model.triangles;
        if triangles.is_empty() {
            return Ok(());
        }
        let step = triangles.len().div_ceil(101);
        let mut distances: Vec<f32> = triangles
            .iter()
            .step_by(step)
            .filter_map(|t| {
                self.texture
                    .distance_to_surface((t.p[0] + t.p[1] + t.p[2]) / 3.0)
            })
            .collect();
        if distances.is_empty() {
            return Ok(());
        }
        distances.sort_unstable_by(f32::total_cmp);
        let median = distances[distances.len() / 2];
        let size = 2.0 * scene.bounds.radius();
        if median > 1e-3 * size {
            return Err(ViewError::Reference(format!(
                "{}: made for another model (this model's triangles lie {median:.3e} from its surface, typically; the model is {size:.3e} across)",
                path.display()
            )));
        }
        Ok(())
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
}
