#!/usr/bin/env bash
# Builds the libFuzzer harnesses of fuzz/ (cmake --preset fuzz: Debian's clang, ASan + UBSan) and runs each on its
# committed seed corpus fuzz/corpus/<harness>/ for a fixed time with a fixed seed, as many at once as there are
# cores. New inputs go to a scratch corpus under build/fuzz/work/ (the committed corpus is left as it is); a crash,
# leak, timeout, out-of-memory or sanitizer report fails the script and leaves the input in build/fuzz/artifacts/.
#   bash scripts/fuzz.sh                                  every harness, 30 s each
#   bash scripts/fuzz.sh --seconds 600 robot_yaml         longer, one harness
#   bash scripts/fuzz.sh --runs 10000000 --parallel 1     a number of executions instead of a time, one at a time
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=30
runs=""
parallel="$(nproc)"
harnesses=()
while [ $# -gt 0 ]; do
  case "$1" in
    --seconds) seconds="$2"; shift 2 ;;
    --runs) runs="$2"; shift 2 ;;
    --parallel) parallel="$2"; shift 2 ;;
    -h|--help) sed -n '2,9p' "$0"; exit 0 ;;
    *) harnesses+=("$1"); shift ;;
  esac
done
if [ ${#harnesses[@]} -eq 0 ]; then
  harnesses=(frame_decoder robot_yaml truth_yaml subjects_yaml controller_yaml scenario_yaml trajectory_csv protocol_yaml
             patient_json study_yaml overrides uncertainty_yaml)
fi
bash scripts/install-deps.sh
cmake --preset fuzz >/dev/null
targets=()
for h in "${harnesses[@]}"; do targets+=("fuzz_$h"); done
cmake --build --preset fuzz -j "$(nproc)" --target "${targets[@]}"
mkdir -p build/fuzz/artifacts build/fuzz/work
export ASAN_OPTIONS=detect_leaks=1:abort_on_error=1
export UBSAN_OPTIONS=print_stacktrace=1:halt_on_error=1

run_one() {
  local h="$1" work="build/fuzz/work/$1" log="build/fuzz/$1.log"
  rm -rf "$work"
  mkdir -p "$work"
  local limit=(-max_total_time="$seconds")
  if [ -n "$runs" ]; then limit=(-runs="$runs"); fi
  local dict=()
  case "$h" in
    *_yaml|overrides) dict=(-dict=fuzz/yaml.dict) ;;
    trajectory_csv) dict=(-dict=fuzz/csv.dict) ;;
  esac
  local rc=0
  "build/fuzz/fuzz/fuzz_$h" -seed=1 "${limit[@]}" "${dict[@]}" -max_len=16384 -timeout=10 -rss_limit_mb=2048 \
    -print_final_stats=1 -artifact_prefix="build/fuzz/artifacts/$h-" "$work" "fuzz/corpus/$h" >"$log" 2>&1 || rc=$?
  echo "$rc" >"build/fuzz/$h.rc"
}

amount="$seconds s"
if [ -n "$runs" ]; then amount="$runs runs"; fi
echo "== fuzz ${harnesses[*]} ($amount each, $parallel at a time)"
for h in "${harnesses[@]}"; do
  run_one "$h" &
  while [ "$(jobs -rp | wc -l)" -ge "$parallel" ]; do wait -n || true; done
done
wait
failed=0
for h in "${harnesses[@]}"; do
  log="build/fuzz/$h.log"
  if [ "$(cat "build/fuzz/$h.rc")" != "0" ]; then
    tail -n 60 "$log"
    echo "fuzz $h: FAILED (the input is in build/fuzz/artifacts/)"
    failed=1
    continue
  fi
  # the last status line (executions, coverage, features), the executions and the peak memory
  echo "fuzz $h: $(grep -E '^#[0-9]+' "$log" | tail -n 1)"
  echo "  $(grep -E '^stat::(number_of_executed_units|peak_rss_mb)' "$log" | tr -s ' ' | tr '\n' ' ')"
done
if [ "$failed" -ne 0 ]; then exit 1; fi
echo "fuzz: ${#harnesses[@]} harness(es), no crash, no sanitizer report"
