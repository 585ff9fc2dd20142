use sdf_core::{BuildOptions, Preset};
fn main() {
    let n: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(500);
    let p = Preset::builtin("random-binary").unwrap();
    let mut acc = 0usize;
    let t0 = std::time::Instant::now();
    for i in 0..n {
        let tex = p
            .build_flat(&BuildOptions {
                seed: 1 + i as u64 % 3,
                tileable: false,
            })
            .unwrap();
        acc += tex.texture().mesh().num_faces();
    }
    eprintln!(
        "{:.3} ms per build",
        t0.elapsed().as_secs_f64() * 1e3 / n as f64
    );
    println!("{acc}");
}
