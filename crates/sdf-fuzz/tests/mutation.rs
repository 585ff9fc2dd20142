//! A bounded mutation run in the normal test suite: every regression input unmutated, then a
//! fixed number of mutated cases per target from its committed corpus, with a fixed seed, in
//! process. A panic, or a case slower than [`SLOW`], writes the input to
//! `target/fuzz-failures/<target>-<n>` and fails with that path.
//!
//! The long runs are libFuzzer's (`crates/sdf-fuzz/fuzz`, see `docs/FUZZING.md`); this keeps
//! what they found fixed.

use sdf_fuzz::{TARGETS, mutate};
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Mutated cases per target, tuned so the whole run takes a few seconds on 2 cores.
fn cases(target: &str) -> usize {
    match target {
        "gltf" | "obj" => 150,
        "preset" => 100,
        "state" | "plugin" => 100,
        _ => 50,
    }
}

/// Largest mutated input.
const MAX_LEN: usize = 64 * 1024;

/// A case this slow is a hang (the runs take milliseconds each).
const SLOW: Duration = Duration::from_secs(10);

const SEED: u64 = 0x5d_f0_22;

fn corpus_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("corpus")
}

fn read_dir_sorted(dir: &Path) -> Vec<(PathBuf, Vec<u8>)> {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut files: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_file())
        .collect();
    files.sort();
    files
        .into_iter()
        .map(|p| {
            let bytes = std::fs::read(&p).unwrap();
            (p, bytes)
        })
        .collect()
}

/// Saves a failing input and returns where.
fn save_failure(target: &str, n: usize, input: &[u8]) -> PathBuf {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../target/fuzz-failures");
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{target}-{n}"));
    std::fs::write(&path, input).unwrap();
    path
}

/// Runs one case; on a panic or a hang, the failure message.
fn run(target: &str, f: fn(&[u8]), n: usize, input: &[u8], what: &str) -> Option<String> {
    let start = Instant::now();
    let result = catch_unwind(AssertUnwindSafe(|| f(input)));
    let took = start.elapsed();
    let problem = match result {
        Err(e) => {
            let message = e
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| e.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            format!("panicked ({message})")
        }
        Ok(()) if took > SLOW => format!("took {took:?}"),
        Ok(()) => return None,
    };
    let path = save_failure(target, n, input);
    Some(format!(
        "{target}: {what} {problem}; input saved to {}",
        path.display()
    ))
}

#[test]
fn regressions_and_mutations() {
    let regressions = read_dir_sorted(&corpus_dir().join("regressions"));
    let mut failures = Vec::new();
    let mut total = 0;
    for &(target, f) in TARGETS {
        let start = Instant::now();
        let prefix = format!("{target}-");
        let mut n = 0;
        for (path, bytes) in &regressions {
            let name = path.file_name().unwrap().to_string_lossy();
            if name.starts_with(&prefix) {
                let what = format!("regression {name}");
                failures.extend(run(target, f, n, bytes, &what));
                n += 1;
            }
        }
        let corpus = read_dir_sorted(&corpus_dir().join(target));
        assert!(!corpus.is_empty(), "no corpus for {target}");
        let mut rng = mutate::Rng::new(SEED ^ target.len() as u64);
        for i in 0..cases(target) {
            let (_, base) = &corpus[rng.below(corpus.len())];
            let (_, other) = &corpus[rng.below(corpus.len())];
            let input = mutate::mutate(&mut rng, base, other, MAX_LEN);
            failures.extend(run(target, f, n, &input, &format!("mutated case {i}")));
            n += 1;
        }
        total += n;
        eprintln!("{target}: {n} cases in {:?}", start.elapsed());
    }
    assert!(
        failures.is_empty(),
        "{} of {total} cases failed:\n{}",
        failures.len(),
        failures.join("\n")
    );
}
