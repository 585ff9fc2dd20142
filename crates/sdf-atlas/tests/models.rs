//! Targets on the shared real models: utilisation >= 0.60 and mean area stretch <= 1.2 at
//! 2048 with padding 4, and a valid layout (no flips, no overlaps, padding kept).

use glam::DVec2;
use sdf_atlas::{Atlas, AtlasParams, generate};
use std::path::Path;

mod common;
use common::{MODELS, load_obj as load};

fn uv_up(atlas: &Atlas, v: u32) -> DVec2 {
    let p = atlas.uvs[v as usize].as_dvec2();
    DVec2::new(p.x, 1.0 - p.y)
}

fn cross(a: DVec2, b: DVec2) -> f64 {
    a.x * b.y - a.y * b.x
}

/// Chart owning each texel centre; panics on a texel centre inside two triangles.
fn owners(atlas: &Atlas, res: usize) -> Vec<u32> {
    let mut owner = vec![u32::MAX; res * res];
    let mut count = vec![0u8; res * res];
    for (t, out) in atlas.triangles.iter().enumerate() {
        let tri = out.map(|v| uv_up(atlas, v) * res as f64);
        let lo = tri[0].min(tri[1]).min(tri[2]);
        let hi = tri[0].max(tri[1]).max(tri[2]);
        for y in (lo.y.floor().max(0.0) as usize)..(hi.y.ceil() as usize).min(res) {
            for x in (lo.x.floor().max(0.0) as usize)..(hi.x.ceil() as usize).min(res) {
                let p = DVec2::new(x as f64 + 0.5, y as f64 + 0.5);
                if (0..3).all(|e| cross(tri[(e + 1) % 3] - tri[e], p - tri[e]) > 1e-9) {
                    count[y * res + x] += 1;
                    owner[y * res + x] = atlas.triangle_chart[t];
                }
            }
        }
    }
    let doubles = count.iter().filter(|&&c| c > 1).count();
    assert_eq!(doubles, 0, "{doubles} texels covered twice");
    owner
}

#[test]
fn shared_models_meet_targets() {
    let dir = Path::new(MODELS);
    if !dir.is_dir() {
        println!(
            "SKIPPED: {} is missing; the shared-model targets were not checked",
            dir.display()
        );
        return;
    }
    let params = AtlasParams {
        resolution: 2048,
        padding: 4,
        ..Default::default()
    };
    // Targets on the first three; the others (open, several components, quads) must only
    // give a valid layout.
    for name in ["bunny", "giraffe", "cow", "suzanne", "spot"] {
        let targets = matches!(name, "bunny" | "giraffe" | "cow");
        let (pos, tris) = load(&dir.join(format!("{name}.obj")));
        let t = std::time::Instant::now();
        let atlas = generate(&pos, &tris, &params).expect("atlas");
        println!(
            "{name}: {} triangles, {} charts, utilisation {:.3}, stretch {:.3}, L2 {:.3}, {:.0} ms",
            tris.len(),
            atlas.charts,
            atlas.utilisation,
            atlas.stretch,
            atlas.l2_stretch,
            t.elapsed().as_secs_f64() * 1e3
        );
        assert_eq!(atlas.triangles.len(), tris.len());
        if targets {
            assert!(
                atlas.utilisation >= 0.60,
                "{name}: utilisation {}",
                atlas.utilisation
            );
            assert!(atlas.stretch <= 1.2, "{name}: stretch {}", atlas.stretch);
        }
        // A face repeated on the same three vertices lies on its twin, mirrored where it is
        // wound the other way (the back of a double-sided face).
        let mut faces = std::collections::HashSet::new();
        for (t, out) in atlas.triangles.iter().enumerate() {
            assert_eq!(out.map(|v| atlas.vertex_source[v as usize]), tris[t]);
            let mut key = tris[t].map(|v| pos[v as usize].to_array().map(|x| (x + 0.0).to_bits()));
            key.sort_unstable();
            let repeated = !faces.insert(key);
            if atlas.triangle_chart[t] != u32::MAX && !repeated {
                let [a, b, c] = out.map(|v| uv_up(&atlas, v));
                assert!(cross(b - a, c - a) > 0.0, "{name}: triangle {t} flipped");
            }
        }
        assert!(
            atlas
                .uvs
                .iter()
                .all(|uv| uv.cmpge(glam::Vec2::ZERO).all() && uv.cmple(glam::Vec2::ONE).all())
        );
        // Texel centres of different charts are more than `padding` texels apart.
        let res = params.resolution as usize;
        let owner = owners(&atlas, res);
        let p = params.padding as usize;
        for y in 0..res {
            for x in 0..res {
                let c = owner[y * res + x];
                if c == u32::MAX {
                    continue;
                }
                for yy in y.saturating_sub(p)..=(y + p).min(res - 1) {
                    for xx in x.saturating_sub(p)..=(x + p).min(res - 1) {
                        let d = owner[yy * res + xx];
                        assert!(
                            d == u32::MAX || d == c,
                            "{name}: charts {c} and {d} touch at {x},{y}"
                        );
                    }
                }
            }
        }
    }
}
