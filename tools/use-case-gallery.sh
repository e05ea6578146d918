#!/usr/bin/env bash
# The README's lens gallery (docs/use-cases/NAME.png): the thesis' five use-cases (section 4.6),
# each rendered plainly (left) and with the automatic lens (right) at the pixel a user would double-click, from the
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
  "bag baggage 322.5 226.8 60"
  "chest chest 270.3 155.1 40"
  "flow flow 319.5 191.5 45"
  "flights flights 326.5 184.5 30"
  "fibres fibres 266.5 212.5 30"
  "fibres-whole fibres 266.5 212.5 135"
)
for entry in "${cases[@]}"; do
  read -r name kind x y radius <<<"$entry"
  "$voxlens" synth "$kind" --size 256 -o "$work/$name.vdb" >/dev/null
  view=(--size 640x360 --azimuth 0 --elevation 0)
  "$voxlens" render "$work/$name.vdb" "${view[@]}" -o "$work/$name-plain.png"
  "$voxlens" render "$work/$name.vdb" "${view[@]}" --lens "$x" "$y" --radius "$radius" --auto -o "$work/$name-lens.png" |
    sed "s/^/$name: /"
  # Side by side, the 240 x 180 pixels about the lens of each at twice their size, or the whole
  # 640 x 360 frames where the disc is larger than that.
  /usr/bin/python3 - "$work/$name-plain.png" "$work/$name-lens.png" "$x" "$y" "$radius" "$out/$name.png" <<'PY'
import sys
from PIL import Image
plain, lens, out = sys.argv[1], sys.argv[2], sys.argv[6]
x, y, radius = (float(v) for v in sys.argv[3:6])
whole = radius > 90
width, height = (640, 360) if whole else (240, 180)
left = int(min(max(x - width / 2, 0), 640 - width)); top = int(min(max(y - height / 2, 0), 360 - height))
pair = Image.new("RGB", (960 + 8, 270 if whole else 360), (255, 255, 255))
for k, path in enumerate((plain, lens)):
    crop = Image.open(path).convert("RGB").crop((left, top, left + width, top + height))
    crop = crop.resize((480, 270), Image.LANCZOS) if whole else crop.resize((480, 360), Image.NEAREST)
    pair.paste(crop, (k * (480 + 8), 0))
pair.save(out, optimize=True)
PY
done
