#!/usr/bin/env bash
# Depth of a method on every dataset of a split, measured by `omnislam eval depth`, and the
# split's figures (rays-weighted mean E and share of rays with E > 3 %, over all its frames).
#
#   training/eval_split.sh OMNISLAM OUT METHOD [DEPTH ARGS…] -- DATASET…
#   e.g. training/eval_split.sh target/release/omnislam /work/train-runs/eval/tiny tiny -- /work/train-data/things/test-*
set -euo pipefail
bin=$1 out=$2 method=$3
shift 3
extra=()
while [ $# -gt 0 ] && [ "$1" != "--" ]; do extra+=("$1"); shift; done
shift
mkdir -p "$out"
for d in "$@"; do
    o="$out/$(basename "$d")"
    [ -e "$o/depth.json" ] || nice -n 19 "$bin" depth --data "$d" --out "$o" --backend cpu --method "$method" "${extra[@]}"
    nice -n 19 "$bin" eval depth --data "$d" --pred "$o" >"$o.eval.json"
done
python3 - "$out" "$@" <<'PY'
import json, os, sys
out, sets = sys.argv[1], sys.argv[2:]
rays = frames = 0; e = e3 = 0.0
for d in sets:
    m = json.load(open(os.path.join(out, os.path.basename(d) + ".eval.json")))["metrics"]
    print(f"{os.path.basename(d)}: {m['frames']} frames, mean E {m['mean_e']:.3f} %, E > 3 % {m['share_e_gt_3']:.2f} %")
    rays += m["rays"]; frames += m["frames"]
    e += m["mean_e"] * m["rays"]; e3 += m["share_e_gt_3"] * m["rays"]
print(f"all: {frames} frames, {rays} rays, mean E {e / rays:.3f} %, E > 3 % {e3 / rays:.2f} %")
PY
