//! The messy-mesh corpus (issue #14): build times of messy against clean meshes of the same
//! area and point count, and the graph figures of every case (isolated points, hit rate,
//! edge lengths, chord deviation, topology of closed components), as a Markdown table.
//!
//! Run with `cargo bench -p sdf-surface --bench messy` (the shared models from
//! `../shared/models` at full point counts; `SDF_MESSY_ONLY=name` measures only the cases
//! whose name contains it).

#[path = "../tests/corpus/mod.rs"]
mod corpus;
use corpus::{HEADER, generated, measure, shared};

fn main() {
    let only = std::env::var("SDF_MESSY_ONLY").unwrap_or_default();
    let mut cases = generated(3000);
    cases.extend(shared(1.0));
    println!("{HEADER}");
    let mut missed = Vec::new();
    for case in cases.iter().filter(|c| c.name.contains(&only)) {
        match measure(case, 50_000) {
            Ok(f) => {
                println!("{f}");
                missed.extend(f.failures().into_iter().map(|m| format!("{}: {m}", f.name)));
            }
            Err(e) => {
                println!("| {} | {e} |", case.name);
                missed.push(e);
            }
        }
    }
    println!("\ntargets missed: {}", missed.len());
    for m in missed {
        println!("- {m}");
    }
}
