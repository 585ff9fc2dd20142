//! The viewer's side of the security model: an OBJ's material library and maps and a scene
//! file's paths stay inside their file's folder, special files never block, and outputs get
//! ordinary permissions and never replace an input.

use std::path::Path;
use std::process::{Command, Output};

fn view(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_sdf-view"))
        .current_dir(dir)
        .args(args)
        .output()
        .expect("sdf-view runs")
}

fn refused(o: &Output, needle: &str) {
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "should fail cleanly: {err}");
    assert!(!err.contains("panicked"), "{err}");
    assert!(
        err.contains(needle),
        "error should mention `{needle}`: {err}"
    );
    assert_eq!(err.trim().lines().count(), 1, "one line: {err}");
}

const TETRA: &str = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n";
const SMALL: &[&str] = &["--width", "8", "--height", "8", "--spp", "1", "-q"];

fn render(dir: &Path, model: &str, out: &str, extra: &[&str]) -> Output {
    let mut args = vec!["render", model, "-o", out];
    args.extend_from_slice(SMALL);
    args.extend_from_slice(extra);
    view(dir, &args)
}

#[test]
fn obj_materials_and_maps_stay_inside_the_folder() {
    let top = tempfile::tempdir().unwrap();
    let dir = top.path().join("m");
    std::fs::create_dir(&dir).unwrap();
    image::RgbImage::new(2, 2)
        .save(top.path().join("outside.png"))
        .unwrap();
    std::fs::write(top.path().join("outside.mtl"), "newmtl a\nKd 1 0 0\n").unwrap();
    let obj = |mtl: &str| format!("mtllib {mtl}\nusemtl a\n{TETRA}");
    let cases = [
        ("abs.obj", obj("/dev/zero"), "is an absolute path"),
        ("up.obj", obj("../outside.mtl"), "lies outside the folder"),
        ("map.obj", obj("map.mtl"), "lies outside the folder"),
    ];
    std::fs::write(dir.join("map.mtl"), "newmtl a\nmap_Kd ../outside.png\n").unwrap();
    for (name, text, needle) in cases {
        std::fs::write(dir.join(name), text).unwrap();
        refused(&render(&dir, name, "o.png", &[]), needle);
        assert!(!dir.join("o.png").exists());
    }
    // Allowed on request.
    let o = render(&dir, "up.obj", "o.png", &["--allow-outside-paths"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // A missing library is only a warning, as before.
    std::fs::write(dir.join("gone.obj"), obj("gone.mtl")).unwrap();
    let o = render(&dir, "gone.obj", "g.png", &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn scene_paths_stay_inside_the_scenes_folder() {
    let top = tempfile::tempdir().unwrap();
    let dir = top.path().join("s");
    std::fs::create_dir(&dir).unwrap();
    std::fs::write(top.path().join("t.obj"), TETRA).unwrap();
    std::fs::write(dir.join("t.obj"), TETRA).unwrap();
    let scene = |name: &str, body: &str| {
        std::fs::write(
            dir.join(name),
            format!("{body}\nwidth = 8\nheight = 8\nspp = 1\n"),
        )
        .unwrap();
    };
    scene("up.toml", "model = \"../t.obj\"");
    scene("abs.toml", "model = \"/etc/passwd\"");
    scene("out.toml", "model = \"t.obj\"\noutput = \"../escaped.png\"");
    scene("ok.toml", "model = \"t.obj\"\noutput = \"inside.png\"");
    for (file, needle) in [
        ("up.toml", "lies outside the folder"),
        ("abs.toml", "is an absolute path"),
        ("out.toml", "lies outside the folder"),
    ] {
        refused(&view(&dir, &["render", "--scene", file, "-q"]), needle);
    }
    assert!(!top.path().join("escaped.png").exists());
    let o = view(&dir, &["render", "--scene", "ok.toml", "-q"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(dir.join("inside.png").exists());
    let o = view(
        &dir,
        &[
            "render",
            "--scene",
            "up.toml",
            "-q",
            "--allow-outside-paths",
            "-o",
            "u.png",
        ],
    );
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
}

#[test]
fn special_files_empty_models_and_outputs() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    #[cfg(unix)]
    {
        let made = Command::new("mkfifo").arg(d.join("f.obj")).status();
        if made.is_ok_and(|s| s.success()) {
            refused(&render(d, "f.obj", "o.png", &[]), "not a regular file");
        }
    }
    // An OBJ with no faces used to say "coordinates up to inf are too large".
    std::fs::write(d.join("empty.obj"), "v 0 0 0\nv 1 0 0\n").unwrap();
    refused(&render(d, "empty.obj", "o.png", &[]), "no triangles");
    std::fs::write(d.join("t.obj"), TETRA).unwrap();
    let o = render(d, "t.obj", "t.png", &[]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    // Rendering over the model's own texture is refused.
    image::RgbImage::new(2, 2).save(d.join("tex.png")).unwrap();
    refused(
        &render(d, "t.obj", "tex.png", &["--texture", "tex.png"]),
        "is the input",
    );
    refused(
        &view(d, &["compare", "/dev/zero", "t.png"]),
        "not a regular file",
    );
    let o = view(d, &["compare", "t.png", "t.png", "--diff", "d.png"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        std::fs::write(d.join("plain"), "").unwrap();
        let want = std::fs::metadata(d.join("plain"))
            .unwrap()
            .permissions()
            .mode()
            & 0o777;
        for f in ["t.png", "d.png"] {
            let got = std::fs::metadata(d.join(f)).unwrap().permissions().mode() & 0o777;
            assert_eq!(got, want, "{f} has the mode of a plain new file (was 0600)");
        }
    }
    let mut left: Vec<String> = std::fs::read_dir(d)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.starts_with('.'))
        .collect();
    left.sort();
    assert!(left.is_empty(), "temporaries left: {left:?}");
}
