//! The command line as clap parses it, before any check that clap cannot make (those are
//! [`super::render::Settings::new`]'s).

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand, ValueEnum};
use glam::Vec3;

use sdf_view::Tonemap;

#[derive(Parser)]
#[command(
    name = "sdf-view",
    version,
    about = "Path tracer for baked SDF textures, reference renders and image comparison"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand)]
pub enum Command {
    /// Render a model (glTF/GLB/OBJ) or a scene file to PNG or EXR.
    Render(Box<RenderArgs>),
    /// Compare two images (PNG/JPEG/EXR): PSNR, SSIM (Wang et al. 2004: 11×11 Gaussian
    /// window on luma), MAE, optional difference image.
    Compare(CompareArgs),
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum Aov {
    /// First-hit base colour averaged over --spp jittered samples per pixel (the beauty
    /// render's positions; the pixel centre for --spp 1).
    Albedo,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
pub enum AovBackground {
    Black,
    Sky,
}

#[derive(Args)]
pub struct RenderArgs {
    /// Model file (.gltf, .glb, .obj); optional with --scene.
    pub model: Option<PathBuf>,
    /// Scene file (TOML); command-line options override it.
    #[arg(long)]
    pub scene: Option<PathBuf>,
    /// Output image, .png (sRGB, tone-mapped) or .exr (linear) [default: the scene's
    /// output, else render.png].
    #[arg(short, long)]
    pub output: Option<PathBuf>,
    /// Base colour texture replacing every material's (OBJ: instead of map_Kd).
    #[arg(long)]
    pub texture: Option<PathBuf>,
    /// Texture-state file: evaluate the procedural pattern at each hit instead of the texture.
    #[arg(long)]
    pub reference: Option<PathBuf>,
    /// Image width in pixels [default: 512].
    #[arg(long)]
    pub width: Option<u32>,
    /// Image height in pixels [default: 512].
    #[arg(long)]
    pub height: Option<u32>,
    /// Samples per pixel [default: 64].
    #[arg(long)]
    pub spp: Option<u32>,
    /// Maximum number of bounces [default: 8].
    #[arg(long)]
    pub max_depth: Option<u32>,
    /// Render seed (bit-identical output for a seed, whatever the thread count).
    #[arg(long)]
    pub seed: Option<u64>,
    /// Orbit camera azimuth, degrees (0 = from +Z, positive towards +X) [default: 35].
    #[arg(long, allow_hyphen_values = true)]
    pub azimuth: Option<f32>,
    /// Orbit camera elevation, degrees [default: 20].
    #[arg(long, allow_hyphen_values = true)]
    pub elevation: Option<f32>,
    /// Vertical field of view, degrees [default: 40].
    #[arg(long)]
    pub fov: Option<f32>,
    /// Explicit camera position X,Y,Z (with --look-at).
    #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true)]
    pub look_from: Option<Vec3>,
    /// Point the camera looks at, X,Y,Z (with --look-from) [default: the model's centre].
    #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true)]
    pub look_at: Option<Vec3>,
    /// Camera up direction, X,Y,Z (with --look-from) [default: 0,1,0].
    #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true)]
    pub up: Option<Vec3>,
    /// Constant sky radiance (also scales --sky-gradient and --env) [default: 1].
    #[arg(long)]
    pub sky: Option<f32>,
    /// Gradient sky instead of a constant one.
    #[arg(long)]
    pub sky_gradient: bool,
    /// Sun: AZIMUTH,ELEVATION,INTENSITY (degrees, degrees, irradiance) [default: none].
    #[arg(long, value_parser = parse_sun, allow_hyphen_values = true)]
    pub sun: Option<Vec3>,
    /// Equirectangular environment map (.hdr).
    #[arg(long)]
    pub env: Option<PathBuf>,
    /// GGX metallic-roughness on every material (default: where the material asks for it).
    #[arg(long, conflicts_with = "lambert")]
    pub ggx: bool,
    /// Lambertian only, whatever the materials say.
    #[arg(long)]
    pub lambert: bool,
    /// Tone map for PNG output: clamp or aces [default: clamp].
    #[arg(long, value_parser = parse_tonemap)]
    pub tonemap: Option<Tonemap>,
    /// Exposure multiplier before the tone map [default: 1].
    #[arg(long)]
    pub exposure: Option<f32>,
    /// Write an AOV instead of radiance.
    #[arg(long, value_enum)]
    pub aov: Option<Aov>,
    /// Background of the albedo AOV.
    #[arg(long, value_enum, default_value = "black")]
    pub aov_background: AovBackground,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Let the model and scene files name files outside their own folder (absolute paths,
    /// `file:` URLs, `..`): only for files you trust.
    #[arg(long)]
    pub allow_outside_paths: bool,
    /// Print the camera as --look-from/--look-at/--up/--fov arguments.
    #[arg(long)]
    pub print_camera: bool,
    /// No progress bar or statistics.
    #[arg(short, long)]
    pub quiet: bool,
    /// More detail on stderr: each stage's time and figures (model, BVH, camera, lights,
    /// render, output).
    #[arg(short, long, conflicts_with = "quiet")]
    pub verbose: bool,
    /// Print the summary as one JSON object on stdout (model, output, size, samples, times).
    #[arg(long)]
    pub json: bool,
}

#[derive(Args)]
pub struct CompareArgs {
    pub a: PathBuf,
    pub b: PathBuf,
    /// Write a false-colour (viridis) image of |A - B|.
    #[arg(long)]
    pub diff: Option<PathBuf>,
    /// Difference mapped to the top of the colour ramp (default: the largest difference).
    #[arg(long)]
    pub diff_max: Option<f32>,
    /// Exit with status 1 when the PSNR is below this many dB.
    #[arg(long)]
    pub min_psnr: Option<f64>,
    /// Exit with status 1 when the SSIM (standard, on luma; 1 = identical) is below this, or
    /// undefined (an image under 11 pixels in a side).
    #[arg(long)]
    pub min_ssim: Option<f64>,
    /// Print the metrics as one JSON object on stdout instead of text (`psnr` is null for
    /// identical images, `ssim` null where undefined; `pass` says whether the thresholds hold).
    #[arg(long)]
    pub json: bool,
}

fn parse_vec3(s: &str) -> std::result::Result<Vec3, String> {
    let v: Vec<f32> = s
        .split(',')
        .map(|c| c.trim().parse::<f32>())
        .collect::<std::result::Result<_, _>>()
        .map_err(|e| format!("expected X,Y,Z: {e}"))?;
    match v.as_slice() {
        [x, y, z] if v.iter().all(|c| c.is_finite()) => Ok(Vec3::new(*x, *y, *z)),
        _ => Err("expected three finite numbers X,Y,Z".into()),
    }
}

fn parse_sun(s: &str) -> std::result::Result<Vec3, String> {
    parse_vec3(s).map_err(|_| {
        "expected AZIMUTH,ELEVATION,INTENSITY: three finite numbers (degrees, degrees, irradiance)"
            .into()
    })
}

fn parse_tonemap(s: &str) -> std::result::Result<Tonemap, String> {
    s.parse()
}
