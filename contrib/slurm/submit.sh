#!/usr/bin/env bash
# Submits a camera-path render to Slurm: one solve job, then a job array of TASKS tasks
# that starts when the solve has succeeded (afterok), each rendering its share of the
# frames from the saved solution (render-path.sbatch). Prints the two job ids.
#
#   contrib/slurm/submit.sh SCENE CAMERA_PATH A..B 'DIR/frame-{:05}.png'
#
# Environment: TASKS (default 4), SOLUTION (default DIR/solution.sol), QUALITY, FPS,
# RENDER_ARGS, RADCAST (the binary the nodes run), SBATCH_ARGS (more sbatch options for
# both jobs, e.g. "--partition=gpu --time=2:00:00"). Logs: DIR/logs/.
set -euo pipefail
if [ $# -ne 4 ]; then
    echo "usage: $0 SCENE CAMERA_PATH A..B 'DIR/frame-{:05}.png'" >&2
    exit 2
fi
here=$(cd "$(dirname "$0")" && pwd)
scene=$(realpath "$1")
path=$(realpath "$2")
frames=$3
out=$(realpath -m "$4")
dir=$(dirname "$out")
mkdir -p "$dir/logs"
export SCENE=$scene CAMERA_PATH=$path FRAMES=$frames OUT=$out
export SOLUTION=${SOLUTION:-$dir/solution.sol}
export RADCAST=${RADCAST:-$(command -v radcast || echo radcast)}
tasks=${TASKS:-4}
# SBATCH_ARGS is split into words on purpose.
# shellcheck disable=SC2086
solve=$(sbatch --parsable ${SBATCH_ARGS:-} --job-name=radcast-solve --export=ALL \
    --output="$dir/logs/solve-%j.out" "$here/render-path.sbatch")
# shellcheck disable=SC2086
render=$(sbatch --parsable ${SBATCH_ARGS:-} --job-name=radcast-render --export=ALL \
    --dependency="afterok:$solve" --kill-on-invalid-dep=yes --array="0-$((tasks - 1))" \
    --output="$dir/logs/render-%A_%a.out" "$here/render-path.sbatch")
echo "solve job $solve"
echo "render job array $render (tasks 0-$((tasks - 1)), after $solve succeeds)"
