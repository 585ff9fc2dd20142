//! `sdf-bake`: the command-line front end. Parses arguments, builds textures through
//! `sdf-core`, and writes files; all the method lives in the library crates.

use sdf_bake::maps::{self, MapKind, MapSet};
use sdf_bake::{bake, export, load, output, preview, raster};

mod batch;

use anyhow::{Context, Result, bail};
use clap::Parser;
use glam::Vec2;
use rayon::prelude::*;
use sdf_core::{BuildOptions, Evaluator, Preset};
use sdf_io::{Access, OutputSet, Planned};
// Smallest `--spacing` accepted: about 1.2 million points (the surface's own limit).
use sdf_surface::MIN_SPACING;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Largest texture side accepted.
const MAX_SIZE: usize = 16384;

// Most surface points accepted (about two minutes of relaxation on two cores): what a
// texture state may hold.
use sdf_surface::state::MAX_POINTS;

#[derive(Parser, Debug)]
#[command(
    name = "sdf-bake",
    version,
    about = "Smooth signed distance field textures (after Choy 2016)"
)]
struct Args {
    /// The model (.obj, .gltf, .glb) to put the pattern on, or `builtin:pebble`,
    /// `builtin:sphere`, `builtin:torus` (generated, no file needed).
    model: Option<PathBuf>,
    /// Render a flat texture over the unit square instead of using a model.
    #[arg(long)]
    flat: bool,
    /// Number of points on the surface (default: from the preset's spacing and the model's size).
    #[arg(long, conflicts_with_all = ["spacing", "flat"])]
    points: Option<usize>,
    /// Point spacing on the surface, in units of the square root of its area (default: the
    /// preset's).
    #[arg(long, conflicts_with = "flat")]
    spacing: Option<f32>,
    /// Texture coordinates: keep the model's when they can hold a unique texture, else
    /// generate an atlas (auto); always keep them; always generate.
    #[arg(long, value_enum, default_value_t = UvMode::Auto, conflicts_with = "flat")]
    uv: UvMode,
    /// Samples per texel or pixel (supersampling, antialiased edges; 1 samples the centre).
    #[arg(long, default_value_t = 1)]
    samples: usize,
    /// Maps to write, comma-separated: basecolor, height, normal, roughness, metallic, id
    /// [default: basecolor,normal,roughness,metallic on a model, basecolor with --flat].
    /// The base colour is always written (the glTF's baseColorTexture, or -o with --flat);
    /// on a model normal, roughness and metallic go into the glTF material (roughness and
    /// metallic together as metallicRoughnessTexture, G and B), height (16-bit) and id as
    /// OUT_height.png and OUT_id.png beside the output; with --flat each is OUT_<map>.png.
    #[arg(long, value_name = "LIST")]
    maps: Option<String>,
    /// Write the surface graph (positions, label and region per point, faces) as PLY.
    #[arg(long, value_name = "OUT.ply", conflicts_with = "flat")]
    dump_graph: Option<PathBuf>,
    /// Write a quick shaded view of the pattern on the model (evaluated directly, no UVs).
    #[arg(long, value_name = "OUT.png", conflicts_with = "flat")]
    preview: Option<PathBuf>,
    /// Camera azimuth for --preview, in degrees.
    #[arg(long, default_value_t = 35.0, requires = "preview")]
    azimuth: f32,
    /// Camera elevation for --preview, in degrees.
    #[arg(long, default_value_t = 20.0, requires = "preview")]
    elevation: f32,
    /// Also write the baked texture as an sRGB PNG.
    #[arg(long, value_name = "OUT.png", conflicts_with = "flat")]
    texture: Option<PathBuf>,
    /// Preset name (see --list-presets) or path to a preset TOML file.
    #[arg(long, short = 'p', default_value = "giraffe")]
    preset: String,
    /// Texture width and height in pixels [default: 2048 on a model, 1024 with --flat].
    #[arg(long)]
    size: Option<usize>,
    /// Output: the textured model (.glb or .gltf) [default: <model stem>_<preset>.glb], or the
    /// PNG with --flat [default: <preset>.png].
    #[arg(long, short = 'o')]
    output: Option<PathBuf>,
    /// Also write an EXR: linear colour plus field, region and label channels (and a
    /// coverage mask for models).
    #[arg(long, value_name = "OUT.exr")]
    exr: Option<PathBuf>,
    /// Random seed.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Make the flat texture tile seamlessly (with --flat).
    #[arg(long)]
    tileable: bool,
    /// Override a preset parameter by its TOML path, e.g. `--set labels.site-spacing=0.2`
    /// (repeatable).
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// Field evaluator for --flat: fast (windowed, local) or naive (reference: every segment)
    /// [default: fast].
    #[arg(long, value_enum)]
    evaluator: Option<EvaluatorArg>,
    /// List the built-in presets, one per line, name first.
    #[arg(long)]
    list_presets: bool,
    /// Print the preset (--preset, with every --set applied) as TOML, to start your own.
    #[arg(long)]
    print_preset: bool,
    /// Print more figures: mesh, point quality, graph.
    #[arg(long)]
    stats: bool,
    /// Let model and preset files name files outside their own folder (absolute paths,
    /// `file:` URLs, `..`): only for files you trust.
    #[arg(long)]
    allow_outside_paths: bool,
    /// No progress bars or summary (warnings and errors still go to stderr).
    #[arg(long, short = 'q')]
    quiet: bool,
    /// Print the summary as one JSON object on stdout (inputs, outputs, figures, stage
    /// times), as `sdf-bake batch` records it.
    #[arg(long)]
    json: bool,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq)]
enum UvMode {
    Auto,
    Keep,
    Generate,
}

#[derive(clap::ValueEnum, Clone, Copy, Debug)]
enum EvaluatorArg {
    Fast,
    Naive,
}

fn main() {
    // `sdf-bake batch MANIFEST.toml`: many bakes (see batch.rs).
    let argv: Vec<String> = std::env::args().collect();
    if argv.get(1).map(String::as_str) == Some("batch") {
        sdf_io::clean_up_on_interrupt("sdf-bake");
        match batch::main(&argv[2..]) {
            Ok(code) => std::process::exit(code),
            Err(e) => {
                eprintln!(
                    "sdf-bake: error: {}",
                    sdf_core::report::one_line(e.as_ref())
                );
                std::process::exit(2);
            }
        }
    }
    let args = Args::parse();
    flat_only(&args);
    sdf_io::clean_up_on_interrupt("sdf-bake");
    if let Err(e) = run(args) {
        eprintln!(
            "sdf-bake: error: {}",
            sdf_core::report::one_line(e.as_ref())
        );
        std::process::exit(1);
    }
}

/// Options that only make sense for flat textures, refused on a model with a usage error
/// that says why (clap's own `requires` would only say "--flat was not provided").
fn flat_only(args: &Args) {
    if args.flat {
        return;
    }
    let why = if args.tileable {
        "--tileable makes a flat texture tile: it needs --flat (a texture baked onto a model follows its surface, which has no borders)"
    } else if args.evaluator.is_some() {
        "--evaluator chooses the evaluator of flat textures: it needs --flat"
    } else {
        return;
    };
    use clap::CommandFactory;
    Args::command()
        .error(clap::error::ErrorKind::ArgumentConflict, why)
        .exit();
}

/// The maps asked for (`--maps`, else the mode's default), base colour always among them.
fn map_set(args: &Args) -> Result<MapSet> {
    let default = if args.flat {
        "basecolor"
    } else {
        MapSet::DEFAULT
    };
    MapSet::parse(&format!(
        "basecolor,{}",
        args.maps.as_deref().unwrap_or(default)
    ))
}

/// `OUT_<map>.png` beside `output`.
fn map_path(output: &Path, kind: MapKind) -> PathBuf {
    let stem = output
        .file_stem()
        .map_or("texture".into(), |s| s.to_string_lossy().into_owned());
    output.with_file_name(format!("{stem}_{}.png", kind.name()))
}

fn run(args: Args) -> Result<()> {
    let maps = map_set(&args)?;
    if args.samples == 0 || args.samples > 64 {
        bail!("--samples must be between 1 and 64");
    }
    if args.list_presets {
        for (name, _) in sdf_core::preset::BUILTIN {
            let p = Preset::builtin(name)?;
            println!("{name}\t{}", p.description());
        }
        return Ok(());
    }
    if args.print_preset {
        print!("{}", load_preset(&args)?.to_toml());
        return Ok(());
    }
    if !args.flat {
        return run_model(&args, &maps);
    }
    if args.model.is_some() {
        bail!("--flat renders without a model: drop the model path or --flat");
    }
    let size = args.size.unwrap_or(1024);
    check_size(size)?;
    let preset = load_preset(&args)?;
    let output = args
        .output
        .clone()
        .unwrap_or_else(|| PathBuf::from(format!("{}.png", preset.name())));
    let mut planned = vec![Planned {
        option: "-o",
        path: output.clone(),
        extensions: &["png"],
    }];
    for &kind in maps.kinds() {
        if kind != MapKind::BaseColor {
            planned.push(Planned {
                option: "--maps",
                path: map_path(&output, kind),
                extensions: &["png"],
            });
        }
    }
    if let Some(exr) = &args.exr {
        planned.push(Planned {
            option: "--exr",
            path: exr.clone(),
            extensions: &["exr"],
        });
    }
    let preset_file = Path::new(&args.preset);
    let inputs: Vec<&Path> = preset_file
        .is_file()
        .then_some(preset_file)
        .into_iter()
        .collect();
    OutputSet::check(&planned, &inputs)?;
    let evaluator = match args.evaluator.unwrap_or(EvaluatorArg::Fast) {
        EvaluatorArg::Fast => Evaluator::Fast,
        EvaluatorArg::Naive => Evaluator::Naive,
    };

    let t0 = Instant::now();
    let texture = preset.build_flat(&BuildOptions {
        seed: args.seed,
        tileable: args.tileable,
    })?;
    let t_build = t0.elapsed();

    let n = size;
    let bar = indicatif::ProgressBar::new(n as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} rows ({eta})")
            .expect("valid template")
            .progress_chars("=> "),
    );
    bar.set_message(format!("rendering {}", preset.name()));
    let tick = |rows: usize| bar.inc(rows as u64);
    let t1 = Instant::now();
    let more = args.exr.is_some() || maps.kinds().len() > 1;
    let (rgb, exr) = if more || args.samples > 1 {
        let samples = if args.samples > 1 {
            render_supersampled(&texture, n, args.samples, evaluator, &tick)
        } else {
            texture.render(n, n, evaluator, Some(&tick), |s| *s)
        };
        let rgb: Vec<[u8; 3]> = samples.iter().map(|s| encode_srgb(s.colour)).collect();
        (rgb, Some(samples))
    } else {
        (
            texture.render(n, n, evaluator, Some(&tick), |s| encode_srgb(s.colour)),
            None,
        )
    };
    let normals =
        (args.exr.is_some() || maps.has(MapKind::Normal)).then(|| flat_normals(&texture, n));
    bar.finish_and_clear();
    let t_render = t1.elapsed();

    let mut set = OutputSet::new("sdf-bake");
    output::write_png(&mut set, &output, n, n, &rgb)?;
    if let Some(samples) = &exr {
        write_flat_maps(&mut set, &output, &maps, n, samples, normals.as_deref())?;
    }
    if let (Some(path), Some(samples)) = (&args.exr, exr) {
        let channel =
            |f: &dyn Fn(&sdf_core::Sample) -> f32| samples.iter().map(f).collect::<Vec<f32>>();
        let id = |x: u32| if x == u32::MAX { -1.0 } else { x as f32 };
        output::write_exr(
            &mut set,
            path,
            n,
            n,
            vec![
                ("R", channel(&|s| s.colour[0])),
                ("G", channel(&|s| s.colour[1])),
                ("B", channel(&|s| s.colour[2])),
                ("field", channel(&|s| s.field)),
                ("region", channel(&|s| id(s.region))),
                ("label", channel(&|s| id(s.label))),
                ("weight", channel(&|s| s.weight)),
                ("height", channel(&|s| s.height)),
                ("roughness", channel(&|s| s.roughness)),
                ("metallic", channel(&|s| s.metallic)),
                ("normal.X", normal_channel(normals.as_deref(), 0)),
                ("normal.Y", normal_channel(normals.as_deref(), 1)),
                ("normal.Z", normal_channel(normals.as_deref(), 2)),
            ],
        )?;
    }
    set.commit()?;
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

/// One coordinate of every flat normal (`(0, 0, 1)` where none were computed).
fn normal_channel(normals: Option<&[[f32; 3]]>, k: usize) -> Vec<f32> {
    normals.map_or_else(Vec::new, |n| n.iter().map(|v| v[k]).collect())
}

/// A flat texture averaged over `samples` points per pixel (a centred Hammersley set, as
/// the model bake's texels), rows in parallel: edges antialiased.
fn render_supersampled(
    texture: &sdf_core::FlatTexture,
    n: usize,
    samples: usize,
    evaluator: Evaluator,
    tick: &(dyn Fn(usize) + Sync),
) -> Vec<sdf_core::Sample> {
    let offsets = bake::sample_offsets(samples);
    let mut out = vec![sdf_core::Sample::default(); n * n];
    out.par_chunks_mut(n).enumerate().for_each(|(y, row)| {
        for (x, px) in row.iter_mut().enumerate() {
            let mut acc = sdf_core::Sample::default();
            for (k, o) in offsets.iter().enumerate() {
                let p = Vec2::new((x as f32 + o.x) / n as f32, (y as f32 + o.y) / n as f32);
                let s = texture.evaluate(p, evaluator);
                if k == 0 {
                    acc = s;
                    continue;
                }
                for c in 0..3 {
                    acc.colour[c] += s.colour[c];
                }
                acc.height += s.height;
                acc.roughness += s.roughness;
                acc.metallic += s.metallic;
            }
            let k = offsets.len() as f32;
            acc.colour = acc.colour.map(|c| c / k);
            acc.height /= k;
            acc.roughness /= k;
            acc.metallic /= k;
            *px = acc;
        }
        tick(1);
    });
    out
}

/// Tangent-space normals of a flat texture at pixel centres, from the analytic height
/// gradient: +X right, +Y up the image (glTF's convention), `z` toward the viewer.
fn flat_normals(texture: &sdf_core::FlatTexture, n: usize) -> Vec<[f32; 3]> {
    let depth = texture.texture().params().maps.depth;
    let mut out = vec![[0.0f32, 0.0, 1.0]; n * n];
    out.par_chunks_mut(n).enumerate().for_each(|(y, row)| {
        for (x, px) in row.iter_mut().enumerate() {
            let p = Vec2::new((x as f32 + 0.5) / n as f32, (y as f32 + 0.5) / n as f32);
            let p = if texture.is_periodic() {
                p - p.floor()
            } else {
                p
            };
            if let Some(face) = texture.locate(p) {
                let (_, g) = texture.texture().height_gradient(p, face);
                // Texture y points down the image, tangent-space Y up.
                let v = glam::Vec3::new(-depth * g[0], depth * g[1], 1.0).normalize();
                *px = v.to_array();
            }
        }
    });
    out
}

/// A flat texture's maps beyond the base colour, as `OUT_<map>.png`.
fn write_flat_maps(
    set: &mut OutputSet,
    output: &Path,
    maps: &MapSet,
    n: usize,
    samples: &[sdf_core::Sample],
    normals: Option<&[[f32; 3]]>,
) -> Result<()> {
    for &kind in maps.kinds() {
        let bytes = match kind {
            MapKind::BaseColor => continue,
            MapKind::Height => {
                let h: Vec<u16> = samples
                    .iter()
                    .map(|s| maps::encode_unit16(s.height))
                    .collect();
                maps::encode_png16(n, n, &h)?
            }
            MapKind::Roughness | MapKind::Metallic => {
                let v: Vec<u8> = samples
                    .iter()
                    .map(|s| {
                        maps::encode_unit8(if kind == MapKind::Roughness {
                            s.roughness
                        } else {
                            s.metallic
                        })
                    })
                    .collect();
                maps::encode_png8(n, n, &v)?
            }
            MapKind::Normal => {
                let v: Vec<[u8; 3]> = normals
                    .expect("normals computed when asked for")
                    .iter()
                    .map(|&v| maps::encode_normal(v))
                    .collect();
                output::encode_png(n, n, &v)?
            }
            MapKind::Id => {
                let v: Vec<[u8; 3]> = samples.iter().map(|s| maps::id_colour(s.label)).collect();
                output::encode_png(n, n, &v)?
            }
        };
        set.write(&map_path(output, kind), |f| {
            std::io::Write::write_all(f, &bytes)
        })?;
    }
    Ok(())
}

/// Every file a model bake writes: the model (with its `.bin` and images beside a `.gltf`),
/// its texture-state file, the maps outside the glTF and the optional extras.
fn planned_model_outputs(args: &Args, maps: &MapSet, output: &Path) -> Vec<Planned<'static>> {
    let plan = |option, path: PathBuf, extensions| Planned {
        option,
        path,
        extensions,
    };
    let mut planned = vec![plan("-o", output.to_path_buf(), &["glb", "gltf"][..])];
    let is_gltf = output
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("gltf"));
    if is_gltf {
        // export::write_gltf names these after the model's stem.
        planned.push(plan("-o", output.with_extension("bin"), &["bin"]));
        let [base, normal, mr] = export::image_names(output);
        planned.push(plan("-o", base, &["png"]));
        if maps.has(MapKind::Normal) {
            planned.push(plan("--maps", normal, &["png"]));
        }
        if maps.metallic_roughness() {
            planned.push(plan("--maps", mr, &["png"]));
        }
    }
    for kind in [MapKind::Height, MapKind::Id] {
        if maps.has(kind) {
            planned.push(plan("--maps", map_path(output, kind), &["png"]));
        }
    }
    planned.push(plan("-o", output.with_extension("sdfstate"), &["sdfstate"]));
    let extras = [
        ("--texture", &args.texture, &["png"][..]),
        ("--exr", &args.exr, &["exr"]),
        ("--preview", &args.preview, &["png"]),
        ("--dump-graph", &args.dump_graph, &["ply"]),
    ];
    for (option, path, extensions) in extras {
        if let Some(path) = path {
            planned.push(plan(option, path.clone(), extensions));
        }
    }
    planned
}

/// Measured cost of relaxation plus graph per point (docs/PERF.md, two cores), for the
/// estimate shown on long bakes. (A generated atlas can add more: its time depends on the
/// mesh's shape, not only its size, so it is not estimated.)
const SECONDS_PER_POINT: f64 = 1.2e-4;

/// ` (N points: about T s)` when the surface stage will take more than a few seconds, so a
/// long run at the accepted limits says so instead of looking stuck.
fn slow_warning(args: &Args, preset_spacing: f32) -> String {
    // Lengths are in units of √area: the area is 1.
    let points = args.points.unwrap_or_else(|| {
        sdf_surface::hexagonal_count(1.0, args.spacing.unwrap_or(preset_spacing) as f64)
    });
    let seconds = points as f64 * SECONDS_PER_POINT;
    if seconds < 5.0 {
        return String::new();
    }
    format!(" ({points} points: about {seconds:.0} s)")
}

/// What model and preset files may name.
fn access(args: &Args) -> Access {
    if args.allow_outside_paths {
        Access::Anywhere
    } else {
        Access::Confined
    }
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
    let mut preset = Preset::load(&args.preset, access(args))?;
    for kv in &args.set {
        let (key, value) = kv
            .split_once('=')
            .with_context(|| format!("--set `{kv}` should be KEY=VALUE"))?;
        preset.set(key.trim(), value.trim())?;
    }
    Ok(preset)
}

/// Bakes the preset onto a model: load, weld, relax, graph, label, lay out UVs, bake, write
/// the textured model, its texture-state file and whatever else was asked for.
fn run_model(args: &Args, maps: &MapSet) -> Result<()> {
    let Some(path) = &args.model else {
        bail!("give a model file (.obj, .gltf, .glb), or --flat for a flat texture");
    };
    let preset = load_preset(args)?;
    let spec = preset.spec()?;
    if args.points == Some(0) || args.points.is_some_and(|n| n > MAX_POINTS) {
        bail!("--points must be between 1 and {MAX_POINTS}");
    }
    if let Some(s) = args.spacing
        && !(s.is_finite() && (MIN_SPACING..=0.5).contains(&s))
    {
        bail!(
            "--spacing {s} is out of range ({MIN_SPACING} to 0.5, in units of the square root of the surface area)"
        );
    }
    if !(args.azimuth.is_finite() && args.elevation.is_finite()) {
        bail!("--azimuth and --elevation must be finite numbers of degrees");
    }
    let size = args.size.unwrap_or(2048);
    check_size(size)?;
    let output = match &args.output {
        Some(o) => o.clone(),
        None => {
            let stem = path
                .file_stem()
                .map_or("model".into(), |s| s.to_string_lossy().into_owned());
            let stem = stem.strip_prefix("builtin:").unwrap_or(&stem);
            PathBuf::from(format!("{stem}_{}.glb", preset.name()))
        }
    };
    let planned = planned_model_outputs(args, maps, &output);
    let preset_file = Path::new(&args.preset);
    let inputs: Vec<&Path> = [path.as_path(), preset_file]
        .into_iter()
        .filter(|p| p.is_file())
        .collect();
    OutputSet::check(&planned, &inputs)?;
    let progress = Progress::new(args.quiet);
    let started = Instant::now();
    let mut stages = Vec::new();

    let t = Instant::now();
    let spinner = progress.spinner(format!("loading {}", path.display()));
    let model = load::load(path, access(args))?;
    // The files the model named are known only now (a .gltf's buffers and images).
    let read: Vec<&Path> = model.files.iter().map(PathBuf::as_path).collect();
    OutputSet::refuse_inputs(&planned, &read)?;
    let mesh = sdf_surface::TriMesh::new(&model.positions, &model.triangles)
        .with_context(|| format!("{}: unusable mesh", path.display()))?;
    spinner.finish_and_clear();
    for w in &model.warnings {
        progress.warn(&format!("{}: {w}", path.display()));
    }
    stages.push(("load", t.elapsed()));

    let ignored = spec.surface_ignores();
    if !ignored.is_empty() {
        progress.warn(&format!(
            "preset `{}`: on a surface its points are spread evenly, so {} {} no effect",
            preset.name(),
            ignored.join(" and "),
            if ignored.len() == 1 { "has" } else { "have" }
        ));
    }
    let t = Instant::now();
    let generate = needs_atlas(args.uv, &model, &mesh, &progress)?;
    stages.push(("UV check", t.elapsed()));

    // The surface pattern and the atlas need only the model: the atlas is built while the
    // surface graph leaves a core idle.
    let spinner = progress.spinner(format!(
        "putting {} on the surface{}{}",
        preset.name(),
        if generate {
            " and generating a UV atlas"
        } else {
            ""
        },
        slow_warning(args, spec.spacing())
    ));
    let built = sdf_surface::SurfaceTexture::build_alongside(
        &mesh,
        &spec,
        &sdf_surface::SurfaceOptions {
            seed: args.seed,
            points: args.points,
            spacing: args.spacing,
        },
        || {
            generate.then(|| {
                let t = Instant::now();
                generate_atlas(&model, size).map(|atlas| (atlas, t.elapsed()))
            })
        },
    );
    spinner.finish_and_clear();
    let (surface, generated) = built.with_context(|| {
        format!(
            "cannot put preset `{}` on {}",
            preset.name(),
            path.display()
        )
    })?;
    stages.extend(surface.stage_times().iter().copied());
    let layout = match generated.transpose()? {
        Some((atlas, time)) => {
            stages.push(("atlas (alongside)", time));
            ChosenLayout {
                generated: Some(atlas),
            }
        }
        None => ChosenLayout { generated: None },
    };

    let t = Instant::now();
    let (uvs, triangles) = layout.uvs_and_triangles(&model);
    // Layout triangle → welded triangle; degenerate ones were dropped and stay unbaked.
    let on_mesh = |queries: &[(u32, [f32; 3])]| -> (Vec<(u32, [f32; 3])>, Vec<usize>) {
        queries
            .iter()
            .enumerate()
            .filter_map(|(i, &(t, bary))| Some((mesh.from_input(t, bary)?, i)))
            .unzip()
    };
    let evaluate = |queries: &[(u32, [f32; 3])], out: &mut [Option<sdf_core::Sample>]| {
        let (kept, slots) = on_mesh(queries);
        let mut found = vec![None; kept.len()];
        surface.evaluate_many(&kept, &mut found);
        out.fill(None);
        for (i, s) in slots.into_iter().zip(found) {
            out[i] = s;
        }
    };
    // Normal maps: MikkTSpace tangents on the layout's vertices, and per texel the analytic
    // height gradient turned into the tangent frame there.
    let want_normals = maps.has(MapKind::Normal) || args.exr.is_some();
    // Per layout vertex: a model attribute, through the atlas's vertex sources if generated.
    let on_layout = |attribute: &[glam::Vec3]| -> Vec<glam::Vec3> {
        match &layout.generated {
            None => attribute.to_vec(),
            Some(a) => a
                .vertex_source
                .iter()
                .map(|&v| attribute[v as usize])
                .collect(),
        }
    };
    // (normals, tangents) of the layout's vertices, only when a normal map is made.
    let frames = want_normals.then(|| {
        let normals = on_layout(&model.normals);
        let tangents = maps::tangents(&on_layout(&model.positions), &normals, uvs, triangles);
        (normals, tangents)
    });
    let depth = surface.texture().params().maps.depth;
    let normals = |queries: &[(u32, [f32; 3])], out: &mut [[f32; 3]]| {
        let Some((layout_normals, tangents)) = &frames else {
            return;
        };
        let (kept, slots) = on_mesh(queries);
        let mut found = vec![None; kept.len()];
        surface.height_gradients(&kept, &mut found);
        for (i, g) in slots.into_iter().zip(found) {
            let Some((_, g)) = g else { continue };
            let (t, bary) = queries[i];
            let corners = triangles[t as usize];
            let (mut n, mut tan) = (glam::Vec3::ZERO, glam::Vec3::ZERO);
            for (&v, &b) in corners.iter().zip(&bary) {
                n += layout_normals[v as usize] * b;
                let tv = tangents[v as usize];
                tan += glam::Vec3::new(tv[0], tv[1], tv[2]) * b;
            }
            let w = tangents[corners[0] as usize][3];
            out[i] = maps::tangent_space_normal(g * depth, n, tan, w).to_array();
        }
    };
    let bar = progress.bar(size as u64, format!("baking {size}²"));
    let baked = bake::bake(
        uvs,
        triangles,
        size,
        args.samples,
        &evaluate,
        want_normals.then_some(&normals as &bake::Normals),
        &|rows| bar.inc(rows as u64),
    )
    .with_context(|| format!("cannot bake {}", path.display()))?;
    bar.finish_and_clear();
    let srgb: Vec<[u8; 3]> = baked
        .texels
        .par_iter()
        .map(|t| encode_srgb(t.colour))
        .collect();
    stages.push(("bake", t.elapsed()));

    // Everything is computed; now write, all files together or none.
    let t = Instant::now();
    let mut set = OutputSet::new("sdf-bake");
    let png = output::encode_png(size, size, &srgb)?;
    let normal_png = if maps.has(MapKind::Normal) {
        let v: Vec<[u8; 3]> = baked
            .texels
            .par_iter()
            .map(|t| maps::encode_normal(t.normal))
            .collect();
        Some(output::encode_png(size, size, &v)?)
    } else {
        None
    };
    let mr_png = if maps.metallic_roughness() {
        let v: Vec<[u8; 3]> = baked
            .texels
            .par_iter()
            .map(|t| {
                [
                    255,
                    maps::encode_unit8(t.roughness),
                    maps::encode_unit8(t.metallic),
                ]
            })
            .collect();
        Some(output::encode_png(size, size, &v)?)
    } else {
        None
    };
    if maps.has(MapKind::Height) {
        let h: Vec<u16> = baked
            .texels
            .par_iter()
            .map(|t| maps::encode_unit16(t.height))
            .collect();
        let bytes = maps::encode_png16(size, size, &h)?;
        set.write(&map_path(&output, MapKind::Height), |f| {
            std::io::Write::write_all(f, &bytes)
        })?;
    }
    if maps.has(MapKind::Id) {
        let label = |l: f32| if l < 0.0 { u32::MAX } else { l as u32 };
        let v: Vec<[u8; 3]> = baked
            .texels
            .par_iter()
            .map(|t| maps::id_colour(label(t.label)))
            .collect();
        let bytes = output::encode_png(size, size, &v)?;
        set.write(&map_path(&output, MapKind::Id), |f| {
            std::io::Write::write_all(f, &bytes)
        })?;
    }
    if maps.has(MapKind::Normal) {
        warn_replaced_maps(&model, &progress, path);
    }
    let export_layout = match &layout.generated {
        None => export::Layout::Kept,
        Some(a) => export::Layout::Generated {
            uvs: &a.uvs,
            vertex_source: &a.vertex_source,
            triangles: &a.triangles,
        },
    };
    let textures = export::Textures {
        base_colour: Some(&png),
        normal: normal_png.as_deref(),
        metallic_roughness: mr_png.as_deref(),
        tangents: frames
            .as_ref()
            .filter(|_| maps.has(MapKind::Normal))
            .map(|(_, t)| t.as_slice()),
    };
    export::write_gltf(&mut set, &output, &model, &export_layout, &textures)?;
    let state_path = output.with_extension("sdfstate");
    let state = surface.state(&preset).to_bytes();
    set.write(&state_path, |f| std::io::Write::write_all(f, &state))?;
    if let Some(out) = &args.texture {
        set.write(out, |f| std::io::Write::write_all(f, &png))?;
    }
    if let Some(out) = &args.exr {
        output::write_exr_texels(&mut set, out, size, &baked.texels, &baked.coverage)?;
    }
    if let Some(out) = &args.preview {
        let n = size.min(2048);
        let shaded = preview::render(&mesh, &surface, n, args.azimuth, args.elevation);
        output::write_png(&mut set, out, n, n, &shaded)?;
    }
    if let Some(out) = &args.dump_graph {
        let tex = surface.texture();
        let graph = surface.graph().mesh();
        let labels = &tex.labels().label;
        let regions: Vec<u32> = (0..graph.num_vertices() as u32)
            .map(|v| tex.regions().group_of(v))
            .collect();
        output::write_graph_ply(
            &mut set,
            out,
            graph.positions(),
            labels,
            &regions,
            graph.faces(),
        )?;
    }
    set.commit()?;
    stages.push(("write", t.elapsed()));

    if !args.quiet {
        let relax = surface.relaxation();
        let covered = baked.coverage.iter().filter(|&&c| c).count() as f64;
        eprintln!(
            "{} → {} (+ {})",
            path.display(),
            output.display(),
            state_path.display()
        );
        eprintln!(
            "  {} points, {} regions, {} triangles; texture {size}², {} sample{} per texel, {:.0} % of texels covered{}",
            relax.points.len(),
            surface.texture().regions().regions().len(),
            model.triangles.len(),
            args.samples,
            if args.samples == 1 { "" } else { "s" },
            100.0 * covered / (size * size) as f64,
            match &layout.generated {
                Some(a) => format!(
                    "; generated atlas: {} charts, utilisation {:.0} %, stretch {:.3}",
                    a.charts,
                    100.0 * a.utilisation,
                    a.stretch
                ),
                None => "; the model's own UVs".into(),
            }
        );
        // Wall clock: the atlas overlaps the surface stages.
        let total = started.elapsed().as_secs_f64();
        let times: Vec<String> = stages
            .iter()
            .map(|(name, d)| format!("{name} {:.2} s", d.as_secs_f64()))
            .collect();
        eprintln!("  {}; total {total:.2} s", times.join(", "));
    }
    if args.json {
        let relax = surface.relaxation();
        let written: Vec<&Path> = [Some(output.as_path()), Some(state_path.as_path())]
            .into_iter()
            .chain(
                [&args.texture, &args.exr, &args.preview, &args.dump_graph].map(|o| o.as_deref()),
            )
            .flatten()
            .collect();
        let summary = serde_json::json!({
            "model": path,
            "preset": preset.name(),
            "seed": args.seed,
            "inputs": model.files,
            "outputs": written.iter().map(|p| std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf())).collect::<Vec<_>>(),
            "points": relax.points.len(),
            "regions": surface.texture().regions().regions().len(),
            "triangles": model.triangles.len(),
            "size": size,
            "samples": args.samples,
            "coverage": baked.coverage.iter().filter(|&&c| c).count() as f64 / (size * size) as f64,
            "atlas": layout.generated.as_ref().map(|a| serde_json::json!({
                "charts": a.charts, "utilisation": a.utilisation, "stretch": a.stretch,
            })),
            "stages": stages.iter().map(|(n, d)| (n.to_string(), serde_json::json!(d.as_secs_f64()))).collect::<serde_json::Map<_, _>>(),
            "seconds": started.elapsed().as_secs_f64(),
        });
        println!("{summary}");
    }
    if args.stats {
        let quality = sdf_surface::quality(&mesh, &surface.relaxation().points)?;
        eprintln!("mesh: {}", mesh.report());
        if let Some(uvs) = &model.uvs {
            let r = raster::check_layout(uvs, &model.triangles);
            eprintln!(
                "file UVs: {:.1} % of texels overlapped, {:.1} % of the area mirrored, {:.1} % of the surface starved of texels",
                100.0 * r.overlap,
                100.0 * r.mirrored,
                100.0 * raster::starved_area(&model.positions, uvs, &model.triangles)
            );
        }
        eprintln!("quality: {quality}");
        eprintln!("graph: {}", surface.graph().stats());
    }
    Ok(())
}

/// Says which of the model's own normal maps and tangents the baked normal map replaces
/// (they are not combined: the model's map may use other UVs, and a combined map would need
/// both in one tangent frame).
fn warn_replaced_maps(model: &load::Model, progress: &Progress, path: &Path) {
    let json = &model.document.json;
    let mut materials: Vec<usize> = model
        .document
        .parts
        .iter()
        .filter_map(|p| json["meshes"][p.mesh]["primitives"][p.primitive]["material"].as_u64())
        .map(|m| m as usize)
        .collect();
    materials.sort_unstable();
    materials.dedup();
    let replaced: Vec<String> = materials
        .into_iter()
        .filter(|&m| json["materials"][m]["normalTexture"].is_object())
        .map(|m| {
            json["materials"][m]["name"]
                .as_str()
                .map_or(format!("material {m}"), |n| format!("material `{n}`"))
        })
        .collect();
    if !replaced.is_empty() {
        progress.warn(&format!(
            "{}: the baked normal map (and TANGENTs) replace the normal map of {}",
            path.display(),
            replaced.join(", ")
        ));
    }
}

/// The UV layout to bake into: the model's own, or a generated atlas.
struct ChosenLayout {
    generated: Option<sdf_atlas::Atlas>,
}

impl ChosenLayout {
    fn uvs_and_triangles<'a>(&'a self, model: &'a load::Model) -> (&'a [Vec2], &'a [[u32; 3]]) {
        match &self.generated {
            Some(a) => (&a.uvs, &a.triangles),
            None => (
                model.uvs.as_deref().expect("kept layouts have UVs"),
                &model.triangles,
            ),
        }
    }
}

/// Whether to generate an atlas: not when asked to keep the model's UVs or when they can
/// hold a unique texture (in `auto` mode, a warning says why they cannot).
fn needs_atlas(
    mode: UvMode,
    model: &load::Model,
    mesh: &sdf_surface::TriMesh,
    progress: &Progress,
) -> Result<bool> {
    let problem = match &model.uvs {
        None => Some("the model has no texture coordinates".to_string()),
        Some(uvs) => {
            // Only the triangles the surface keeps: a duplicated face overlapping its twin in
            // UV space shows the same surface there, and is baked through its twin.
            let kept: Vec<[u32; 3]> = mesh
                .triangle_to_original()
                .iter()
                .map(|&o| model.triangles[o as usize])
                .collect();
            uv_problem(&model.positions, uvs, &kept)
        }
    };
    let generate = match (mode, &problem) {
        (UvMode::Generate, _) => true,
        (UvMode::Keep, Some(p)) if model.uvs.is_none() => bail!("--uv keep: {p}"),
        (UvMode::Keep, Some(p)) => {
            progress.warn(&format!("--uv keep: {p}; baking into it anyway"));
            false
        }
        (UvMode::Keep, None) | (UvMode::Auto, None) => {
            let outside = outside_count(model.uvs.as_deref().unwrap_or_default(), -1e-4, 1.0001);
            if outside > 0 {
                progress.warn(&format!(
                    "{outside} texture coordinates lie slightly outside [0, 1]; what falls outside the image is not baked"
                ));
            }
            false
        }
        (UvMode::Auto, Some(p)) => {
            if model.uvs.is_some() {
                progress.warn(&format!("{p}; generating a new UV atlas"));
            }
            true
        }
    };
    Ok(generate)
}

/// A new UV atlas for `model`, padded for a `size`² texture.
fn generate_atlas(model: &load::Model, size: usize) -> Result<sdf_atlas::Atlas> {
    let params = sdf_atlas::AtlasParams {
        resolution: size as u32,
        padding: (size as u32 / 512).max(2),
        ..Default::default()
    };
    sdf_atlas::generate(&model.positions, &model.triangles, &params)
        .context("cannot generate a UV atlas")
}

/// How many texture coordinates lie outside the square `[lo, hi]²`.
fn outside_count(uvs: &[Vec2], lo: f32, hi: f32) -> usize {
    let range = lo..=hi;
    uvs.iter()
        .filter(|uv| !range.contains(&uv.x) || !range.contains(&uv.y))
        .count()
}

/// Largest fraction of a layout's texels that may overlap, or of the surface that may be
/// starved of texels, for the layout to be kept.
const MAX_UV_FLAW: f32 = 0.005;

/// Why a UV layout cannot hold a unique surface texture, if it cannot.
fn uv_problem(positions: &[glam::Vec3], uvs: &[Vec2], triangles: &[[u32; 3]]) -> Option<String> {
    // Tiling layouts reach well past the square, or put many vertices outside it; a few
    // vertices just across the border are an export's slack, not repetition.
    let far = outside_count(uvs, -0.1, 1.1);
    let out = outside_count(uvs, -0.01, 1.01);
    if far > 0 || out * 200 > uvs.len() {
        return Some(format!(
            "{} texture coordinates lie outside [0, 1] (a repeating layout)",
            out.max(far)
        ));
    }
    // Each texel shared by two places shows one of them wrong: more than half a percent and
    // the baked texture no longer matches the pattern where a viewer looks (tests/end_to_end).
    let layout = raster::check_layout(uvs, triangles);
    if layout.overlap > MAX_UV_FLAW {
        return Some(format!(
            "the UV layout overlaps itself ({:.1} % of its texels are shared by several triangles)",
            100.0 * layout.overlap
        ));
    }
    let starved = raster::starved_area(positions, uvs, triangles);
    if starved > MAX_UV_FLAW {
        return Some(format!(
            "{:.1} % of the surface has almost no room in the UV layout (it would come out smeared)",
            100.0 * starved
        ));
    }
    // Mirrored charts alone are fine: each texel still maps to one surface point (folds
    // within a chart show up as overlap).
    None
}

/// Progress bars and warnings on stderr (hidden with `--quiet` or when stderr is not a
/// terminal, where indicatif draws nothing anyway).
struct Progress {
    quiet: bool,
}

impl Progress {
    fn new(quiet: bool) -> Progress {
        Progress { quiet }
    }

    fn spinner(&self, message: String) -> indicatif::ProgressBar {
        if self.quiet {
            return indicatif::ProgressBar::hidden();
        }
        let bar = indicatif::ProgressBar::new_spinner();
        bar.set_style(
            indicatif::ProgressStyle::with_template("{spinner} {msg} ({elapsed})")
                .expect("valid template"),
        );
        bar.set_message(message);
        bar.enable_steady_tick(std::time::Duration::from_millis(120));
        bar
    }

    fn bar(&self, len: u64, message: String) -> indicatif::ProgressBar {
        if self.quiet {
            return indicatif::ProgressBar::hidden();
        }
        let bar = indicatif::ProgressBar::new(len);
        bar.set_style(
            indicatif::ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} rows ({eta})")
                .expect("valid template")
                .progress_chars("=> "),
        );
        bar.set_message(message);
        bar
    }

    fn warn(&self, message: &str) {
        eprintln!("sdf-bake: warning: {message}");
    }
}

fn encode_srgb(c: [f32; 3]) -> [u8; 3] {
    c.map(sdf_core::encode_srgb8)
}
