#!/usr/bin/env bash
# Builds the libFuzzer harnesses of fuzz/ (cmake --preset fuzz: Debian's clang, ASan + UBSan) and runs each on its
# committed seed corpus fuzz/corpus/<harness>/ for a fixed time with a fixed seed. New inputs go to a scratch
# corpus under build/fuzz/work/ (the committed corpus is left as it is); a crash, leak, timeout, out-of-memory or
# sanitizer report stops the script with a non-zero exit and leaves the input in build/fuzz/artifacts/.
#   bash scripts/fuzz.sh                   every harness, 30 s each
#   bash scripts/fuzz.sh --seconds 600     longer
#   bash scripts/fuzz.sh --runs 10000000 scenario_yaml   a number of executions instead of a time, one harness
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=30
runs=""
harnesses=()
while [ $# -gt 0 ]; do
  case "$1" in
    --seconds) seconds="$2"; shift 2 ;;
    --runs) runs="$2"; shift 2 ;;
    -h|--help) sed -n '2,9p' "$0"; exit 0 ;;
    *) harnesses+=("$1"); shift ;;
  esac
done
if [ ${#harnesses[@]} -eq 0 ]; then
  harnesses=(frame_decoder robot_yaml truth_yaml subjects_yaml controller_yaml scenario_yaml trajectory_csv)
fi
bash scripts/install-deps.sh
cmake --preset fuzz >/dev/null
targets=()
for h in "${harnesses[@]}"; do targets+=("fuzz_$h"); done
cmake --build --preset fuzz -j "$(nproc)" --target "${targets[@]}"
mkdir -p build/fuzz/artifacts build/fuzz/work
export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1
for h in "${harnesses[@]}"; do
  work="build/fuzz/work/$h"
  rm -rf "$work"
  mkdir -p "$work"
  limit=(-max_total_time="$seconds")
  if [ -n "$runs" ]; then limit=(-runs="$runs"); fi
  dict=()
  case "$h" in
    *_yaml) dict=(-dict=fuzz/yaml.dict) ;;
    trajectory_csv) dict=(-dict=fuzz/csv.dict) ;;
  esac
  echo "== fuzz $h (${runs:-${seconds} s})"
  log="build/fuzz/$h.log"
  if ! "build/fuzz/fuzz/fuzz_$h" -seed=1 "${limit[@]}" "${dict[@]}" -max_len=16384 -timeout=10 \
      -rss_limit_mb=2048 -print_final_stats=1 -artifact_prefix="build/fuzz/artifacts/$h-" \
      "$work" "fuzz/corpus/$h" >"$log" 2>&1; then
    tail -n 60 "$log"
    echo "fuzz $h: FAILED (the input is in build/fuzz/artifacts/)"
    exit 1
  fi
  # the last status line (executions, coverage, features) and the totals
  grep -E '^#[0-9]+' "$log" | tail -n 1
  grep -E '^stat::(number_of_executed_units|peak_rss_mb)' "$log" | tr '\n' ' '
  echo
done
echo "fuzz: ${#harnesses[@]} harness(es), no crash, no sanitizer report"
