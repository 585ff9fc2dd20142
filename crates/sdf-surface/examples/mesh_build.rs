//! Times the surface mesh alone (`TriMesh::new`: weld, deduplication, edges, winding,
//! components) on one OBJ: `cargo run --release -p sdf-surface --example mesh_build --
//! MODEL.obj` prints the best of five builds.

#[path = "../tests/common/mod.rs"]
mod common;

fn main() {
    let Some(path) = std::env::args().nth(1) else {
        eprintln!("usage: mesh_build MODEL.obj");
        std::process::exit(2);
    };
    let Some((positions, triangles)) = common::load_obj(std::path::Path::new(&path)) else {
        eprintln!("{path}: not found");
        std::process::exit(1);
    };
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        let start = std::time::Instant::now();
        match sdf_surface::TriMesh::new(&positions, &triangles) {
            Ok(mesh) => drop(std::hint::black_box(mesh)),
            Err(e) => {
                eprintln!("{path}: {e}");
                std::process::exit(1);
            }
        }
        best = best.min(start.elapsed().as_secs_f64());
    }
    println!(
        "{path}: {} triangles, TriMesh::new best of 5: {best:.3} s",
        triangles.len()
    );
}
