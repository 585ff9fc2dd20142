//! The bake's load stage on one model: `cargo run --release -p sdf-bake --example load_stage
//! -- MODEL` prints the time of `load::load` and of the surface mesh (built by the OBJ
//! winding check, or afresh), as the pipeline takes them.

use std::time::Instant;

fn main() {
    let Some(path) = std::env::args().nth(1) else {
        eprintln!("usage: load_stage MODEL");
        std::process::exit(2);
    };
    let t = Instant::now();
    let mut model = match sdf_bake::load::load(path.as_ref(), sdf_io::Access::Confined) {
        Ok(m) => m,
        Err(e) => {
            eprintln!("{e:#}");
            std::process::exit(1)
        }
    };
    let loaded = t.elapsed();
    let t = Instant::now();
    let reused = model.mesh.is_some();
    let mesh = match model.mesh.take() {
        Some(mesh) => mesh,
        None => match sdf_surface::TriMesh::new(&model.positions, &model.triangles) {
            Ok(mesh) => mesh,
            Err(e) => {
                eprintln!("{path}: unusable mesh: {e}");
                std::process::exit(1)
            }
        },
    };
    println!(
        "{path}: {} triangles; load {:.3} s, surface mesh {:.3} s ({})",
        mesh.triangle_count(),
        loaded.as_secs_f64(),
        t.elapsed().as_secs_f64(),
        if reused { "from loading" } else { "built" }
    );
}
