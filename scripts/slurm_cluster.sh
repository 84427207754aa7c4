#!/usr/bin/env bash
# A one-node Slurm cluster on this Debian machine, for blinddex's Slurm end-to-end test (tests/test_slurm.py).
#
#   sudo scripts/slurm_cluster.sh up      # install (apt) and start munge, MariaDB, slurmdbd, slurmctld, slurmd
#   sudo scripts/slurm_cluster.sh status  # sinfo / sacct answer?
#   sudo scripts/slurm_cluster.sh down    # stop exactly the daemons `up` started (nothing else)
#
# Debian 12's Slurm 22.05: select/cons_tres with cores and memory as consumables, proctrack/linuxproc and
# task/none (no cgroups: it runs in containers), ReturnToService=2, accounting through slurmdbd + MariaDB so
# that `sacct` (and submitit's job states) work. One partition `debug` (default) with this machine's cores and
# memory. Daemons already running before `up` are left alone and not stopped by `down`. Needs root.
set -euo pipefail
STATE=${BLINDDEX_SLURM_STATE:-/var/lib/blinddex-slurm}
PIDS="$STATE/started"
HOST=$(hostname -s)
CLUSTER=blinddex
DB_PASS=blinddex-slurm

log() { echo "[slurm_cluster] $*"; }

need_root() {
  if [ "$(id -u)" -ne 0 ]; then
    echo "error: $0 needs root (it installs packages and starts daemons)" >&2
    exit 2
  fi
}

install_packages() {
  local missing=()
  for p in slurmctld slurmd slurmdbd slurm-client munge mariadb-server; do
    dpkg -s "$p" >/dev/null 2>&1 || missing+=("$p")
  done
  if [ ${#missing[@]} -gt 0 ]; then
    log "installing ${missing[*]}"
    export DEBIAN_FRONTEND=noninteractive
    apt-get update -qq
    # policy-rc.d 101: the packages' maintainer scripts must not start (or fail to start) daemons themselves
    printf '#!/bin/sh\nexit 101\n' >/usr/sbin/policy-rc.d && chmod +x /usr/sbin/policy-rc.d
    apt-get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
    rm -f /usr/sbin/policy-rc.d
  fi
}

running() { pgrep -x "$1" >/dev/null 2>&1; }

# start NAME PIDFILE CMD...: run the daemon unless one is running; record its pid when we started it (from
# its pid file once written: the daemons fork, so the first process seen may be the parent that exits)
start() {
  local name=$1 pidfile=$2
  shift 2
  if running "$name"; then
    log "$name already running: left alone"
    return
  fi
  rm -f "$pidfile"
  "$@"
  local pid=""
  for _ in $(seq 100); do
    if [ -s "$pidfile" ] && kill -0 "$(cat "$pidfile")" 2>/dev/null; then
      pid=$(cat "$pidfile")
      break
    fi
    sleep 0.1
  done
  [ -n "$pid" ] || { echo "error: $name did not start (see $STATE/*.log, /var/log/slurm/)" >&2; exit 1; }
  echo "$name $pid" >>"$PIDS"
  log "started $name ($pid)"
}

wait_port() {
  for _ in $(seq 100); do
    (echo >/dev/tcp/127.0.0.1/"$1") 2>/dev/null && return 0
    sleep 0.2
  done
  echo "error: nothing listens on port $1" >&2
  exit 1
}

up() {
  need_root
  install_packages
  mkdir -p "$STATE"
  : >>"$PIDS"
  # munge: a key, its run directory, the daemon as the munge user
  if [ ! -s /etc/munge/munge.key ]; then
    dd if=/dev/urandom bs=1 count=1024 of=/etc/munge/munge.key status=none
  fi
  chown munge:munge /etc/munge/munge.key && chmod 400 /etc/munge/munge.key
  mkdir -p /run/munge /var/log/munge /var/lib/munge && chown munge:munge /run/munge /var/log/munge /var/lib/munge
  start munged /run/munge/munged.pid runuser -u munge -- /usr/sbin/munged
  # MariaDB for slurmdbd's accounting
  mkdir -p /run/mysqld && chown mysql:mysql /run/mysqld
  start mariadbd /run/mysqld/mariadbd.pid bash -c "runuser -u mysql -- /usr/sbin/mariadbd --skip-networking=0 \
      --bind-address=127.0.0.1 --pid-file=/run/mysqld/mariadbd.pid >$STATE/mariadb.log 2>&1 &"
  wait_port 3306
  mysql -uroot <<SQL
CREATE DATABASE IF NOT EXISTS slurm_acct_db;
CREATE USER IF NOT EXISTS 'slurm'@'localhost' IDENTIFIED BY '$DB_PASS';
GRANT ALL ON slurm_acct_db.* TO 'slurm'@'localhost';
FLUSH PRIVILEGES;
SQL
  mkdir -p /etc/slurm /var/lib/slurm/slurmctld /var/lib/slurm/slurmd /var/log/slurm /run/slurm
  chown -R slurm:slurm /var/lib/slurm /var/log/slurm /run/slurm
  cat >/etc/slurm/slurmdbd.conf <<EOF
AuthType=auth/munge
DbdHost=localhost
SlurmUser=slurm
StorageType=accounting_storage/mysql
StorageHost=localhost
StorageUser=slurm
StoragePass=$DB_PASS
StorageLoc=slurm_acct_db
LogFile=/var/log/slurm/slurmdbd.log
PidFile=/run/slurm/slurmdbd.pid
EOF
  chown slurm:slurm /etc/slurm/slurmdbd.conf && chmod 600 /etc/slurm/slurmdbd.conf
  local cpus mem
  cpus=$(nproc)
  mem=$(( $(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 - 1024 ))   # MB, 1 GB left to the system
  cat >/etc/slurm/slurm.conf <<EOF
ClusterName=$CLUSTER
SlurmctldHost=$HOST(127.0.0.1)
SlurmUser=slurm
AuthType=auth/munge
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
ReturnToService=2
SchedulerType=sched/backfill
SelectType=select/cons_tres
SelectTypeParameters=CR_Core_Memory
StateSaveLocation=/var/lib/slurm/slurmctld
SlurmdSpoolDir=/var/lib/slurm/slurmd
SlurmctldPidFile=/run/slurm/slurmctld.pid
SlurmdPidFile=/run/slurm/slurmd.pid
SlurmctldLogFile=/var/log/slurm/slurmctld.log
SlurmdLogFile=/var/log/slurm/slurmd.log
AccountingStorageType=accounting_storage/slurmdbd
AccountingStorageHost=localhost
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
KillWait=30
MinJobAge=30
NodeName=$HOST NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=debug Nodes=$HOST Default=YES MaxTime=INFINITE State=UP
EOF
  start slurmdbd /run/slurm/slurmdbd.pid /usr/sbin/slurmdbd
  wait_port 6819
  sacctmgr -i add cluster "$CLUSTER" >/dev/null 2>&1 || true
  start slurmctld /run/slurm/slurmctld.pid /usr/sbin/slurmctld
  start slurmd /run/slurm/slurmd.pid /usr/sbin/slurmd
  for _ in $(seq 60); do
    if sinfo -h -o "%t" 2>/dev/null | grep -qE "idle|mix|alloc"; then
      log "up: $(sinfo -h -o '%P %D %c CPUs %m MB %t' | tr '\n' ' ')"
      return 0
    fi
    scontrol update nodename="$HOST" state=resume >/dev/null 2>&1 || true
    sleep 1
  done
  echo "error: the node did not become idle: $(sinfo -h 2>&1 | head -3)" >&2
  exit 1
}

down() {
  need_root
  [ -f "$PIDS" ] || { log "nothing was started by $0"; return 0; }
  # reverse order: slurmd, slurmctld, slurmdbd, mariadbd, munged
  tac "$PIDS" | while read -r name pid; do
    if kill -0 "$pid" 2>/dev/null && [ "$(cat /proc/"$pid"/comm 2>/dev/null)" = "$name" ]; then
      kill "$pid"
      for _ in $(seq 100); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
      log "stopped $name ($pid)"
    fi
  done
  rm -f "$PIDS"
}

status() {
  sinfo && sacct -n -X -S now-1hours -o JobID,JobName,State | tail -5
}

case "${1:-}" in
  up) up ;;
  down) down ;;
  status) status ;;
  *) echo "usage: $0 up|down|status" >&2; exit 2 ;;
esac
