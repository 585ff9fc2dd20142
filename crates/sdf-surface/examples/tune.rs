use glam::Vec3;
use sdf_surface::{RelaxParams, TriMesh, quality, relax_points, test_shapes};
fn main() {
    let a: Vec<String> = std::env::args().collect();
    let name = a[1].as_str();
    let count: usize = a[2].parse().unwrap();
    let rf: f32 = a[3].parse().unwrap();
    let iters: u32 = a[4].parse().unwrap();
    let mesh = match name {
        "ico" => test_shapes::icosphere(1.0, 5).weld().unwrap(),
        "torus" => test_shapes::torus(1.0, 0.35, 160, 60).weld().unwrap(),
        "grid" => test_shapes::flat_grid(1.0, 40).weld().unwrap(),
        _ => {
            let path = format!(
                concat!(env!("CARGO_MANIFEST_DIR"), "/../../../shared/models/{}.obj"),
                name
            );
            let (models, _) = tobj::load_obj(
                &path,
                &tobj::LoadOptions {
                    triangulate: true,
                    single_index: false,
                    ..Default::default()
                },
            )
            .unwrap();
            let m = &models[0].mesh;
            let pos: Vec<Vec3> = m
                .positions
                .chunks(3)
                .map(|p| Vec3::new(p[0], p[1], p[2]))
                .collect();
            let tris: Vec<[u32; 3]> = m.indices.chunks(3).map(|t| [t[0], t[1], t[2]]).collect();
            TriMesh::new(&pos, &tris).unwrap()
        }
    };
    let mut p = RelaxParams::with_count(count);
    p.radius_factor = rf;
    p.max_iterations = iters;
    if let Some(t) = a.get(5) {
        p.tolerance = t.parse().unwrap();
    }
    let t0 = std::time::Instant::now();
    let r = relax_points(&mesh, &p).unwrap();
    let dt = t0.elapsed().as_secs_f64();
    let q = quality(&mesh, &r.points).unwrap();
    println!(
        "{name} n={count} rf={rf} it={} conv={} {dt:.3}s | {q}",
        r.iterations, r.converged
    );
}
