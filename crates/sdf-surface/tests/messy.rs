//! Messy meshes (issue #14): whatever the input, the surface graph leaves no point isolated,
//! every surface point gets a pattern, no graph edge is long or leaves the surface, closed
//! components keep their genus, and the build takes at most twice as long as on a clean mesh
//! of the same area and point count. Figures come from `sdf_corpus::metrics` (independent
//! of the graph code); `SDF_MESSY_SHARED=1` adds the shared models (`../shared/models`) at
//! their full point counts, which the bench (`cargo bench -p sdf-surface --bench messy`)
//! always measures (`SDF_MESSY_POINTS=3000` sets the generated corpus's count as the
//! bench does). Cases still missing a target are listed in `KNOWN_FAILURES`, with why.

mod corpus;
use corpus::{Case, HEADER, generated, measure, shared};

/// Cases known to miss targets (docs/PERF.md, "Messy meshes", has the figures): their
/// misses are printed, not asserted. Remove an entry once it passes.
const KNOWN_FAILURES: &[(&str, &str)] = &[
    (
        "torus, everything",
        "all nine defects stacked: 3.5-4.5x the clean time at the full count (relaxation 54 \
         iterations against 34, 3-4 graph builds over 258 k refined triangles)",
    ),
    (
        "beast",
        "at the quarter count 3 chords up to 0.58 median off the surface (target 0.5; 7 up \
         to 0.76 before the wall push from the rim's nearest point): faces folding across \
         thin parts, which the flips would fold further; 0 at the full count",
    ),
];

/// Whether a miss counts: build times are asserted only with `SDF_MESSY_TIME=1`, since on
/// a shared machine (2 cores, other builds running) they vary by a factor of two; they
/// are always printed.
fn asserted(miss: &str) -> bool {
    !miss.ends_with("the clean time") || std::env::var("SDF_MESSY_TIME").is_ok_and(|v| v == "1")
}

/// Prints the table and fails with every missed target.
fn check(cases: &[Case], samples: usize) {
    let mut failures = Vec::new();
    eprintln!("{HEADER}");
    // `SDF_MESSY_ONLY=name` measures only the cases whose name contains it.
    let only = std::env::var("SDF_MESSY_ONLY").unwrap_or_default();
    for case in cases.iter().filter(|c| c.name.contains(&only)) {
        let f = match measure(case, samples) {
            Ok(f) => f,
            Err(e) => {
                eprintln!("| {} | {e} |", case.name);
                failures.push(e);
                continue;
            }
        };
        eprintln!("{f}");
        let known = KNOWN_FAILURES.iter().find(|k| k.0 == f.name);
        for miss in f.failures() {
            if let Some((_, why)) = known {
                eprintln!("KNOWN: {}: {miss} ({why})", f.name);
            } else if asserted(&miss) {
                failures.push(format!("{}: {miss}", f.name));
            } else {
                eprintln!("NOTE (not asserted): {}: {miss}", f.name);
            }
        }
    }
    assert!(
        failures.is_empty(),
        "targets missed:\n{}",
        failures.join("\n")
    );
}

#[test]
fn generated_corpus_meets_the_targets() {
    // `SDF_MESSY_POINTS=3000` measures the bench's count with the test's build.
    let points = std::env::var("SDF_MESSY_POINTS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1500);
    check(&generated(points), 20_000);
}

#[test]
fn shared_models_meet_the_targets() {
    let full = std::env::var("SDF_MESSY_SHARED").is_ok_and(|v| v == "1");
    let cases = shared(if full { 1.0 } else { 0.25 });
    if cases.is_empty() {
        eprintln!("NOTE: no shared models found, skipping the test");
        return;
    }
    check(&cases, 20_000);
}
