//! Scene description files (TOML) shared with the bake step.
//!
//! Relative paths are resolved against the scene file's directory. Command-line options
//! override the file. Unknown keys are kept in [`SceneFile::extra`] (the CLI warns about them).
//!
//! ```toml
//! model = "../models/spot.obj"     # required: .obj, .gltf or .glb
//! texture = "spot_baked.png"       # optional: replaces every material's base colour texture
//! reference = "spot.state"         # optional: render the procedural pattern (texture state)
//! output = "spot.png"              # optional default for -o
//!
//! # Bake-step keys: read by sdf-bake, exposed but unused by the viewer.
//! preset = "giraffe"
//! seed = 7
//! size = 2048
//!
//! # Render settings (all optional).
//! width = 512
//! height = 512
//! spp = 64
//! max_depth = 8
//! render_seed = 0
//! tonemap = "clamp"                # or "aces"
//! exposure = 1.0
//! ggx = false                      # true: GGX on every material; absent: as the material says
//!
//! [camera]                         # either the orbit form ...
//! azimuth = 35.0                   # degrees, 0 = looking from +Z, positive towards +X
//! elevation = 20.0
//! fov = 40.0                       # vertical, degrees
//! # ... or explicit: look_from = [x, y, z], look_at = [x, y, z], up = [0, 1, 0], fov = 40.0
//!
//! [lights]
//! sky = 1.0                        # constant sky radiance (or gradient/env scale)
//! sky_gradient = false             # true: blue zenith, white horizon, dark ground
//! env = "studio.hdr"               # optional equirectangular environment map
//! sun = { azimuth = 30.0, elevation = 45.0, intensity = 3.0 }   # or sun = [30, 45, 3]
//! ```

use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::error::{Result, ViewError};

/// The `[camera]` table: an orbit (`azimuth`, `elevation`, degrees) or an explicit
/// `look_from`/`look_at`/`up`, and `fov`.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct CameraSpec {
    /// Orbit azimuth, degrees.
    pub azimuth: Option<f32>,
    /// Orbit elevation, degrees.
    pub elevation: Option<f32>,
    /// Vertical field of view, degrees.
    pub fov: Option<f32>,
    /// Explicit eye position (with `look_at`, instead of the orbit).
    pub look_from: Option<[f32; 3]>,
    /// Explicit target.
    pub look_at: Option<[f32; 3]>,
    /// Explicit up direction.
    pub up: Option<[f32; 3]>,
}

/// `sun = [azimuth, elevation, intensity]` or `sun = { azimuth, elevation, intensity }`.
#[derive(Clone, Copy, Debug, Deserialize, PartialEq)]
#[serde(untagged)]
pub enum SunSpec {
    /// `[azimuth, elevation, intensity]`.
    Array([f32; 3]),
    /// The same values by name.
    Table {
        /// Degrees.
        azimuth: f32,
        /// Degrees above the horizon.
        elevation: f32,
        /// Irradiance on a surface facing the sun.
        intensity: f32,
    },
}

impl SunSpec {
    /// `(azimuth, elevation, intensity)`.
    pub fn values(&self) -> [f32; 3] {
        match *self {
            SunSpec::Array(a) => a,
            SunSpec::Table {
                azimuth,
                elevation,
                intensity,
            } => [azimuth, elevation, intensity],
        }
    }
}

/// The `[lights]` table.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct LightsSpec {
    /// Constant sky radiance, or the gradient's or environment map's scale.
    pub sky: Option<f32>,
    /// Use the zenith-to-horizon gradient sky.
    pub sky_gradient: Option<bool>,
    /// Equirectangular environment map, relative to the scene file.
    pub env: Option<PathBuf>,
    /// A sun.
    pub sun: Option<SunSpec>,
}

/// A parsed scene file. See the module documentation for the format.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
pub struct SceneFile {
    /// The model to render, relative to the scene file.
    pub model: PathBuf,
    /// A texture to put on every material (`--texture`).
    pub texture: Option<PathBuf>,
    /// A texture-state file to render the pattern from (`--reference`).
    pub reference: Option<PathBuf>,
    /// Where to write the image.
    pub output: Option<PathBuf>,
    /// Bake preset name (bake step).
    pub preset: Option<String>,
    /// Bake seed (bake step); the render seed is `render_seed`.
    pub seed: Option<u64>,
    /// Baked texture size in texels (bake step).
    pub size: Option<u32>,
    /// Image width in pixels.
    pub width: Option<u32>,
    /// Image height in pixels.
    pub height: Option<u32>,
    /// Samples per pixel.
    pub spp: Option<u32>,
    /// Maximum path depth.
    pub max_depth: Option<u32>,
    /// The render's seed (`seed` is the bake's).
    pub render_seed: Option<u64>,
    /// `clamp` or `aces`.
    pub tonemap: Option<String>,
    /// Multiplies radiance before the tone map.
    pub exposure: Option<f32>,
    /// `true`: GGX for every material; `false`: Lambertian only; absent: as materials ask.
    pub ggx: Option<bool>,
    /// The `[camera]` table.
    #[serde(default)]
    pub camera: CameraSpec,
    /// The `[lights]` table.
    #[serde(default)]
    pub lights: LightsSpec,
    /// Keys this crate does not know (kept so the bake step can add its own).
    #[serde(flatten)]
    pub extra: toml::Table,
    /// The scene file's folder, where its paths resolve (set by [`SceneFile::load`]).
    #[serde(skip)]
    pub folder: Option<sdf_io::Folder>,
}

impl SceneFile {
    /// Parse TOML text; relative paths are resolved against `base_dir`.
    pub fn parse(text: &str, base_dir: &Path, origin: &Path) -> Result<SceneFile> {
        let mut s: SceneFile = toml::from_str(text).map_err(|e| ViewError::Scene {
            path: origin.to_path_buf(),
            message: crate::error::toml_message(text, &e),
        })?;
        let fix = |p: &mut PathBuf| {
            if p.is_relative() {
                *p = base_dir.join(&*p);
            }
        };
        // `builtin:NAME` models exist only inside sdf-bake; kept as written for the message.
        if !s.model.to_string_lossy().starts_with("builtin:") {
            fix(&mut s.model);
        }
        for p in [
            &mut s.texture,
            &mut s.reference,
            &mut s.output,
            &mut s.lights.env,
        ]
        .into_iter()
        .flatten()
        {
            fix(p);
        }
        Ok(s)
    }

    /// Reads a scene file. The files it names are resolved when used ([`SceneFile::input`],
    /// [`SceneFile::output_path`]) and must lie in its folder unless `access` allows any.
    pub fn load(path: &Path, access: sdf_io::Access) -> Result<SceneFile> {
        let bytes = sdf_io::read_file("scene file", path, sdf_io::limits::TEXT)?;
        let text = String::from_utf8(bytes).map_err(|_| ViewError::Scene {
            path: path.to_path_buf(),
            message: "the file is not UTF-8 text".into(),
        })?;
        let mut s = SceneFile::parse(&text, Path::new(""), path)?;
        s.folder = Some(sdf_io::Folder::of(path, access)?);
        Ok(s)
    }

    /// An input the scene names (`what`: "model", "texture", ...), resolved in its folder.
    pub fn input(&self, what: &str, p: &Path) -> Result<PathBuf> {
        match &self.folder {
            Some(folder) if !p.to_string_lossy().starts_with("builtin:") => {
                Ok(folder.resolve(&format!("scene's {what}"), &p.to_string_lossy())?)
            }
            _ => Ok(p.to_path_buf()),
        }
    }

    /// The scene's output, inside its folder.
    pub fn output_path(&self, p: &Path) -> Result<PathBuf> {
        match &self.folder {
            Some(folder) => Ok(folder.output("scene's output", &p.to_string_lossy())?),
            None => Ok(p.to_path_buf()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_documented_format() {
        let text = r#"
            model = "../models/spot.obj"
            texture = "/abs/t.png"
            preset = "giraffe"
            seed = 7
            size = 2048
            spp = 16
            future_key = 3
            [camera]
            azimuth = 10.0
            fov = 30.0
            [lights]
            sky = 0.5
            sun = { azimuth = 30.0, elevation = 45.0, intensity = 3.0 }
        "#;
        let s = SceneFile::parse(text, Path::new("/scenes"), Path::new("x.toml")).unwrap();
        assert_eq!(s.model, PathBuf::from("/scenes/../models/spot.obj"));
        assert_eq!(s.texture, Some(PathBuf::from("/abs/t.png")));
        assert_eq!(s.preset.as_deref(), Some("giraffe"));
        assert_eq!((s.seed, s.size, s.spp), (Some(7), Some(2048), Some(16)));
        assert_eq!(s.camera.azimuth, Some(10.0));
        assert_eq!(s.lights.sun.unwrap().values(), [30.0, 45.0, 3.0]);
        assert!(s.extra.contains_key("future_key"));
        let arr = SceneFile::parse(
            "model='m.glb'\n[lights]\nsun=[1,2,3]",
            Path::new(""),
            Path::new("x"),
        )
        .unwrap();
        assert_eq!(arr.lights.sun.unwrap().values(), [1.0, 2.0, 3.0]);
        let bad = SceneFile::parse(
            "model='m.glb'\n[camera]\nazimut=3",
            Path::new(""),
            Path::new("x"),
        );
        assert!(bad.is_err());
        assert!(SceneFile::parse("spp=3", Path::new(""), Path::new("x")).is_err());
    }
}
