#!/usr/bin/env bash
# Runs every libFuzzer target of a fuzz build (-DDINEMO_BUILD_FUZZERS=ON, README.md) for SECONDS
# on its seed corpus, one after the other, and prints per target: executions, coverage (cov and
# ft from libFuzzer's final line), new corpus inputs and crashes (artifacts written).
#
# Usage: tests/fuzz/run_fuzzers.sh BUILD_DIR SECONDS [TARGET ...]   (TARGET: off, npy, ...)
# Work files go to BUILD_DIR/fuzz-campaign/<target>/: corpus/ (inputs found, seeded from
# tests/fuzz/corpus/<target>), artifacts/ (crash-*, leak-*, timeout-*, oom-*) and log.txt.
# Exits 1 when any target left an artifact.
set -euo pipefail
if [ $# -lt 2 ]; then
  echo "usage: $0 BUILD_DIR SECONDS [TARGET ...]" >&2
  exit 2
fi
build=$(cd "$1" && pwd)
seconds=$2
shift 2
here=$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)
if [ $# -gt 0 ]; then
  targets=("$@")
else
  targets=()
  for d in "$here"/corpus/*/; do targets+=("$(basename "$d")"); done
fi

status=0
printf '%-22s %8s %12s %8s %8s %8s %8s\n' target seconds executions cov ft new_inputs crashes
for t in "${targets[@]}"; do
  exe=$(find "$build" -type f -name "fuzz_$t" -perm -u+x | head -n 1)
  if [ -z "$exe" ]; then
    echo "$t: no fuzz_$t in $build (configure with -DDINEMO_BUILD_FUZZERS=ON)" >&2
    status=1
    continue
  fi
  work="$build/fuzz-campaign/$t"
  mkdir -p "$work/corpus" "$work/artifacts"
  before=$(find "$work/corpus" -type f | wc -l)
  # The first folder receives new inputs; the seeds are only read.
  "$exe" "$work/corpus" "$here/corpus/$t" -max_total_time="$seconds" -rss_limit_mb=2048 -timeout=2 \
    -print_final_stats=1 -artifact_prefix="$work/artifacts/" > "$work/log.txt" 2>&1 || true
  execs=$(grep -o 'stat::number_of_executed_units: [0-9]*' "$work/log.txt" | tail -n 1 | awk '{print $2}')
  cov=$(grep -oE '(DONE|pulse|NEW|REDUCE|INITED) +cov: [0-9]+ ft: [0-9]+' "$work/log.txt" | tail -n 1)
  after=$(find "$work/corpus" -type f | wc -l)
  crashes=$(find "$work/artifacts" -type f | wc -l)
  printf '%-22s %8s %12s %8s %8s %8s %8s\n' "$t" "$seconds" "${execs:-?}" \
    "$(echo "$cov" | awk '{print $3}')" "$(echo "$cov" | awk '{print $5}')" "$((after - before))" "$crashes"
  if [ "$crashes" -gt 0 ]; then
    status=1
    find "$work/artifacts" -type f | sed 's/^/  artifact: /'
    grep -m 3 -E 'ERROR: |SUMMARY: |runtime error|uncaught exception|terminate called' "$work/log.txt" | sed 's/^/  /' || true
  fi
done
exit $status
