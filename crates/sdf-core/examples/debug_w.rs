use glam::Vec2;
use sdf_core::*;
fn main() {
    let p = Preset::builtin("random-binary").unwrap();
    let tex = p
        .build_flat(&BuildOptions {
            seed: 3,
            tileable: false,
        })
        .unwrap();
    let n = 256;
    let img = tex.render(n, n, Evaluator::Fast, None, |s| *s);
    let (i, s) = img
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.weight.total_cmp(&b.1.weight))
        .unwrap();
    let q = (Vec2::new((i % n) as f32, (i / n) as f32) + 0.5) / n as f32;
    println!("min w {} at {q}", s.weight);
    let t = tex.texture();
    let f = tex.locate(q).unwrap();
    let fv = t.mesh().faces()[f as usize];
    println!(
        "face {f} verts {:?} groups {:?} labels {:?}",
        fv,
        fv.map(|v| t.regions().group_of(v)),
        fv.map(|v| t.labels().label[v as usize])
    );
    for fr in t.regions().face_regions(f) {
        let (a, b) = t.regions().entry_segments(fr);
        println!(
            "region {} in_i {} in_e {} nint {} next {} fields {:?}",
            fr.region,
            fr.in_interior,
            fr.in_exterior,
            a.len(),
            b.len(),
            t.region_fields(q, f, fr.region)
        );
    }
    let sn = t.sample(q, f, Evaluator::Naive);
    println!("naive w {}", sn.weight);
}
