#!/bin/bash
# SPDX-License-Identifier: Apache-2.0
# The farm on a real scheduler: munged, slurmctld and slurmd started by hand on
# localhost (a generated slurm.conf and munge key in a temporary folder, no
# systemd), then
#   dfxtool --farm slurm --tiles 2 --wait --frames 1-4 <chain>
# = a job array of 4 frames x 2 tiles and a dependent merge job. One task
# (frame 3, tile 2) is killed with SIGKILL on its first attempt after leaving a
# half-written temporary output behind; the merge job sees it incomplete and
# submits it again. Oracle: the merged outputs (EXR, PNG, passes, OBJ) equal a
# single local run of the same chain bit for bit (idiff -fail 0, cmp).
# Skipped (exit 77, with the reason) where the daemons cannot run: Slurm or
# munge not installed, not root.
set -u
DFXTOOL=${1:?usage: $0 path/to/dfxtool}
SRC=${DFX_SOURCE_DIR:-$(cd "$(dirname "$0")/../.." && pwd)}
skip() { echo "SKIP: $*"; exit 77; }
for p in munged slurmctld slurmd sbatch squeue sinfo; do
  command -v "$p" >/dev/null 2>&1 || [ -x "/usr/sbin/$p" ] \
    || skip "$p is not installed (Debian: apt-get install slurm-wlm slurm-client munge)"
done
[ "$(id -u)" -eq 0 ] || skip "the Slurm daemons run as root here (SlurmdUser=root); run as root"
export PATH="$PATH:/usr/sbin"

T=$(mktemp -d)
PIDS=()
cleanup() {
  # Only the daemons this test started, by their process ids.
  local p
  for p in "${PIDS[@]}"; do kill "$p" 2>/dev/null; done
  sleep 1
  for p in "${PIDS[@]}"; do kill -9 "$p" 2>/dev/null; done
  wait 2>/dev/null
  rm -rf "$T"
}
trap cleanup EXIT
fail() {
  echo "FAIL: $*"
  for f in "$T"/slurm/slurmctld.log "$T"/slurm/slurmd.log "$T"/farm/logs/*; do
    [ -f "$f" ] && { echo "--- $f"; tail -n 15 "$f"; }
  done
  exit 1
}

# --- The daemons ---------------------------------------------------------------
S="$T/slurm"
mkdir -p "$S/state" "$S/spool" "$S/munge"
chmod 700 "$S/munge"
head -c 1024 /dev/urandom > "$S/munge/munge.key"
chmod 600 "$S/munge/munge.key"
munged -F --force --socket="$S/munge/munge.sock" --key-file="$S/munge/munge.key" \
  --log-file="$S/munge/munged.log" --pid-file="$S/munge/munged.pid" \
  --seed-file="$S/munge/munged.seed" > "$S/munged.out" 2>&1 &
PIDS+=($!)
host=$(hostname -s)
# Ports away from a system Slurm's 6817/6818.
port=$((20000 + RANDOM % 20000))
cat > "$S/slurm.conf" <<EOF
ClusterName=dfxtest
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=$port
SlurmdPort=$((port + 1))
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
AuthInfo=socket=$S/munge/munge.sock
CredType=cred/munge
MpiDefault=none
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
SchedulerType=sched/builtin
StateSaveLocation=$S/state
SlurmdSpoolDir=$S/spool
SlurmctldPidFile=$S/slurmctld.pid
SlurmdPidFile=$S/slurmd.pid
SlurmctldLogFile=$S/slurmctld.log
SlurmdLogFile=$S/slurmd.log
ReturnToService=2
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
MinJobAge=300
KillWait=2
InactiveLimit=0
NodeName=$host NodeAddr=127.0.0.1 CPUs=2 State=UNKNOWN
PartitionName=dfx Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF
export SLURM_CONF="$S/slurm.conf"
for i in $(seq 1 20); do [ -S "$S/munge/munge.sock" ] && break; sleep 0.5; done
[ -S "$S/munge/munge.sock" ] || fail "munged did not start: $(cat "$S/munged.out")"
slurmctld -D -i > "$S/slurmctld.out" 2>&1 &
PIDS+=($!)
slurmd -D > "$S/slurmd.out" 2>&1 &
PIDS+=($!)
# Start-up takes seconds here, up to a minute on a slow machine.
state=""
for i in $(seq 1 90); do
  state=$(sinfo -h -o %T 2>/dev/null | head -n 1)
  [ "$state" = idle ] && break
  sleep 1
done
[ "$state" = idle ] || fail "the node is not idle after 90 s (sinfo: '$state')"
echo "slurm: node $host idle after ${i} s"

# --- The shot and its single local run ---------------------------------------------
source "$SRC/tests/cli/farm_common.bash"
SHOT="$T/shot"
make_shot "$SHOT" || fail "could not make the test shot"
cd "$T"
mkdir -p ref out
mapfile -t REF < <(chain "$T/ref")
"$DFXTOOL" -q --threads 2 --frames 1-4 "${REF[@]}" || fail "the single local run failed"

# --- The farm, with one task killed on its first attempt ------------------------------
# The tasks run this wrapper (--farm-exe): task 5 (frame 3, tile 2), attempt 1,
# leaves a temporary output as a killed write would and is killed (SIGKILL).
cat > "$T/wrapper.sh" <<EOF
#!/bin/bash
if [ "\$1" = --farm-task ] && [ "\$3" = 5 ] && [ "\$4" = 1 ]; then
  mkdir -p "\$2/parts/f3"
  head -c 1000 /dev/urandom > "\$2/parts/f3/.o3.t2.dfxtmp-999999-1.exr"
  echo "wrapper: killing task 5 on its first attempt"
  kill -9 \$\$
fi
exec "$DFXTOOL" "\$@"
EOF
chmod +x "$T/wrapper.sh"
mapfile -t FARM < <(chain "$T/out")
start=$(date +%s)
timeout 240 "$DFXTOOL" --farm slurm --tiles 2 --wait --retries 2 --farmdir "$T/farm" \
  --farm-exe "$T/wrapper.sh" -q --frames 1-4 "${FARM[@]}" > "$T/farm.out" 2>&1
rc=$?
cat "$T/farm.out"
[ $rc -eq 0 ] || fail "dfxtool --farm slurm exited $rc"
echo "farm: $(($(date +%s) - start)) s from submission to merged outputs"

# --- Checks ------------------------------------------------------------------------
grep -q "attempt 2: 1 task(s)" "$T/farm/logs/finish.try1.log" || fail "the merge job did not submit the killed task again"
[ -f "$T/farm/logs/task-5.try2.log" ] || fail "no log of the second attempt of task 5"
grep -q "exit 0" "$T/farm/logs/task-5.try2.log" || fail "task 5's second attempt did not succeed"
for i in 0 1 2 3 4 6 7; do
  [ -f "$T/farm/logs/task-$i.try1.log" ] || fail "no log for task $i"
  [ ! -f "$T/farm/logs/task-$i.try2.log" ] || fail "task $i ran twice although it succeeded"
done
compare_frames "$T/ref" "$T/out" || fail "the farm's outputs differ from the single run"
ls -a "$T/out" "$T/farm/parts" 2>/dev/null | grep -q dfxtmp && fail "a temporary file was left behind"
[ "$(cat "$T/farm/status")" = done ] || fail "status is not 'done'"

# Resume: the same command again finds everything complete and submits nothing.
"$DFXTOOL" --farm slurm --tiles 2 --wait --farmdir "$T/farm" --farm-exe "$T/wrapper.sh" \
  -q --frames 1-4 "${FARM[@]}" > "$T/resume.out" 2>&1 || fail "resume failed: $(cat "$T/resume.out")"
grep -q "8 task(s), 8 already complete" "$T/resume.out" || fail "resume did not skip: $(cat "$T/resume.out")"
echo "farm_slurm: ok"
