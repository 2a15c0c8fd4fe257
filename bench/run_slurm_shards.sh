#!/usr/bin/env bash
# docs/sharding.md's Slurm recipe on a real Slurm: a one-node cluster on
# localhost (slurmctld, slurmd and munged as plain processes under a
# temporary folder; no systemd), the doc's array job over the five default
# catalogs in 8 shards, one task killed mid-way and resubmitted as the doc
# says, the doc's dependent merge and verify, and the merged cache compared
# byte for byte with a single run. Stops everything it started; prints a JSON
# summary (wall times) and writes it to bench/out/slurm/summary.json.
#   bash bench/run_slurm_shards.sh
# Installs slurm-wlm and munge when missing (as setup.sh does its packages).
set -euo pipefail
cd "$(dirname "$0")/.."
repo=$PWD
bash scripts/setup.sh dmask dmask-client > /dev/null
sudo=""
if [[ $(id -u) -ne 0 ]]; then sudo="sudo"; fi
for package in slurm-wlm munge; do
  if ! dpkg-query -W -f='${Status}' "$package" 2>/dev/null | grep -q "install ok installed"; then
    $sudo apt-get update -qq
    DEBIAN_FRONTEND=noninteractive $sudo apt-get install -y -q --no-install-recommends slurm-wlm munge
    break
  fi
done

shards=8
out_root=$repo/bench/out/slurm
rm -rf "$out_root"
mkdir -p "$out_root"
work=$(mktemp -d /tmp/dmask-slurm.XXXXXX)
mkdir -p "$work"/{state,spool,log,out,munge}
pids=()
cleanup() {
  for pid in "${pids[@]}"; do kill "$pid" 2>/dev/null || true; done
  wait 2>/dev/null || true
  rm -rf "$work"
}
trap cleanup EXIT

# munge: a key of our own, its socket under $work.
dd if=/dev/urandom of="$work/munge/munge.key" bs=1024 count=1 status=none
chmod 0400 "$work/munge/munge.key"
munged --force --foreground --key-file="$work/munge/munge.key" \
  --socket="$work/munge/munge.socket" --pid-file="$work/munge/munged.pid" \
  --seed-file="$work/munge/seed" --log-file="$work/log/munged.log" &
pids+=($!)

host=$(hostname -s)
cpus=$(nproc)
memory=$(($(awk '/MemTotal/ { print $2 }' /proc/meminfo) / 1024 - 1024))
export SLURM_CONF=$work/slurm.conf
cat > "$SLURM_CONF" <<EOF
ClusterName=dmask-bench
SlurmctldHost=$host
SlurmctldPort=16817
SlurmdPort=16818
SlurmUser=root
AuthType=auth/munge
AuthInfo=socket=$work/munge/munge.socket
CredType=cred/munge
StateSaveLocation=$work/state
SlurmdSpoolDir=$work/spool
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/log/slurmctld.log
SlurmdLogFile=$work/log/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU_Memory
SchedulerType=sched/backfill
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
MpiDefault=none
ReturnToService=2
NodeName=$host CPUs=$cpus RealMemory=$memory State=UNKNOWN
PartitionName=bench Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
slurmctld -D -i -f "$SLURM_CONF" &
pids+=($!)
slurmd -D -f "$SLURM_CONF" &
pids+=($!)
for _ in $(seq 60); do
  [[ $(sinfo -h -o %T 2>/dev/null) == idle ]] && break
  sleep 1
done
[[ $(sinfo -h -o %T) == idle ]] || { echo "slurm did not come up; logs in $work/log" >&2; exit 1; }

# The doc's script, with its paths and sizes put to this machine: the five
# catalogs for /shared/library, $work/out for /shared/out, 8 shards, one CPU
# and 2 GiB a task.
catalogs=(/usr/share/sweethome3d/furniture/*.sh3f)
script=$work/precompute.sh
awk '/^#!\/bin\/bash/,/--cache "\/shared\/out/' docs/sharding.md |
  sed -e "s|--array=0-15|--array=0-$((shards - 1))|" -e "s|/16\"|/$shards\"|" \
    -e 's|--cpus-per-task=4|--cpus-per-task=1|' -e 's|--mem=4G|--mem=2G|' \
    -e "s|/shared/library|${catalogs[*]}|" -e "s|/shared/out|$work/out|g" > "$script"
grep -q 'dmask precompute' "$script" || { echo "no Slurm script in docs/sharding.md" >&2; exit 1; }
export PATH=$repo/build/cli:$PATH
# The doc's merge and check, each catalog with its own --library.
check="dmask merge --out $work/out/library.dmask $work/out/shard-*.dmask && dmask verify --cache $work/out/library.dmask$(printf ' --library %s' "${catalogs[@]}")"

now() { date +%s%N; }
seconds_since() { printf '%d.%03d' $((($(now) - $1) / 1000000000)) $(((($(now) - $1) / 1000000) % 1000)); }
wait_for() {  # JOBID: until it has left the queue
  while squeue -h -j "$1" 2>/dev/null | grep -q .; do sleep 0.5; done
}

# A single run, for the bytes and the time.
start=$(now)
dmask precompute "${catalogs[@]}" --jobs "$cpus" --cache "$work/single.dmask" > /dev/null
single_seconds=$(seconds_since "$start")

# The array, as the doc submits it; one task killed while it renders.
start=$(now)
jobid=$(sbatch --parsable --chdir="$work" --output="$work/log/task-%a.out" "$script")
victim=3
for _ in $(seq 240); do
  state=$(squeue -h -r -j "${jobid}_$victim" -o %T 2>/dev/null || true)
  [[ $state == RUNNING ]] && break
  sleep 0.25
done
sleep 1
scancel --signal=KILL "${jobid}_$victim"
merge_id=$(sbatch --parsable --chdir="$work" --output="$work/log/merge.out" \
  --dependency=afterok:"$jobid" \
  --wrap "$check")
wait_for "$jobid"
sleep 2
merge_reason=$(squeue -h -j "$merge_id" -o %r 2>/dev/null || true)
# What the doc says to do: resubmit the failed task, then the merge after it.
scancel "$merge_id" 2>/dev/null || true
retry_id=$(sbatch --parsable --chdir="$work" --output="$work/log/retry.out" \
  --array="$victim" "$script")
merge_id=$(sbatch --parsable --chdir="$work" --output="$work/log/merge.out" \
  --dependency=afterok:"$retry_id" \
  --wrap "$check")
wait_for "$retry_id"
wait_for "$merge_id"
array_seconds=$(seconds_since "$start")

identical=false
cmp -s "$work/out/library.dmask" "$work/single.dmask" && identical=true
cp "$work/log/merge.out" "$out_root/merge.out"
cp "$work/log/retry.out" "$out_root/retry.out"
cp "$work/log/task-$victim.out" "$out_root/killed-task.out" 2>/dev/null || true
cat > "$out_root/summary.json" <<EOF
{
  "shards": $shards,
  "cpus": $cpus,
  "single_run_seconds": $single_seconds,
  "array_with_kill_and_retry_seconds": $array_seconds,
  "killed_task": $victim,
  "merge_pending_reason_after_the_kill": "$merge_reason",
  "merged_identical_to_single_run": $identical,
  "retried_task_output": $(python3 -c 'import json,sys; print(json.dumps(open(sys.argv[1]).read()))' "$work/log/retry.out"),
  "merge_and_verify_output": $(python3 -c 'import json,sys; print(json.dumps(open(sys.argv[1]).read()))' "$work/log/merge.out")
}
EOF
cat "$out_root/summary.json"
$identical && grep -q 'it holds exactly' "$work/log/merge.out"
