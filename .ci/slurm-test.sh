#!/usr/bin/env bash
# A real test against a real scheduler: a single-node Slurm cluster on loopback runs the
# smoke campaign as a 4-task job array (`dfsim run --shard` from SLURM_ARRAY_TASK_*), and
# the merged result must equal a single-process run: every column except the timing
# columns bit-identical, each run_id once.
#
# Needs root (it installs Debian's slurmctld, slurmd, slurm-client and munge, writes
# /etc/slurm/slurm.conf and starts the daemons). It stops the daemons it started, by pid,
# and removes what it configured. It skips, loudly, only when the packages cannot be
# installed; any other failure exits non-zero.
set -euo pipefail
cd "$(dirname "$0")/.."
repo=$(pwd)

say() { printf 'slurm-test: %s\n' "$*"; }

if ! command -v sbatch >/dev/null || ! command -v slurmctld >/dev/null || ! command -v munged >/dev/null; then
    say "installing slurmctld slurmd slurm-client munge"
    if ! { apt-get update -q && DEBIAN_FRONTEND=noninteractive apt-get install -y -q --no-install-recommends \
            slurmctld slurmd slurm-client munge; } >/tmp/slurm-test-apt.log 2>&1; then
        tail -n 20 /tmp/slurm-test-apt.log || true
        echo
        echo "################################################################"
        echo "## SKIP: the Slurm test did NOT run: apt could not install     ##"
        echo "## slurmctld slurmd slurm-client munge (log above)             ##"
        echo "################################################################"
        exit 0
    fi
fi

work=$(mktemp -d /tmp/dfsim-slurm.XXXXXX)
chmod 755 "$work"
trap 'rm -rf "$work"' EXIT
target=${CARGO_TARGET_DIR:-$repo/target}
say "building the release binary"
# A private copy: a target folder shared with other checkouts may be rebuilt meanwhile,
# so check that the copy is this checkout's (it knows --shard) and relink if not.
for attempt in 1 2 3; do
    cargo build --locked --release --quiet
    cp "$target/release/dfsim" "$work/dfsim"
    "$work/dfsim" run --help | grep -q -- '--shard <I/N>' && break
    say "the release binary is another checkout's; relinking"
    touch src/main.rs
done
bin="$work/dfsim"
"$bin" run --help | grep -q -- '--shard <I/N>' || { say "cannot build this checkout's binary"; exit 1; }
conf=/etc/slurm/slurm.conf
conf_backup=""
pids=()
cleanup() {
    set +e
    for pid in "${pids[@]}"; do kill "$pid" 2>/dev/null; done
    for pid in "${pids[@]}"; do
        for _ in $(seq 50); do kill -0 "$pid" 2>/dev/null || break; sleep 0.1; done
        kill -9 "$pid" 2>/dev/null
    done
    rm -f "$conf"
    [[ -n $conf_backup ]] && mv "$conf_backup" "$conf"
    rm -rf "$work" /var/spool/slurmctld-dfsim-test /var/spool/slurmd-dfsim-test
}
trap cleanup EXIT

host=$(hostname -s)
cpus=$(nproc)
mem=$(( $(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 / 2 ))
[[ -e $conf ]] && { conf_backup="$work/slurm.conf.orig"; cp -p "$conf" "$conf_backup"; }
mkdir -p /etc/slurm /var/spool/slurmctld-dfsim-test /var/spool/slurmd-dfsim-test /run/munge
chown munge:munge /run/munge
cat >"$conf" <<EOF
ClusterName=dfsim-test
SlurmctldHost=$host(127.0.0.1)
SlurmUser=root
SlurmctldPort=6817
SlurmdPort=6818
AuthType=auth/munge
StateSaveLocation=/var/spool/slurmctld-dfsim-test
SlurmdSpoolDir=/var/spool/slurmd-dfsim-test
SlurmctldPidFile=$work/slurmctld.pid
SlurmdPidFile=$work/slurmd.pid
SlurmctldLogFile=$work/slurmctld.log
SlurmdLogFile=$work/slurmd.log
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
AccountingStorageType=accounting_storage/none
SelectType=select/cons_tres
SelectTypeParameters=CR_CPU
ReturnToService=2
MpiDefault=none
NodeName=$host NodeAddr=127.0.0.1 CPUs=$cpus RealMemory=$mem State=UNKNOWN
PartitionName=debug Nodes=$host Default=YES MaxTime=INFINITE State=UP
EOF

say "starting munged, slurmctld, slurmd"
runuser -u munge -- munged --foreground >"$work/munged.out" 2>&1 &
pids+=($!)
for _ in $(seq 50); do [[ -S /run/munge/munge.socket.2 ]] && break; sleep 0.1; done
slurmctld -D -i >"$work/slurmctld.out" 2>&1 &
pids+=($!)
sleep 1
slurmd -D >"$work/slurmd.out" 2>&1 &
pids+=($!)
idle=""
for _ in $(seq 60); do
    if sinfo -h -o '%T' 2>/dev/null | grep -q idle; then idle=yes; break; fi
    sleep 1
done
if [[ -z $idle ]]; then
    say "the node never became idle"
    sinfo || true
    tail -n 30 "$work/slurmctld.log" "$work/slurmd.log" 2>/dev/null || true
    exit 1
fi
say "node idle; submitting a 4-task array"

cat >"$work/job.sh" <<EOF
#!/bin/bash
#SBATCH --job-name=dfsim-smoke
#SBATCH --cpus-per-task=1
#SBATCH --output=$work/task-%a.log
exec "$bin" run "$repo/campaigns/smoke.toml" --out "$work/sharded" --trajectories
EOF
if ! sbatch --wait --array=0-3 "$work/job.sh"; then
    say "the array failed"
    cat "$work"/task-*.log || true
    exit 1
fi
cat "$work"/task-*.log

"$bin" status "$work/sharded"
"$bin" merge "$work/sharded" --out "$work/merged"
"$bin" run "$repo/campaigns/smoke.toml" --out "$work/single" --trajectories --quiet

python3 - "$work" <<'PY'
import sys, json, pyarrow.parquet as pq, pyarrow as pa, pyarrow.compute as pc
work = sys.argv[1]
timing = {"wall_time_s"}
ok = True
def same(a, b):
    # Bit for bit: compare float64 columns as their raw 64-bit patterns.
    if pa.types.is_floating(a.type):
        a, b = (pa.Array.from_buffers(pa.uint64(), len(x), x.buffers()[:2]) if x.null_count == 0 else x
                for x in (a.combine_chunks(), b.combine_chunks()))
    return a.equals(b)
# sort_by is stable, and each run's trajectory rows are written in one block in the same order.
for ds, key in (("metrics", ["run_id"]), ("trajectories", ["run_id"])):
    merged = pq.read_table(f"{work}/merged/{ds}")
    single = pq.read_table(f"{work}/single/{ds}").sort_by([(k, "ascending") for k in key])
    merged = merged.sort_by([(k, "ascending") for k in key])
    if merged.schema.names != single.schema.names or merged.num_rows != single.num_rows:
        print(f"{ds}: shape differs: {merged.num_rows} vs {single.num_rows} rows"); ok = False; continue
    for c in merged.schema.names:
        if c in timing: continue
        if not same(merged[c], single[c]):
            print(f"{ds}: column {c} differs"); ok = False
    print(f"{ds}: {merged.num_rows} rows compared")
ids = pq.read_table(f"{work}/sharded/metrics").column("run_id").to_pylist()
if sorted(ids) != list(range(18)):
    print("sharded run_ids are not 0..17 each once:", sorted(ids)); ok = False
sys.exit(0 if ok else 1)
PY
say "PASS: 4 Slurm array tasks merged equal the single-process run (metric columns bit-identical, each run_id once)"

# The shipped template's early signal must reach dfsim before the time limit. With a 4-minute
# limit, B:TERM@120 arrives 60-120 s after the start (Slurm may send it up to 60 s early),
# long before the limit's own TERM at 240 s, while the campaign below is still going.
say "the shipped sbatch template: the early TERM reaches dfsim, which commits and exits"
mkdir -p "$work/bin"
ln -s "$bin" "$work/bin/dfsim"
# 900 000 runs of 3000 s each: hours of work at one thread, under the 10^6-run cap.
{ sed 's/^duration_s = 30.0/duration_s = 3000.0/' "$repo/campaigns/smoke.toml"
  printf '\n[montecarlo]\nsamples = 50000\n[montecarlo.param."disturbance.force_x_n"]\n'
  printf 'dist = "uniform"\nlow = 0.9e-4\nhigh = 1.1e-4\n'; } >"$work/long.toml"
set +e
PATH="$work/bin:$PATH" sbatch --wait --export=ALL --array=0 --time=4 --cpus-per-task=1 \
    --output="$work/signal-%a.log" "$repo/examples/slurm/campaign-array.sbatch" \
    "$work/long.toml" "$work/signal"
set -e
cat "$work/signal-0.log"
grep -q "interrupted, finished runs committed" "$work/signal-0.log" \
    || { say "dfsim was not interrupted by the template's early TERM"; exit 1; }
secs=$(sed -n 's/^dfsim: [0-9]* runs in \([0-9.]*\) s.*/\1/p' "$work/signal-0.log")
python3 -c "import sys; s = float(sys.argv[1]); sys.exit(0 if s < 200 else 1)" "$secs" \
    || { say "dfsim stopped after $secs s: that is the time limit's TERM, not the template's"; exit 1; }
set +e
"$bin" status "$work/signal"
code=$?
set -e
[[ $code -eq 1 ]] || { say "status of the interrupted folder exited $code, expected 1 (runs missing)"; exit 1; }
say "PASS: the template's B:TERM@120 stopped dfsim after $secs s with its finished runs committed"
