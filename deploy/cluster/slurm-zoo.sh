#!/usr/bin/env bash
# bench/tracking's zoo (part 3: every animal of configs/animals/ against the 1-, 2- and
# 3-vehicle tracking missions, ZOO_SEEDS draws each) as a SLURM array job: task K of N runs
# every N-th draw from K into one shared directory, and skips a draw already scored there (a
# task re-run after a failure does only what is missing). Once the last task is done,
#
#   ZOO_DIR="$OUT" ZOO_TASK=merge PARTS=3 bench/tracking 1 1 20
#
# prints the zoo's table as one machine's run would, naming every draw without a score.
#
#   sbatch --array=0-31 deploy/cluster/slurm-zoo.sh              # 32 tasks, 420 draws
#
# Settings (environment):
#   CIRCUM     the circum binary (default: circum on PATH)
#   OUT        the shared output directory (default: zoo-$SLURM_ARRAY_JOB_ID)
#   ZOO_SEEDS  draws per animal and fleet (default 20)
#   ZOO_ANIMALS, ZOO_FLEETS, TRACK_CONFIGS narrow or replace the zoo, as in bench/tracking
# Run from the repository's root. Each draw takes about 3 s on one core.
#SBATCH --job-name=circum-zoo
#SBATCH --cpus-per-task=1
#SBATCH --mem=1G
#SBATCH --time=00:30:00
set -euo pipefail

: "${SLURM_ARRAY_TASK_ID:?run as an array job (sbatch --array=0-N), or set SLURM_ARRAY_TASK_ID}"
count="${SLURM_ARRAY_TASK_COUNT:?SLURM_ARRAY_TASK_COUNT is not set}"
CIRCUM="${CIRCUM:-$(command -v circum || true)}"
[ -x "$CIRCUM" ] || { echo "slurm-zoo: no circum binary on PATH; set CIRCUM" >&2; exit 2; }
export CIRCUM
export ZOO_DIR="${OUT:-zoo-${SLURM_ARRAY_JOB_ID:-local}}"
export ZOO_TASK="$SLURM_ARRAY_TASK_ID/$count"
export PARTS=3
exec bench/tracking 1 1 "${ZOO_SEEDS:-20}"
