use glam::Vec3;
use sdf_surface::{RelaxParams, TriMesh, relax_points};

fn main() {
    let name = std::env::args().nth(1).unwrap_or("spot".into());
    let count: usize = std::env::args()
        .nth(2)
        .map(|s| s.parse().unwrap())
        .unwrap_or(5000);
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
    let mesh = TriMesh::new(&pos, &tris).unwrap();
    let r = relax_points(&mesh, &RelaxParams::with_count(count)).unwrap();
    let p: Vec<Vec3> = r
        .points
        .iter()
        .map(|s| s.position(&mesh).unwrap())
        .collect();
    let d = r.spacing;
    // nn brute force, with/without filter
    let mut worst = vec![];
    for i in 0..p.len() {
        let ni = mesh.normals()[r.points[i].triangle as usize];
        let mut best = (f32::INFINITY, 0);
        for j in 0..p.len() {
            if j != i {
                let nj = mesh.normals()[r.points[j].triangle as usize];
                if ni.dot(nj) >= 0.0 {
                    let dd = p[i].distance(p[j]);
                    if dd < best.0 {
                        best = (dd, j);
                    }
                }
            }
        }
        worst.push((best.0 / d, i, best.1));
    }
    worst.sort_by(|a, b| a.0.total_cmp(&b.0));
    for &(dd, i, j) in worst.iter().take(6) {
        let (ti, tj) = (r.points[i].triangle as usize, r.points[j].triangle as usize);
        let sn = |k: usize| {
            mesh.smooth_normal(r.points[k].triangle, r.points[k].bary)
                .unwrap()
        };
        println!(
            "  smooth dot {:.3} ni {:?} nj {:?} tri areas {:e} {:e}",
            sn(i).dot(sn(j)),
            sn(i),
            sn(j),
            mesh.areas()[ti],
            mesh.areas()[tj]
        );
        println!(
            "close pair {dd:.3}: {i} {j} at {:?} bary {:?} {:?} ndot {:.3} tris {ti} {tj} adj {:?}",
            p[i],
            r.points[i].bary,
            r.points[j].bary,
            mesh.normals()[ti].dot(mesh.normals()[tj]),
            mesh.adjacency()[ti]
        );
    }
    if let Some(t) = std::env::var("TRI")
        .ok()
        .and_then(|s| s.parse::<u32>().ok())
    {
        let show = |t: u32| {
            println!(
                "tri {t}: {:?} n {:?} area {:e} adj {:?}",
                mesh.corners(t),
                mesh.normals()[t as usize],
                mesh.areas()[t as usize],
                mesh.adjacency()[t as usize]
            )
        };
        show(t);
        for &a in &mesh.adjacency()[t as usize] {
            show(a);
        }
        let inside: Vec<usize> = (0..p.len())
            .filter(|&i| r.points[i].triangle == t)
            .collect();
        println!("points in tri: {inside:?}");
    }
    // hole: vertices farthest from points
    let mut holes: Vec<(f32, usize)> = mesh
        .positions()
        .iter()
        .enumerate()
        .map(|(v, q)| {
            (
                p.iter()
                    .map(|x| x.distance(*q))
                    .fold(f32::INFINITY, f32::min)
                    / d,
                v,
            )
        })
        .collect();
    holes.sort_by(|a, b| b.0.total_cmp(&a.0));
    for &(h, v) in holes.iter().take(5) {
        println!("hole {h:.3} at vertex {v} {:?}", mesh.positions()[v]);
    }
}
#[allow(dead_code)]
fn dummy() {}
