#!/usr/bin/env bash
# The whole test suite from a fresh clone: install dependencies, build and run every test, then
# rebuild the readers and their robustness tests with AddressSanitizer + UndefinedBehaviorSanitizer
# and run those (only that target is built: the rest of the suite already ran above).
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/setup-debian.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build build -j2
ctest --test-dir build --output-on-failure -j2
cmake -S . -B build-asan -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DVOXLENS_SANITIZE=ON -DVOXLENS_BUILD_BENCH=OFF
cmake --build build-asan -j2 --target test_robustness
ASAN_OPTIONS=detect_leaks=0 UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1 \
  ctest --test-dir build-asan --output-on-failure -j2 -L robustness
