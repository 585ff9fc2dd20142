//! Bad preset parameters give one clear error naming the `--set` key, fast, and never a
//! panic, hang or huge allocation; the largest allowed values still build.

use sdf_core::{BuildOptions, Error, Preset};
use std::time::{Duration, Instant};

/// Applies `sets` to the built-in `preset` and builds it (flat and tileable), giving the
/// first error; the time it all took must be short.
fn outcome(preset: &str, sets: &[(&str, &str)]) -> Result<(), Error> {
    let start = Instant::now();
    let result = (|| {
        let mut p = Preset::builtin(preset)?;
        for (k, v) in sets {
            p.set(k, v)?;
        }
        for tileable in [false, true] {
            p.build_flat(&BuildOptions { seed: 1, tileable })?;
        }
        Ok(())
    })();
    let took = start.elapsed();
    assert!(
        took < Duration::from_secs(3),
        "{preset} {sets:?} took {took:?}"
    );
    result
}

/// The error for `sets` on `preset`; it must name the last key set (or `key`).
fn bad_named(preset: &str, sets: &[(&str, &str)], key: &str) -> String {
    let message = match outcome(preset, sets) {
        Ok(()) => panic!("{preset} {sets:?} built"),
        Err(e) => e.to_string(),
    };
    assert!(
        message.contains(key),
        "{preset} {sets:?}: `{message}` does not name `{key}`"
    );
    message
}

fn bad(preset: &str, sets: &[(&str, &str)]) -> String {
    bad_named(preset, sets, sets.last().unwrap().0)
}

fn good(preset: &str, sets: &[(&str, &str)]) {
    if let Err(e) = outcome(preset, sets) {
        panic!("{preset} {sets:?}: {e}");
    }
}

/// Few points, so that a debug build stays fast.
const COARSE: (&str, &str) = ("points.spacing", "0.05");

#[test]
fn spacing_too_large() {
    for v in [
        "1000000",
        "4294967296",
        "10000",
        "2",
        "0.51",
        "inf",
        "nan",
        "-1",
        "0",
    ] {
        let m = bad("spots", &[("points.spacing", v)]);
        if v == "2" {
            assert!(m.contains("fewer than") && m.contains("at most 0.5"), "{m}");
        }
        bad("uniform-points", &[("points.spacing", v)]);
        bad("spots", &[("points.kind", "grid"), ("points.spacing", v)]);
        bad("density-spots", &[("points.spacing", v)]);
        bad("ring-boundary", &[("points.spacing", v)]);
        bad("smooth-stripes", &[("points.width", v)]);
        bad("smooth-stripes", &[("points.height", v)]);
        if v != "0.51" {
            bad("giraffe", &[COARSE, ("labels.site-spacing", v)]);
        }
    }
    bad("giraffe", &[COARSE, ("labels.site-spacing", "1.01")]);
    for v in ["0.51", "1000000", "inf", "nan"] {
        bad("smooth-stripes", &[("points.step", v)]);
    }
    bad("smooth-stripes", &[("points.step", "-1")]);
}

#[test]
fn spacing_too_small_is_an_error_before_any_allocation() {
    bad("spots", &[("points.spacing", "1e-6")]);
    bad("uniform-points", &[("points.spacing", "1e-6")]);
    bad(
        "spots",
        &[("points.kind", "grid"), ("points.spacing", "1e-6")],
    );
    bad_named(
        "smooth-stripes",
        &[("points.width", "1e-6"), ("points.height", "1e-6")],
        "points.width",
    );
}

#[test]
fn largest_spacings_build() {
    good("spots", &[("points.spacing", "0.5")]);
    good("uniform-points", &[("points.spacing", "0.5")]);
    good(
        "spots",
        &[("points.kind", "grid"), ("points.spacing", "0.5")],
    );
    good("smooth-stripes", &[("points.width", "0.5")]);
    good("smooth-stripes", &[("points.height", "0.5")]);
    good("smooth-stripes", &[("points.step", "0.5")]);
    good("giraffe", &[COARSE, ("labels.site-spacing", "1")]);
    good("density-spots", &[COARSE, ("points.sparse", "20")]);
}

#[test]
fn rings_are_bounded() {
    for v in [
        "inf",
        "1e6",
        "4294967296",
        "1e30",
        "10.01",
        "nan",
        "0",
        "-1",
    ] {
        bad("ring-boundary", &[("points.rings.radius", v)]);
    }
    bad("ring-boundary", &[("points.rings.centre.0", "1e30")]);
    bad("ring-boundary", &[("points.rings.count", "3")]);
    good("ring-boundary", &[COARSE, ("points.rings.radius", "10")]);
}

#[test]
fn maps_must_be_finite() {
    bad("density-spots", &[("points.density.centre.0", "nan")]);
    bad("density-spots", &[("points.density.centre.1", "inf")]);
    bad("density-spots", &[("points.density.radius", "nan")]);
    bad("cluster-size-map", &[("labels.size-map.from.0", "nan")]);
    bad("cluster-size-map", &[("labels.size-map.to.1", "-inf")]);
    // Finite, but far enough out that the gradient's arithmetic overflows to NaN.
    bad("cluster-size-map", &[("labels.size-map.from.0", "-1e30")]);
    good(
        "cluster-size-map",
        &[
            COARSE,
            ("labels.size-map.from.0", "-1000"),
            ("labels.size-map.to.0", "1000"),
        ],
    );
    for (density, key) in [
        (
            r#"{kind = "constant", value = nan}"#,
            "points.density.value",
        ),
        (
            r#"{kind = "radial", centre = [nan, 0.5], radius = 0.5}"#,
            "points.density.centre.0",
        ),
        (
            r#"{kind = "gradient", from = [nan, 0.5], to = [1.0, 0.5]}"#,
            "points.density.from.0",
        ),
        (r#"{kind = "noise", scale = nan}"#, "points.density.scale"),
    ] {
        let text = format!(
            "[points]\nkind = \"poisson\"\nspacing = 0.05\ndensity = {density}\n\
             [labels]\nkind = \"random\"\np = 0.5\n[[style]]\nfill = \"#000000\"\n"
        );
        let start = Instant::now();
        let e = Preset::parse("file", &text, None).unwrap_err().to_string();
        assert!(e.contains(key), "{density}: {e}");
        assert!(start.elapsed() < Duration::from_secs(1));
    }
}

#[test]
fn labelling_work_is_bounded() {
    // Wider or thicker than the graph means everything: it builds, and fast.
    for v in ["4294967295", "1000000"] {
        good("branching", &[COARSE, ("labels.thickness", v)]);
        good("giraffe", &[COARSE, ("labels.width", v)]);
        good("dragonfly-wing", &[COARSE, ("labels.width", v)]);
        good("tortoise-shell", &[COARSE, ("labels.width", v)]);
    }
    good("branching", &[COARSE, ("labels.terminals", "4294967295")]);
    good("holstein", &[COARSE, ("labels.centres", "4294967295")]);
    good("spots", &[COARSE, ("labels.size", "100000")]);
    good("stripes", &[COARSE, ("labels.length", "100000")]);
    bad("spots", &[("labels.size", "100001")]);
    bad("spots", &[("labels.size", "0")]);
    bad("cluster-size-map", &[("labels.size-min", "100001")]);
    bad("stripes", &[("labels.length", "4294967295")]);
    bad("clusters", &[("labels.centres", "0")]);
    let m = bad("branching", &[("labels.thickness", "4294967296")]);
    assert!(m.contains("whole number"), "{m}");
    bad("branching", &[("labels.thickness", "-1")]);
    // Bands: at most a million per unit length.
    bad("zebra", &[("labels.width", "1e-9")]);
    bad("zebra", &[("labels.width", "0")]);
    bad("zebra", &[("labels.direction.0", "1e30")]);
    good(
        "zebra",
        &[
            COARSE,
            ("labels.direction", "[1.0, 0.0, 0.0]"),
            ("labels.width", "1e-6"),
        ],
    );
    good("zebra", &[COARSE, ("labels.width", "1e30")]);
}

#[test]
fn style_and_label_floats_must_be_finite() {
    bad("spots", &[("style.1.variation", "nan")]);
    bad("spots", &[("style.1.offset", "-inf")]);
    for v in ["nan", "inf", "1e39"] {
        bad("outlined-spots", &[("style.1.bands.0.at", v)]);
        bad("outlined-spots", &[("style.1.bands.0.soft", v)]);
    }
    bad("zebra", &[("labels.direction.1", "nan")]);
    bad(
        "random-binary",
        &[("labels.mask", "{centre = [0.5, 0.5], radius = nan}")],
    );
    bad(
        "random-binary",
        &[
            ("labels.mask", "{centre = [0.5, 0.5], radius = 0.3}"),
            ("labels.mask.radius", "nan"),
        ],
    );
    bad("random-binary", &[("labels.p", "nan")]);
    bad("maze", &[("labels.threshold", "nan")]);
    bad("spots", &[("field.blend", "nan")]);
    bad("spots", &[("field.m", "inf")]);
    bad("spots", &[("field.window", "0.5")]);
    bad("spots", &[("field.offset", "nan")]);
    bad("smooth-voronoi", &[("mesh.shrink", "nan")]);
    bad("spots", &[("style.1.fill", "red")]);
    bad("spots", &[("background", "#12")]);
}

#[test]
fn point_shape_floats_must_be_finite() {
    for v in ["nan", "inf", "-inf"] {
        bad("smooth-stripes", &[("points.amplitude", v)]);
        bad("smooth-stripes", &[("points.frequency", v)]);
        bad("spots", &[("points.kind", "grid"), ("points.jitter", v)]);
        bad("density-spots", &[("points.sparse", v)]);
    }
    bad("density-spots", &[("points.sparse", "21")]);
    bad("smooth-stripes", &[("points.amplitude", "1e30")]);
    good("smooth-stripes", &[("points.amplitude", "1000")]);
    good("smooth-stripes", &[("points.frequency", "1e20")]);
    good(
        "spots",
        &[COARSE, ("points.kind", "grid"), ("points.jitter", "1e30")],
    );
}

#[test]
fn messages_speak_the_presets_language() {
    for (preset, key, words) in [
        (
            "spots",
            "points",
            "points must be a table with a `kind` (poisson, uniform",
        ),
        (
            "spots",
            "labels",
            "labels must be a table with a `kind` (random, spots",
        ),
        ("spots", "mesh", "mesh must be a table with a `kind`"),
        ("spots", "field", "field must be a table"),
        (
            "density-spots",
            "points.density",
            "map must be a table with a `kind`",
        ),
        (
            "ring-boundary",
            "points.rings",
            "points.rings must be a table",
        ),
        ("spots", "style.0", "style must be a table"),
        ("outlined-spots", "style.1.bands.0", "band must be a table"),
    ] {
        let m = bad(preset, &[(key, "3")]);
        assert!(m.contains(words), "{key}: {m}");
        assert!(!m.contains("Spec") && !m.contains("enum"), "{key}: {m}");
    }
    let m = bad("spots", &[("points.spacing", "wide")]);
    assert!(m.contains("expected a number"), "{m}");
}
