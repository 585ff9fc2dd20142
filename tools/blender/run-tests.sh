#!/usr/bin/env bash
# Headless tests of the Blender add-on (tools/blender/tests/test_addon.py) with the bpy wheel
# from PyPI, installed once into target/bpy-venv (about 370 MB to download, 1 GB unpacked).
# When the wheel cannot be installed (no network, no wheel for this Python) the tests are
# skipped with a message saying so; SDF_REQUIRE_BPY=1 makes that an error instead.
# SDF_BAKE and SDF_VIEW name the binaries (default: target/release, built if absent);
# SDF_BPY_VENV the venv. Arguments go to the test script (e.g. a test name, -v).
set -euo pipefail
cd "$(dirname "$0")/../.."
venv=${SDF_BPY_VENV:-target/bpy-venv}
t0=$SECONDS
if ! "$venv/bin/python" -c "import bpy" >/dev/null 2>&1; then
    rm -rf "$venv"
    if ! { python3 -m venv "$venv" && "$venv/bin/pip" install -q --disable-pip-version-check bpy==5.0.1; } >target/bpy-install.log 2>&1; then
        why=$(grep -v '^\s*$' target/bpy-install.log | tail -1)
        rm -rf "$venv"
        if [ "${SDF_REQUIRE_BPY:-0}" = 1 ]; then
            echo "blender add-on tests: FAILED: cannot install bpy 5.0.1 ($why)" >&2
            exit 1
        fi
        echo "blender add-on tests: SKIPPED: cannot install bpy 5.0.1 from PyPI ($why)"
        exit 0
    fi
    echo "blender add-on tests: installed bpy 5.0.1 into $venv in $((SECONDS - t0)) s"
fi
if [ -z "${SDF_BAKE:-}" ] || [ -z "${SDF_VIEW:-}" ]; then
    cargo build --release -q -p sdf-bake -p sdf-view --bins
    export SDF_BAKE=${SDF_BAKE:-target/release/sdf-bake} SDF_VIEW=${SDF_VIEW:-target/release/sdf-view}
fi
t1=$SECONDS
"$venv/bin/python" tools/blender/tests/test_addon.py "$@" 2>&1 | grep -v -E '^(Info: |Read |Fra:|[0-9:.]+ +render |[0-9:]+ \| INFO: |STATUS )' || test "${PIPESTATUS[0]}" = 0
echo "blender add-on tests: passed in $((SECONDS - t1)) s"
