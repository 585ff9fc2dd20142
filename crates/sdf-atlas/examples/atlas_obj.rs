//! `cargo run --release -p sdf-atlas --example atlas_obj -- model.obj [resolution] [padding] [deviation] [chart stretch]`
//! prints the atlas figures for one OBJ file.

#[path = "../tests/common/mod.rs"]
mod common;
use sdf_atlas::{AtlasParams, generate};
use std::time::Instant;

fn main() {
    let mut args = std::env::args().skip(1);
    let path = args
        .next()
        .expect("usage: atlas_obj model.obj [resolution] [padding] [deviation] [chart stretch]");
    let mut params = AtlasParams::default();
    if let Some(r) = args.next() {
        params.resolution = r.parse().expect("resolution");
    }
    if let Some(p) = args.next() {
        params.padding = p.parse().expect("padding");
    }
    if let Some(d) = args.next() {
        params.max_normal_deviation = d.parse().expect("max normal deviation");
    }
    if let Some(s) = args.next() {
        params.max_chart_stretch = s.parse().expect("max chart stretch");
    }
    let (pos, tris) = common::load_obj(path.as_ref());
    let t = Instant::now();
    let atlas = generate(&pos, &tris, &params).expect("atlas");
    println!(
        "{path}: {} triangles, {} charts, utilisation {:.3}, stretch {:.4}, L2 {:.4}, {:.1} ms",
        tris.len(),
        atlas.charts,
        atlas.utilisation,
        atlas.stretch,
        atlas.l2_stretch,
        t.elapsed().as_secs_f64() * 1e3
    );
    if let Ok(out) = std::env::var("SDF_ATLAS_DUMP") {
        dump(&atlas, &out, 1024);
    }
}

/// Writes a binary PPM of the layout, one colour per chart (debugging aid).
fn dump(atlas: &sdf_atlas::Atlas, path: &str, n: usize) {
    let mut img = vec![0u8; n * n * 3];
    for (t, tri) in atlas.triangles.iter().enumerate() {
        let c = atlas.triangle_chart[t];
        if c == u32::MAX {
            continue;
        }
        let h = c.wrapping_mul(2654435761);
        let col = [
            (h >> 24) as u8 | 64,
            (h >> 16) as u8 | 64,
            (h >> 8) as u8 | 64,
        ];
        let p = tri.map(|v| atlas.uvs[v as usize] * n as f32);
        let lo = p[0].min(p[1]).min(p[2]);
        let hi = p[0].max(p[1]).max(p[2]);
        for y in (lo.y.floor().max(0.0) as usize)..(hi.y.ceil() as usize).min(n) {
            for x in (lo.x.floor().max(0.0) as usize)..(hi.x.ceil() as usize).min(n) {
                let q = glam::Vec2::new(x as f32 + 0.5, y as f32 + 0.5);
                let e = |a: glam::Vec2, b: glam::Vec2| (b - a).perp_dot(q - a);
                let (e0, e1, e2) = (e(p[0], p[1]), e(p[1], p[2]), e(p[2], p[0]));
                if (e0 <= 0.0 && e1 <= 0.0 && e2 <= 0.0) || (e0 >= 0.0 && e1 >= 0.0 && e2 >= 0.0) {
                    img[(y * n + x) * 3..(y * n + x) * 3 + 3].copy_from_slice(&col);
                }
            }
        }
    }
    let mut data = format!("P6 {n} {n} 255\n").into_bytes();
    data.extend_from_slice(&img);
    std::fs::write(path, data).expect("write dump");
}
