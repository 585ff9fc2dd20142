//! Whether a texture state was made for a given model. The pattern is evaluated at the
//! closest point of the state's own surface, so for another model every query would get
//! some colour, silently wrong; the viewer and the plugin check first.

use crate::SurfaceTexture;
use glam::Vec3;

/// How far a model lies from a texture's surface.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Fit {
    /// Median distance of the sampled triangle centroids from the texture's surface.
    pub median: f32,
    /// The model's bounding-box diagonal.
    pub size: f32,
}

impl Fit {
    /// Largest median distance, as a fraction of the model's size, of a model the texture
    /// was made for (rounding in files and transforms stays far below it).
    pub const TOLERANCE: f32 = 1e-3;

    /// Whether the texture was made for the model.
    pub fn fits(&self) -> bool {
        self.median <= Self::TOLERANCE * self.size
    }
}

impl std::fmt::Display for Fit {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "the model's triangles lie {:.3e} from the texture's surface, typically; the model is {:.3e} across",
            self.median, self.size
        )
    }
}

impl SurfaceTexture {
    /// How far the model with these triangles (world-space corners) lies from the surface
    /// the texture was made on, judged on up to 101 triangle centroids; `None` for a model
    /// without finite triangles.
    pub fn fit(&self, triangles: &[[Vec3; 3]]) -> Option<Fit> {
        let step = triangles.len().div_ceil(101).max(1);
        let mut distances: Vec<f32> = triangles
            .iter()
            .step_by(step)
            .filter_map(|t| self.distance_to_surface((t[0] + t[1] + t[2]) / 3.0))
            .collect();
        if distances.is_empty() {
            return None;
        }
        distances.sort_unstable_by(f32::total_cmp);
        let (lo, hi) = triangles
            .iter()
            .flatten()
            .fold((Vec3::INFINITY, Vec3::NEG_INFINITY), |(lo, hi), &p| {
                (lo.min(p), hi.max(p))
            });
        Some(Fit {
            median: distances[distances.len() / 2],
            size: (hi - lo).length(),
        })
    }
}
