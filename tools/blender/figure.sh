#!/usr/bin/env bash
# Regenerates docs/blender-cycles.png, the Cycles cross-check figure of docs/scenes.md: the
# tests' three Cycles checks (the bunny needs ../shared/models) at 256 samples per pixel,
# with shaded renders of the add-on's material. Columns: Cycles (base colour as emission),
# sdf-view's albedo AOV, difference (viridis, yellow = 0.25), Cycles with the full material
# under a sky and a sun.
set -euo pipefail
cd "$(dirname "$0")/../.."
cargo build --release -q -p sdf-bake -p sdf-view --bins
export SDF_BAKE=target/release/sdf-bake SDF_VIEW=target/release/sdf-view
export SDF_BLENDER_SPP=256 SDF_BLENDER_SHADED=1
r=target/blender/renders
tools/blender/run-tests.sh AddonTest.test_cycles_matches_sdf_view_and_gltf_import \
    AddonTest.test_cycles_matches_sdf_view_on_generated_atlas AddonTest.test_cycles_matches_sdf_view_on_the_bunny
target/release/contact-sheet docs/blender-cycles.png 4 \
    $r/suzanne_cycles_linear.png $r/suzanne_sdf-view.png $r/suzanne_diff_linear.png $r/suzanne_cycles_shaded.png \
    $r/sphere_cycles_linear.png $r/sphere_sdf-view.png $r/sphere_diff_linear.png $r/sphere_cycles_shaded.png \
    $r/bunny_cycles_linear.png $r/bunny_sdf-view.png $r/bunny_diff_linear.png $r/bunny_cycles_shaded.png
cat $r/suzanne_linear.txt $r/suzanne_byte.txt $r/suzanne_noncolor.txt $r/sphere_linear.txt $r/bunny_linear.txt
