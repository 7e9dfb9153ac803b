#!/usr/bin/env bash
# radcast on Slurm: solve a scene once, then render a camera path's frames as a job array
# whose tasks each render one contiguous range from the shared solution. submit.sh (beside
# this file) submits both jobs; by hand:
#
#   solve=$(sbatch --parsable --export=ALL,SCENE=s.toml,SOLUTION=s.sol render-path.sbatch)
#   sbatch --dependency=afterok:$solve --array=0-3 \
#       --export=ALL,SCENE=s.toml,SOLUTION=s.sol,CAMERA_PATH=walk.txt,FRAMES=0..120,OUT='frames/frame-{:05}.png' \
#       render-path.sbatch
#
# Without SLURM_ARRAY_TASK_ID (a plain job) it solves SCENE into SOLUTION; as a task of an
# array of N it renders the task's share of FRAMES (A..B, A included, B excluded) with
# --resume, so a requeued or preempted task redoes only the frames it had not finished.
# Every frame depends only on its index, so the shares add up to the files of one run.
#
# Settings (environment): RADCAST (binary, default `radcast` on PATH), SCENE, SOLUTION,
# QUALITY (solve preset, default `default`), CAMERA_PATH, FPS (default 30), FRAMES, OUT
# (frame pattern), RENDER_ARGS (more `render` options, e.g. "--width 1280 --height 720").
# The folders of SOLUTION and OUT must be on storage every node sees.
#SBATCH --job-name=radcast
#SBATCH --cpus-per-task=1
set -euo pipefail

RADCAST=${RADCAST:-radcast}
THREADS=${SLURM_CPUS_PER_TASK:-1}
: "${SCENE:?set SCENE}" "${SOLUTION:?set SOLUTION}"

if [ -z "${SLURM_ARRAY_TASK_ID:-}" ]; then
    echo "radcast solve: $SCENE -> $SOLUTION on $(hostname) (job ${SLURM_JOB_ID:-none})"
    exec "$RADCAST" --threads "$THREADS" --quiet solve "$SCENE" \
        --quality "${QUALITY:-default}" --save "$SOLUTION"
fi

: "${CAMERA_PATH:?set CAMERA_PATH}" "${FRAMES:?set FRAMES (A..B)}" "${OUT:?set OUT}"
first=${FRAMES%%..*}
end=${FRAMES##*..}
tasks=${SLURM_ARRAY_TASK_COUNT:-1}
index=$((SLURM_ARRAY_TASK_ID - ${SLURM_ARRAY_TASK_MIN:-0}))
share=$(((end - first + tasks - 1) / tasks))
a=$((first + index * share))
b=$((a + share < end ? a + share : end))
echo "radcast render: task $index of $tasks (job ${SLURM_ARRAY_JOB_ID:-?}_${SLURM_ARRAY_TASK_ID}) on $(hostname): frames $a..$b of $FRAMES"
if [ "$a" -ge "$b" ]; then
    echo "radcast render: no frames left for this task"
    exit 0
fi
# RENDER_ARGS is split into words on purpose.
# shellcheck disable=SC2086
exec "$RADCAST" --threads "$THREADS" --quiet render "$SCENE" --solution "$SOLUTION" \
    --camera-path "$CAMERA_PATH" --fps "${FPS:-30}" --frames "$a..$b" --resume \
    -o "$OUT" ${RENDER_ARGS:-}
