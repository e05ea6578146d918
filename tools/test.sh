#!/usr/bin/env bash
# The whole test suite from a fresh clone: install dependencies, build and run every test, then
# rebuild the readers' robustness tests and voxlens serve's protocol tests with AddressSanitizer +
# UndefinedBehaviorSanitizer and run those (only those targets are built: the rest of the suite
# already ran above), then build
# the libFuzzer targets with clang and run the fuzz label (10,000 executions per reader).
set -euo pipefail
cd "$(dirname "$0")/.."
bash tools/setup-debian.sh
cmake -S . -B build -G Ninja -DCMAKE_BUILD_TYPE=Release
cmake --build build -j2
ctest --test-dir build --output-on-failure -j2
cmake -S . -B build-asan -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DVOXLENS_SANITIZE=ON -DVOXLENS_BUILD_BENCH=OFF
cmake --build build-asan -j2 --target test_robustness test_serve
ASAN_OPTIONS=detect_leaks=0 UBSAN_OPTIONS=halt_on_error=1:print_stacktrace=1 \
  ctest --test-dir build-asan --output-on-failure -j2 -L '^(robustness|serve)$'
CC=clang CXX=clang++ cmake -S . -B build-fuzz -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo -DVOXLENS_FUZZ=ON -DVOXLENS_BUILD_BENCH=OFF
cmake --build build-fuzz -j2 --target fuzz-targets
ctest --test-dir build-fuzz --output-on-failure -j2 -L '^fuzz$'
