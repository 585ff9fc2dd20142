#!/usr/bin/env bash
# Shows every organic preset flat (docs/presets.png) and on a model (docs/presets-on-models.png,
# the pattern evaluated on the surface with --preview). The model is ../shared/models/bunny.obj
# when present, else a sphere this script writes itself.
# Usage: tools/presets.sh [MODEL]
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release -q -p sdf-bake
bake=target/release/sdf-bake
presets="giraffe leopard cheetah zebra holstein spotted-frog poison-dart-frog pufferfish clown-triggerfish angelfish tortoise-shell coral-maze dragonfly-wing"
model="${1:-../shared/models/bunny.obj}"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
if [ ! -f "$model" ]; then
  echo "model $model not found: using a generated sphere" >&2
  model="$tmp/sphere.obj"
  python3 - "$model" <<'PY'
import math, sys
n, m = 64, 32
with open(sys.argv[1], "w") as f:
    f.write("v 0 1 0\n")
    for r in range(1, m):
        for k in range(n):
            p, t = math.pi * r / m, 2 * math.pi * k / n
            f.write(f"v {math.sin(p)*math.cos(t)} {math.cos(p)} {math.sin(p)*math.sin(t)}\n")
    f.write("v 0 -1 0\n")
    ring = lambda r, k: 2 + (r - 1) * n + k % n
    bottom = 2 + (m - 1) * n
    for k in range(n):
        f.write(f"f 1 {ring(1, k+1)} {ring(1, k)}\nf {bottom} {ring(m-1, k)} {ring(m-1, k+1)}\n")
    for r in range(1, m - 1):
        for k in range(n):
            a, b, c, d = ring(r, k), ring(r, k+1), ring(r+1, k+1), ring(r+1, k)
            f.write(f"f {a} {b} {c}\nf {a} {c} {d}\n")
PY
fi
flat=() ; shaded=()
for p in $presets; do
  "$bake" --flat --preset "$p" --size 320 -o "$tmp/$p.png"
  "$bake" "$model" --preset "$p" --preview "$tmp/$p-model.png" --size 320
  flat+=("$tmp/$p.png"); shaded+=("$tmp/$p-model.png")
done
target/release/contact-sheet docs/presets.png 7 "${flat[@]}"
target/release/contact-sheet docs/presets-on-models.png 7 "${shaded[@]}"
echo "order: $presets"
echo "wrote docs/presets.png and docs/presets-on-models.png"
