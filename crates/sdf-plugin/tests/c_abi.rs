//! Compiles `examples/evaluate.c` with gcc against the cdylib and checks its answers
//! against the Rust API on the same texture-state file.

use sdf_surface::{SurfaceOptions, SurfaceTexture, test_shapes};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// The cdylib cargo built beside this test (target/<profile>/deps or its parent).
fn library() -> PathBuf {
    let exe = std::env::current_exe().unwrap();
    let deps = exe.parent().unwrap().to_path_buf();
    for dir in [deps.clone(), deps.parent().unwrap().to_path_buf()] {
        for name in ["libsdf_plugin.so", "libsdf_plugin.dylib"] {
            if dir.join(name).exists() {
                return dir.join(name);
            }
        }
    }
    panic!("libsdf_plugin not found near {}", deps.display());
}

/// `readelf -d` of `file`, or `None` where readelf is missing.
fn dynamic_section(file: &Path) -> Option<String> {
    let o = Command::new("readelf").arg("-d").arg(file).output().ok()?;
    assert!(o.status.success(), "readelf -d {}", file.display());
    Some(String::from_utf8_lossy(&o.stdout).into_owned())
}

/// Compiles `examples/evaluate.c` as the header and the README say: the library under the
/// name of its SONAME in `lib`, linked with an rpath to it.
fn build_example(dir: &Path) -> PathBuf {
    let crate_dir = Path::new(env!("CARGO_MANIFEST_DIR"));
    let built = library();
    let lib = dir.join("lib");
    std::fs::create_dir_all(&lib).unwrap();
    let file = built.file_name().unwrap();
    std::fs::copy(&built, lib.join(file)).unwrap();
    let versioned = format!("libsdf_plugin.so.{}", sdf_plugin::SDF_ABI_VERSION);
    #[cfg(unix)]
    std::os::unix::fs::symlink(file, lib.join(&versioned)).unwrap();
    let exe = dir.join("evaluate");
    let o = Command::new("gcc")
        .arg(crate_dir.join("examples/evaluate.c"))
        .arg("-I")
        .arg(crate_dir.join("include"))
        .arg("-L")
        .arg(&lib)
        .arg("-lsdf_plugin")
        .arg(format!("-Wl,-rpath,{}", lib.display()))
        .args(["-Wall", "-Wextra", "-Werror", "-std=c99", "-o"])
        .arg(&exe)
        .output()
        .unwrap();
    assert!(
        o.status.success(),
        "gcc: {}",
        String::from_utf8_lossy(&o.stderr)
    );
    // On Linux the library names its ABI, and the program asks for that name.
    if cfg!(target_os = "linux")
        && let (Some(library), Some(program)) = (dynamic_section(&built), dynamic_section(&exe))
    {
        assert!(
            library.contains(&format!("Library soname: [{versioned}]")),
            "{library}"
        );
        assert!(
            program.contains(&format!("Shared library: [{versioned}]")),
            "{program}"
        );
    }
    exe
}

/// Parses a line the example prints for a hit and checks it against `want`.
fn check_line(line: &str, want: &sdf_surface::Sample) {
    let got: Vec<&str> = line.split(' ').collect();
    assert_eq!(got.len(), 10, "{line}");
    assert_eq!(got[0], "1", "{line}");
    let f = |k: usize| got[k].parse::<f32>().unwrap();
    for k in 0..3 {
        assert!(
            (f(1 + k) - want.colour[k]).abs() < 2e-6,
            "{line} vs {want:?}"
        );
    }
    assert!((f(4) - want.field).abs() < 2e-6, "{line} vs {want:?}");
    assert_eq!(got[5].parse::<u32>().unwrap(), want.region);
    assert_eq!(got[6].parse::<u32>().unwrap(), want.label);
    for (k, w) in [(7, want.height), (8, want.roughness), (9, want.metallic)] {
        assert!((f(k) - w).abs() < 2e-6, "{line} vs {want:?}");
        assert!((0.0..=1.0).contains(&f(k)), "{line}");
    }
}

/// Writes `raw` as an OBJ file.
fn write_obj(path: &Path, raw: &sdf_surface::RawMesh) {
    let mut s = String::new();
    for p in &raw.positions {
        s += &format!("v {:?} {:?} {:?}\n", p.x, p.y, p.z);
    }
    for t in &raw.triangles {
        s += &format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1);
    }
    std::fs::write(path, s).unwrap();
}

#[test]
fn the_c_example_matches_the_rust_api() {
    if Command::new("gcc").arg("--version").output().is_err() {
        eprintln!("skipping: gcc is not installed");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let raw = test_shapes::icosphere(2.0, 3);
    let mesh = raw.weld().unwrap();
    // Raised, sleeker patches made metallic here: every material value varies.
    let mut preset = sdf_core::Preset::builtin("giraffe").unwrap();
    preset.set("style.1.material.metallic", "0.7").unwrap();
    let texture = SurfaceTexture::build(
        &mesh,
        &preset.spec().unwrap(),
        &SurfaceOptions {
            seed: 3,
            points: Some(800),
            spacing: None,
        },
    )
    .unwrap();
    let state = dir.path().join("ball.sdfstate");
    std::fs::write(&state, texture.state(&preset).to_bytes()).unwrap();
    let model = dir.path().join("ball.obj");
    write_obj(&model, &raw);
    let exe = build_example(dir.path());

    let points: Vec<glam::Vec3> = (0..50)
        .map(|i| {
            let t = i as f32 * 0.7;
            glam::Vec3::new(t.cos() * t.sin(), (0.3 * t).cos(), t.sin()).normalize() * 2.0
        })
        .collect();
    let hits: Vec<(u32, f32, f32)> = (0..40u32)
        .map(|i| {
            (
                i * 31 % raw.triangles.len() as u32,
                0.1 + 0.015 * i as f32,
                0.2,
            )
        })
        .collect();
    let mut child = Command::new(&exe)
        .arg(&state)
        .arg(&model)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    {
        let stdin = child.stdin.as_mut().unwrap();
        for p in &points {
            writeln!(stdin, "{:.7} {:.7} {:.7}", p.x, p.y, p.z).unwrap();
        }
        writeln!(stdin, "triangles").unwrap();
        for (t, b1, b2) in &hits {
            writeln!(stdin, "{t} {b1:.7} {b2:.7}").unwrap();
        }
    }
    let o = child.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stdout} {stderr}");
    assert!(
        stderr.contains(&format!("libsdf_plugin {}", env!("CARGO_PKG_VERSION"))),
        "{stderr}"
    );
    let lines: Vec<&str> = stdout.lines().collect();
    assert_eq!(
        lines.len(),
        1 + points.len() + 2 + hits.len() + 1,
        "{stdout}"
    );
    let depth = texture.texture().params().maps.depth * texture.unit();
    let printed: f32 = lines[0].strip_prefix("depth ").unwrap().parse().unwrap();
    assert!(
        depth > 0.0 && (printed - depth).abs() <= 1e-6 * depth,
        "{printed} vs {depth}"
    );
    let (point_lines, rest) = lines[1..].split_at(points.len());
    for (line, p) in point_lines.iter().zip(&points) {
        // The C side read the point back from 7 decimals, as we do here.
        let q: Vec<f32> = format!("{:.7} {:.7} {:.7}", p.x, p.y, p.z)
            .split(' ')
            .map(|x| x.parse().unwrap())
            .collect();
        let want = texture
            .evaluate_point(glam::Vec3::new(q[0], q[1], q[2]))
            .unwrap();
        check_line(line, &want);
    }
    assert_eq!(rest[0], "batch 2");
    let n = raw.triangles.len();
    assert_eq!(
        rest[1],
        format!("mesh {n} {n} 1"),
        "every triangle maps straight"
    );
    for (line, &(t, b1, b2)) in rest[2..].iter().zip(&hits) {
        let (b1, b2): (f32, f32) = (
            format!("{b1:.7}").parse().unwrap(),
            format!("{b2:.7}").parse().unwrap(),
        );
        let [a, b, c] = raw.triangles[t as usize].map(|i| raw.positions[i as usize]);
        let p = a * (1.0 - b1 - b2) + b * b1 + c * b2;
        let want = texture.evaluate_point(p).unwrap();
        check_line(line, &want);
    }
    assert_eq!(rest[2 + hits.len()], "mesh batch 2");
    assert!(stderr.contains("no/such/file"));
}

/// Loads `bytes` as a state file through the C ABI: NULL and the message, or a texture.
fn load_through_abi(dir: &Path, bytes: &[u8]) -> Result<(), String> {
    let path = dir.join("hostile.sdfstate");
    std::fs::write(&path, bytes).unwrap();
    let c = std::ffi::CString::new(path.to_str().unwrap()).unwrap();
    // SAFETY: a NUL-terminated path; the texture is freed at once.
    unsafe {
        let t = sdf_plugin::sdf_texture_load(c.as_ptr());
        if t.is_null() {
            let e = std::ffi::CStr::from_ptr(sdf_plugin::sdf_last_error());
            return Err(e.to_string_lossy().into_owned());
        }
        sdf_plugin::sdf_texture_free(t);
    }
    Ok(())
}

#[test]
fn hostile_states_are_refused_without_hurting_the_host() {
    let dir = tempfile::tempdir().unwrap();
    let preset = sdf_core::Preset::builtin("leopard").unwrap();
    let tri = sdf_surface::TextureState {
        preset_name: "leopard".into(),
        preset_toml: preset.to_toml(),
        seed: 1,
        positions: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]],
        triangles: vec![[0, 1, 2]],
        points: vec![],
        spacing: None,
        revision: None,
    };
    // 100 000 points on one triangle ran for minutes; now it loads or is refused, in seconds.
    let crowded = sdf_surface::TextureState {
        points: (0..100_000u32)
            .map(|i| {
                let u = (i % 300) as f32 / 301.0 * 0.5;
                let v = (i / 300) as f32 / 334.0 * 0.5;
                (0, [1.0 - u - v, u, v])
            })
            .collect(),
        ..tri.clone()
    };
    let _ = load_through_abi(dir.path(), &crowded.to_bytes());
    // A point on a triangle that does not exist, and one off its triangle.
    for point in [
        (5, [0.3, 0.3, 0.4]),
        (0, [2.0, -0.5, -0.5]),
        (0, [f32::NAN, 0.5, 0.5]),
    ] {
        let bad = sdf_surface::TextureState {
            points: vec![point],
            ..tri.clone()
        };
        eprintln!("case {point:?}");
        assert!(
            load_through_abi(dir.path(), &bad.to_bytes()).is_err(),
            "{point:?}"
        );
    }
    // A length field claiming 2^40 positions in a file of a few bytes.
    let mut claim = b"SDFSTATE".to_vec();
    claim.extend_from_slice(&1u32.to_le_bytes());
    claim.extend_from_slice(&[1, b'x', 0, 1]); // name "x", empty TOML, seed 1
    claim.extend_from_slice(&[0x80, 0x80, 0x80, 0x80, 0x80, 0x20]); // varint 2^40
    eprintln!("claim");
    let e = load_through_abi(dir.path(), &claim).unwrap_err();
    assert!(!e.is_empty());
    // Not a regular file.
    #[cfg(unix)]
    {
        let c = std::ffi::CString::new("/dev/zero").unwrap();
        // SAFETY: a NUL-terminated path.
        let t = unsafe { sdf_plugin::sdf_texture_load(c.as_ptr()) };
        assert!(t.is_null());
    }
}

/// `sdf_texture_check_model` reads the model with the tools' reader: the model a state was
/// made from fits, a moved copy does not, and an unreadable file is an error.
/// A state baked before pattern revisions were recorded loads with a note; one baked now
/// loads without.
#[test]
fn older_states_load_with_a_note() {
    let dir = tempfile::tempdir().unwrap();
    let preset = sdf_core::Preset::builtin("leopard").unwrap();
    let options = SurfaceOptions {
        seed: 1,
        points: Some(200),
        spacing: None,
    };
    let mesh = test_shapes::icosphere(1.0, 2).weld().unwrap();
    let texture = SurfaceTexture::build(&mesh, &preset.spec().unwrap(), &options).unwrap();
    let now = texture.state(&preset);
    let before = sdf_surface::TextureState {
        revision: None,
        ..now.clone()
    };
    for (state, noted) in [(now, false), (before, true)] {
        let path = dir.path().join("ball.sdfstate");
        std::fs::write(&path, state.to_bytes()).unwrap();
        let c = std::ffi::CString::new(path.to_str().unwrap()).unwrap();
        // SAFETY: a NUL-terminated path; the note is read before the texture is freed.
        unsafe {
            let t = sdf_plugin::sdf_texture_load(c.as_ptr());
            assert!(!t.is_null());
            let note = sdf_plugin::sdf_texture_note(t);
            assert_eq!(!note.is_null(), noted);
            if noted {
                let text = std::ffi::CStr::from_ptr(note)
                    .to_string_lossy()
                    .into_owned();
                assert!(text.contains("pattern revision"), "{text}");
            }
            sdf_plugin::sdf_texture_free(t);
            assert!(sdf_plugin::sdf_texture_note(std::ptr::null()).is_null());
        }
    }
}

#[test]
fn the_model_check_tells_the_right_model() {
    let dir = tempfile::tempdir().unwrap();
    let raw = test_shapes::icosphere(1.0, 2);
    let obj = |offset: f32| {
        let mut s = String::new();
        for p in &raw.positions {
            s += &format!("v {} {} {}\n", p.x + offset, p.y, p.z);
        }
        for t in &raw.triangles {
            s += &format!("f {} {} {}\n", t[0] + 1, t[1] + 1, t[2] + 1);
        }
        s
    };
    let preset = sdf_core::Preset::builtin("leopard").unwrap();
    let options = SurfaceOptions {
        seed: 1,
        points: Some(300),
        spacing: None,
    };
    let texture =
        SurfaceTexture::build(&raw.weld().unwrap(), &preset.spec().unwrap(), &options).unwrap();
    let state = dir.path().join("ball.sdfstate");
    std::fs::write(&state, texture.state(&preset).to_bytes()).unwrap();
    std::fs::write(dir.path().join("ball.obj"), obj(0.0)).unwrap();
    std::fs::write(dir.path().join("moved.obj"), obj(0.5)).unwrap();
    let c = |p: &Path| std::ffi::CString::new(p.to_str().unwrap()).unwrap();
    let (state, good, moved) = (
        c(&state),
        c(&dir.path().join("ball.obj")),
        c(&dir.path().join("moved.obj")),
    );
    let missing = c(&dir.path().join("none.obj"));
    // SAFETY: NUL-terminated paths and a texture from sdf_texture_load, freed at the end.
    unsafe {
        let t = sdf_plugin::sdf_texture_load(state.as_ptr());
        assert!(!t.is_null());
        let error = || {
            std::ffi::CStr::from_ptr(sdf_plugin::sdf_last_error())
                .to_string_lossy()
                .into_owned()
        };
        assert_eq!(sdf_plugin::sdf_texture_check_model(t, good.as_ptr()), 1);
        assert_eq!(sdf_plugin::sdf_texture_check_model(t, moved.as_ptr()), 0);
        assert!(error().contains("not the model"), "{}", error());
        assert_eq!(sdf_plugin::sdf_texture_check_model(t, missing.as_ptr()), -1);
        assert!(error().contains("none.obj"), "{}", error());
        assert_eq!(sdf_plugin::sdf_texture_check_model(t, std::ptr::null()), -1);
        sdf_plugin::sdf_texture_free(t);
    }
}

/// `SdfSample.field` is finite and within the documented `[−L, L]` everywhere, also deep
/// inside a patch far wider than the contour windows (it used to be −5e17 there).
#[test]
fn the_field_is_finite_and_bounded_deep_inside_a_patch() {
    let dir = tempfile::tempdir().unwrap();
    let mesh = test_shapes::icosphere(2.0, 3).weld().unwrap();
    let mut preset = sdf_core::Preset::builtin("giraffe").unwrap();
    preset.set("points.spacing", "0.02").unwrap();
    preset.set("labels.site-spacing", "0.8").unwrap();
    let texture = SurfaceTexture::build(
        &mesh,
        &preset.spec().unwrap(),
        &SurfaceOptions {
            seed: 3,
            points: None,
            spacing: None,
        },
    )
    .unwrap();
    let limit = texture.texture().field_limit();
    let state = dir.path().join("ball.sdfstate");
    std::fs::write(&state, texture.state(&preset).to_bytes()).unwrap();
    let c = std::ffi::CString::new(state.to_str().unwrap()).unwrap();
    let mut deep = 0;
    // SAFETY: a NUL-terminated path, 3 floats per point, one sample out; freed at the end.
    unsafe {
        let t = sdf_plugin::sdf_texture_load(c.as_ptr());
        assert!(!t.is_null());
        for i in 0..400 {
            let a = i as f32 * 0.37;
            let p = [
                a.cos() * a.sin() * 2.0,
                (0.7 * a).cos() * 2.0,
                a.sin() * 2.0,
            ];
            let mut s = sdf_plugin::SdfSample::default();
            if sdf_plugin::sdf_texture_evaluate(t, p.as_ptr(), &mut s) == 1 {
                assert!(s.field.is_finite() && s.field.abs() <= limit, "{}", s.field);
                deep += usize::from(s.field < -0.5 * limit);
            }
        }
        sdf_plugin::sdf_texture_free(t);
    }
    assert!(deep > 0, "no point deep inside a patch");
}
