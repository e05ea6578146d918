#!/usr/bin/env bash
# run-fuzz.sh TARGET RUNS CORPUS SEED...: runs a libFuzzer target for RUNS executions from its
# seeds (files) into a fresh CORPUS folder, each input limited to 10 s (a hang fails), the same
# mutations every time (-seed=1). Exits non-zero on any finding; libFuzzer writes the input
# that found it as crash-*, timeout-* or leak-* in the working folder.
set -euo pipefail
target=$1 runs=$2 corpus=$3
shift 3
rm -rf "$corpus" && mkdir -p "$corpus"
seeds=$(IFS=,; echo "$*")
exec "$target" -runs="$runs" -timeout=10 -rss_limit_mb=2048 -max_len=65536 -seed=1 -print_final_stats=1 \
  -seed_inputs="$seeds" "$corpus"
