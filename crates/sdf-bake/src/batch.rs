//! `sdf-bake batch MANIFEST.toml`: many bakes from one list, for asset libraries.
//!
//! Each job runs as a child `sdf-bake` process with `--json`, so a job that fails (or runs
//! out of memory) cannot take the others down, and its one-line error lands in the report.
//! Jobs run side by side over the cores; a job whose outputs exist with a record of the same
//! inputs (file hashes, arguments, tool version) beside them is skipped, so an interrupted
//! batch resumes where it stopped. `--job N` runs one job, for render-farm managers that fan
//! a list out over machines.

use anyhow::{Context, Result, bail};
use sdf_io::{Access, Folder, OutputSet};
use serde::Deserialize;
use serde_json::{Value, json};
use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Mutex;
use std::time::Instant;

/// A manifest: defaults and jobs. Paths are relative to the manifest's folder.
#[derive(Deserialize, Debug)]
#[serde(deny_unknown_fields)]
struct Manifest {
    #[serde(default)]
    defaults: JobSpec,
    #[serde(default)]
    job: Vec<JobSpec>,
}

/// One bake; every field may come from `[defaults]`.
#[derive(Deserialize, Debug, Default, Clone)]
#[serde(deny_unknown_fields)]
struct JobSpec {
    model: Option<String>,
    preset: Option<String>,
    seed: Option<u64>,
    size: Option<usize>,
    output: Option<String>,
    /// Further `sdf-bake` options, as on the command line.
    options: Option<Vec<String>>,
}

/// A job ready to run: the child's arguments and where its record goes.
struct Job {
    index: usize,
    args: Vec<String>,
    output: PathBuf,
    record: PathBuf,
}

/// Options of `sdf-bake batch`.
struct BatchArgs {
    manifest: PathBuf,
    job: Option<usize>,
    parallel: usize,
    report: Option<PathBuf>,
    access: Access,
}

const USAGE: &str = "usage: sdf-bake batch MANIFEST.toml [--job N] [--parallel K] [--report OUT.jsonl] [--allow-outside-paths]";

fn parse_args(args: &[String]) -> Result<BatchArgs> {
    let mut out = BatchArgs {
        manifest: PathBuf::new(),
        job: None,
        parallel: std::thread::available_parallelism().map_or(1, |n| n.get()),
        report: None,
        access: Access::Confined,
    };
    let mut manifest = None;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        let mut value = |name: &str| {
            it.next()
                .cloned()
                .with_context(|| format!("{name} needs a value; {USAGE}"))
        };
        match a.as_str() {
            "--job" => {
                let n: usize = value("--job")?
                    .parse()
                    .context("--job takes a job number")?;
                if n == 0 {
                    bail!("--job counts from 1");
                }
                out.job = Some(n - 1);
            }
            "--parallel" => {
                out.parallel = value("--parallel")?
                    .parse()
                    .ok()
                    .filter(|&k| k > 0)
                    .context("--parallel takes a number of jobs at once, at least 1")?;
            }
            "--report" => out.report = Some(value("--report")?.into()),
            "--allow-outside-paths" => out.access = Access::Anywhere,
            "-h" | "--help" => {
                println!("{USAGE}\n\n{}", HELP.trim());
                std::process::exit(0);
            }
            s if s.starts_with('-') => bail!("unknown option {s}; {USAGE}"),
            s if manifest.is_none() => manifest = Some(PathBuf::from(s)),
            s => bail!("unexpected argument {s}; {USAGE}"),
        }
    }
    out.manifest = manifest.with_context(|| format!("no manifest given; {USAGE}"))?;
    Ok(out)
}

const HELP: &str = "
Bakes every [[job]] of MANIFEST.toml (model, preset, seed, size, output, options; any of them
may be set once under [defaults]), K at a time (default: one per core). A job whose outputs
exist beside a matching record (OUTPUT.job.json: input hashes, arguments, tool version) is
skipped. Failed jobs do not stop the others. One JSON line per job goes to stdout and to the
report (default: MANIFEST.report.jsonl); the exit status is 1 if any job failed.
--job N runs job N alone (counting from 1).";

/// Runs a batch; the process exit code.
pub fn main(args: &[String]) -> Result<i32> {
    let args = parse_args(args)?;
    let text = sdf_io::read_file("manifest", &args.manifest, sdf_io::limits::TEXT)?;
    let text = String::from_utf8(text).context("the manifest is not UTF-8")?;
    let manifest: Manifest = toml::from_str(&text)
        .map_err(|e| anyhow::anyhow!("{}: {}", args.manifest.display(), e.message()))?;
    let folder = Folder::of(&args.manifest, args.access)?;
    // A job that cannot even be set up (a missing model) fails alone, like one that fails
    // while baking.
    let jobs: Vec<Result<Job, (usize, String)>> = manifest
        .job
        .iter()
        .enumerate()
        .map(|(i, spec)| {
            job(i, &manifest.defaults, spec, &folder, args.access)
                .map_err(|e| (i, sdf_core::report::one_line(e.as_ref())))
        })
        .collect();
    if jobs.is_empty() {
        bail!("{}: the manifest has no [[job]]", args.manifest.display());
    }
    let selected: Vec<&Result<Job, (usize, String)>> =
        match args.job {
            Some(n) => vec![jobs.get(n).with_context(|| {
                format!("--job {}: the manifest has {} jobs", n + 1, jobs.len())
            })?],
            None => jobs.iter().collect(),
        };
    let report = args
        .report
        .clone()
        .unwrap_or_else(|| args.manifest.with_extension("report.jsonl"));
    OutputSet::check(
        &[sdf_io::Planned {
            option: "--report",
            path: report.clone(),
            extensions: &["jsonl"],
        }],
        &[&args.manifest],
    )?;
    let lines = run_all(&selected, args.parallel, folder.path());
    let failed = lines.iter().filter(|l| l["status"] == "failed").count();
    let mut set = OutputSet::new("sdf-bake");
    set.write(&report, |f| {
        for line in &lines {
            writeln!(f, "{line}")?;
        }
        Ok::<_, std::io::Error>(())
    })?;
    set.commit()?;
    eprintln!(
        "{} jobs: {} baked, {} skipped, {failed} failed; report {}",
        lines.len(),
        lines.iter().filter(|l| l["status"] == "ok").count(),
        lines.iter().filter(|l| l["status"] == "skipped").count(),
        report.display()
    );
    Ok(if failed > 0 { 1 } else { 0 })
}

use std::io::Write as _;

/// A job's child arguments from its spec over the defaults; paths checked against the
/// manifest's folder.
fn job(
    index: usize,
    defaults: &JobSpec,
    spec: &JobSpec,
    folder: &Folder,
    access: Access,
) -> Result<Job> {
    let pick = |a: &Option<String>, b: &Option<String>| a.clone().or_else(|| b.clone());
    let n = index + 1;
    let model =
        pick(&spec.model, &defaults.model).with_context(|| format!("job {n} has no model"))?;
    let preset = pick(&spec.preset, &defaults.preset).unwrap_or_else(|| "giraffe".into());
    let model_path = if model.starts_with("builtin:") {
        PathBuf::from(&model)
    } else {
        folder.resolve(&format!("model of job {n}"), &model)?
    };
    let stem = Path::new(&model).file_stem().map_or("model".into(), |s| {
        s.to_string_lossy().replace("builtin:", "")
    });
    let output = pick(&spec.output, &defaults.output).unwrap_or_else(|| {
        format!(
            "{stem}_{}.glb",
            Path::new(&preset)
                .file_stem()
                .map_or("preset".into(), |s| s.to_string_lossy())
        )
    });
    let output = folder.output(&format!("output of job {n}"), &output)?;
    let mut args = vec![model_path.to_string_lossy().into_owned()];
    args.extend(["--preset".into(), preset]);
    if let Some(seed) = spec.seed.or(defaults.seed) {
        args.extend(["--seed".into(), seed.to_string()]);
    }
    if let Some(size) = spec.size.or(defaults.size) {
        args.extend(["--size".into(), size.to_string()]);
    }
    args.extend(["-o".into(), output.to_string_lossy().into_owned()]);
    args.extend(defaults.options.iter().flatten().cloned());
    args.extend(spec.options.iter().flatten().cloned());
    if access == Access::Anywhere {
        args.push("--allow-outside-paths".into());
    }
    let record = output.with_extension("job.json");
    Ok(Job {
        index,
        args,
        output,
        record,
    })
}

/// Runs `jobs`, `parallel` at a time, each child with its share of the cores; the report
/// lines in job order.
fn run_all(jobs: &[&Result<Job, (usize, String)>], parallel: usize, dir: &Path) -> Vec<Value> {
    let mut lines: Vec<(usize, Value)> = Vec::new();
    for (i, e) in jobs.iter().filter_map(|j| j.as_ref().err()) {
        let line = json!({"job": i + 1, "status": "failed", "error": e});
        println!("{line}");
        lines.push((*i, line));
    }
    let jobs: Vec<&Job> = jobs.iter().filter_map(|j| j.as_ref().ok()).collect();
    let parallel = parallel.min(jobs.len()).max(1);
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let threads = (cores / parallel).max(1);
    let queue = Mutex::new(jobs.iter().copied().collect::<VecDeque<&Job>>());
    let lines = Mutex::new(lines);
    std::thread::scope(|s| {
        for _ in 0..parallel {
            s.spawn(|| {
                loop {
                    let Some(job) = queue.lock().expect("queue").pop_front() else {
                        break;
                    };
                    let line = run_one(job, threads, dir);
                    println!("{line}");
                    lines.lock().expect("lines").push((job.index, line));
                }
            });
        }
    });
    let mut lines = lines.into_inner().expect("lines");
    lines.sort_by_key(|(i, _)| *i);
    lines.into_iter().map(|(_, l)| l).collect()
}

/// One job: skipped if its record matches, else baked by a child process and recorded.
fn run_one(job: &Job, threads: usize, dir: &Path) -> Value {
    let start = Instant::now();
    let mut line = json!({"job": job.index + 1, "output": job.output, "args": job.args});
    if let Some(previous) = up_to_date(job) {
        line["status"] = json!("skipped");
        line["summary"] = previous;
        return line;
    }
    let result = Command::new(std::env::current_exe().unwrap_or_else(|_| "sdf-bake".into()))
        .args(&job.args)
        .args(["--json", "-q"])
        .current_dir(dir)
        .env("RAYON_NUM_THREADS", threads.to_string())
        .output();
    line["seconds"] = json!(start.elapsed().as_secs_f64());
    let outcome = match result {
        Err(e) => Err(format!("cannot start sdf-bake: {e}")),
        Ok(o) if !o.status.success() => {
            let stderr = String::from_utf8_lossy(&o.stderr);
            Err(stderr
                .lines()
                .rev()
                .find(|l| !l.trim().is_empty())
                .map_or_else(
                    || format!("sdf-bake ended with {}", o.status),
                    |l| l.trim_start_matches("sdf-bake: error: ").to_string(),
                ))
        }
        Ok(o) => serde_json::from_slice::<Value>(&o.stdout)
            .map_err(|e| format!("unreadable summary from sdf-bake: {e}"))
            .and_then(|summary| record(job, &summary).map(|()| summary)),
    };
    match outcome {
        Ok(summary) => {
            line["status"] = json!("ok");
            line["summary"] = summary;
        }
        Err(e) => {
            line["status"] = json!("failed");
            line["error"] = json!(e);
        }
    }
    line
}

/// What a job's outcome depends on: its arguments, the tool version and every input file's
/// hash.
fn fingerprint(job: &Job, inputs: &[PathBuf]) -> Result<Value, String> {
    let mut hashes = serde_json::Map::new();
    for path in inputs {
        let bytes =
            sdf_io::read_file("input", path, sdf_io::limits::MODEL).map_err(|e| e.to_string())?;
        hashes.insert(
            path.to_string_lossy().into_owned(),
            json!(blake3::hash(&bytes).to_hex().as_str()),
        );
    }
    Ok(json!({
        "version": env!("CARGO_PKG_VERSION"),
        "args": job.args,
        "inputs": hashes,
    }))
}

/// Writes the job's record beside its output: the fingerprint of what it was made from, and
/// the bake's summary.
fn record(job: &Job, summary: &Value) -> Result<(), String> {
    let inputs: Vec<PathBuf> = summary["inputs"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|v| v.as_str().map(PathBuf::from))
        .collect();
    let record = json!({"fingerprint": fingerprint(job, &inputs)?, "summary": summary});
    let mut set = OutputSet::new("sdf-bake");
    let text = serde_json::to_vec_pretty(&record).map_err(|e| e.to_string())?;
    set.write(&job.record, |f| f.write_all(&text))
        .map_err(|e| e.to_string())?;
    set.commit().map_err(|e| e.to_string())
}

/// The recorded summary if the job's outputs exist and its record matches what it would be
/// made from now.
fn up_to_date(job: &Job) -> Option<Value> {
    let bytes = sdf_io::read_file("job record", &job.record, sdf_io::limits::TEXT).ok()?;
    let record: Value = serde_json::from_slice(&bytes).ok()?;
    let summary = &record["summary"];
    let outputs = summary["outputs"].as_array()?;
    if !job.output.exists()
        || outputs
            .iter()
            .any(|o| o.as_str().is_none_or(|p| !Path::new(p).exists()))
    {
        return None;
    }
    let inputs: Vec<PathBuf> = summary["inputs"]
        .as_array()?
        .iter()
        .filter_map(|v| v.as_str().map(PathBuf::from))
        .collect();
    (fingerprint(job, &inputs).ok()? == record["fingerprint"]).then(|| summary.clone())
}
