//! `cargo bench -p sdf-atlas`: atlas figures and timings on the shared real models, and on
//! bunny subdivided twice (1.1 M triangles). `benches/xatlas_peer.py` gives the peer's
//! figures on the same meshes (see docs/PERF.md, "Atlas against xatlas").

use glam::Vec3;
use sdf_atlas::{AtlasParams, generate};
use std::collections::HashMap;
use std::path::Path;
use std::time::Instant;

#[path = "../tests/common/mod.rs"]
mod common;
use common::{MODELS, load_obj as load};

/// Each triangle into four at its edge midpoints (shared between neighbours), `levels`
/// times; the surface does not change, only the triangle count.
fn subdivide(
    mut pos: Vec<Vec3>,
    mut tris: Vec<[u32; 3]>,
    levels: u32,
) -> (Vec<Vec3>, Vec<[u32; 3]>) {
    for _ in 0..levels {
        let mut mid: HashMap<(u32, u32), u32> = HashMap::new();
        let mut out = Vec::with_capacity(4 * tris.len());
        for &[a, b, c] in &tris {
            let mut m = |u: u32, v: u32| {
                *mid.entry((u.min(v), u.max(v))).or_insert_with(|| {
                    pos.push(0.5 * (pos[u as usize] + pos[v as usize]));
                    (pos.len() - 1) as u32
                })
            };
            let (ab, bc, ca) = (m(a, b), m(b, c), m(c, a));
            out.extend([[a, ab, ca], [ab, b, bc], [ca, bc, c], [ab, bc, ca]]);
        }
        tris = out;
    }
    (pos, tris)
}

/// FNV-1a over the UV bits and the triangles: equal hashes mean the same layout (compare
/// `RAYON_NUM_THREADS=1` against 2).
fn layout_hash(atlas: &sdf_atlas::Atlas) -> u64 {
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    let words = (atlas
        .uvs
        .iter()
        .flat_map(|uv| [uv.x.to_bits(), uv.y.to_bits()]))
    .chain(atlas.triangles.iter().flatten().copied());
    for w in words {
        for b in w.to_le_bytes() {
            h = (h ^ b as u64).wrapping_mul(0x0100_0000_01b3);
        }
    }
    h
}

fn main() {
    let dir = Path::new(MODELS);
    if !dir.is_dir() {
        println!(
            "sdf-atlas bench: {} is missing, nothing to measure",
            dir.display()
        );
        return;
    }
    let params = AtlasParams::default();
    println!(
        "resolution {} padding {}, {} threads\n{:<14} {:>9} {:>7} {:>12} {:>8} {:>8} {:>9} {:>16}",
        params.resolution,
        params.padding,
        rayon::current_num_threads(),
        "model",
        "triangles",
        "charts",
        "utilisation",
        "stretch",
        "L2",
        "time ms",
        "UV hash"
    );
    // `cargo bench -p sdf-atlas -- bunny cow` measures only those ("x2": the big one).
    let only: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with("--"))
        .collect();
    let models = ["bunny", "ogre", "beast", "giraffe", "cow", "bunny x2"];
    for name in models {
        if !only.is_empty()
            && !only
                .iter()
                .any(|o| name == o || (o == "x2" && name.ends_with("x2")))
        {
            continue;
        }
        let file = dir.join(format!("{}.obj", name.trim_end_matches(" x2")));
        if !file.is_file() {
            println!("{name:<14} skipped: {} absent", file.display());
            continue;
        }
        let (pos, tris) = load(&file);
        let (pos, tris, runs) = if name.ends_with(" x2") {
            let (p, t) = subdivide(pos, tris, 2);
            (p, t, 1)
        } else {
            (pos, tris, 3)
        };
        // One warm-up run (thread pool start, page faults), then the best of three (one
        // for the big mesh).
        let mut best = f64::INFINITY;
        let mut atlas = generate(&pos, &tris, &params).expect("atlas");
        for _ in 0..runs {
            let t = Instant::now();
            atlas = generate(&pos, &tris, &params).expect("atlas");
            best = best.min(t.elapsed().as_secs_f64() * 1e3);
        }
        println!(
            "{:<14} {:>9} {:>7} {:>12.3} {:>8.3} {:>8.3} {:>9.1} {:>16x}",
            name,
            tris.len(),
            atlas.charts,
            atlas.utilisation,
            atlas.stretch,
            atlas.l2_stretch,
            best,
            layout_hash(&atlas)
        );
    }
}
