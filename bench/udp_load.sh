#!/usr/bin/env bash
# The udp run under load (docs/runtime.md, "The udp link under load"): `softankle serve-sim` and `softankle run
# --backend udp://...` (both at SCHED_FIFO), with HOGS busy loops beside them (a second process's load, as a build
# would make), RUNS times; one line per run: the fault (if any), the box's latest tick wake-up, the loop's longest
# period, the link's counts. With PERF=1 each run is recorded with `perf record` (scheduler events, CLOCK_MONOTONIC)
# for bench/udp_stalls.py.
#   bash bench/udp_load.sh OUT_DIR [RUNS=10] [HOGS=2] [SECONDS=10] [-- extra run options, e.g. --comm-timeout-ms 15]
# Needs build/release/softankle; as root (or with CAP_SYS_NICE) for the real-time priorities.
set -u
out=${1:?usage: udp_load.sh OUT_DIR [RUNS] [HOGS] [SECONDS] [-- run options]}; shift
runs=${1:-10}; hogs=${2:-2}; dur=${3:-10}
shift $(( $# < 3 ? $# : 3 ))
[ "${1:-}" = "--" ] && shift
extra=("$@")
root=$(cd "$(dirname "$0")/.." && pwd)
cli=$root/build/release/softankle
scenario=$root/scenarios/sine-no-subject.yaml
mkdir -p "$out"
for r in $(seq 1 "$runs"); do
  d=$out/run$r; rm -rf "$d"; mkdir -p "$d"
  "$cli" serve-sim --port 0 --duration-s $((dur + 30)) --json --scenario "$scenario" > "$d/box.json" 2> "$d/box.err" &
  box=$!
  echo "$box" > "$d/box.pid"
  for _ in $(seq 50); do grep -q "udp://" "$d/box.json" 2> /dev/null && break; sleep 0.1; done
  port=$(grep -o 'udp://127.0.0.1:[0-9]*' "$d/box.json" | head -1 | sed 's/.*://')
  pids=()
  for _ in $(seq 1 "$hogs"); do timeout $((dur + 8)) sh -c 'while :; do :; done' & pids+=($!); done
  perf_pid=
  if [ "${PERF:-0}" = 1 ]; then
    perf record -q -e sched:sched_switch -e sched:sched_wakeup -a -k CLOCK_MONOTONIC -o "$d/perf.data" \
      -- sleep $((dur + 4)) > /dev/null 2>&1 &
    perf_pid=$!
  fi
  sleep 0.5
  "$cli" run "$scenario" --controller abs-smc-bounded --backend "udp://127.0.0.1:$port" --duration "$dur" \
    --out "$d/run" --quiet --json "${extra[@]}" > "$d/summary.json" 2> "$d/run.err"
  kill -INT "$box"; wait "$box"
  for p in "${pids[@]}"; do kill "$p" 2> /dev/null; done
  [ -n "$perf_pid" ] && wait "$perf_pid"
  python3 - "$d" <<'PY'
import json, sys
d = sys.argv[1]
s = json.load(open(d + "/summary.json"))
b = json.loads([l for l in open(d + "/box.json") if l.startswith("{")][-1])
l = s["link"]
print(f"{d}: watchdog {s['comm_watchdog_periods']} periods, fault: {s.get('fault', 'none')}; box: latest tick "
      f"{b['max_tick_late_us'] / 1e3:.1f} ms late, {b['late_ticks']} late ticks; loop: longest period "
      f"{s['period_ms']['max']:.1f} ms, {s['stale_reads']} stale reads; link: {l['lost']} lost, max age "
      f"{l['max_age_cycles']} periods")
PY
done
