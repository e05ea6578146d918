#!/usr/bin/env bash
# run-fuzz.sh TARGET RUNS CORPUS SEED...: runs a libFuzzer target for RUNS executions from its
# seeds (files) into a fresh CORPUS folder, each input limited to 10 s (a hang fails), from
# -seed=1 (or FUZZ_SEED from the environment: FUZZ_SEED=2 ctest -L fuzz explores elsewhere; runs
# are not repeatable even so, since coverage varies with the threads' timing). Exits non-zero on
# any finding. The input that found it (crash-*, timeout-*, leak-*, oom-*) goes to the fresh
# folder CORPUS-findings and is printed in base64 with the exit status: a CI log is then enough
# to add it to regressions/. The readers
# point stderr at a temporary file while GDCM reads (ingest/src/StderrCapture.h), where a report
# of a crash inside GDCM was lost: libFuzzer and the sanitizers report to a copy of stderr, and
# the target's own stderr is discarded (-close_fd_mask=2).
set -euo pipefail
target=$1 runs=$2 corpus=$3
shift 3
findings=$corpus-findings
rm -rf "$corpus" "$findings" && mkdir -p "$corpus" "$findings"
seeds=$(IFS=,; echo "$*")
status=0
"$target" -runs="$runs" -timeout=10 -rss_limit_mb=2048 -max_len=65536 -seed=${FUZZ_SEED:-1} -close_fd_mask=2 -print_final_stats=1 \
  -artifact_prefix="$findings/" -seed_inputs="$seeds" "$corpus" || status=$?
if (( status != 0 )); then
  signal=""
  if (( status > 128 )); then signal=" (signal $(kill -l $((status - 128))))"; fi
  echo "run-fuzz.sh: $(basename "$target") exited with status $status$signal"
  for finding in "$findings"/*; do
    [[ -f $finding ]] && echo "$(basename "$finding") in base64: $(base64 -w0 "$finding")"
  done
fi
exit "$status"
