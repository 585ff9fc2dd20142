//! Messy meshes (issue #14): whatever the input, the surface graph leaves no point isolated,
//! every surface point gets a pattern, no graph edge is long or leaves the surface, closed
//! components keep their genus, and the build takes at most twice as long as on a clean mesh
//! of the same area and point count. Figures come from `sdf_corpus::metrics` (independent
//! of the graph code); `SDF_MESSY_SHARED=1` adds the shared models (`../shared/models`) at
//! their full point counts, which the bench (`cargo bench -p sdf-surface --bench messy`)
//! always measures.

mod corpus;
use corpus::{Case, HEADER, generated, measure, shared};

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
        for miss in f.failures() {
            failures.push(format!("{}: {miss}", f.name));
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
    check(&generated(1500), 20_000);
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
