//! OBJ loading against tobj's own parse: `cargo run --release -p sdf-model --example obj_load
//! -- MODEL.obj [RUNS]` prints the best of RUNS (default 3) for tobj alone (the same bytes and
//! options the reader uses) and for `sdf_model::read` (read, index check, tobj, primitives),
//! and their ratio.

use std::time::{Duration, Instant};

fn best(runs: usize, mut f: impl FnMut()) -> Duration {
    (0..runs)
        .map(|_| {
            let t = Instant::now();
            f();
            t.elapsed()
        })
        .min()
        .unwrap_or_default()
}

fn main() {
    let mut args = std::env::args().skip(1);
    let Some(path) = args.next() else {
        eprintln!("usage: obj_load MODEL.obj [RUNS]");
        std::process::exit(2);
    };
    let runs = args.next().and_then(|r| r.parse().ok()).unwrap_or(3);
    let bytes = std::fs::read(&path).unwrap_or_else(|e| {
        eprintln!("{path}: {e}");
        std::process::exit(1)
    });
    let options = tobj::LoadOptions {
        triangulate: true,
        single_index: true,
        ignore_points: true,
        ignore_lines: true,
    };
    let mut triangles = 0;
    let tobj_time = best(runs, || {
        let (objects, _) = tobj::load_obj_buf(&mut &bytes[..], &options, |_| {
            Err(tobj::LoadError::OpenFileFailed)
        })
        .expect("tobj parses the file");
        triangles = objects.iter().map(|o| o.mesh.indices.len() / 3).sum();
    });
    let ours = best(runs, || {
        sdf_model::read(path.as_ref(), sdf_io::Access::Confined)
            .expect("the reader reads the file");
    });
    println!(
        "{path}: {triangles} triangles, {:.1} MB; tobj {:.3} s, sdf_model::read {:.3} s ({:.2}x)",
        bytes.len() as f64 / 1e6,
        tobj_time.as_secs_f64(),
        ours.as_secs_f64(),
        ours.as_secs_f64() / tobj_time.as_secs_f64()
    );
}
