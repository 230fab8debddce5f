#!/usr/bin/env bash
# Whole-process figures of BENCHMARKS.md (issue 20): every case of benches/whole/*.toml,
# the release binary as one process, interleaved rounds, medians per paired run.
#   benches/whole/measure.sh [DFSIM] [ROUNDS]        (defaults: target/release/dfsim, 5)
# Prints per case and thread count: runs, median wall (s), median user+sys CPU (s), CPU
# per paired run (ms), and, where `perf` is available, instructions:u and cycles:u per
# paired run. Instruction counts hold on a busy machine; times only on a quiet one.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
bin=${1:-$here/../../target/release/dfsim}
rounds=${2:-5}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
# Hardware counters: a virtual machine without a PMU reports them as <not supported>.
have_perf=0
if perf stat -x, -e instructions:u true 2>&1 >/dev/null | grep -q '^[0-9]'; then have_perf=1; fi

# name|file|threads|extra --set arguments
cases=(
  "rk4_distinct|rk4_distinct.toml|1|"
  "rk4_distinct_2t|rk4_distinct.toml|2|"
  "rk4_shared|rk4_shared.toml|1|"
  "exact_distinct|exact_distinct.toml|1|"
  "exact_distinct_2t|exact_distinct.toml|2|"
  "noise_chacha8|noise_homologous.toml|1|"
  "noise_mrg32k3a|noise_homologous.toml|1|--set noise.generator=mrg32k3a"
  "noise_independent|noise_homologous.toml|1|--set noise.pairing=independent"
  "overhead_1s_exact|exact_distinct.toml|1|--set sim.duration_s=1"
)

one() { # name file threads extra... -> appends "wall cpu instr cycles" to $tmp/name
  local name=$1 file=$2 threads=$3; shift 3
  local out=$tmp/out-$name
  rm -rf "$out"
  local cmd=("$bin" run "$here/$file" --out "$out" --threads "$threads" --quiet "$@")
  if [ $have_perf = 1 ]; then
    perf stat -x, -e instructions:u,cycles:u,task-clock -o "$tmp/perf" \
      /usr/bin/time -f "%e %U %S" -o "$tmp/time" "${cmd[@]}"
    local ins cyc
    ins=$(awk -F, '/instructions/ {print $1}' "$tmp/perf")
    cyc=$(awk -F, '/cycles/ {print $1}' "$tmp/perf")
  else
    /usr/bin/time -f "%e %U %S" -o "$tmp/time" "${cmd[@]}"
    ins=NA; cyc=NA
  fi
  read -r wall user sys <"$tmp/time"
  echo "$wall $(echo "$user + $sys" | bc) $ins $cyc" >>"$tmp/$name"
}

for ((r = 0; r < rounds; r++)); do
  for c in "${cases[@]}"; do
    IFS='|' read -r name file threads extra <<<"$c"
    # shellcheck disable=SC2086
    one "$name" "$file" "$threads" $extra
  done
done

printf '%-20s %6s %9s %9s %12s %12s %12s\n' case runs wall_s cpu_s cpu_ms/run Minstr/run Mcyc/run
for c in "${cases[@]}"; do
  IFS='|' read -r name file threads extra <<<"$c"
  runs=$("$bin" plan "$here/$file" | head -1 | awk '{print $3}')
  python3 - "$tmp/$name" "$runs" "$name" <<'PY'
import sys, statistics as st
rows = [l.split() for l in open(sys.argv[1])]
runs = int(sys.argv[2])
med = lambda i: st.median(float(r[i]) for r in rows) if rows[0][i] != 'NA' else float('nan')
print(f"{sys.argv[3]:<20} {runs:6d} {med(0):9.3f} {med(1):9.3f} {1e3*med(1)/runs:12.4f} "
      f"{med(2)/runs/1e6:12.4f} {med(3)/runs/1e6:12.4f}")
PY
done
