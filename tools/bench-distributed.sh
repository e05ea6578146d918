#!/usr/bin/env bash
# bench-distributed.sh [SIZES] [RUNS]: voxlens_bench_distributed on synthetic bags (default 512
# and 1024) at 1280x720, in one process and on 2 and 4 MPI ranks, one thread per rank. On a
# machine with fewer cores than ranks they share cores: read the work (samples) and memory per
# rank against the one-process row, not the wall-clock times.
set -euo pipefail
cd "$(dirname "$0")/.."
sizes=${1:-512,1024} runs=${2:-3}
root=""
if [ "$(id -u)" -eq 0 ]; then root="--allow-run-as-root"; fi
mkdir -p out
for size in ${sizes//,/ }; do
  bag=out/bench-bag$size.vdb
  [ -f "$bag" ] || build/apps/voxlens synth baggage --size "$size" -o "$bag" >/dev/null
  echo "## bag $size^3, 1280x720, step 1"
  build/bench/voxlens_bench_distributed "$bag" "$runs"
  for n in 2 4; do
    mpirun $root --oversubscribe --bind-to none -np "$n" build/bench/voxlens_bench_distributed "$bag" "$runs" | grep -v '^| ranks\|^|---'
  done
done
