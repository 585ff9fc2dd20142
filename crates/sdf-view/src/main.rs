//! `sdf-view`: render baked assets or the reference pattern, and compare images.
//! See the library documentation (`sdf_view`) for the scene-file format.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::{Args, Parser, Subcommand, ValueEnum};
use glam::Vec3;

use sdf_io::{Access, OutputSet};
use sdf_view::compare;
use sdf_view::scene::SceneFile;
use sdf_view::{
    Albedo, BakedAlbedo, Camera, GgxMode, Lights, LoadOptions, Model, ReferenceAlbedo,
    RenderSettings, Scene, Sky, Sun, Tonemap,
};

#[derive(Parser)]
#[command(
    name = "sdf-view",
    version,
    about = "Path tracer for baked SDF textures, reference renders and image comparison"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Render a model (glTF/GLB/OBJ) or a scene file to PNG or EXR.
    Render(Box<RenderArgs>),
    /// Compare two images (PNG/JPEG/EXR): PSNR, SSIM, MAE, optional difference image.
    Compare(CompareArgs),
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum Aov {
    /// First-hit base colour averaged over --spp jittered samples per pixel (the beauty
    /// render's positions; the pixel centre for --spp 1).
    Albedo,
}

#[derive(Clone, Copy, Debug, ValueEnum)]
enum AovBackground {
    Black,
    Sky,
}

#[derive(Args)]
struct RenderArgs {
    /// Model file (.gltf, .glb, .obj); optional with --scene.
    model: Option<PathBuf>,
    /// Scene file (TOML); command-line options override it.
    #[arg(long)]
    scene: Option<PathBuf>,
    /// Output image, .png (sRGB, tone-mapped) or .exr (linear) [default: the scene's
    /// output, else render.png].
    #[arg(short, long)]
    output: Option<PathBuf>,
    /// Base colour texture replacing every material's (OBJ: instead of map_Kd).
    #[arg(long)]
    texture: Option<PathBuf>,
    /// Texture-state file: evaluate the procedural pattern at each hit instead of the texture.
    #[arg(long)]
    reference: Option<PathBuf>,
    /// Image width in pixels [default: 512].
    #[arg(long)]
    width: Option<u32>,
    /// Image height in pixels [default: 512].
    #[arg(long)]
    height: Option<u32>,
    /// Samples per pixel [default: 64].
    #[arg(long)]
    spp: Option<u32>,
    /// Maximum number of bounces [default: 8].
    #[arg(long)]
    max_depth: Option<u32>,
    /// Render seed (bit-identical output for a seed, whatever the thread count).
    #[arg(long)]
    seed: Option<u64>,
    /// Orbit camera azimuth, degrees (0 = from +Z, positive towards +X) [default: 35].
    #[arg(long, allow_hyphen_values = true)]
    azimuth: Option<f32>,
    /// Orbit camera elevation, degrees [default: 20].
    #[arg(long, allow_hyphen_values = true)]
    elevation: Option<f32>,
    /// Vertical field of view, degrees [default: 40].
    #[arg(long)]
    fov: Option<f32>,
    /// Explicit camera position X,Y,Z (with --look-at).
    #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true)]
    look_from: Option<Vec3>,
    /// Point the camera looks at, X,Y,Z (with --look-from) [default: the model's centre].
    #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true)]
    look_at: Option<Vec3>,
    /// Camera up direction, X,Y,Z (with --look-from) [default: 0,1,0].
    #[arg(long, value_parser = parse_vec3, allow_hyphen_values = true)]
    up: Option<Vec3>,
    /// Constant sky radiance (also scales --sky-gradient and --env) [default: 1].
    #[arg(long)]
    sky: Option<f32>,
    /// Gradient sky instead of a constant one.
    #[arg(long)]
    sky_gradient: bool,
    /// Sun: AZIMUTH,ELEVATION,INTENSITY (degrees, degrees, irradiance) [default: none].
    #[arg(long, value_parser = parse_sun, allow_hyphen_values = true)]
    sun: Option<Vec3>,
    /// Equirectangular environment map (.hdr).
    #[arg(long)]
    env: Option<PathBuf>,
    /// GGX metallic-roughness on every material (default: where the material asks for it).
    #[arg(long, conflicts_with = "lambert")]
    ggx: bool,
    /// Lambertian only, whatever the materials say.
    #[arg(long)]
    lambert: bool,
    /// Tone map for PNG output: clamp or aces [default: clamp].
    #[arg(long, value_parser = parse_tonemap)]
    tonemap: Option<Tonemap>,
    /// Exposure multiplier before the tone map [default: 1].
    #[arg(long)]
    exposure: Option<f32>,
    /// Write an AOV instead of radiance.
    #[arg(long, value_enum)]
    aov: Option<Aov>,
    /// Background of the albedo AOV.
    #[arg(long, value_enum, default_value = "black")]
    aov_background: AovBackground,
    /// Worker threads (default: all cores).
    #[arg(long)]
    threads: Option<usize>,
    /// Let the model and scene files name files outside their own folder (absolute paths,
    /// `file:` URLs, `..`): only for files you trust.
    #[arg(long)]
    allow_outside_paths: bool,
    /// Print the camera as --look-from/--look-at/--up/--fov arguments.
    #[arg(long)]
    print_camera: bool,
    /// No progress bar or statistics.
    #[arg(short, long)]
    quiet: bool,
}

#[derive(Args)]
struct CompareArgs {
    a: PathBuf,
    b: PathBuf,
    /// Write a false-colour (viridis) image of |A - B|.
    #[arg(long)]
    diff: Option<PathBuf>,
    /// Difference mapped to the top of the colour ramp (default: the largest difference).
    #[arg(long)]
    diff_max: Option<f32>,
    /// Exit with status 1 when the PSNR is below this many dB.
    #[arg(long)]
    min_psnr: Option<f64>,
    /// Exit with status 1 when the SSIM is below this.
    #[arg(long)]
    min_ssim: Option<f64>,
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

fn main() -> ExitCode {
    let cli = Cli::parse();
    sdf_io::clean_up_on_interrupt("sdf-view");
    let result = match cli.command {
        Command::Render(args) => render(*args),
        Command::Compare(args) => compare_cmd(args),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!(
                "sdf-view: error: {}",
                sdf_core::report::one_line(e.as_ref())
            );
            ExitCode::FAILURE
        }
    }
}

fn compare_cmd(args: CompareArgs) -> Result<()> {
    if args.diff_max.is_some_and(|v| v.is_nan() || v <= 0.0) {
        bail!("--diff-max must be > 0");
    }
    // The difference image is written as PNG, so the name must say so.
    if let Some(out) = &args.diff
        && !out
            .extension()
            .is_some_and(|e| e.eq_ignore_ascii_case("png"))
    {
        bail!("--diff {}: the file name must end in .png", out.display());
    }
    let a = compare::load_display(&args.a)?;
    let b = compare::load_display(&args.b)?;
    let m = compare::compare(&a, &b)?;
    // Written with `write!`, not `println!`: a closed pipe (`| head`) is not worth a panic.
    use std::io::Write;
    let mut stdout = std::io::stdout().lock();
    let _ = writeln!(
        stdout,
        "PSNR {:.3} dB\nSSIM {:.5}\nMAE  {:.6}\nmax  {:.6}",
        m.psnr, m.ssim, m.mae, m.max_abs
    );
    if let Some(out) = &args.diff {
        let (img, scale) = compare::diff_image(&a, &b, args.diff_max)?;
        let mut set = OutputSet::new("sdf-view");
        set.write(out, |w| img.write_to(w, image::ImageFormat::Png))?;
        set.commit()?;
        let _ = writeln!(
            stdout,
            "diff {} (viridis, yellow = {:.4})",
            out.display(),
            scale
        );
    }
    if let Some(min) = args.min_psnr
        && (m.psnr.is_nan() || m.psnr < min)
    {
        bail!("PSNR {:.3} dB is below --min-psnr {min}", m.psnr);
    }
    if let Some(min) = args.min_ssim
        && (m.ssim.is_nan() || m.ssim < min)
    {
        bail!("SSIM {:.5} is below --min-ssim {min}", m.ssim);
    }
    Ok(())
}

/// The render's output must be a `.png` or `.exr` in an existing folder, and none of its inputs.
fn check_output(path: &Path, inputs: &[Option<&PathBuf>]) -> Result<()> {
    let planned = [sdf_io::Planned {
        option: "-o",
        path: path.to_path_buf(),
        extensions: &["png", "exr"],
    }];
    let inputs: Vec<&Path> = inputs.iter().flatten().map(|p| p.as_path()).collect();
    OutputSet::check(&planned, &inputs)?;
    Ok(())
}

fn render(args: RenderArgs) -> Result<()> {
    let access = if args.allow_outside_paths {
        Access::Anywhere
    } else {
        Access::Confined
    };
    let file = match &args.scene {
        Some(p) => Some(SceneFile::load(p, access)?),
        None => None,
    };
    if let Some(f) = &file
        && !f.extra.is_empty()
        && !args.quiet
    {
        let keys: Vec<&str> = f.extra.keys().map(|k| k.as_str()).collect();
        eprintln!(
            "sdf-view: warning: unknown scene keys ignored: {}",
            keys.join(", ")
        );
    }
    let f = file.clone().unwrap_or_default();
    let model_path = args
        .model
        .clone()
        .map(Ok)
        .or_else(|| file.as_ref().map(|f| f.input("model", &f.model)))
        .transpose()?
        .context("no model given (pass MODEL or --scene)")?;
    if let Some(name) = model_path.to_str().and_then(|p| p.strip_prefix("builtin:")) {
        bail!(
            "`builtin:{name}` is generated by sdf-bake: bake it first (sdf-bake builtin:{name} --preset NAME) and pass the .glb it writes as MODEL"
        );
    }
    let output = args
        .output
        .clone()
        .map(Ok)
        .or(f.output.as_ref().map(|p| f.output_path(p)))
        .transpose()?
        .unwrap_or_else(|| PathBuf::from("render.png"));
    // The command line's paths as given; the scene file's resolved in its folder.
    let input = |what: &str, arg: &Option<PathBuf>, scene: &Option<PathBuf>| match (arg, scene) {
        (Some(a), _) => Ok(Some(a.clone())),
        (None, Some(s)) => f.input(what, s).map(Some),
        (None, None) => Ok(None),
    };
    let texture = input("texture", &args.texture, &f.texture)?;
    let reference_path = input("reference", &args.reference, &f.reference)?;
    let env = input("environment map", &args.env, &f.lights.env)?;
    check_output(
        &output,
        &[
            Some(&model_path),
            args.scene.as_ref(),
            texture.as_ref(),
            reference_path.as_ref(),
            env.as_ref(),
        ],
    )?;

    let width = args.width.or(f.width).unwrap_or(512);
    let height = args.height.or(f.height).unwrap_or(512);
    const MAX_SIDE: u32 = 65_536;
    use sdf_view::film::MAX_PIXELS;
    if width > MAX_SIDE || height > MAX_SIDE || width as u64 * height as u64 > MAX_PIXELS {
        bail!(
            "--width {width} --height {height} is too large (at most {MAX_SIDE} a side and {MAX_PIXELS} pixels in all)"
        );
    }
    let spp = args.spp.or(f.spp).unwrap_or(64);
    if spp == 0 {
        bail!("--spp must be at least 1");
    }
    const MAX_SPP: u32 = 1 << 20;
    if spp > MAX_SPP {
        bail!("--spp must be at most {MAX_SPP}");
    }
    const MAX_THREADS: usize = 1024;
    if args.threads.is_some_and(|t| t > MAX_THREADS) {
        bail!("--threads must be at most {MAX_THREADS}");
    }
    for (name, value) in [
        ("azimuth", args.azimuth.or(f.camera.azimuth)),
        ("elevation", args.elevation.or(f.camera.elevation)),
        ("fov", args.fov.or(f.camera.fov)),
    ] {
        if value.is_some_and(|v| !v.is_finite()) {
            bail!("{name} must be a finite number of degrees");
        }
    }
    let settings = RenderSettings {
        spp,
        max_depth: args.max_depth.or(f.max_depth).unwrap_or(8),
        seed: args.seed.or(f.render_seed).unwrap_or(0),
        ggx: if args.lambert {
            GgxMode::Never
        } else if args.ggx {
            GgxMode::Always
        } else {
            match f.ggx {
                Some(true) => GgxMode::Always,
                Some(false) => GgxMode::Never,
                None => GgxMode::Auto,
            }
        },
        ..RenderSettings::default()
    };
    let tonemap = match args.tonemap {
        Some(t) => t,
        None => match &f.tonemap {
            Some(s) => s.parse().map_err(anyhow::Error::msg)?,
            None => Tonemap::Clamp,
        },
    };
    let exposure = args.exposure.or(f.exposure).unwrap_or(1.0);
    if !(exposure.is_finite() && exposure > 0.0) {
        bail!("exposure must be a finite number > 0, not {exposure}");
    }

    // obvhs's CWBVH conversion recurses once per tree level, and PLOC can make chains as deep
    // as a run of nested boxes (30 000 nested triangles overflowed 2 MiB): a deep stack
    // costs address space only, pages are touched as used.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(args.threads.unwrap_or(0))
        .stack_size(512 << 20)
        .build()
        .context("thread pool")?;

    let t0 = Instant::now();
    let model = Model::load(&model_path, &LoadOptions { texture, access })?;
    if !args.quiet {
        for w in &model.warnings {
            eprintln!("sdf-view: warning: {}: {w}", model_path.display());
        }
    }
    let scene = pool.install(|| Scene::new(model));
    if scene.duplicates_dropped > 0 && !args.quiet {
        eprintln!(
            "sdf-view: warning: {}: {} duplicate triangles (same corners and material as another) dropped",
            model_path.display(),
            scene.duplicates_dropped
        );
    }
    let load_time = t0.elapsed();

    let reference = match &reference_path {
        Some(p) => {
            let reference = ReferenceAlbedo::load(p)?;
            reference.check_fits(&scene, p)?;
            Some(reference)
        }
        None => None,
    };
    let albedo: &dyn Albedo = match &reference {
        Some(r) => r,
        None => &BakedAlbedo,
    };

    // Camera: explicit look-from/look-at, else the orbit framing.
    let fov = args.fov.or(f.camera.fov).unwrap_or(40.0);
    let look_from = args.look_from.or(f.camera.look_from.map(Vec3::from_array));
    let look_at = args.look_at.or(f.camera.look_at.map(Vec3::from_array));
    let up = args.up.or(f.camera.up.map(Vec3::from_array));
    // The command line parses only finite vectors; scene files must hold to the same.
    for (name, v) in [("look-from", look_from), ("look-at", look_at), ("up", up)] {
        if v.is_some_and(|v| !v.is_finite()) {
            bail!("camera {name} must be three finite numbers");
        }
    }
    let camera = match (look_from, look_at) {
        (Some(from), at) => {
            let at = at.unwrap_or(scene.bounds.centre());
            let up = up.unwrap_or(Vec3::Y);
            Camera::look_at(from, at, up, fov, width, height)?
        }
        (None, Some(_)) => bail!("--look-at needs --look-from"),
        (None, None) => Camera::framed(
            &scene.bounds,
            args.azimuth.or(f.camera.azimuth).unwrap_or(35.0),
            args.elevation.or(f.camera.elevation).unwrap_or(20.0),
            fov,
            width,
            height,
        )?,
    };
    if args.print_camera {
        println!("{}", camera.describe());
    }

    let sky_scale = args.sky.or(f.lights.sky).unwrap_or(1.0);
    if !(sky_scale >= 0.0 && sky_scale.is_finite()) {
        bail!("--sky must be a finite value >= 0");
    }
    let sky = if let Some(env) = &env {
        Sky::environment(env, sky_scale)?
    } else if args.sky_gradient || f.lights.sky_gradient == Some(true) {
        Sky::Gradient { scale: sky_scale }
    } else {
        Sky::Constant(Vec3::splat(sky_scale))
    };
    let sun = args
        .sun
        .map(|v| v.to_array())
        .or(f.lights.sun.map(|s| s.values()));
    if sun
        .is_some_and(|[az, el, i]| !(az.is_finite() && el.is_finite() && i.is_finite() && i >= 0.0))
    {
        bail!("sun must be a finite azimuth, elevation and intensity >= 0");
    }
    let sun = sun.map(|[az, el, i]| Sun::from_angles(az, el, i));
    let lights = Lights { sky, sun };

    let t1 = Instant::now();
    let film = match args.aov {
        Some(Aov::Albedo) => {
            let bg = matches!(args.aov_background, AovBackground::Sky).then_some(&lights);
            pool.install(|| {
                sdf_view::render_albedo_samples(
                    &scene,
                    &camera,
                    albedo,
                    bg,
                    settings.spp,
                    settings.seed,
                )
            })
        }
        None => {
            let bar = if args.quiet {
                indicatif::ProgressBar::hidden()
            } else {
                indicatif::ProgressBar::new(height as u64)
            };
            let tick = || bar.inc(1);
            let film = pool.install(|| {
                sdf_view::render(&scene, &camera, &lights, albedo, &settings, Some(&tick))
            });
            bar.finish_and_clear();
            film
        }
    };
    let render_time = t1.elapsed();
    // The albedo AOV is reflectance, not radiance: never tone-mapped or exposed.
    let (tm, ex) = if args.aov.is_some() {
        (Tonemap::Clamp, 1.0)
    } else {
        (tonemap, exposure)
    };
    let mut set = OutputSet::new("sdf-view");
    film.write(&mut set, &output, tm, ex)?;
    set.commit()?;
    if !args.quiet {
        eprintln!(
            "sdf-view: {} triangles, load+BVH {:.0} ms (BVH {:.1} ms), render {:.2} s ({} spp, {} threads){} -> {}",
            scene.model.triangles.len(),
            load_time.as_secs_f64() * 1e3,
            scene.build_time.as_secs_f64() * 1e3,
            render_time.as_secs_f64(),
            settings.spp,
            pool.current_num_threads(),
            if reference.is_some() {
                ", reference pattern"
            } else {
                ""
            },
            output.display()
        );
        if film.non_finite_samples > 0 {
            eprintln!(
                "sdf-view: warning: {} non-finite samples dropped",
                film.non_finite_samples
            );
        }
    }
    Ok(())
}
