//! Times the batched contour-distance kernel (`contour_distances` over a `Batch`) on 64
//! segments, for profiling the field's inner loop.

use glam::Vec2;
use sdf_core::{Batch, contour_distances};
use sdf_core::{FieldParams, Segment};
fn main() {
    let segs: Vec<Segment<Vec2>> = (0..64)
        .map(|i| {
            Segment::new(
                Vec2::new(i as f32 * 0.01, 0.3),
                Vec2::new(i as f32 * 0.01 + 0.02, 0.31),
                0.5,
            )
        })
        .collect();
    let pts: Vec<Vec2> = (0..8)
        .map(|i| Vec2::new(0.1 + i as f32 * 0.001, 0.35))
        .collect();
    let b = Batch::new(&pts);
    let fp = FieldParams::default();
    let n = 200_000;
    let t = std::time::Instant::now();
    let mut acc = 0.0;
    for _ in 0..n {
        let d = contour_distances(std::hint::black_box(&b), segs.iter(), &fp, true);
        acc += d[3];
    }
    let e = t.elapsed();
    println!(
        "{acc} {:.2} ns per segment-lane",
        e.as_nanos() as f64 / (n as f64 * 64.0 * 8.0)
    );
}
