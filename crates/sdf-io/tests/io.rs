//! Confined reads and all-or-nothing output sets, on real files in a temporary folder.

use sdf_io::{Access, Error, Folder, OutputSet, Planned, read_file};
use std::path::Path;

fn write(path: &Path, text: &str) {
    std::fs::write(path, text).unwrap();
}

#[test]
fn references_stay_inside_the_folder() {
    let top = tempfile::tempdir().unwrap();
    let dir = top.path().join("model");
    std::fs::create_dir_all(dir.join("sub")).unwrap();
    write(&dir.join("model.gltf"), "{}");
    write(&dir.join("sub/a.bin"), "abcd");
    write(&top.path().join("secret.txt"), "root:x:0:0");
    let folder = Folder::of(&dir.join("model.gltf"), Access::Confined).unwrap();
    assert_eq!(
        folder.read("buffer URI", "sub/a.bin", 100).unwrap(),
        b"abcd"
    );
    assert_eq!(
        folder.read("buffer URI", "sub/../sub/a.bin", 100).unwrap(),
        b"abcd"
    );
    let outside = folder.read("buffer URI", "../secret.txt", 100).unwrap_err();
    assert!(matches!(outside, Error::Outside { .. }), "{outside}");
    assert!(
        outside.to_string().contains("--allow-outside-paths"),
        "{outside}"
    );
    let absolute = folder
        .read("buffer URI", "/etc/passwd", 1 << 20)
        .unwrap_err();
    assert!(matches!(absolute, Error::Absolute { .. }), "{absolute}");
    let missing = folder.read("image URI", "nope.png", 100).unwrap_err();
    assert!(matches!(missing, Error::Missing { .. }), "{missing}");
    let dir_ref = folder.read("image URI", "sub", 100).unwrap_err();
    assert!(matches!(dir_ref, Error::NotRegular { .. }), "{dir_ref}");
    // Anywhere: the same references are read.
    let anywhere = Folder::of(&dir.join("model.gltf"), Access::Anywhere).unwrap();
    assert_eq!(
        anywhere.read("buffer URI", "../secret.txt", 100).unwrap(),
        b"root:x:0:0"
    );
    let abs = top.path().join("secret.txt");
    assert!(
        anywhere
            .read("buffer URI", abs.to_str().unwrap(), 100)
            .is_ok()
    );
}

#[cfg(unix)]
#[test]
fn links_and_special_files_are_refused() {
    let top = tempfile::tempdir().unwrap();
    let dir = top.path().join("m");
    std::fs::create_dir(&dir).unwrap();
    write(&top.path().join("secret.txt"), "secret");
    write(&dir.join("inside.bin"), "ok");
    std::os::unix::fs::symlink(top.path().join("secret.txt"), dir.join("link.bin")).unwrap();
    std::os::unix::fs::symlink(dir.join("inside.bin"), dir.join("good.bin")).unwrap();
    let folder = Folder::of(&dir.join("x.obj"), Access::Confined).unwrap();
    let e = folder
        .read("material library", "link.bin", 100)
        .unwrap_err();
    assert!(matches!(e, Error::Outside { .. }), "{e}");
    assert_eq!(
        folder.read("material library", "good.bin", 100).unwrap(),
        b"ok"
    );
    // A FIFO would block a plain read forever.
    let fifo = dir.join("x.obj");
    let made = std::process::Command::new("mkfifo").arg(&fifo).status();
    if made.is_ok_and(|s| s.success()) {
        let e = read_file("model", &fifo, 100).unwrap_err();
        assert!(matches!(e, Error::NotRegular { .. }), "{e}");
        let e = folder.read("material library", "x.obj", 100).unwrap_err();
        assert!(matches!(e, Error::NotRegular { .. }), "{e}");
    }
    let e = read_file("preset", Path::new("/dev/zero"), 100).unwrap_err();
    assert!(matches!(e, Error::NotRegular { .. }), "{e}");
}

#[test]
fn sizes_are_checked_before_reading() {
    let dir = tempfile::tempdir().unwrap();
    let big = dir.path().join("big.bin");
    write(&big, &"x".repeat(1000));
    let e = read_file("buffer", &big, 999).unwrap_err();
    assert!(
        matches!(
            e,
            Error::TooLarge {
                size: 1000,
                limit: 999,
                ..
            }
        ),
        "{e}"
    );
    assert_eq!(read_file("buffer", &big, 1000).unwrap().len(), 1000);
    // A /proc file reports size 0 but holds process state: refused even where any file is
    // allowed.
    if Path::new("/proc/self/environ").exists() {
        let e = read_file("buffer", Path::new("/proc/self/environ"), 1 << 20).unwrap_err();
        assert!(matches!(e, Error::NotRegular { .. }), "{e}");
        let anywhere = Folder::of(Path::new("/tmp/x.gltf"), Access::Anywhere).unwrap();
        let e = anywhere
            .read("buffer URI", "/proc/self/environ", 1 << 20)
            .unwrap_err();
        assert!(matches!(e, Error::NotRegular { .. }), "{e}");
    }
}

fn names(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().into_string().unwrap())
        .collect();
    v.sort();
    v
}

#[test]
fn a_set_appears_whole_or_not_at_all() {
    let dir = tempfile::tempdir().unwrap();
    let (a, b) = (dir.path().join("a.glb"), dir.path().join("a.sdfstate"));
    write(&a, "old a");
    write(&b, "old b");
    // Dropped before commit: nothing changes, nothing is left.
    let mut set = OutputSet::new("sdf-test");
    set.write(&a, |w| std::io::Write::write_all(w, b"new a"))
        .unwrap();
    drop(set);
    assert_eq!(names(dir.path()), ["a.glb", "a.sdfstate"]);
    assert_eq!(std::fs::read_to_string(&a).unwrap(), "old a");
    // A failure in the middle of the renames puts the first target back.
    let c = dir.path().join("c.png");
    let mut set = OutputSet::new("sdf-test");
    set.write(&a, |w| std::io::Write::write_all(w, b"new a"))
        .unwrap();
    set.write(&c, |w| std::io::Write::write_all(w, b"new c"))
        .unwrap();
    std::fs::create_dir(&c).unwrap();
    std::fs::write(c.join("keep"), "x").unwrap();
    assert!(set.commit().is_err());
    assert_eq!(std::fs::read_to_string(&a).unwrap(), "old a");
    assert_eq!(names(dir.path()), ["a.glb", "a.sdfstate", "c.png"]);
    std::fs::remove_dir_all(&c).unwrap();
    // A writer's error leaves nothing either.
    let mut set = OutputSet::new("sdf-test");
    let e = set
        .write(&b, |_| Err::<(), _>(std::io::Error::other("disk full")))
        .unwrap_err();
    assert!(e.to_string().contains("disk full"), "{e}");
    drop(set);
    assert_eq!(names(dir.path()), ["a.glb", "a.sdfstate"]);
    // Success: both new, with ordinary permissions.
    let mut set = OutputSet::new("sdf-test");
    set.write(&a, |w| std::io::Write::write_all(w, b"new a"))
        .unwrap();
    set.write(&b, |w| std::io::Write::write_all(w, b"new b"))
        .unwrap();
    set.commit().unwrap();
    assert_eq!(std::fs::read_to_string(&a).unwrap(), "new a");
    assert_eq!(std::fs::read_to_string(&b).unwrap(), "new b");
    assert_eq!(names(dir.path()), ["a.glb", "a.sdfstate"]);
    #[cfg(unix)]
    {
        use std::os::unix::fs::PermissionsExt;
        let plain = dir.path().join("plain");
        std::fs::File::create(&plain).unwrap();
        let want = std::fs::metadata(&plain).unwrap().permissions().mode() & 0o777;
        let got = std::fs::metadata(&a).unwrap().permissions().mode() & 0o777;
        assert_eq!(got, want, "outputs get the mode a plain new file gets");
    }
}

#[test]
fn temporaries_of_dead_runs_are_swept() {
    let dir = tempfile::tempdir().unwrap();
    // No process has an id this large (Linux caps them at 2^22).
    let dead = dir.path().join(".sdf-bake-999999999-AbC123.tmp");
    let mine = dir
        .path()
        .join(format!(".sdf-bake-{}-XyZ789.tmp", std::process::id()));
    write(&dead, "stale");
    write(&mine, "in use");
    let mut set = OutputSet::new("sdf-test");
    set.write(&dir.path().join("x.png"), |w| {
        std::io::Write::write_all(w, b"x")
    })
    .unwrap();
    set.commit().unwrap();
    assert!(!dead.exists());
    assert!(mine.exists());
}

#[test]
fn outputs_are_checked_against_inputs_and_each_other() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("sub")).unwrap();
    let model = dir.path().join("in.glb");
    write(&model, "glTF");
    let plan = |option, path: std::path::PathBuf| Planned {
        option,
        path,
        extensions: &["glb", "png"],
    };
    let e = OutputSet::check(&[plan("-o", model.clone())], &[&model]).unwrap_err();
    assert!(e.to_string().contains("is the input"), "{e}");
    let e = OutputSet::check(
        &[
            plan("--texture", dir.path().join("a.png")),
            plan("--preview", dir.path().join("sub/../a.png")),
        ],
        &[],
    )
    .unwrap_err();
    assert!(e.to_string().contains("would both write"), "{e}");
    let e = OutputSet::check(&[plan("-o", dir.path().join("x.txt"))], &[]).unwrap_err();
    assert!(e.to_string().contains("must end in"), "{e}");
    OutputSet::check(&[plan("-o", dir.path().join("out.glb"))], &[&model]).unwrap();
    assert_eq!(
        names(dir.path()),
        ["in.glb", "sub"],
        "the check leaves nothing"
    );
}
