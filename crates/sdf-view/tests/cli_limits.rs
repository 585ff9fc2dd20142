//! The binary refuses settings it cannot honour (image sizes beyond memory, absurd thread
//! counts, non-finite camera angles, a difference image named as another format) with one
//! clear error, before loading anything and without writing a file.

use std::path::Path;
use std::process::{Command, Output};

fn run(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_sdf-view"))
        .current_dir(dir)
        .args(args)
        .output()
        .unwrap()
}

#[test]
fn impossible_settings_give_one_clear_error_and_no_file() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("tri.obj"),
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n",
    )
    .unwrap();
    image::RgbImage::new(4, 4)
        .save(dir.path().join("a.png"))
        .unwrap();
    std::fs::write(
        dir.path().join("nan-up.toml"),
        "model = \"tri.obj\"\n[camera]\nlook_from = [0, 0, 3]\nup = [nan, 0, 0]\n",
    )
    .unwrap();
    std::fs::write(
        dir.path().join("nan-sun.toml"),
        "model = \"tri.obj\"\n[lights]\nsun = [30, 45, nan]\n",
    )
    .unwrap();
    let cases: [(&[&str], &str); 10] = [
        (
            &["render", "tri.obj", "--spp", "4294967295", "-o", "r.png"],
            "--spp",
        ),
        (
            &["render", "tri.obj", "--exposure", "nan", "-o", "r.png"],
            "exposure",
        ),
        (&["render", "--scene", "nan-up.toml", "-o", "r.png"], "up"),
        (&["render", "--scene", "nan-sun.toml", "-o", "r.png"], "sun"),
        (
            &[
                "render", "tri.obj", "--width", "100000", "--height", "100000", "-o", "r.png",
            ],
            "too large",
        ),
        (
            &[
                "render",
                "tri.obj",
                "--width",
                "4294967295",
                "--height",
                "1",
                "-o",
                "r.png",
            ],
            "too large",
        ),
        (
            &["render", "tri.obj", "--threads", "100000", "-o", "r.png"],
            "--threads",
        ),
        (
            &["render", "tri.obj", "--azimuth", "nan", "-o", "r.png"],
            "azimuth",
        ),
        (
            &["render", "tri.obj", "--elevation", "inf", "-o", "r.png"],
            "elevation",
        ),
        (
            &["compare", "a.png", "a.png", "--diff", "d.exr"],
            "must end in .png",
        ),
    ];
    for (args, needle) in cases {
        let o = run(dir.path(), args);
        let err = String::from_utf8_lossy(&o.stderr);
        assert_eq!(o.status.code(), Some(1), "{args:?}: {err}");
        assert!(err.contains(needle), "{args:?}: want `{needle}` in {err}");
        assert_eq!(err.trim().lines().count(), 1, "{args:?}: one line: {err}");
        for name in ["r.png", "d.exr"] {
            assert!(!dir.path().join(name).exists(), "{args:?} wrote {name}");
        }
    }
}
