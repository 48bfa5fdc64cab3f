#!/usr/bin/env bash
# The Slurm check of `softankle study` (docs/studies.md): starts a one-node Slurm here (munge, slurmctld, slurmd from
# Debian's slurm-wlm and munge, a generated configuration, everything under WORK), runs STUDY locally and as a job
# array, and checks that `study collect` gives the local results.csv byte for byte; then loses one array task's shard,
# checks that collect names its tasks, resubmits them with --resubmit-missing and checks the table again; then runs a
# small `softankle calibrate` locally and with --slurm, and checks that collecting it gives the local sample and
# calibration.json; then `reproduce --uncertainty` over that sample, locally and with --slurm, and checks that
# collecting it gives the local summary.json (docs/calibration.md). Stops every
# daemon it started, whatever happens (scripts/slurm-lib.sh). Fails (never skips) when Slurm cannot be started, saying
# why.
#   bash scripts/slurm-test.sh build/ci/softankle tests/studies/slurm-64.yaml /tmp/softankle-slurm
set -euo pipefail
if [ $# -ne 3 ]; then echo "usage: $0 SOFTANKLE STUDY WORK" >&2; exit 2; fi
softankle=$(realpath "$1")
study=$(realpath "$2")
work=$3
fail() { echo "slurm-test: $*" >&2; exit 1; }
# shellcheck source=scripts/slurm-lib.sh
source "$(dirname "$(realpath "$0")")/slurm-lib.sh"
trap slurm_stop EXIT
slurm_start "$work"
work=$SLURM_WORK

t0=$(date +%s.%N)
"$softankle" study run "$study" --out "$work/local" --quiet >/dev/null
t1=$(date +%s.%N)
job=$("$softankle" study run "$study" --out "$work/slurm" --slurm --tasks-per-job 8 --max-parallel 2 2>/dev/null)
echo "slurm-test: submitted job $job"
# collect --wait: until every task is in a shard (counted there, not asked of the scheduler), then the table.
"$softankle" study collect "$work/slurm" --wait --timeout-s 300 --quiet ||
  { cat "$work"/slurm/slurm/*.out >&2 || true; fail "collect --wait found missing or failed tasks"; }
t2=$(date +%s.%N)
slurm_wait_job "$job"  # the array tasks' processes gone too, before the shards are touched below
cmp "$work/local/results.csv" "$work/slurm/results.csv" || fail "the job array's table differs from the local run's"
rows=$(($(wc -l < "$work/local/results.csv") - 1))
echo "slurm-test: the job array's table equals the local run's ($rows tasks): local $(awk "BEGIN {print $t1 - $t0}") s, Slurm $(awk "BEGIN {print $t2 - $t1}") s from submit to collect"

# A lost array task: its shard goes, collect names its tasks and fails; --resubmit-missing runs it again.
# Array task 3 of the 8 ran the tasks 3, 11, 19, ..., 59 (every 8th from 3).
rm -rf "$work/slurm/shards/3"
sqlite3 "$work/slurm/study.db" "DELETE FROM task WHERE task % 8 = 3"
if "$softankle" study collect "$work/slurm" > "$work/collect.txt"; then fail "collect did not notice the lost array task"; fi
grep -q "missing tasks: 3,11,19,27,35,43,51,59 (array tasks 3)" "$work/collect.txt" || { cat "$work/collect.txt" >&2; fail "collect did not name the lost tasks"; }
# collect --wait does not wait for tasks whose job has left the queue: at once, it names them and exits 1.
w0=$SECONDS
if "$softankle" study collect "$work/slurm" --wait --timeout-s 120 --quiet > "$work/collect.txt"; then
  fail "collect --wait did not notice the lost array task"
fi
grep -q "missing tasks: 3,11,19,27,35,43,51,59" "$work/collect.txt" || { cat "$work/collect.txt" >&2; fail "collect --wait did not name the lost tasks"; }
[ $((SECONDS - w0)) -lt 60 ] || fail "collect --wait waited for a job that had left the queue"
# (collect exits 1 here: it found the tasks missing before it resubmitted them)
out=$("$softankle" study collect "$work/slurm" --resubmit-missing --json || true)
again=$(echo "$out" | sed -n 's/.*"resubmitted_job": "\([0-9]*\)".*/\1/p')
[ -n "$again" ] || fail "--resubmit-missing submitted nothing"
slurm_wait_job "$again"
"$softankle" study collect "$work/slurm" >/dev/null || fail "collect after the resubmission found missing tasks"
cmp "$work/local/results.csv" "$work/slurm/results.csv" || fail "the table after the resubmission differs"
echo "slurm-test: the resubmitted array task (job $again) completed the table again"

# A calibration as a job array (docs/calibration.md): 13 robots (the shipped one and 12 drawn) on short runs, 4 per
# array task; the same command without --slurm collects them, runs none of its own, and writes the local run's files.
cat > "$work/ranges.yaml" <<'RANGES'
parameters:
  - {key: truth.mass_scale, from: 1.05, to: 1.25, source: the check}
  - {key: robot.effects.muscle_damping_ns_per_m, from: 120, to: 250, scale: log, source: the check}
RANGES
cal=(calibrate --sets 12 --periods 1 --seed 3 --ranges "$work/ranges.yaml")
"$softankle" "${cal[@]}" --out "$work/cal-local" --quiet >/dev/null || fail "the local calibration failed"
job=$("$softankle" "${cal[@]}" --out "$work/cal-slurm" --slurm --robots-per-job 4 --max-parallel 2 --quiet) ||
  fail "calibrate --slurm failed"
echo "slurm-test: submitted the calibration as job $job"
slurm_wait_job "$job"
ls "$work"/cal-slurm/shards/robots-*.jsonl >/dev/null 2>&1 || { cat "$work"/cal-slurm/slurm/*.out >&2 || true; fail "the calibration's array tasks wrote no shard"; }
collected=$("$softankle" "${cal[@]}" --out "$work/cal-slurm") || fail "collecting the calibration failed"
echo "$collected" | grep -q "resumed: 13 of the 13 robots" || { echo "$collected" >&2; fail "collect ran robots the array should have run"; }
cmp "$work/cal-local/sample.json" "$work/cal-slurm/sample.json" || fail "the job array's calibrated sample differs from the local one"
/usr/bin/python3 - "$work/cal-local/calibration.json" "$work/cal-slurm/calibration.json" <<'PY' || fail "the job array's calibration.json differs from the local one"
import json, sys
a, b = (json.load(open(f)) for f in sys.argv[1:])
for d in (a, b):
    d.pop("wall_s")
sys.exit(0 if a == b else 1)
PY
echo "slurm-test: the calibration's job array gave the local run's sample and calibration.json"

# The reproduction over that sample as a job array (docs/calibration.md): its 5 robots x 2 seeds on short runs, 3 per
# array task; the same reproduce without --slurm collects them, runs none of its own, and writes the local summary.
unc=(reproduce --uncertainty "$work/cal-local" --uncertainty-seeds 2 --periods 1 --experiments step,sine-no-subject
     --subjects none --no-figures --no-logs --quiet)
"$softankle" "${unc[@]}" --out "$work/unc-local" >/dev/null || fail "the local reproduction over the sample failed"
job=$("$softankle" "${unc[@]}" --out "$work/unc-slurm" --slurm --tasks-per-job 3 --max-parallel 2) ||
  fail "reproduce --uncertainty --slurm failed"
echo "slurm-test: submitted the reproduction over the sample as job $job"
slurm_wait_job "$job"
ls "$work"/unc-slurm/shards/uncertainty-*.jsonl >/dev/null 2>&1 ||
  { cat "$work"/unc-slurm/slurm/*.out >&2 || true; fail "the reproduction's array tasks wrote no shard"; }
collected=$("$softankle" "${unc[@]}" --out "$work/unc-slurm") || fail "collecting the reproduction over the sample failed"
echo "$collected" | grep -q "resumed: 10 of the 10 tasks" ||
  { echo "$collected" >&2; fail "collect ran tasks over the sample that the array should have run"; }
cmp "$work/unc-local/summary.json" "$work/unc-slurm/summary.json" ||
  fail "the job array's reproduction over the sample differs from the local one"
echo "slurm-test: the reproduction's job array gave the local run's summary.json"
