#!/usr/bin/env bash
# Starts or resumes the training of a depth network (training/train.py) in the background and
# follows its progress. The run lives outside the repository, in $RUNS/$NAME (checkpoint.pt,
# best.pt, log.csv, train.out); running this again after an interruption resumes it from its
# checkpoint with the arguments it started with.
#
#   scripts/train.sh                 # Tiny+ on the things datasets in $DATA (default run)
#   NAME=x scripts/train.sh -- ARGS  # another run, ARGS passed to train.py when it starts
#   FOLLOW=0 scripts/train.sh        # start/resume without following the output
#
# Environment: RUNS (default /work/train-runs), DATA (default /work/train-data/things: train-*/,
# val-*/ from `omnislam sim`, see training/README.md), PY (default the venv of scripts/test.sh,
# else /work/venv-torch), THREADS (default 1: the machine is shared).
set -euo pipefail
cd "$(dirname "$0")/.."
RUNS=${RUNS:-/work/train-runs}
NAME=${NAME:-tiny-things}
DATA=${DATA:-/work/train-data/things}
THREADS=${THREADS:-1}
cache_venv="${XDG_CACHE_HOME:-$HOME/.cache}/omnislam/venv-torch"
if [ -z "${PY:-}" ]; then
    if [ -x "$cache_venv/bin/python" ]; then PY="$cache_venv/bin/python"; else PY=/work/venv-torch/bin/python; fi
fi
[ "${1:-}" = "--" ] && shift
run="$RUNS/$NAME"
mkdir -p "$run"
if [ -f "$run/pid" ] && kill -0 "$(cat "$run/pid")" 2>/dev/null; then
    echo "already running (pid $(cat "$run/pid")); following $run/train.out"
else
    if [ -f "$run/checkpoint.pt" ]; then
        echo "resuming $run from its checkpoint"
        args=(--name "$NAME" --runs "$RUNS" --threads "$THREADS")
    else
        echo "starting $run"
        args=(--name "$NAME" --runs "$RUNS" --threads "$THREADS"
            --train "$DATA"/train-* --val "$DATA"/val-* "$@")
        if [ $# -eq 0 ]; then args+=(--size tiny --grid 640 160 192 --crop 160 64); fi
    fi
    OMP_NUM_THREADS=$THREADS nohup nice -n 19 "$PY" training/train.py "${args[@]}" \
        >>"$run/train.out" 2>&1 </dev/null &
    echo $! >"$run/pid"
    echo "pid $!; output in $run/train.out"
fi
if [ "${FOLLOW:-1}" = 1 ]; then
    exec tail -n 20 -f "$run/train.out"
fi
