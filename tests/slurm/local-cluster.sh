#!/usr/bin/env bash
# A private SLURM cluster on this host, for tests and for trying `collisiongen cluster slurm`:
# munge, slurmctld and one slurmd per node, every node on a loopback address of this host
# (127.0.0.1, 127.0.0.2, ...), all state under DIR. Needs Debian's slurmctld, slurmd, munge and
# slurm-client (`.ci/run` installs them).
#
#   tests/slurm/local-cluster.sh start DIR [NODES]   # prints the SLURM_CONF to export
#   tests/slurm/local-cluster.sh stop DIR
set -euo pipefail

command=${1:?usage: local-cluster.sh start|stop DIR [NODES]}
dir=$(realpath -m "${2:?usage: local-cluster.sh start|stop DIR [NODES]}")
nodes=${3:-2}

stop() {
  for pidfile in "$dir"/run/*.pid; do
    [[ -e $pidfile ]] || continue
    kill "$(cat "$pidfile")" 2>/dev/null || true
  done
  sleep 0.5
  for pidfile in "$dir"/run/*.pid; do
    [[ -e $pidfile ]] || continue
    kill -9 "$(cat "$pidfile")" 2>/dev/null || true
    rm -f "$pidfile"
  done
}

if [[ $command == stop ]]; then
  stop
  exit 0
fi
[[ $command == start ]] || { echo "usage: local-cluster.sh start|stop DIR [NODES]" >&2; exit 2; }
for tool in munged slurmctld slurmd sbatch scontrol sinfo; do
  command -v "$tool" >/dev/null || {
    echo "local-cluster.sh: $tool is not installed (apt-get install slurmctld slurmd munge slurm-client)" >&2
    exit 1
  }
done

mkdir -p "$dir"/{munge,state,log,run}
chmod 700 "$dir/munge"
# Free ports for the controller and each node, chosen by the kernel.
ports=($(python3 -c "
import socket
socks = [socket.socket() for _ in range($nodes + 1)]
for s in socks: s.bind(('127.0.0.1', 0))
print(' '.join(str(s.getsockname()[1]) for s in socks))"))

[[ -e $dir/munge/munge.key ]] || { head -c 1024 /dev/urandom > "$dir/munge/munge.key"; chmod 400 "$dir/munge/munge.key"; }
munged --force --socket="$dir/munge/munge.socket" --key-file="$dir/munge/munge.key" \
  --log-file="$dir/log/munged.log" --pid-file="$dir/run/munged.pid" --seed-file="$dir/munge/munged.seed"

host=$(hostname -s)
user=$(id -un)
{
  echo "ClusterName=collisiongen"
  echo "SlurmctldHost=$host(127.0.0.1)"
  echo "SlurmctldPort=${ports[0]}"
  echo "SlurmUser=$user"
  echo "SlurmdUser=$user"
  echo "AuthType=auth/munge"
  echo "AuthInfo=socket=$dir/munge/munge.socket"
  echo "CredType=cred/munge"
  echo "ProctrackType=proctrack/linuxproc"
  echo "TaskPlugin=task/none"
  echo "SelectType=select/cons_tres"
  echo "SelectTypeParameters=CR_Core"
  echo "MpiDefault=none"
  echo "ReturnToService=2"
  echo "SchedulerType=sched/backfill"
  echo "JobAcctGatherType=jobacct_gather/none"
  echo "AccountingStorageType=accounting_storage/none"
  # Seconds between scancel's SIGTERM and its SIGKILL.
  echo "KillWait=10"
  echo "StateSaveLocation=$dir/state"
  echo "SlurmdSpoolDir=$dir/spool/%n"
  echo "SlurmctldPidFile=$dir/run/slurmctld.pid"
  echo "SlurmdPidFile=$dir/run/slurmd-%n.pid"
  echo "SlurmctldLogFile=$dir/log/slurmctld.log"
  echo "SlurmdLogFile=$dir/log/slurmd-%n.log"
  names=()
  for ((i = 1; i <= nodes; i++)); do
    echo "NodeName=node$i NodeHostname=$host NodeAddr=127.0.0.$i Port=${ports[$i]} CPUs=2 State=UNKNOWN"
    names+=("node$i")
  done
  echo "PartitionName=local Nodes=$(IFS=,; echo "${names[*]}") Default=YES MaxTime=INFINITE State=UP OverSubscribe=YES"
} > "$dir/slurm.conf"
export SLURM_CONF=$dir/slurm.conf

slurmctld -i >"$dir/log/slurmctld.out" 2>&1
for ((i = 1; i <= nodes; i++)); do
  mkdir -p "$dir/spool/node$i"
  slurmd -N "node$i" >"$dir/log/slurmd-node$i.out" 2>&1
done
for _ in $(seq 100); do
  idle=$(sinfo -h -N -t idle -o %N 2>/dev/null | wc -l)
  if [[ $idle -ge $nodes ]]; then
    echo "$SLURM_CONF"
    exit 0
  fi
  sleep 0.2
done
echo "local-cluster.sh: the nodes did not come up; see $dir/log" >&2
sinfo >&2 || true
exit 1
