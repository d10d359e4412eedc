#!/usr/bin/env bash
# A Slurm array job over the lines of `vantage table --emit-jobs FILE`: task N runs line N, one
# mission, into its own folder. Submit it from the folder the lines were emitted in (their paths
# are relative to it), with `vantage` on PATH or built in target/release there:
#
#   target/release/vantage table --seeds 1-10 --out runs/table-s1-10 --emit-jobs runs/table-s1-10.jobs
#   sbatch --array=1-$(wc -l < runs/table-s1-10.jobs) scripts/slurm/table-array.sh runs/table-s1-10.jobs
#   target/release/vantage table --collect runs/table-s1-10 --out runs/table-s1-10
#
# A line whose mission is already finished in its folder returns at once, so the same array can
# be submitted again after a failure or a pre-emption; add --retry-failed to the lines (sed) to run
# failed missions again. A mission is eight processes of about 20 MB each in lockstep, one of them
# busy at a time, so two cores per task are plenty; the pipeline's shared memory lives in the
# node's /dev/shm under a prefix of its own, so tasks can share a node.
#
#SBATCH --job-name=vantage-table
#SBATCH --cpus-per-task=2
#SBATCH --mem=2G
#SBATCH --time=01:00:00
#SBATCH --output=slurm-%A_%a.out
set -euo pipefail

jobs_file=${1:?usage: sbatch --array=1-N scripts/slurm/table-array.sh JOBS_FILE}
task=${SLURM_ARRAY_TASK_ID:?not a Slurm array task (submit with sbatch --array=1-N)}
cd "${SLURM_SUBMIT_DIR:-.}"
if [ -x target/release/vantage ]; then
    PATH="$PWD/target/release:$PATH"
fi
command -v vantage >/dev/null || { echo "vantage is not on PATH and not built in target/release" >&2; exit 2; }

line=$(sed -n "${task}p" "$jobs_file")
if [ -z "$line" ]; then
    echo "$jobs_file has no line $task" >&2
    exit 2
fi
echo "task $task on $(hostname): $line"
exec bash -c "$line"
