#!/usr/bin/env bash
# What the Slurm path adds to a study (docs/studies.md, "Speed"): runs STUDY on this machine's cores, then the same
# tasks as a job array on the one-node Slurm of the check (scripts/slurm-lib.sh), one array task per core
# (--tasks-per-job N/cores, --max-parallel cores), checks that the two tables are the same byte for byte, and prints
# where the Slurm run's time went: the submit, the wait for the scheduler, the array tasks' run (from slurmctld's
# log), and the wait that sees the tasks finished plus collect: `study collect --wait` (the shards counted every
# 0.25 s), or with SLURM_POLL_S set the older observer, squeue every SLURM_POLL_S seconds and then collect. On a machine
# whose cores the array tasks fill, each squeue (a process, a munge credential, slurmctld's answer) takes from their
# time: measured, the array tasks ran 2.4-2.6 % longer than the local run with a 0.5-s poll, 1.1-1.2 % with a 2-s one
# (the 384 runs of studies/robustness.yaml; docs/studies.md, "Speed").
#   bash bench/slurm_measure.sh build/ci/softankle studies/robustness.yaml /tmp/slurm-measure [SEEDS [REPEATS]]
# SEEDS replaces the study's `seeds:` line with SEEDS seeds (from 1), for a longer study of the same runs; REPEATS
# (default 1) runs the pair that many times on the same Slurm.
set -euo pipefail
if [ $# -lt 3 ] || [ $# -gt 5 ]; then echo "usage: $0 SOFTANKLE STUDY WORK [SEEDS [REPEATS]]" >&2; exit 2; fi
softankle=$(realpath "$1")
study=$(realpath "$2")
seeds=${4:-}
repeats=${5:-1}
source "$(dirname "$(realpath "$0")")/../scripts/slurm-lib.sh"
trap slurm_stop EXIT
slurm_start "$3"
work=$SLURM_WORK
if [ -n "$seeds" ]; then
  grep -q '^seeds:' "$study" || slurm_fail "$study has no top-level seeds: line to replace"
  sed "s/^seeds:.*/seeds: {from: 1, count: $seeds}/" "$study" > "$work/study.yaml"
  study=$work/study.yaml
fi
cores=$(nproc)
now() { date +%s.%N; }
log_time() {  # the time of the first or last slurmctld log line matching $2 ($1: head or tail)
  date -d "$(grep -E "$2" "$work/slurmctld.log" | "$1" -n 1 | sed 's/^\[\([^]]*\)\].*/\1/')" +%s.%N
}
for r in $(seq 1 "$repeats"); do
  rm -rf "$work/local" "$work/slurm"
  t0=$(now)
  "$softankle" study run "$study" --out "$work/local" --jobs "$cores" --quiet >/dev/null
  t1=$(now)
  n=$(($(wc -l < "$work/local/results.csv") - 1))
  k=$(((n + cores - 1) / cores))
  job=$("$softankle" study run "$study" --out "$work/slurm" --slurm --tasks-per-job "$k" --max-parallel "$cores" 2>/dev/null)
  ts=$(now)
  if [ -n "${SLURM_POLL_S:-}" ]; then  # the old observer: squeue every SLURM_POLL_S, then collect
    slurm_wait_job "$job" "$SLURM_POLL_S"
    tw=$(now)
    "$softankle" study collect "$work/slurm" >/dev/null
  else  # collect --wait: the shards counted every 0.25 s
    "$softankle" study collect "$work/slurm" --wait --quiet >/dev/null
    tw=$(now)
  fi
  t2=$(now)
  slurm_wait_job "$job"
  cmp -s "$work/local/results.csv" "$work/slurm/results.csv" || slurm_fail "the job array's table differs from the local run's"
  # The array's first start: the scheduler's Allocate line, or its submission when it was started at submit.
  if grep -qE "Allocate JobId=${job}_" "$work/slurmctld.log"; then
    ta=$(log_time head "Allocate JobId=${job}_")
  else
    ta=$(log_time head "submit_batch_job: JobId=${job} ")
  fi
  te=$(log_time tail "JobId=${job}_[0-9]+\([0-9]+\) done")
  awk -v n="$n" -v c="$cores" -v k="$k" -v t0="$t0" -v t1="$t1" -v ts="$ts" -v ta="$ta" -v te="$te" -v tw="$tw" -v t2="$t2" \
    -v r="$r" 'BEGIN {
      l = t1 - t0; s = t2 - t1
      printf "run %d: %d tasks; local (%d threads) %.2f s; Slurm (%d array tasks of %d) %.2f s from submit to the collected table, %+.1f %%\n", r, n, c, l, c, k, s, 100 * (s / l - 1)
      p = s - (tw - te)
      printf "  without the wait after the last array task ended: %.2f s, %+.1f %%\n", p, 100 * (p / l - 1)
      printf "  submit %.2f s, to the first start %.2f s, array tasks %.2f s (%+.1f %% of local), seen finished %+.2f s after the last ended, collect %.2f s\n", ts - t1, ta - ts, te - ta, 100 * ((te - ta) / l - 1), tw - te, t2 - tw
    }'
done
