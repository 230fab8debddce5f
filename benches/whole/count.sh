#!/usr/bin/env bash
# Instruction counts per paired run (BENCHMARKS.md, issue 20), for machines whose `perf`
# has no hardware counters (a virtual machine without a PMU): callgrind on a stratified
# sample of each case of benches/whole/, 1 thread. Exact and repeatable, so an A/B holds
# on a busy machine; about a minute per case.
#   benches/whole/count.sh [DFSIM] [SAMPLE]        (defaults: target/release/dfsim, 400)
# Per case: Ir of the whole process, of the lane kernel (`run_group_*`, inclusive: the
# group's gathering, loop and results) and of the per-run work around it on the worker
# (`run_block_until` minus the kernel), each divided by the runs. The load's fixed cost
# (parsing, expanding and checking every axis value) is in the whole-process figure only.
# Caveat: valgrind counts a `rep movsb` copy byte by byte, so large memcpy weigh more in
# Ir than in cycles.
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
bin=${1:-$here/../../target/release/dfsim}
sample=${2:-400}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
cases=(
  "rk4_distinct|rk4_distinct.toml|"
  "rk4_shared|rk4_shared.toml|"
  "exact_distinct|exact_distinct.toml|"
  "noise_chacha8|noise_homologous.toml|"
  "noise_mrg32k3a|noise_homologous.toml|--set noise.generator=mrg32k3a"
  "noise_independent|noise_homologous.toml|--set noise.pairing=independent"
)
printf '%-20s %6s %14s %12s %12s\n' case runs Ir/run kernel/run around/run
for c in "${cases[@]}"; do
  IFS='|' read -r name file extra <<<"$c"
  # shellcheck disable=SC2086
  valgrind --tool=callgrind --callgrind-out-file="$tmp/cg" "$bin" run "$here/$file" \
    --out "$tmp/out-$name" --threads 1 --quiet --sample "$sample" $extra >/dev/null 2>&1
  callgrind_annotate --inclusive=yes "$tmp/cg" >"$tmp/ann" 2>/dev/null
  pick() { grep -E "$1" "$tmp/ann" | head -1 | awk '{gsub(",", "", $1); print $1}'; }
  total=$(pick 'PROGRAM TOTALS')
  kernel=$(pick 'lanes::run_group_(avx2|avx512|scalar) \[')
  block=$(pick 'batch::run_block_until \[')
  echo "$name $sample $total $kernel $block" |
    awk '{printf "%-20s %6d %14.0f %12.0f %12.0f\n", $1, $2, $3/$2, $4/$2, ($5-$4)/$2}'
done
