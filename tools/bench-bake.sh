#!/usr/bin/env bash
# Times whole bakes (start to written .glb) with sdf-bake's per-stage summary, on the models
# of the bake issue: giraffe_uv (the giraffe preset, 2048²) and bunny (no UVs: atlas
# generated, 2048²), plus the built-in pebble. Needs ../shared/models for the first two.
# Usage: tools/bench-bake.sh [RUNS]
set -euo pipefail
cd "$(dirname "$0")/.."
runs="${1:-3}"
# SDF_BAKE, SDF_VIEW and CONTACT_SHEET may name prebuilt binaries; otherwise they are built.
[ -n "${SDF_BAKE:-}" ] || cargo build --release -q -p sdf-bake --bins
bake=${SDF_BAKE:-target/release/sdf-bake}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
echo "machine: $(nproc) cores, load $(cut -d' ' -f1-3 /proc/loadavg), $(date -u +%F)"
for spec in "../shared/models/giraffe_uv.obj giraffe" "../shared/models/bunny.obj giraffe" "builtin:pebble giraffe"; do
  set -- $spec
  model=$1 preset=$2
  if [[ $model != builtin:* && ! -f $model ]]; then
    echo "$model: missing, skipped"
    continue
  fi
  walls=()
  for i in $(seq "$runs"); do
    start=$(date +%s.%N)
    "$bake" "$model" --preset "$preset" --size 2048 -o "$tmp/out.glb" 2>"$tmp/log"
    end=$(date +%s.%N)
    wall=$(echo "$end - $start" | bc)
    walls+=("$wall")
    printf '%s run %d: wall %.2f s; %s\n' "$(basename "$model")" "$i" "$wall" \
      "$(grep -E '^  load' "$tmp/log" | sed 's/^  //')"
  done
  # Median and fastest of the runs (the machine is shared: the fastest is the least disturbed).
  sorted=$(printf '%s\n' "${walls[@]}" | sort -g)
  printf '%s: median %.2f s, fastest %.2f s of %d runs\n' "$(basename "$model")" \
    "$(echo "$sorted" | sed -n "$(( (runs + 1) / 2 ))p")" "$(echo "$sorted" | head -1)" "$runs"
done
