//! `sdf_textures._native`: the Python extension module (PyO3, numpy). Flat textures, model
//! bakes through the same pipeline as the `sdf-bake` binary (`sdf_bake::pipeline`), and
//! texture states evaluated at arrays of points with the GIL released. The Python package
//! (`python/sdf_textures`) re-exports it and adds the Mitsuba 3 plugin.

use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArrayMethods, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::{PyException, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use rayon::prelude::*;
use sdf_bake::maps::{MapKind, MapSet};
use sdf_bake::pipeline::{self, ModelBake, UvMode};
use sdf_core::{BuildOptions, Evaluator, Preset, Sample};
use sdf_io::Access;
use sdf_surface::SurfaceTexture;
use std::path::PathBuf;
use std::sync::Arc;

pyo3::create_exception!(
    sdf_textures,
    SdfError,
    PyException,
    "A bad input or a failed step: the message is the one line `sdf-bake` prints."
);

/// The one-line message of an error chain, as the command line prints it.
fn sdf_error(e: anyhow::Error) -> PyErr {
    SdfError::new_err(sdf_core::report::one_line(e.as_ref()))
}

/// `None` ids (`u32::MAX`) become -1.
fn id(x: u32) -> i32 {
    if x == u32::MAX { -1 } else { x as i32 }
}

/// `{"key": value}` or `["key=value", ...]` as the command line's `--set` strings.
fn set_strings(set: Option<&Bound<'_, PyAny>>) -> PyResult<Vec<String>> {
    let Some(set) = set else {
        return Ok(Vec::new());
    };
    if let Ok(d) = set.cast::<PyDict>() {
        let mut out = Vec::new();
        for (k, v) in d.iter() {
            let key: String = k.extract()?;
            // TOML spells booleans in lower case.
            let value = if let Ok(b) = v.extract::<bool>() {
                b.to_string()
            } else {
                v.str()?.to_string()
            };
            out.push(format!("{key}={value}"));
        }
        return Ok(out);
    }
    set.extract::<Vec<String>>().map_err(|_| {
        PyValueError::new_err("set= takes a dict {key: value} or a list of \"key=value\" strings")
    })
}

/// `"basecolor,normal"` or `["basecolor", "normal"]`, base colour always among them.
fn map_set(maps: Option<&Bound<'_, PyAny>>, default: &str) -> PyResult<MapSet> {
    let list = match maps {
        None => default.to_string(),
        Some(m) => match m.extract::<String>() {
            Ok(s) => s,
            Err(_) => m.extract::<Vec<String>>()?.join(","),
        },
    };
    MapSet::parse(&format!("basecolor,{list}")).map_err(sdf_error)
}

fn access(allow_outside_paths: bool) -> Access {
    if allow_outside_paths {
        Access::Anywhere
    } else {
        Access::Confined
    }
}

/// The built-in presets: name → one-line description, in the order `sdf-bake --list-presets`
/// prints them.
#[pyfunction]
fn presets(py: Python<'_>) -> PyResult<Bound<'_, PyDict>> {
    let out = PyDict::new(py);
    for (name, _) in sdf_core::BUILTIN {
        let p = Preset::builtin(name).map_err(|e| sdf_error(e.into()))?;
        out.set_item(*name, p.description())?;
    }
    Ok(out)
}

/// Renders a flat texture over the unit square as arrays, as `sdf-bake --flat` renders its
/// PNG (row 0 is the image's top row): `colour` (H×W×3 float32, linear RGB), `field`,
/// `weight`, `height`, `roughness`, `metallic` (H×W float32), `region`, `label` (H×W int32,
/// -1 where none), `normal` (H×W×3 float32, tangent space, +Y up the image).
#[pyfunction]
#[pyo3(signature = (preset = "giraffe", size = 1024, *, seed = 1, tileable = false, set = None, samples = 1, evaluator = "fast", allow_outside_paths = false))]
#[allow(clippy::too_many_arguments)]
fn flat<'py>(
    py: Python<'py>,
    preset: &str,
    size: usize,
    seed: u64,
    tileable: bool,
    set: Option<&Bound<'py, PyAny>>,
    samples: usize,
    evaluator: &str,
    allow_outside_paths: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let set = set_strings(set)?;
    let evaluator = match evaluator {
        "fast" => Evaluator::Fast,
        "naive" => Evaluator::Naive,
        other => {
            return Err(PyValueError::new_err(format!(
                "evaluator `{other}`: use \"fast\" or \"naive\""
            )));
        }
    };
    let preset = preset.to_string();
    let (rendered, normals) = py
        .detach(|| -> anyhow::Result<_> {
            pipeline::check_samples(samples)?;
            pipeline::check_size(size)?;
            let preset = pipeline::load_preset(&preset, &set, access(allow_outside_paths))?;
            let texture = preset.build_flat(&BuildOptions { seed, tileable })?;
            let rendered = pipeline::render_flat(&texture, size, samples, evaluator, &|_| {});
            let normals = pipeline::flat_normals(&texture, size);
            Ok((rendered, normals))
        })
        .map_err(sdf_error)?;
    let out = samples_dict(py, &rendered, &[size, size])?;
    let normal: Vec<f32> = normals.into_iter().flatten().collect();
    let normal = Array3::from_shape_vec((size, size, 3), normal).expect("n² normals");
    out.set_item("normal", normal.into_pyarray(py))?;
    Ok(out)
}

/// The arrays of evaluated samples, shaped `shape` (× 3 for the colour).
fn samples_dict<'py>(
    py: Python<'py>,
    samples: &[Sample],
    shape: &[usize],
) -> PyResult<Bound<'py, PyDict>> {
    let out = PyDict::new(py);
    let colour: Vec<f32> = samples.iter().flat_map(|s| s.colour).collect();
    let mut colour_shape = shape.to_vec();
    colour_shape.push(3);
    let put_f32 = |name: &str, f: &dyn Fn(&Sample) -> f32| -> PyResult<()> {
        let v: Vec<f32> = samples.iter().map(f).collect();
        out.set_item(name, numpy::PyArray1::from_vec(py, v).reshape(shape)?)
    };
    out.set_item(
        "colour",
        numpy::PyArray1::from_vec(py, colour).reshape(colour_shape)?,
    )?;
    put_f32("field", &|s| s.field)?;
    let region: Vec<i32> = samples.iter().map(|s| id(s.region)).collect();
    out.set_item(
        "region",
        numpy::PyArray1::from_vec(py, region).reshape(shape)?,
    )?;
    let label: Vec<i32> = samples.iter().map(|s| id(s.label)).collect();
    out.set_item(
        "label",
        numpy::PyArray1::from_vec(py, label).reshape(shape)?,
    )?;
    put_f32("weight", &|s| s.weight)?;
    put_f32("height", &|s| s.height)?;
    put_f32("roughness", &|s| s.roughness)?;
    put_f32("metallic", &|s| s.metallic)?;
    Ok(out)
}

/// Bakes a preset onto a model, as `sdf-bake MODEL --preset PRESET -o OUTPUT` does (the same
/// pipeline, the same files), and returns the report `sdf-bake --json` prints: model, preset,
/// seed, inputs, outputs, points, regions, triangles, size, samples, coverage, atlas, stages
/// (seconds each), seconds; plus `warnings` (each also given as a Python warning) and, with
/// `stats=True`, `stats` (lines of mesh, UV, point-quality and graph figures).
#[pyfunction]
#[pyo3(signature = (model, preset = "giraffe", output = None, *, size = None, points = None, spacing = None, seed = 1, samples = 1, uv = "auto", maps = None, set = None, texture = None, exr = None, preview = None, azimuth = 35.0, elevation = 20.0, dump_graph = None, allow_outside_paths = false, stats = false))]
#[allow(clippy::too_many_arguments)]
fn bake<'py>(
    py: Python<'py>,
    model: PathBuf,
    preset: &str,
    output: Option<PathBuf>,
    size: Option<usize>,
    points: Option<usize>,
    spacing: Option<f32>,
    seed: u64,
    samples: usize,
    uv: &str,
    maps: Option<&Bound<'py, PyAny>>,
    set: Option<&Bound<'py, PyAny>>,
    texture: Option<PathBuf>,
    exr: Option<PathBuf>,
    preview: Option<PathBuf>,
    azimuth: f32,
    elevation: f32,
    dump_graph: Option<PathBuf>,
    allow_outside_paths: bool,
    stats: bool,
) -> PyResult<Bound<'py, PyAny>> {
    let uv = match uv {
        "auto" => UvMode::Auto,
        "keep" => UvMode::Keep,
        "generate" => UvMode::Generate,
        other => {
            return Err(PyValueError::new_err(format!(
                "uv `{other}`: use \"auto\", \"keep\" or \"generate\""
            )));
        }
    };
    let settings = ModelBake {
        set: set_strings(set)?,
        output,
        size,
        points,
        spacing,
        seed,
        samples,
        uv,
        maps: map_set(maps, MapSet::DEFAULT)?,
        texture,
        exr,
        preview,
        azimuth,
        elevation,
        dump_graph,
        access: access(allow_outside_paths),
        stats,
        ..ModelBake::new(model, preset)
    };
    let report = py
        .detach(|| pipeline::bake_model(&settings, &pipeline::Silent))
        .map_err(sdf_error)?;
    let json = py.import("json")?;
    let out = json.call_method1("loads", (report.to_json().to_string(),))?;
    let warn = py.import("warnings")?;
    for w in &report.warnings {
        warn.call_method1("warn", (format!("sdf-bake: {w}"),))?;
    }
    out.set_item("warnings", PyList::new(py, &report.warnings)?)?;
    match report.stats {
        Some(Ok(lines)) => out.set_item("stats", PyList::new(py, lines)?)?,
        Some(Err(e)) => return Err(SdfError::new_err(e)),
        None => {}
    }
    Ok(out)
}

/// A texture state (`.sdfstate`, written beside every bake): the pattern on the model's
/// surface, evaluated at any point in the model's world space (the closest surface point
/// stands for it).
#[pyclass(frozen, module = "sdf_textures")]
struct Texture {
    inner: Arc<SurfaceTexture>,
    preset: String,
}

/// Points per parallel chunk: large enough to amortise the task, small enough to spread
/// a wavefront over the cores.
const CHUNK: usize = 2048;

#[pymethods]
impl Texture {
    /// Loads a `.sdfstate` file (checked: a malformed or hostile file is an `SdfError`).
    #[staticmethod]
    fn load(py: Python<'_>, path: PathBuf) -> PyResult<Texture> {
        let (inner, preset) = py
            .detach(|| -> anyhow::Result<_> {
                let state = sdf_surface::state::TextureState::read(&path)?;
                let texture = SurfaceTexture::from_state(&state)
                    .map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
                Ok((texture, state.preset_name))
            })
            .map_err(sdf_error)?;
        // A state baked with other pattern steps still loads; the user is told (a
        // `UserWarning`, which the caller may filter or turn into an error).
        if let Some(note) = inner.state_note() {
            let message = std::ffi::CString::new(format!("{}: {note}", path.display()))
                .map_err(|e| PyValueError::new_err(e.to_string()))?;
            let category = py.get_type::<pyo3::exceptions::PyUserWarning>();
            PyErr::warn(py, &category, &message, 1)?;
        }
        Ok(Texture {
            inner: Arc::new(inner),
            preset,
        })
    }

    /// The preset the state was made with.
    #[getter]
    fn preset(&self) -> &str {
        &self.preset
    }

    /// Why the pattern evaluated here can differ slightly from the baked texture (the state
    /// was baked with other pattern steps than this build's), or `None`.
    #[getter]
    fn note(&self) -> Option<&str> {
        self.inner.state_note()
    }

    /// The welded surface's vertex positions (V×3 float32, world space).
    #[getter]
    fn positions<'py>(&self, py: Python<'py>) -> Bound<'py, numpy::PyArray2<f32>> {
        let p = self.inner.mesh().positions();
        let v: Vec<f32> = p.iter().flat_map(|q| q.to_array()).collect();
        Array2::from_shape_vec((p.len(), 3), v)
            .expect("3 per vertex")
            .into_pyarray(py)
    }

    /// Evaluates the pattern at N points (an N×3 array, float32 or float64, world space).
    /// Returns `colour` (N×3 float32, linear RGB), `field`, `weight`, `height`, `roughness`,
    /// `metallic` (N float32), `region`, `label` (N int32, -1 where none) and `hit` (N bool:
    /// false for non-finite points and parts of the surface the pattern does not cover,
    /// whose values are 0). Runs on all cores with the GIL released.
    fn evaluate<'py>(
        &self,
        py: Python<'py>,
        points: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let np = py.import("numpy")?;
        let points = np.call_method1("ascontiguousarray", (points, "float32"))?;
        let points: PyReadonlyArray2<'py, f32> = points
            .extract()
            .map_err(|_| PyValueError::new_err("points must be an N×3 array of numbers"))?;
        if points.shape()[1] != 3 {
            return Err(PyValueError::new_err(format!(
                "points must be an N×3 array, not {:?}",
                points.shape()
            )));
        }
        let flat = points.as_slice().expect("made contiguous");
        let n = points.shape()[0];
        let inner = &self.inner;
        let samples: Vec<Option<Sample>> = py.detach(|| {
            let mut out = vec![None; n];
            out.par_chunks_mut(CHUNK)
                .zip(flat.par_chunks(3 * CHUNK))
                .for_each(|(out, xyz)| {
                    for (o, p) in out.iter_mut().zip(xyz.chunks_exact(3)) {
                        *o = inner.evaluate_point(glam::Vec3::new(p[0], p[1], p[2]));
                    }
                });
            out
        });
        let hit: Vec<bool> = samples.iter().map(Option::is_some).collect();
        let values: Vec<Sample> = samples
            .into_iter()
            .map(|s| {
                s.unwrap_or(Sample {
                    region: u32::MAX,
                    label: u32::MAX,
                    ..Sample::default()
                })
            })
            .collect();
        let out = samples_dict(py, &values, &[n])?;
        out.set_item("hit", Array1::from_vec(hit).into_pyarray(py))?;
        Ok(out)
    }

    fn __repr__(&self) -> String {
        format!(
            "<sdf_textures.Texture preset={:?}, {} triangles>",
            self.preset,
            self.inner.mesh().triangles().len()
        )
    }
}

/// The extension module: `sdf_textures` re-exports everything here.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("SdfError", m.py().get_type::<SdfError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_function(wrap_pyfunction!(presets, m)?)?;
    m.add_function(wrap_pyfunction!(flat, m)?)?;
    m.add_function(wrap_pyfunction!(bake, m)?)?;
    m.add_class::<Texture>()?;
    // The map names `bake(maps=...)` and `flat` know.
    let names: Vec<&str> = MapKind::ALL.map(MapKind::name).to_vec();
    m.add("MAPS", names)?;
    Ok(())
}
