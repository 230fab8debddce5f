#!/bin/bash
# A campaign as a Slurm job array: one shard per array task, all writing into one folder
# on a shared file system. dfsim reads SLURM_ARRAY_TASK_{ID,MIN,MAX,STEP,COUNT} for the
# shard and SLURM_CPUS_PER_TASK for its threads; the array must be dense (0-N or 0-N:S).
#
#   sbatch --array=0-15 examples/slurm/campaign-array.sbatch campaigns/paper.toml results/paper
#
# A task that dies (node failure, time limit) is rerun with the same command plus
# --resume, e.g. `sbatch --array=7 ... ` after editing RESUME below, or all at once:
#   RESUME=--resume sbatch --array=0-15 --export=ALL examples/slurm/campaign-array.sbatch ...
# Then: dfsim status results/paper; dfsim merge results/paper.
#SBATCH --job-name=dfsim
#SBATCH --cpus-per-task=8
#SBATCH --mem=2G
#SBATCH --time=12:00:00
#SBATCH --output=dfsim-%A_%a.log
# B: sends the early TERM to the batch shell, which `exec` below makes dfsim itself;
# without B: Slurm signals only job steps (srun), and this script starts none.
#SBATCH --signal=B:TERM@120
set -euo pipefail
campaign=${1:?usage: sbatch --array=0-N campaign-array.sbatch CAMPAIGN OUT}
out=${2:?usage: sbatch --array=0-N campaign-array.sbatch CAMPAIGN OUT}
# SIGTERM (from --signal, about 120 s before the time limit) commits the finished runs
# and exits 130; resubmit with RESUME=--resume to finish.
exec dfsim run "$campaign" --out "$out" ${RESUME:-}
