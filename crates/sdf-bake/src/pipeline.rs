//! The bake as one call: validated settings in, files written, a typed report out. The
//! `sdf-bake` binary and the Python package (`sdf_textures.bake`, `sdf_textures.flat`) run
//! these same functions, so both make the same files and report the same figures.
//!
//! ```text
//! ModelBake ──bake_model──▶ load ─▶ UV check ─▶ surface (+ atlas alongside) ─▶ bake ─▶ write
//!                                                                   ──▶ BakeReport
//! ```

use crate::maps::{self, MapKind, MapSet};
use crate::{bake, export, load, output, preview, raster};

use anyhow::{Context, Result, bail};
use glam::Vec2;
use rayon::prelude::*;
use sdf_core::{Evaluator, Preset};
use sdf_io::{Access, OutputSet, Planned};
// Smallest `--spacing` accepted: about 1.2 million points (the surface's own limit).
use sdf_surface::MIN_SPACING;
// Most surface points accepted (about two minutes of relaxation on two cores): what a
// texture state may hold.
use sdf_surface::state::MAX_POINTS;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Largest texture side accepted.
pub const MAX_SIZE: usize = 16384;

/// Texture coordinates for a model bake (`--uv`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum UvMode {
    /// Keep the model's UVs when they can hold a unique texture, else generate an atlas.
    #[default]
    Auto,
    /// Always keep the model's UVs.
    Keep,
    /// Always generate an atlas.
    Generate,
}

/// Everything a model bake needs, as the command line's options give it.
#[derive(Clone, Debug)]
pub struct ModelBake {
    /// The model file, or `builtin:NAME`.
    pub model: PathBuf,
    /// Preset name or preset TOML file (`--preset`).
    pub preset: String,
    /// `KEY=VALUE` overrides of the preset (`--set`), applied in order.
    pub set: Vec<String>,
    /// The textured model (`.glb` or `.gltf`); `None`: `<model stem>_<preset>.glb`.
    pub output: Option<PathBuf>,
    /// Texture side in pixels; `None`: 2048.
    pub size: Option<usize>,
    /// Surface points (`--points`); `None`: from the spacing.
    pub points: Option<usize>,
    /// Point spacing in units of `sqrt(area)` (`--spacing`); `None`: the preset's.
    pub spacing: Option<f32>,
    /// Random seed.
    pub seed: u64,
    /// Samples per texel, 1 to 64.
    pub samples: usize,
    /// Which UVs to bake into.
    pub uv: UvMode,
    /// The maps to write (base colour always among them).
    pub maps: MapSet,
    /// Also write the base colour PNG here (`--texture`).
    pub texture: Option<PathBuf>,
    /// Also write the texels as EXR here (`--exr`).
    pub exr: Option<PathBuf>,
    /// Also write a shaded preview here (`--preview`), seen from `azimuth`, `elevation`.
    pub preview: Option<PathBuf>,
    /// Preview camera azimuth in degrees.
    pub azimuth: f32,
    /// Preview camera elevation in degrees.
    pub elevation: f32,
    /// Also write the surface graph as PLY here (`--dump-graph`).
    pub dump_graph: Option<PathBuf>,
    /// What model and preset files may name (`--allow-outside-paths`).
    pub access: Access,
    /// Gather the mesh, point-quality and graph figures (`--stats`).
    pub stats: bool,
}

impl ModelBake {
    /// A bake of `preset` onto `model` with every other setting at the command line's default.
    pub fn new(model: impl Into<PathBuf>, preset: impl Into<String>) -> ModelBake {
        ModelBake {
            model: model.into(),
            preset: preset.into(),
            set: Vec::new(),
            output: None,
            size: None,
            points: None,
            spacing: None,
            seed: 1,
            samples: 1,
            uv: UvMode::Auto,
            maps: MapSet::parse(&format!("basecolor,{}", MapSet::DEFAULT))
                .expect("the default maps parse"),
            texture: None,
            exr: None,
            preview: None,
            azimuth: 35.0,
            elevation: 20.0,
            dump_graph: None,
            access: Access::Confined,
            stats: false,
        }
    }
}

/// Atlas figures of a bake that generated one.
#[derive(Clone, Debug, PartialEq)]
pub struct AtlasFigures {
    /// Number of charts.
    pub charts: usize,
    /// Fraction of the square the charts cover.
    pub utilisation: f32,
    /// Area-weighted stretch.
    pub stretch: f32,
}

/// What a model bake did: inputs, outputs, figures and stage times.
#[derive(Clone, Debug)]
pub struct BakeReport {
    /// The model as given.
    pub model: PathBuf,
    /// The preset's name.
    pub preset: String,
    /// The seed.
    pub seed: u64,
    /// Every file the model read.
    pub inputs: Vec<PathBuf>,
    /// The textured model written.
    pub output: PathBuf,
    /// The texture-state file written beside it.
    pub state: PathBuf,
    /// The model, the state and the optional extras, as absolute paths.
    pub outputs: Vec<PathBuf>,
    /// Surface points.
    pub points: usize,
    /// Regions of the pattern.
    pub regions: usize,
    /// The model's triangles.
    pub triangles: usize,
    /// Texture side.
    pub size: usize,
    /// Samples per texel.
    pub samples: usize,
    /// Fraction of texels on the model.
    pub coverage: f64,
    /// The generated atlas, `None` where the model's UVs were kept.
    pub atlas: Option<AtlasFigures>,
    /// Named stages and their wall-clock times, in order (the atlas overlaps the surface).
    pub stages: Vec<(String, Duration)>,
    /// Total wall-clock time.
    pub seconds: f64,
    /// Warnings given on the way, in order.
    pub warnings: Vec<String>,
    /// With [`ModelBake::stats`]: lines of mesh, UV, point-quality and graph figures, or the
    /// one-line error that stopped them (after the files were written).
    pub stats: Option<std::result::Result<Vec<String>, String>>,
}

impl BakeReport {
    /// The summary `sdf-bake --json` prints (and `sdf-bake batch` records).
    pub fn to_json(&self) -> serde_json::Value {
        serde_json::json!({
            "model": self.model,
            "preset": self.preset,
            "seed": self.seed,
            "inputs": self.inputs,
            "outputs": self.outputs,
            "points": self.points,
            "regions": self.regions,
            "triangles": self.triangles,
            "size": self.size,
            "samples": self.samples,
            "coverage": self.coverage,
            "atlas": self.atlas.as_ref().map(|a| serde_json::json!({
                "charts": a.charts, "utilisation": a.utilisation, "stretch": a.stretch,
            })),
            "stages": self.stages.iter().map(|(n, d)| (n.clone(), serde_json::json!(d.as_secs_f64()))).collect::<serde_json::Map<_, _>>(),
            "seconds": self.seconds,
        })
    }
}

/// Where a bake shows its progress and warnings. The methods are called from one thread at
/// a time except [`Progress::advance`], which the bake's worker threads call.
pub trait Progress: Sync {
    /// A step of unknown length begins (a spinner).
    fn spinner(&self, _message: String) {}
    /// A step of `len` rows begins (a bar).
    fn bar(&self, _len: u64, _message: String) {}
    /// `rows` more rows of the current bar are done.
    fn advance(&self, _rows: u64) {}
    /// The current step is over.
    fn finish(&self) {}
    /// A warning (it is also kept in the report).
    fn warn(&self, _message: &str) {}
}

/// Shows nothing.
pub struct Silent;

impl Progress for Silent {}

/// Forwards to a [`Progress`] and keeps the warnings for the report.
struct Reporter<'a> {
    progress: &'a dyn Progress,
    warnings: std::sync::Mutex<Vec<String>>,
}

impl Reporter<'_> {
    fn warn(&self, message: &str) {
        self.progress.warn(message);
        self.warnings
            .lock()
            .expect("warnings are pushed whole")
            .push(message.to_string());
    }
}

/// `--size` must be a usable texture side.
pub fn check_size(size: usize) -> Result<()> {
    if size == 0 || size > MAX_SIZE {
        bail!("--size {size} is out of range (1 to {MAX_SIZE})");
    }
    Ok(())
}

/// `--samples` must be between 1 and 64.
pub fn check_samples(samples: usize) -> Result<()> {
    if samples == 0 || samples > 64 {
        bail!("--samples must be between 1 and 64");
    }
    Ok(())
}

/// The preset `name` (built-in name or TOML file), with every `KEY=VALUE` of `set` applied.
pub fn load_preset(name: &str, set: &[String], access: Access) -> Result<Preset> {
    let mut preset = Preset::load(name, access)?;
    for kv in set {
        let (key, value) = kv
            .split_once('=')
            .with_context(|| format!("--set `{kv}` should be KEY=VALUE"))?;
        preset.set(key.trim(), value.trim())?;
    }
    Ok(preset)
}

/// A flat texture's samples at every pixel of an `n`² image (rows top to bottom): at pixel
/// centres, or averaged over `samples` points per pixel.
pub fn render_flat(
    texture: &sdf_core::FlatTexture,
    n: usize,
    samples: usize,
    evaluator: Evaluator,
    tick: &(dyn Fn(usize) + Sync),
) -> Vec<sdf_core::Sample> {
    if samples > 1 {
        render_supersampled(texture, n, samples, evaluator, tick)
    } else {
        texture.render(n, n, evaluator, Some(tick), |s| *s)
    }
}

/// `OUT_<map>.png` beside `output`.
pub fn map_path(output: &Path, kind: MapKind) -> PathBuf {
    let stem = output
        .file_stem()
        .map_or("texture".into(), |s| s.to_string_lossy().into_owned());
    output.with_file_name(format!("{stem}_{}.png", kind.name()))
}

/// A flat texture averaged over `samples` points per pixel (a centred Hammersley set, as
/// the model bake's texels), rows in parallel: edges antialiased.
pub fn render_supersampled(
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
pub fn flat_normals(texture: &sdf_core::FlatTexture, n: usize) -> Vec<[f32; 3]> {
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

/// Every file a model bake writes: the model (with its `.bin` and images beside a `.gltf`),
/// its texture-state file, the maps outside the glTF and the optional extras.
fn planned_model_outputs(args: &ModelBake, maps: &MapSet, output: &Path) -> Vec<Planned<'static>> {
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
fn slow_warning(args: &ModelBake, preset_spacing: f32) -> String {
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

/// Bakes the preset onto a model: load, weld, relax, graph, label, lay out UVs, bake, write
/// the textured model, its texture-state file and whatever else was asked for.
/// Checks the settings before anything is read, and writes nothing unless everything
/// succeeds (all files together, through one [`OutputSet`]).
pub fn bake_model(args: &ModelBake, progress: &dyn Progress) -> Result<BakeReport> {
    let path = &args.model;
    let maps = &args.maps;
    check_samples(args.samples)?;
    let preset = load_preset(&args.preset, &args.set, args.access)?;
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
    let progress = Reporter {
        progress,
        warnings: Default::default(),
    };
    let started = Instant::now();
    let mut stages = Vec::new();

    let t = Instant::now();
    progress
        .progress
        .spinner(format!("loading {}", path.display()));
    let mut model = load::load(path, args.access)?;
    // The files the model named are known only now (a .gltf's buffers and images).
    let read: Vec<&Path> = model.files.iter().map(PathBuf::as_path).collect();
    OutputSet::refuse_inputs(&planned, &read)?;
    let mesh = match model.mesh.take() {
        Some(mesh) => mesh,
        None => sdf_surface::TriMesh::new(&model.positions, &model.triangles)
            .with_context(|| format!("{}: unusable mesh", path.display()))?,
    };
    progress.progress.finish();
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
    progress.progress.spinner(format!(
        "putting {} on the surface{}{}",
        preset.name(),
        if generate {
            " and generating a UV atlas"
        } else {
            ""
        },
        slow_warning(args, spec.spacing())
    ));
    let want_normals = maps.has(MapKind::Normal) || args.exr.is_some();
    let built = sdf_surface::SurfaceTexture::build_alongside(
        &mesh,
        &spec,
        &sdf_surface::SurfaceOptions {
            seed: args.seed,
            points: args.points,
            spacing: args.spacing,
        },
        || -> Result<Side> {
            let t = Instant::now();
            let generated = generate.then(|| generate_atlas(&model, size)).transpose()?;
            let atlas_time = generate.then(|| t.elapsed());
            let layout = ChosenLayout { generated };
            // The tangents are serial (MikkTSpace) and need only the layout: made here
            // too rather than before the bake, where both cores would wait for them.
            let t = Instant::now();
            let frames = want_normals.then(|| layout.frames(&model));
            let frames_time = want_normals.then(|| t.elapsed());
            Ok(Side {
                layout,
                atlas_time,
                frames,
                frames_time,
            })
        },
    );
    progress.progress.finish();
    let (surface, generated) = built.with_context(|| {
        format!(
            "cannot put preset `{}` on {}",
            preset.name(),
            path.display()
        )
    })?;
    // Once the surface stands, so that a bad spacing is reported alone.
    for (key, depth) in spec.deep_bands() {
        progress.warn(&format!(
            "preset `{}`: {key} reaches {depth:.1} point spacings inside its region, deeper than \
             the field is a distance ({} spacings): it will crease there",
            preset.name(),
            sdf_core::MAX_BAND_DEPTH
        ));
    }
    stages.extend(surface.stage_times().iter().copied());
    let Side {
        layout,
        atlas_time,
        frames,
        frames_time,
    } = generated?;
    if let Some(time) = atlas_time {
        stages.push(("atlas (alongside)", time));
    }
    if let Some(time) = frames_time {
        stages.push(("tangents (alongside)", time));
    }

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
    // Normal maps: MikkTSpace tangents on the layout's vertices (`frames`, made alongside
    // the graph), and per texel the analytic height gradient turned into the tangent frame
    // there.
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
    progress
        .progress
        .bar(size as u64, format!("baking {size}²"));
    let keep = bake::Keep {
        normal: maps.has(MapKind::Normal),
        metallic_roughness: maps.metallic_roughness(),
        height: maps.has(MapKind::Height),
        id: maps.has(MapKind::Id),
        texels: args.exr.is_some(),
    };
    let baked = bake::bake(
        uvs,
        triangles,
        size,
        args.samples,
        keep,
        &evaluate,
        want_normals.then_some(&normals as &bake::Normals),
        &|rows| progress.progress.advance(rows as u64),
    )
    .with_context(|| format!("cannot bake {}", path.display()))?;
    progress.progress.finish();
    stages.push(("bake", t.elapsed()));

    // Everything is computed; now write, all files together or none. Each map is dropped
    // once encoded; the base colour is encoded beside the other two (PNG encoding is serial).
    let t = Instant::now();
    let mut set = OutputSet::new("sdf-bake");
    let bake::Baked {
        base_colour,
        normal,
        metallic_roughness,
        height,
        id,
        texels,
        coverage,
    } = baked;
    let encode = |rgb: Vec<[u8; 3]>| -> Result<Option<Vec<u8>>> {
        if rgb.is_empty() {
            return Ok(None);
        }
        Ok(Some(output::encode_png(size, size, &rgb)?))
    };
    let (png, others) = rayon::join(
        || encode(base_colour),
        || -> Result<_> { Ok((encode(normal)?, encode(metallic_roughness)?)) },
    );
    let ((normal_png, mr_png), png) = (others?, png?);
    let png = png.expect("the base colour is always baked");
    if !height.is_empty() {
        let bytes = maps::encode_png16(size, size, &height)?;
        drop(height);
        set.write(&map_path(&output, MapKind::Height), |f| {
            std::io::Write::write_all(f, &bytes)
        })?;
    }
    if let Some(bytes) = encode(id)? {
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
        output::write_exr_texels(&mut set, out, size, &texels, &coverage)?;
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

    let covered = coverage.iter().filter(|&&c| c).count() as f64;
    let written: Vec<PathBuf> = [Some(output.as_path()), Some(state_path.as_path())]
        .into_iter()
        .chain([&args.texture, &args.exr, &args.preview, &args.dump_graph].map(|o| o.as_deref()))
        .flatten()
        .map(|p| std::path::absolute(p).unwrap_or_else(|_| p.to_path_buf()))
        .collect();
    let stats = args.stats.then(|| {
        stats_lines(&mesh, &surface, &model).map_err(|e| sdf_core::report::one_line(e.as_ref()))
    });
    Ok(BakeReport {
        model: path.clone(),
        preset: preset.name().to_string(),
        seed: args.seed,
        inputs: model.files.clone(),
        output,
        state: state_path,
        outputs: written,
        points: surface.relaxation().points.len(),
        regions: surface.texture().regions().regions().len(),
        triangles: model.triangles.len(),
        size,
        samples: args.samples,
        coverage: covered / (size * size) as f64,
        atlas: layout.generated.as_ref().map(|a| AtlasFigures {
            charts: a.charts,
            utilisation: a.utilisation,
            stretch: a.stretch,
        }),
        stages: stages
            .into_iter()
            .map(|(n, d)| (n.to_string(), d))
            .collect(),
        seconds: started.elapsed().as_secs_f64(),
        warnings: progress
            .warnings
            .into_inner()
            .expect("warnings are pushed whole"),
        stats,
    })
}

/// `--stats`: the mesh report, the file's UV figures, point quality and graph checks.
fn stats_lines(
    mesh: &sdf_surface::TriMesh,
    surface: &sdf_surface::SurfaceTexture,
    model: &load::Model,
) -> Result<Vec<String>> {
    let quality = sdf_surface::quality(mesh, &surface.relaxation().points)?;
    let mut lines = vec![format!("mesh: {}", mesh.report())];
    if let Some(uvs) = &model.uvs {
        let r = raster::check_layout(uvs, &model.triangles);
        lines.push(format!(
            "file UVs: {:.1} % of texels overlapped, {:.1} % of the area mirrored, {:.1} % of the surface starved of texels",
            100.0 * r.overlap,
            100.0 * r.mirrored,
            100.0 * raster::starved_area(&model.positions, uvs, &model.triangles)
        ));
    }
    let r = surface.relaxation();
    lines.push(format!(
        "relaxation: {} iterations, last movement {:.2e} of the spacing{}",
        r.iterations,
        r.last_movement,
        if r.converged {
            ", converged"
        } else {
            ", stopped at the limit"
        }
    ));
    lines.push(format!("quality: {quality}"));
    lines.push(format!("graph: {}", surface.graph().stats()));
    Ok(lines)
}

/// Says which of the model's own normal maps and tangents the baked normal map replaces
/// (they are not combined: the model's map may use other UVs, and a combined map would need
/// both in one tangent frame).
fn warn_replaced_maps(model: &load::Model, progress: &Reporter, path: &Path) {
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

/// What the bake makes beside the surface pattern: the layout (with the atlas's time when
/// generated) and, when a normal map is made, its tangent frames.
struct Side {
    layout: ChosenLayout,
    atlas_time: Option<std::time::Duration>,
    frames: Option<(Vec<glam::Vec3>, Vec<[f32; 4]>)>,
    frames_time: Option<std::time::Duration>,
}

impl ChosenLayout {
    /// (normals, MikkTSpace tangents) of the layout's vertices.
    fn frames(&self, model: &load::Model) -> (Vec<glam::Vec3>, Vec<[f32; 4]>) {
        // Per layout vertex: a model attribute, through the atlas's vertex sources if
        // generated.
        let on_layout = |attribute: &[glam::Vec3]| -> Vec<glam::Vec3> {
            match &self.generated {
                None => attribute.to_vec(),
                Some(a) => a
                    .vertex_source
                    .iter()
                    .map(|&v| attribute[v as usize])
                    .collect(),
            }
        };
        let (uvs, triangles) = self.uvs_and_triangles(model);
        let normals = on_layout(&model.normals);
        let tangents = maps::tangents(&on_layout(&model.positions), &normals, uvs, triangles);
        (normals, tangents)
    }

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
    progress: &Reporter,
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
