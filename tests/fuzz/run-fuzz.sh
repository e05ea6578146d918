#!/usr/bin/env bash
# run-fuzz.sh TARGET RUNS CORPUS SEED...: runs a libFuzzer target for RUNS executions from its
# seeds (files) into a fresh CORPUS folder, each input limited to 10 s (a hang fails), from
# -seed=1 (or FUZZ_SEED from the environment: FUZZ_SEED=2 ctest -L fuzz explores elsewhere; runs
# are not repeatable even so, since coverage varies with the threads' timing). Exits non-zero on
# any finding.
#
# A crash inside a library called from a function that the reader's trial-parse child runs first
# for users (VOXLENS_FUZZ_TRIALS: their names' beginnings, comma-separated; contained.py judges)
# is no finding: its input goes to CORPUS-contained, with a line for it in CORPUS-contained/summary,
# and fuzzing goes on from the corpus, from the next seed, for the executions left. Not a crash
# while the seeds are read: a regression or seed must not crash a library any more.
#
# libFuzzer's whole output goes to CORPUS.log. This prints the end of it (on a finding, the
# report), the contained crashes, and any finding: the input (crash-*, timeout-*, leak-*, oom-*, in
# the fresh folder CORPUS-findings) in base64, so that a CI log is enough to add it to regressions/.
# The readers point stderr at a temporary file while GDCM reads (ingest/src/StderrCapture.h),
# where a report of a crash would be lost: libFuzzer and the sanitizers report to a copy of
# stderr, and the target's own stderr is discarded (-close_fd_mask=2).
set -euo pipefail
target=$1 runs=$2 corpus=$3
shift 3
findings=$corpus-findings contained=$corpus-contained attempt=$corpus-attempt.log
rm -rf "$corpus" "$findings" "$contained" "$corpus.log" && mkdir -p "$corpus" "$findings" "$contained"
touch "$contained/summary"
IFS=, read -r -a trials <<<"${VOXLENS_FUZZ_TRIALS:-}"
sources=$(cd "$(dirname "$0")/../.." && pwd)
seeds=$(IFS=,; echo "$*")
seed=${FUZZ_SEED:-1} executed=0
while :; do
  status=0
  "$target" -runs=$((runs - executed)) -timeout=10 -rss_limit_mb=2048 -max_len=65536 -seed="$seed" -close_fd_mask=2 \
    -print_final_stats=1 -artifact_prefix="$findings/" -seed_inputs="$seeds" "$corpus" >"$attempt" 2>&1 || status=$?
  cat "$attempt" >>"$corpus.log"
  (( status != 0 && ${#trials[@]} > 0 )) && grep -q INITED "$attempt" || break
  verdict=$(python3 "$(dirname "$0")/contained.py" "$attempt" "$sources" "${trials[@]}") || break
  echo "$verdict" >>"$contained/summary"
  find "$findings" -type f -exec mv -t "$contained" {} +
  done_now=$(grep -oE 'stat::number_of_executed_units: [0-9]+' "$attempt" | grep -oE '[0-9]+$' || echo 1)
  executed=$((executed + done_now)) seed=$((seed + 1)) status=0
  (( executed < runs )) || break
done
tail -n $(( status == 0 ? 8 : 60 )) "$attempt"
echo "run-fuzz.sh: $(wc -l <"$contained/summary") crashes of libraries contained in trial children"
sort "$contained/summary" | uniq -c | sort -rn | head -n 10
if (( status != 0 )); then
  signal=""
  if (( status > 128 )); then signal=" (signal $(kill -l $((status - 128))))"; fi
  echo "run-fuzz.sh: $(basename "$target") exited with status $status$signal"
  for finding in "$findings"/*; do
    [[ -f $finding ]] && echo "$(basename "$finding") in base64: $(base64 -w0 "$finding")"
  done
fi
exit "$status"
