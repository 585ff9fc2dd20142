//! `sdf-bake batch`: jobs run, a failed one does not stop the others, a second run skips
//! what is up to date, a changed job is baked again, `--job N` runs one, and a batch's
//! output is byte for byte what the single command makes.

use serde_json::Value;
use std::path::Path;
use std::process::{Command, Output};

fn bake(dir: &Path, args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_sdf-bake"))
        .current_dir(dir)
        .args(args)
        .output()
        .unwrap()
}

fn report(dir: &Path) -> Vec<Value> {
    std::fs::read_to_string(dir.join("jobs.report.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

fn statuses(dir: &Path) -> Vec<String> {
    report(dir)
        .iter()
        .map(|l| l["status"].as_str().unwrap().to_string())
        .collect()
}

const MANIFEST: &str = r#"
[defaults]
preset = "giraffe"
size = 128
options = ["--points", "400"]

[[job]]
model = "builtin:pebble"
output = "out/pebble.glb"
seed = 3

[[job]]
model = "builtin:sphere"
preset = "leopard"
output = "out/sphere.glb"

[[job]]
model = "missing.obj"
"#;

#[test]
fn batch_runs_resumes_and_reports() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::create_dir(d.join("out")).unwrap();
    std::fs::write(d.join("jobs.toml"), MANIFEST).unwrap();

    let o = bake(d, &["batch", "jobs.toml"]);
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "one job fails: {err}");
    assert_eq!(statuses(d), ["ok", "ok", "failed"]);
    let lines = report(d);
    assert!(
        lines[2]["error"].as_str().unwrap().contains("missing.obj"),
        "{:?}",
        lines[2]
    );
    let summary = &lines[0]["summary"];
    assert_eq!(summary["points"], 400);
    assert!(
        summary["stages"]["relaxation"].as_f64().unwrap() > 0.0,
        "{summary}"
    );
    for f in [
        "out/pebble.glb",
        "out/pebble.sdfstate",
        "out/pebble.job.json",
        "out/sphere.glb",
    ] {
        assert!(d.join(f).exists(), "{f}");
    }
    // Stdout carries the same lines as the report, as jobs finish.
    assert_eq!(String::from_utf8_lossy(&o.stdout).lines().count(), 3);

    // The single command with the same arguments makes the same bytes.
    let single = bake(
        d,
        &[
            "builtin:pebble",
            "--preset",
            "giraffe",
            "--seed",
            "3",
            "--size",
            "128",
            "--points",
            "400",
            "-o",
            "single.glb",
            "-q",
        ],
    );
    assert!(single.status.success());
    assert_eq!(
        std::fs::read(d.join("single.glb")).unwrap(),
        std::fs::read(d.join("out/pebble.glb")).unwrap()
    );

    // Again: what is up to date is skipped.
    let before = std::fs::metadata(d.join("out/pebble.glb"))
        .unwrap()
        .modified()
        .unwrap();
    bake(d, &["batch", "jobs.toml"]);
    assert_eq!(statuses(d), ["skipped", "skipped", "failed"]);
    let after = std::fs::metadata(d.join("out/pebble.glb"))
        .unwrap()
        .modified()
        .unwrap();
    assert_eq!(before, after);

    // A changed job is baked again; a removed output too.
    std::fs::write(
        d.join("jobs.toml"),
        MANIFEST.replace("seed = 3", "seed = 4"),
    )
    .unwrap();
    std::fs::remove_file(d.join("out/sphere.sdfstate")).unwrap();
    bake(d, &["batch", "jobs.toml"]);
    assert_eq!(statuses(d), ["ok", "ok", "failed"]);

    // One job alone, counted from 1, as a farm manager runs them.
    let o = bake(d, &["batch", "jobs.toml", "--job", "2"]);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(statuses(d), ["skipped"]);
    assert_eq!(report(d)[0]["job"], 2);
}

#[test]
fn bad_manifests_give_one_line_and_no_report() {
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    let cases = [
        (
            "[[job]]\nmodel = \"builtin:pebble\"\ncolour = 3\n",
            "unknown field `colour`",
        ),
        ("", "no [[job]]"),
        ("[[job]]\nmodel = \"/etc/passwd.obj\"\n", "absolute path"),
    ];
    for (text, needle) in cases {
        std::fs::write(d.join("jobs.toml"), text).unwrap();
        let o = bake(d, &["batch", "jobs.toml"]);
        let err = String::from_utf8_lossy(&o.stderr);
        if needle == "absolute path" {
            // A job that cannot be set up fails alone; the report says why.
            assert_eq!(o.status.code(), Some(1), "{err}");
            assert!(report(d)[0]["error"].as_str().unwrap().contains(needle));
            std::fs::remove_file(d.join("jobs.report.jsonl")).unwrap();
            continue;
        }
        assert_eq!(o.status.code(), Some(2), "{text}: {err}");
        assert!(err.contains(needle), "{text}: {err}");
        assert_eq!(err.trim().lines().count(), 1, "{err}");
        assert!(!d.join("jobs.report.jsonl").exists());
    }
    let o = bake(d, &["batch", "jobs.toml", "--job", "0"]);
    assert!(String::from_utf8_lossy(&o.stderr).contains("counts from 1"));
}

/// `tools/ray-batch.py` fans the jobs out over a local Ray instance, one task per job.
/// Skipped (said on stderr) where Python's `ray` is not installed (`pip install ray`).
#[test]
fn ray_recipe_bakes_every_job() {
    let has_ray = Command::new("python3")
        .args(["-c", "import ray"])
        .output()
        .is_ok_and(|o| o.status.success());
    if !has_ray {
        eprintln!("SKIPPED: Python's ray is not installed (pip install ray)");
        return;
    }
    let dir = tempfile::tempdir().unwrap();
    let d = dir.path();
    std::fs::write(
        d.join("jobs.toml"),
        "[defaults]\nsize = 64\noptions = [\"--points\", \"300\"]\n\
         [[job]]\nmodel = \"builtin:pebble\"\n[[job]]\nmodel = \"builtin:torus\"\n",
    )
    .unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../tools/ray-batch.py");
    let o = Command::new("python3")
        .arg(script)
        .arg(d.join("jobs.toml"))
        .env("SDF_BAKE", env!("CARGO_BIN_EXE_sdf-bake"))
        .env("RAY_ADDRESS", "local")
        .current_dir(d)
        .output()
        .unwrap();
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{out} {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let lines: Vec<Value> = out
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect();
    assert_eq!(lines.len(), 2, "{out}");
    assert!(lines.iter().all(|l| l["status"] == "ok"), "{out}");
    assert!(d.join("pebble_giraffe.glb").exists() && d.join("torus_giraffe.glb").exists());
}
