//! The committed header is what cbindgen makes of the source: a changed signature or doc
//! comment without a regenerated header fails here (and so in CI).

use std::path::Path;

#[test]
fn the_committed_header_is_the_generated_one() {
    let crate_dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let config = cbindgen::Config::from_file(crate_dir.join("cbindgen.toml")).unwrap();
    // Only this crate's own files: no `cargo metadata`, no dependencies parsed.
    let bindings = cbindgen::Builder::new()
        .with_config(config)
        .with_src(crate_dir.join("src/lib.rs"))
        .generate()
        .expect("cbindgen parses the crate");
    let mut generated = Vec::new();
    bindings.write(&mut generated);
    let path = crate_dir.join("include/sdf_plugin.h");
    if std::env::var_os("SDF_UPDATE_HEADER").is_some() {
        std::fs::write(&path, &generated).unwrap();
        return;
    }
    let committed = std::fs::read(&path).unwrap_or_default();
    if committed != generated {
        let first = committed
            .split(|&b| b == b'\n')
            .zip(generated.split(|&b| b == b'\n'))
            .position(|(a, b)| a != b)
            .map_or("the end".into(), |l| format!("line {}", l + 1));
        panic!(
            "include/sdf_plugin.h is not what cbindgen generates from the source (first \
             difference at {first}); regenerate it with\n\n    \
             SDF_UPDATE_HEADER=1 cargo test -p sdf-plugin --test header\n"
        );
    }
}
