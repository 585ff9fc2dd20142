//! One build + render of the thesis's Table 6.1 case, for profilers (callgrind, perf).
use sdf_core::{BuildOptions, Evaluator, Preset};
fn main() {
    let size: usize = std::env::args()
        .nth(1)
        .and_then(|s| s.parse().ok())
        .unwrap_or(400);
    let p = Preset::builtin("random-binary").unwrap();
    let tex = p
        .build_flat(&BuildOptions {
            seed: 1,
            tileable: false,
        })
        .unwrap();
    let px = tex.render(size, size, Evaluator::Fast, None, |s| {
        sdf_core::encode_srgb8(s.colour[0])
    });
    println!("{}", px.iter().map(|&x| x as u64).sum::<u64>());
}
