#!/usr/bin/env bash
# The README's lens gallery (docs/use-cases/): the thesis' five use-cases (section 4.6), each
# rendered plainly and with the automatic lens at the pixel a user would double-click, from the
# same view as tests/render/test_lens_cases.cpp (640x360, azimuth 0, elevation 0). The click
# pixels are where each hidden structure shows most in the plain image (that test's glimpse()),
# or the lens-gap glimpse of the bag and chest tests.
# Usage: bash tools/use-case-gallery.sh [build folder]   (after building voxlens)
set -euo pipefail
cd "$(dirname "$0")/.."
voxlens="${1:-build}/apps/voxlens"
out=docs/use-cases
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# name, synth kind, click x y, lens radius (px)
cases=(
  "bag baggage 322.5 226.8 30"
  "chest chest 270.3 155.1 30"
  "flow flow 319.5 191.5 45"
  "flights flights 326.5 184.5 30"
  "fibres fibres 266.5 212.5 60"
)
for entry in "${cases[@]}"; do
  read -r name kind x y radius <<<"$entry"
  "$voxlens" synth "$kind" --size 256 -o "$work/$name.vdb" >/dev/null
  view=(--size 640x360 --azimuth 0 --elevation 0)
  "$voxlens" render "$work/$name.vdb" "${view[@]}" -o "$out/$name-plain.png"
  "$voxlens" render "$work/$name.vdb" "${view[@]}" --lens "$x" "$y" --radius "$radius" --auto -o "$out/$name-lens.png" |
    sed "s/^/$name: /"
done
