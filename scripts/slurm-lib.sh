# A one-node Slurm on this machine, for the Slurm check (scripts/slurm-test.sh) and its measurement
# (bench/slurm_measure.sh): munge, slurmctld and slurmd from Debian's slurm-wlm and munge, a generated configuration,
# everything under one folder. Source it, then:
#   slurm_start WORK      start the daemons (sets SLURM_CONF; fails, never skips, saying why when they cannot start)
#   slurm_wait_job JOB [S]  wait until the job has left the queue (polls squeue every S seconds, default 0.5; at
#                         most 300 s)
#   slurm_stop            stop every daemon slurm_start started (call it from an EXIT trap)
# The caller sets `set -euo pipefail` and defines nothing of these names.

slurm_fail() { echo "slurm: $*" >&2; exit 1; }

slurm_logs() {
  local f
  for f in "$SLURM_WORK"/slurmctld.log "$SLURM_WORK"/slurmd.log "$SLURM_WORK"/munge/munged.log; do
    [ -f "$f" ] && tail -n 20 "$f" >&2
  done
  return 0
}

slurm_stop() {
  [ -n "${SLURM_WORK:-}" ] || return 0
  local f
  for f in "$SLURM_WORK/slurmd.pid" "$SLURM_WORK/slurmctld.pid" "$SLURM_WORK/munge/munged.pid"; do
    [ -f "$f" ] && kill "$(cat "$f")" 2>/dev/null || true
  done
  sleep 1
  for f in "$SLURM_WORK/slurmd.pid" "$SLURM_WORK/slurmctld.pid" "$SLURM_WORK/munge/munged.pid"; do
    [ -f "$f" ] && kill -9 "$(cat "$f")" 2>/dev/null || true
  done
  return 0
}

slurm_free_port() { /usr/bin/python3 -c 'import socket; s = socket.socket(); s.bind(("127.0.0.1", 0)); print(s.getsockname()[1])'; }

slurm_start() {
  local c
  for c in munged slurmctld slurmd sbatch squeue sinfo; do
    command -v "$c" >/dev/null ||
      slurm_fail "cannot start Slurm: $c not found (Debian's slurm-wlm and munge: bash scripts/install-deps.sh)"
  done
  rm -rf "$1"
  mkdir -p "$1"/state "$1"/spool "$1"/munge
  chmod 700 "$1/munge"
  SLURM_WORK=$(realpath "$1")
  local work=$SLURM_WORK host ctld_port slurmd_port state=""
  host=$(hostname -s)
  ctld_port=$(slurm_free_port)
  slurmd_port=$(slurm_free_port)
  while [ "$slurmd_port" = "$ctld_port" ]; do slurmd_port=$(slurm_free_port); done
  # munge's key, made here (the package's own is not needed): 1024 random bytes, readable by root only.
  head -c 1024 /dev/urandom > "$work/munge/munge.key"
  chmod 400 "$work/munge/munge.key"
  # batch_sched_delay=0: a submitted job array, and each array task after a throttled one ends, is scheduled at
  # once instead of up to 3 s later (Slurm's default, meant for sites with thousands of submissions a minute);
  # measured here, 8 array tasks of nothing, 2 at a time: 12.0 s from submit to the last end with the default,
  # 3.0-3.1 s with 0 (docs/studies.md, "Speed").
  cat > "$work/slurm.conf" <<CONF
ClusterName=softankle-check
SlurmctldHost=$host
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$work/munge/munge.sock
CredType=cred/munge
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldPort=$ctld_port
SlurmdPort=$slurmd_port
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/backfill
SchedulerParameters=batch_sched_delay=0
ReturnToService=2
MpiDefault=none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SlurmctldLogFile=$work/slurmctld.log
SlurmdLogFile=$work/slurmd.log
NodeName=$host CPUs=$(nproc) State=UNKNOWN
PartitionName=check Nodes=$host Default=YES MaxTime=INFINITE State=UP
CONF
  export SLURM_CONF="$work/slurm.conf"
  munged --force --socket="$work/munge/munge.sock" --key-file="$work/munge/munge.key" \
    --pid-file="$work/munge/munged.pid" --log-file="$work/munge/munged.log" --seed-file="$work/munge/seed" ||
    { slurm_logs; slurm_fail "cannot start munged"; }
  slurmctld -f "$SLURM_CONF" || { slurm_logs; slurm_fail "cannot start slurmctld"; }
  slurmd -f "$SLURM_CONF" || { slurm_logs; slurm_fail "cannot start slurmd"; }
  for _ in $(seq 1 60); do
    state=$(sinfo -h -o %t 2>/dev/null || true)
    [ "$state" = "idle" ] && break
    sleep 0.5
  done
  [ "$state" = "idle" ] || { slurm_logs; slurm_fail "the node did not come up (sinfo: '${state:-no answer}')"; }
  echo "slurm: Slurm is up on $host (slurmctld port $ctld_port, slurmd port $slurmd_port)"
}

slurm_wait_job() {
  local every=${2:-0.5} deadline=$((SECONDS + 300))
  while [ "$SECONDS" -lt "$deadline" ]; do
    [ -z "$(squeue -h -j "$1" 2>/dev/null)" ] && return 0
    sleep "$every"
  done
  slurm_logs
  slurm_fail "job $1 did not finish in 300 s"
}
