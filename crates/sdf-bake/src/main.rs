//! `sdf-bake`: the command-line front end. Parses arguments, builds textures through
//! `sdf-core`, and writes files; all the method lives in the library crates.

mod output;

use anyhow::{Context, Result, bail};
use clap::Parser;
use sdf_core::{BuildOptions, Evaluator, Preset};
use std::path::PathBuf;
use std::time::Instant;

/// Largest texture side accepted.
const MAX_SIZE: usize = 16384;

#[derive(Parser, Debug)]
#[command(
    name = "sdf-bake",
    version,
    about = "Smooth signed distance field textures (after Choy 2016)"
)]
struct Args {
    /// Render a flat texture over the unit square (the only mode so far).
    #[arg(long)]
    flat: bool,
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
        bail!("only flat textures are supported so far: pass --flat");
    }
    if args.size == 0 || args.size > MAX_SIZE {
        bail!("--size {} is out of range (1 to {MAX_SIZE})", args.size);
    }
    let mut preset = Preset::load(&args.preset)?;
    for kv in &args.set {
        let (key, value) = kv
            .split_once('=')
            .with_context(|| format!("--set `{kv}` should be KEY=VALUE"))?;
        preset.set(key.trim(), value.trim())?;
    }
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

fn encode_srgb(c: [f32; 3]) -> [u8; 3] {
    c.map(sdf_core::encode_srgb8)
}
