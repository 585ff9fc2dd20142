//! Prints what a texture-state file holds and how long rebuilding it takes:
//! `cargo run -p sdf-fuzz --example inspect_state -- FILE`.

use std::time::Instant;

fn main() {
    let path = std::env::args().nth(1).expect("usage: inspect_state FILE");
    let bytes = std::fs::read(&path).expect("cannot read the file");
    let state = match sdf_surface::TextureState::from_bytes(&bytes) {
        Ok(s) => s,
        Err(e) => return println!("not decoded: {e}"),
    };
    println!(
        "preset `{}` ({} bytes of TOML), seed {}, {} positions, {} triangles, {} points",
        state.preset_name,
        state.preset_toml.len(),
        state.seed,
        state.positions.len(),
        state.triangles.len(),
        state.points.len()
    );
    println!("{}", state.preset_toml);
    let start = Instant::now();
    let built = sdf_surface::SurfaceTexture::from_state(&state);
    let took = start.elapsed();
    match built {
        Ok(_) => println!("from_state: ok after {took:?}"),
        Err(e) => println!("from_state: error after {took:?}: {e}"),
    }
}
