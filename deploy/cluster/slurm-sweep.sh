#!/usr/bin/env bash
# A `circum sweep` as a SLURM array job: task K of N runs shard K/N of the grid (every N-th
# point from K on) into one shared directory; `circum sweep merge OUT` then joins the shards
# into the table and sweep.csv one whole run would have written, naming any point missing.
#
#   sbatch --array=0-15 deploy/cluster/slurm-sweep.sh            # 16 shards
#   circum sweep merge "$OUT"                                     # after the last task
#
# Settings (environment; the defaults run the field model's robustness cases, as
# bench/field-model/robustness does on one machine):
#   CIRCUM     the circum binary (default: circum on PATH)
#   GRID       the grid file (default: bench/field-model/robustness.toml)
#   CONFIG     the mission (default: configs/table3-field-compensated.toml)
#   SIM_MODEL  the simulated world (default: configs/uvc-sim-model-field-paper.toml)
#   OUT        the shared output directory (default: sweep-$SLURM_ARRAY_JOB_ID)
#   EXTRA      more `circum sweep` flags (default: --settle 200)
# Run from the repository's root (or set each path). Each task runs its points on one core
# (--jobs 1): ask SLURM for more tasks, not more cores per task.
#SBATCH --job-name=circum-sweep
#SBATCH --cpus-per-task=1
#SBATCH --mem=2G
#SBATCH --time=01:00:00
set -euo pipefail

: "${SLURM_ARRAY_TASK_ID:?run as an array job (sbatch --array=0-N), or set SLURM_ARRAY_TASK_ID}"
count="${SLURM_ARRAY_TASK_COUNT:?SLURM_ARRAY_TASK_COUNT is not set}"
circum="${CIRCUM:-circum}"
grid="${GRID:-bench/field-model/robustness.toml}"
config="${CONFIG:-configs/table3-field-compensated.toml}"
sim_model="${SIM_MODEL:-configs/uvc-sim-model-field-paper.toml}"
out="${OUT:-sweep-${SLURM_ARRAY_JOB_ID:-local}}"
read -r -a extra <<<"${EXTRA:---settle 200}"

mkdir -p "$out"
exec "$circum" sweep "$grid" --config "$config" --sim-model "$sim_model" \
  --shard "$SLURM_ARRAY_TASK_ID/$count" --jobs 1 --out "$out" "${extra[@]}"
