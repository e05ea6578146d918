#!/usr/bin/env bash
# Runs the render benchmark under a virtual display (VTK's offscreen rendering here needs GLX).
set -euo pipefail
cd "$(dirname "$0")/.."
cmake --build build -j2 --target voxlens_bench_render
xvfb-run -a -s "-screen 0 1920x1080x24" ./build/bench/voxlens_bench_render "$@"
