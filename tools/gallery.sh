#!/usr/bin/env bash
# Regenerates every figure of THESIS-NOTES §4 into docs/gallery/, one contact sheet
# docs/gallery.png, and docs/gallery.md pairing each figure with its command.
# Usage: tools/gallery.sh [SIZE]   (default 384 pixels a side)
set -euo pipefail
cd "$(dirname "$0")/.."
size="${1:-384}"
# SDF_BAKE, SDF_VIEW and CONTACT_SHEET may name prebuilt binaries; otherwise they are built.
[ -n "${SDF_BAKE:-}" ] || cargo build --release -q -p sdf-bake --bins
bake=${SDF_BAKE:-target/release/sdf-bake}
out=docs/gallery
mkdir -p "$out"
rm -f "$out"/*.png
md=docs/gallery.md
{
  echo "# Gallery: the thesis's figures, regenerated"
  echo
  echo "Made by \`tools/gallery.sh $size\` (every command below is what the script ran, with"
  echo "\`-o docs/gallery/NAME.png --size $size\` added). Seed 1 unless stated."
  echo
  echo "![contact sheet](gallery.png)"
  echo
  echo "| figure | image | command |"
  echo "|---|---|---|"
} > "$md"
images=()
fig() { # fig NAME "THESIS FIGURE" ARGS...
  local name="$1" what="$2"
  shift 2
  "$bake" --flat --size "$size" -o "$out/$name.png" "$@"
  images+=("$out/$name.png")
  echo "| $what | ![$name](gallery/$name.png) | \`sdf-bake --flat $*\` |" >> "$md"
}
fig binary-d010 "4.18 random binary, d = 0.10" --preset random-binary --set points.spacing=0.10 --set field.blend=0.025
fig binary-d005 "4.18 random binary, d = 0.05" --preset random-binary --set points.spacing=0.05 --set field.blend=0.0125
fig binary-d0025 "4.11b, 4.18 random binary, d = 0.025" --preset random-binary
fig blend-r0 "4.12 blending radius r = 0" --preset blend-radius --set field.blend=0
fig blend-r005 "4.12 blending radius r = 0.05" --preset blend-radius
fig blend-r010 "4.12 blending radius r = 0.10" --preset blend-radius --set field.blend=0.10
fig offset-0 "4.14 offset K = 0" --preset offset-grow --set points.spacing=0.1 --set style.1.offset=0
fig offset-minus "4.14 offset K = -0.05" --preset offset-grow --set points.spacing=0.1 --set style.1.offset=-0.05
fig offset-plus "4.14 offset K = 0.05" --preset offset-grow --set points.spacing=0.1 --set style.1.offset=0.05
fig spots-d010-k4 "4.16a, 5.3 spots d = 0.10, k = 4" --preset spots --set points.spacing=0.10 --set labels.size=4
fig spots-d005-k8 "5.3 spots d = 0.05, k = 8" --preset spots --set points.spacing=0.05 --set labels.size=8
fig spots-d0025-k35 "5.2a, 5.3 spots d = 0.025, k = 35" --preset spots
fig stripes-k8 "4.16b, 5.4 stripes d = 0.05, k = 8" --preset stripes --set points.spacing=0.05 --set labels.length=8
fig stripes-k15 "5.4 stripes d = 0.05, k = 15" --preset stripes --set points.spacing=0.05 --set labels.length=15
fig stripes-k25 "5.2b, 5.4 stripes d = 0.05, k = 25" --preset stripes --set points.spacing=0.05
fig branching "4.17 branching (approximate Steiner tree)" --preset branching
fig clusters "4.4.2 round-robin clusters" --preset clusters
fig uniform "4.19a uniform random points" --preset uniform-points
fig density "4.19b, 5.14 density map (non-stationary)" --preset density-spots
fig outline-hard "4.20 colour-spline outline, hard" --preset outlined-spots
fig outline-smooth "4.20 colour-spline outline, smooth" --preset outlined-spots --set style.1.bands.0.soft=0.006
fig rounded-spots "5.6a rounded spots, d = 0.10" --preset rounded-spots
fig smooth-stripes "5.6b smooth stripes, w = 0.05, h = 0.05 + 0.01n" --preset smooth-stripes
fig giraffe-d030-w1 "5.9 irregular Voronoi d = 0.030, w = 1" --preset giraffe --set points.spacing=0.03 --set labels.width=1
fig giraffe-d015-w2 "5.9 irregular Voronoi d = 0.015, w = 2" --preset giraffe --set points.spacing=0.015 --set labels.width=2
fig giraffe-d0075-w4 "5.8a, 5.9 irregular Voronoi d = 0.0075, w = 4" --preset giraffe --set labels.width=4
fig voronoi-point "5.10 smooth Voronoi, sites only" --preset smooth-voronoi --set mesh.shrink=0
fig voronoi-mid "5.8b, 5.10 smooth Voronoi, offset polygons 0.55" --preset smooth-voronoi
fig voronoi-tight "5.10 smooth Voronoi, offset polygons 0.8" --preset smooth-voronoi --set mesh.shrink=0.8
fig maze "5.12 binary image (procedural maze)" --preset maze
fig grayscale "5.13 grayscale image, probabilistic labels" --preset grayscale
fig cluster-size "5.15 cluster size from an image" --preset cluster-size-map
fig ring-1 "5.16 boundary constraint, one ring" --preset ring-boundary --set points.rings.count=1
fig ring-2 "5.17 boundary constraint, two rings" --preset ring-boundary
fig giraffe-tile "tileable giraffe (2×2 tiles show no seam)" --preset giraffe --tileable --set points.spacing=0.012
"${CONTACT_SHEET:-target/release/contact-sheet}" docs/gallery.png 7 "${images[@]}"
echo "wrote ${#images[@]} figures to $out/, docs/gallery.png and $md"
