#!/usr/bin/env bash
# Shows every organic preset flat (docs/presets.png) and baked onto spot, giraffe and bunny
# (docs/presets-on-models.png: one row per preset, rendered by sdf-view through the baked
# texture and its material maps). Models come from ../shared/models; missing ones are replaced by builtin:pebble.
# Usage: tools/presets.sh
set -euo pipefail
cd "$(dirname "$0")/.."
# SDF_BAKE, SDF_VIEW and CONTACT_SHEET may name prebuilt binaries; otherwise they are built.
[ -n "${SDF_BAKE:-}" ] || cargo build --release -q -p sdf-bake -p sdf-view --bins
bake=${SDF_BAKE:-target/release/sdf-bake}
view=${SDF_VIEW:-target/release/sdf-view}
presets="giraffe leopard cheetah zebra holstein spotted-frog poison-dart-frog pufferfish clown-triggerfish angelfish tortoise-shell coral-maze dragonfly-wing"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
models=()
for m in spot giraffe bunny; do
  if [ -f "../shared/models/$m.obj" ]; then
    models+=("../shared/models/$m.obj")
  else
    echo "../shared/models/$m.obj not found: using builtin:pebble" >&2
    models+=("builtin:pebble")
  fi
done
flat=() ; shaded=()
for p in $presets; do
  "$bake" --flat --preset "$p" --size 320 -o "$tmp/$p.png"
  flat+=("$tmp/$p.png")
  i=0
  for m in "${models[@]}"; do
    i=$((i + 1))
    "$bake" "$m" --preset "$p" --size 1024 -q -o "$tmp/$p-$i.glb"
    # The full material (normal, roughness, metallic maps) under a sun low enough for the
    # relief to read.
    "$view" render "$tmp/$p-$i.glb" --width 320 --height 320 --spp 16 --sun 40,25,3 --sky 0.6 \
      -q -o "$tmp/$p-$i.png"
    shaded+=("$tmp/$p-$i.png")
  done
done
"${CONTACT_SHEET:-target/release/contact-sheet}" docs/presets.png 7 "${flat[@]}"
"${CONTACT_SHEET:-target/release/contact-sheet}" docs/presets-on-models.png 3 "${shaded[@]}"
echo "rows: $presets"
echo "wrote docs/presets.png and docs/presets-on-models.png"
