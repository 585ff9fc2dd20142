//! Writes the seed corpus into `crates/sdf-fuzz/corpus/<target>/`, then checks that every
//! seed loads (a seed the readers refuse would only test their error paths).

use std::path::Path;

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("corpus");
    let n = sdf_fuzz::seeds::write_all(&root).expect("cannot write the seed corpus");
    println!("{n} seeds written under {}", root.display());
}
