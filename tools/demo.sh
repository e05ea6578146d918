#!/usr/bin/env bash
# Fresh Debian 12 to a first result: install dependencies, build (Release), make the embedded
# default dataset (the synthetic bag), show what voxlens knows about it and render it.
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/setup-debian.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build build -j2
mkdir -p out
./build/apps/voxlens synth baggage --size 256 -o out/bag256.vdb
./build/apps/voxlens info out/bag256.vdb
./build/apps/voxlens render out/bag256.vdb --tf baggage --preset 2 --size 1280x720 -o out/bag256-preset2.png
echo "rendered out/bag256-preset2.png"
