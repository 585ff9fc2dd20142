//! `sdf-bake`: the command-line front end. Parses arguments, builds textures through
//! `sdf-core`, and writes files; all the method lives in the library crates.

mod load;
mod output;
mod preview;
mod raster;

use anyhow::{Context, Result, bail};
use clap::Parser;
use sdf_core::{BuildOptions, Evaluator, Preset};
use std::path::PathBuf;
use std::time::Instant;

/// Largest texture side accepted.
const MAX_SIZE: usize = 16384;

/// Most surface points accepted (about two minutes of relaxation on two cores).
const MAX_POINTS: usize = 1_000_000;

#[derive(Parser, Debug)]
#[command(
    name = "sdf-bake",
    version,
    about = "Smooth signed distance field textures (after Choy 2016)"
)]
struct Args {
    /// The model (.obj, .gltf, .glb) to put the pattern on.
    model: Option<PathBuf>,
    /// Render a flat texture over the unit square instead of using a model.
    #[arg(long)]
    flat: bool,
    /// Number of points on the surface (default: from the preset's spacing and the model's size).
    #[arg(long)]
    points: Option<usize>,
    /// Write the surface graph (positions, label and region per point, faces) as PLY.
    #[arg(long, value_name = "OUT.ply")]
    dump_graph: Option<PathBuf>,
    /// Write a quick shaded view of the pattern on the model (evaluated directly, no UVs).
    #[arg(long, value_name = "OUT.png")]
    preview: Option<PathBuf>,
    /// Camera azimuth for --preview, in degrees.
    #[arg(long, default_value_t = 35.0)]
    azimuth: f32,
    /// Camera elevation for --preview, in degrees.
    #[arg(long, default_value_t = 20.0)]
    elevation: f32,
    /// Bake the pattern into the model's own UV layout and write it as an sRGB PNG.
    #[arg(long, value_name = "OUT.png")]
    texture: Option<PathBuf>,
    /// Preset name (see --list-presets) or path to a preset TOML file.
    #[arg(long, short = 'p', default_value = "giraffe")]
    preset: String,
    /// Texture width and height in pixels.
    #[arg(long, default_value_t = 1024)]
    size: usize,
    /// Output PNG (sRGB).
    #[arg(long, short = 'o')]
    output: Option<PathBuf>,
    /// Also write an EXR: linear colour plus field, region, label and weight channels.
    #[arg(long)]
    exr: Option<PathBuf>,
    /// Random seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Make the texture tile seamlessly.
    #[arg(long)]
    tileable: bool,
    /// Override a preset parameter, e.g. `--set labels.p=0.3` (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Field evaluator: fast (windowed, local) or naive (reference: every segment).
    #[arg(long, value_enum, default_value_t = EvaluatorArg::Fast)]
    evaluator: EvaluatorArg,
    /// List the built-in presets, one per line, name first.
    #[arg(long)]
    list_presets: bool,
    /// Print timings and sizes.
    #[arg(long)]
    stats: bool,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug)]
enum EvaluatorArg {
    Fast,
    Naive,
}

fn main() {
    let args = Args::parse();
    if let Err(e) = run(args) {
        eprintln!("sdf-bake: error: {e:#}");
        std::process::exit(1);
    }
}

fn run(args: Args) -> Result<()> {
    if args.list_presets {
        for (name, _) in sdf_core::preset::BUILTIN {
            let p = Preset::builtin(name)?;
            println!("{name}\t{}", p.description());
        }
        return Ok(());
    }
    if !args.flat {
        return run_model(&args);
    }
    if args.model.is_some() {
        bail!("--flat renders without a model: drop the model path or --flat");
    }
    check_size(args.size)?;
    let preset = load_preset(&args)?;
    let output = args
        .output
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("{}.png", preset.name())));
    let evaluator = match args.evaluator {
        EvaluatorArg::Fast => Evaluator::Fast,
        EvaluatorArg::Naive => Evaluator::Naive,
    };

    let t0 = Instant::now();
    let texture = preset.build_flat(&BuildOptions {
        seed: args.seed,
        tileable: args.tileable,
    })?;
    let t_build = t0.elapsed();

    let n = args.size;
    let bar = indicatif::ProgressBar::new(n as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} rows ({eta})")
            .expect("valid template")
            .progress_chars("=> "),
    );
    bar.set_message(format!("rendering {}", preset.name()));
    let tick = |rows: usize| bar.inc(rows as u64);
    let t1 = Instant::now();
    let (rgb, exr) = if args.exr.is_some() {
        let samples = texture.render(n, n, evaluator, Some(&tick), |s| *s);
        let rgb: Vec<[u8; 3]> = samples.iter().map(|s| encode_srgb(s.colour)).collect();
        (rgb, Some(samples))
    } else {
        (
            texture.render(n, n, evaluator, Some(&tick), |s| encode_srgb(s.colour)),
            None,
        )
    };
    bar.finish_and_clear();
    let t_render = t1.elapsed();

    output::write_png(&output, n, n, &rgb)?;
    if let (Some(path), Some(samples)) = (&args.exr, exr) {
        let channel =
            |f: &dyn Fn(&sdf_core::Sample) -> f32| samples.iter().map(f).collect::<Vec<f32>>();
        let id = |x: u32| if x == u32::MAX { -1.0 } else { x as f32 };
        output::write_exr(
            path,
            n,
            n,
            vec![
                ("R", channel(&|s| s.colour[0])),
                ("G", channel(&|s| s.colour[1])),
                ("B", channel(&|s| s.colour[2])),
                ("field", channel(&|s| s.field.clamp(-1.0e4, 1.0e4))),
                ("region", channel(&|s| id(s.region))),
                ("label", channel(&|s| id(s.label))),
                ("weight", channel(&|s| s.weight)),
            ],
        )?;
    }
    if args.stats {
        let tex = texture.texture();
        let (entries, refs) = tex.regions().index_size();
        eprintln!(
            "points {}  faces {}  regions {}  primitives {}  face entries {entries}  primitive refs {refs}",
            tex.mesh().num_vertices(),
            tex.mesh().num_faces(),
            tex.regions().regions().len(),
            tex.regions().primitives().len(),
        );
        eprintln!(
            "build {:.1} ms  render {:.1} ms",
            t_build.as_secs_f64() * 1e3,
            t_render.as_secs_f64() * 1e3
        );
    }
    Ok(())
}

/// `--size` must be a usable texture side.
fn check_size(size: usize) -> Result<()> {
    if size == 0 || size > MAX_SIZE {
        bail!("--size {size} is out of range (1 to {MAX_SIZE})");
    }
    Ok(())
}

/// The preset named by `--preset`, with every `--set` applied.
fn load_preset(args: &Args) -> Result<Preset> {
    let mut preset = Preset::load(&args.preset)?;
    for kv in &args.set {
        let (key, value) = kv
            .split_once('=')
            .with_context(|| format!("--set `{kv}` should be KEY=VALUE"))?;
        preset.set(key.trim(), value.trim())?;
    }
    Ok(preset)
}

/// Puts the preset on a model's surface: load, weld, relax, graph, label.
fn run_model(args: &Args) -> Result<()> {
    let Some(path) = &args.model else {
        bail!("give a model file (.obj, .gltf, .glb), or --flat for a flat texture");
    };
    let preset = load_preset(args)?;
    let spec = preset.spec()?;
    if args.points == Some(0) || args.points.is_some_and(|n| n > MAX_POINTS) {
        bail!("--points must be between 1 and {MAX_POINTS}");
    }
    if args.texture.is_some() || args.preview.is_some() {
        check_size(args.size)?;
    }
    let t0 = Instant::now();
    let model = load::load(path)?;
    for w in &model.warnings {
        eprintln!("sdf-bake: warning: {}: {w}", path.display());
    }
    let mesh = sdf_surface::TriMesh::new(&model.positions, &model.triangles)
        .with_context(|| format!("{}: unusable mesh", path.display()))?;
    let t_load = t0.elapsed();
    let t1 = Instant::now();
    let surface = sdf_surface::SurfaceTexture::build(
        &mesh,
        &spec,
        &sdf_surface::SurfaceOptions {
            seed: args.seed,
            points: args.points,
        },
    )
    .with_context(|| {
        format!(
            "cannot put preset `{}` on {}",
            preset.name(),
            path.display()
        )
    })?;
    let t_surface = t1.elapsed();
    if args.stats {
        let report = mesh.report();
        eprintln!("mesh: {report}");
        let relax = surface.relaxation();
        let quality = sdf_surface::quality(&mesh, &relax.points)?;
        eprintln!(
            "points: {} in {} iterations{}",
            relax.points.len(),
            relax.iterations,
            if relax.converged {
                ""
            } else {
                " (not converged)"
            }
        );
        eprintln!("quality: {quality}");
        eprintln!("graph: {}", surface.graph().stats());
        eprintln!(
            "regions: {}; load {:.0} ms, points + graph + regions {:.0} ms",
            surface.texture().regions().regions().len(),
            t_load.as_secs_f64() * 1e3,
            t_surface.as_secs_f64() * 1e3
        );
    }
    if args.dump_graph.is_none() && args.texture.is_none() && args.preview.is_none() && !args.stats
    {
        bail!(
            "nothing to write: give --texture OUT.png, --preview OUT.png, --dump-graph OUT.ply or --stats (glTF output is not available yet)"
        );
    }
    // Compute everything first, write afterwards: a failure leaves no file behind.
    let baked = match &args.texture {
        Some(_) => {
            let t2 = Instant::now();
            let image = bake_texture(&model, &mesh, &surface, args.size)
                .with_context(|| format!("cannot bake {}", path.display()))?;
            if args.stats {
                eprintln!(
                    "bake {}² in {:.0} ms",
                    args.size,
                    t2.elapsed().as_secs_f64() * 1e3
                );
            }
            Some(image)
        }
        None => None,
    };
    let preview_size = args.size.min(4096);
    let shaded = args
        .preview
        .as_ref()
        .map(|_| preview::render(&mesh, &surface, preview_size, args.azimuth, args.elevation));
    if let Some(out) = &args.dump_graph {
        let tex = surface.texture();
        let graph = surface.graph().mesh();
        let labels = &tex.labels().label;
        let regions: Vec<u32> = (0..graph.num_vertices() as u32)
            .map(|v| tex.regions().group_of(v))
            .collect();
        output::write_graph_ply(out, graph.positions(), labels, &regions, graph.faces())?;
    }
    if let (Some(out), Some(image)) = (&args.texture, &baked) {
        output::write_png(out, args.size, args.size, image)?;
    }
    if let (Some(out), Some(image)) = (&args.preview, &shaded) {
        output::write_png(out, preview_size, preview_size, image)?;
    }
    Ok(())
}

/// Bakes the surface texture into the model's UV layout: every texel a triangle covers or
/// touches samples the pattern at its surface point; gutters are then dilated.
fn bake_texture(
    model: &load::Model,
    mesh: &sdf_surface::TriMesh,
    surface: &sdf_surface::SurfaceTexture,
    size: usize,
) -> Result<Vec<[u8; 3]>> {
    use rayon::prelude::*;
    let Some(uvs) = &model.uvs else {
        bail!(
            "the model has no texture coordinates, and generating a UV atlas is not available yet"
        );
    };
    let inside = |lo: f32, hi: f32| {
        move |uv: &&glam::Vec2| (lo..=hi).contains(&uv.x) && (lo..=hi).contains(&uv.y)
    };
    let far = uvs.len() - uvs.iter().filter(inside(-0.1, 1.1)).count();
    let near = uvs.len() - uvs.iter().filter(inside(-1e-4, 1.0001)).count();
    if far > 0 {
        bail!(
            "{far} texture coordinates lie well outside [0, 1]: a repeating layout cannot hold a unique texture"
        );
    }
    if near > 0 {
        eprintln!(
            "sdf-bake: warning: {near} texture coordinates lie slightly outside [0, 1]; what falls outside the image is not baked"
        );
    }
    // Charts that overlap or mirror each other would show one texel at two surface points.
    let layout = raster::check_layout(uvs, &model.triangles);
    if layout.overlap > 0.02 {
        bail!(
            "the UV layout overlaps itself ({:.0} % of its texels are shared by several triangles) and cannot hold a unique texture; generating an atlas is not available yet",
            100.0 * layout.overlap
        );
    }
    if layout.mirrored > 0.02 {
        // Mirrored or folded charts (the winding flips): such layouts come from symmetric
        // reuse or broken parameterisations and give stretched, doubled patterns.
        bail!(
            "the UV layout has mirrored or folded charts ({:.0} % of its area) and cannot hold a unique texture; generating an atlas is not available yet",
            100.0 * layout.mirrored
        );
    }
    // File triangle → welded triangle (degenerate ones were dropped and stay unbaked).
    let mut welded_of = vec![u32::MAX; model.triangles.len()];
    for (w, &o) in mesh.triangle_to_original().iter().enumerate() {
        welded_of[o as usize] = w as u32;
    }
    let buckets = raster::bucket_triangles(uvs, &model.triangles, size);
    let mut colours = vec![[0u8; 3]; size * size];
    let mut covered = vec![false; size * size];
    for (band, candidates) in buckets.iter().enumerate() {
        let y0 = band * raster::BAND;
        let rows = raster::BAND.min(size - y0);
        let hits = raster::rasterize_band(uvs, &model.triangles, candidates, size, y0, rows);
        let texels: Vec<Option<[u8; 3]>> = hits
            .par_iter()
            .map(|hit| {
                let hit = (*hit)?;
                let t = welded_of[hit.triangle as usize];
                if t == u32::MAX {
                    return None;
                }
                surface.evaluate(t, hit.bary).map(|s| encode_srgb(s.colour))
            })
            .collect();
        for (i, c) in texels.into_iter().enumerate() {
            if let Some(c) = c {
                colours[y0 * size + i] = c;
                covered[y0 * size + i] = true;
            }
        }
    }
    if !covered.iter().any(|&c| c) {
        bail!("no texel is covered: the UV layout is empty or degenerate");
    }
    // Gutters: dilate until the charts meet, so bilinear and mipmapped lookups never mix in
    // anything but the chart's own colours.
    raster::dilate(&mut colours, &mut covered, size, usize::MAX);
    Ok(colours)
}

fn encode_srgb(c: [f32; 3]) -> [u8; 3] {
    c.map(sdf_core::encode_srgb8)
}
