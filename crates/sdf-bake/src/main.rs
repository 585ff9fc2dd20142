//! `sdf-bake`: the command-line front end. Parses arguments, builds textures through
//! `sdf-core`, and writes files; all the method lives in the library crates.

use sdf_bake::maps::{self, MapKind, MapSet, encode_srgb};
use sdf_bake::output;
use sdf_bake::pipeline::{self, map_path};

mod batch;

use anyhow::{Result, bail};
use clap::Parser;
use sdf_core::{BuildOptions, Evaluator, Preset};
use sdf_io::{Access, OutputSet, Planned};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::Instant;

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
    /// More detail after the summary: the mesh, the point relaxation, point quality and
    /// the surface graph.
    #[arg(long, short = 'v', visible_alias = "verbose")]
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

fn run(args: Args) -> Result<()> {
    let maps = map_set(&args)?;
    pipeline::check_samples(args.samples)?;
    if args.list_presets {
        for (name, _) in sdf_core::BUILTIN {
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
    pipeline::check_size(size)?;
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
        let samples = pipeline::render_flat(&texture, n, args.samples, evaluator, &tick);
        let rgb: Vec<[u8; 3]> = samples.iter().map(|s| encode_srgb(s.colour)).collect();
        (rgb, Some(samples))
    } else {
        (
            texture.render(n, n, evaluator, Some(&tick), |s| encode_srgb(s.colour)),
            None,
        )
    };
    let normals = (args.exr.is_some() || maps.has(MapKind::Normal))
        .then(|| pipeline::flat_normals(&texture, n));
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

/// What model and preset files may name.
fn access(args: &Args) -> Access {
    if args.allow_outside_paths {
        Access::Anywhere
    } else {
        Access::Confined
    }
}

/// The preset named by `--preset`, with every `--set` applied.
fn load_preset(args: &Args) -> Result<Preset> {
    pipeline::load_preset(&args.preset, &args.set, access(args))
}

/// Bakes the preset onto a model ([`pipeline::bake_model`]) and prints its summary.
fn run_model(args: &Args, maps: &MapSet) -> Result<()> {
    let Some(path) = &args.model else {
        bail!("give a model file (.obj, .gltf, .glb), or --flat for a flat texture");
    };
    let settings = pipeline::ModelBake {
        model: path.clone(),
        preset: args.preset.clone(),
        set: args.set.clone(),
        output: args.output.clone(),
        size: args.size,
        points: args.points,
        spacing: args.spacing,
        seed: args.seed,
        samples: args.samples,
        uv: match args.uv {
            UvMode::Auto => pipeline::UvMode::Auto,
            UvMode::Keep => pipeline::UvMode::Keep,
            UvMode::Generate => pipeline::UvMode::Generate,
        },
        maps: maps.clone(),
        texture: args.texture.clone(),
        exr: args.exr.clone(),
        preview: args.preview.clone(),
        azimuth: args.azimuth,
        elevation: args.elevation,
        dump_graph: args.dump_graph.clone(),
        access: access(args),
        stats: args.stats,
    };
    let report = pipeline::bake_model(&settings, &Progress::new(args.quiet))?;
    if !args.quiet {
        eprintln!(
            "{} → {} (+ {})",
            path.display(),
            report.output.display(),
            report.state.display()
        );
        eprintln!(
            "  {} points, {} regions, {} triangles; texture {}², {} sample{} per texel, {:.0} % of texels covered{}",
            report.points,
            report.regions,
            report.triangles,
            report.size,
            report.samples,
            if report.samples == 1 { "" } else { "s" },
            100.0 * report.coverage,
            match &report.atlas {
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
        let times: Vec<String> = report
            .stages
            .iter()
            .map(|(name, d)| format!("{name} {:.2} s", d.as_secs_f64()))
            .collect();
        eprintln!("  {}; total {:.2} s", times.join(", "), report.seconds);
    }
    if args.json {
        println!("{}", report.to_json());
    }
    match &report.stats {
        Some(Ok(lines)) => lines.iter().for_each(|l| eprintln!("{l}")),
        Some(Err(e)) => bail!("{e}"),
        None => {}
    }
    Ok(())
}

/// Progress bars and warnings on stderr (hidden with `--quiet` or when stderr is not a
/// terminal, where indicatif draws nothing anyway).
struct Progress {
    quiet: bool,
    current: Mutex<Option<indicatif::ProgressBar>>,
}

impl Progress {
    fn new(quiet: bool) -> Progress {
        Progress {
            quiet,
            current: Mutex::new(None),
        }
    }

    fn show(&self, bar: indicatif::ProgressBar) {
        let old = self
            .current
            .lock()
            .expect("no panics holding it")
            .replace(bar);
        if let Some(old) = old {
            old.finish_and_clear();
        }
    }
}

impl pipeline::Progress for Progress {
    fn spinner(&self, message: String) {
        if self.quiet {
            return;
        }
        let bar = indicatif::ProgressBar::new_spinner();
        bar.set_style(
            indicatif::ProgressStyle::with_template("{spinner} {msg} ({elapsed})")
                .expect("valid template"),
        );
        bar.set_message(message);
        bar.enable_steady_tick(std::time::Duration::from_millis(120));
        self.show(bar);
    }

    fn bar(&self, len: u64, message: String) {
        if self.quiet {
            return;
        }
        let bar = indicatif::ProgressBar::new(len);
        bar.set_style(
            indicatif::ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} rows ({eta})")
                .expect("valid template")
                .progress_chars("=> "),
        );
        bar.set_message(message);
        self.show(bar);
    }

    fn advance(&self, rows: u64) {
        if let Some(bar) = &*self.current.lock().expect("no panics holding it") {
            bar.inc(rows);
        }
    }

    fn finish(&self) {
        if let Some(bar) = self.current.lock().expect("no panics holding it").take() {
            bar.finish_and_clear();
        }
    }

    fn warn(&self, message: &str) {
        eprintln!("sdf-bake: warning: {message}");
    }
}
