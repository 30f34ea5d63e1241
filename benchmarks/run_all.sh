#!/usr/bin/env bash
# `make bench`: regenerate every figure of docs/BENCHMARKS.md on rendered data, one log per step.
#
#   bash benchmarks/run_all.sh [OUT]        (default OUT=out/bench)
#   ONLY="render eval_sequence" bash benchmarks/run_all.sh   (just those steps)
#
# Each step runs the exact command its section of docs/BENCHMARKS.md names; its output goes to
# OUT/YYYYmmdd-HHMMSS/<step>.txt (and to the terminal), and OUT/latest points at the newest
# complete run. The folder is written under a temporary name and renamed at the end, so an
# interrupted run (Ctrl-C) leaves no half-written results. A failing step is reported and the
# others still run; the exit status is the number of failed steps. Steps whose data or script is
# missing (ScanNet outside the project machines) are skipped with the reason. It takes long.
set -u
cd "$(dirname "$0")/.."

PY=${PY:-.venv/bin/python}
EVO=${EVO:-.venv/bin/epigraph-vo}
BASE=${1:-out/bench}
SCANNET=${SCANNET:-/work/shared/data/scannet_pairs}
KITTI01=${KITTI01:-/work/shared/data/kitti01/sequences/01}
ONLY=${ONLY:-}  # e.g. ONLY="render eval_sequence": run just these steps
STAMP=$(date +%Y%m%d-%H%M%S)
TMP="$BASE/.$STAMP.partial"
FINAL="$BASE/$STAMP"
mkdir -p "$TMP"
trap 'echo "interrupted: nothing kept" >&2; rm -rf "$TMP"; exit 130' INT TERM

failed=()
ran=()

step() {  # step NAME COMMAND... : run it, keep its output as NAME.txt
  local name=$1; shift
  if [ -n "$ONLY" ] && [[ " $ONLY " != *" $name "* ]]; then return; fi
  if [ "$1" = "$PY" ] && [ ! -f "$2" ]; then skip "$name" "$2 is not there"; return; fi
  echo "=== $name: $*" | tee "$TMP/$name.txt"
  local t0=$SECONDS
  if "$@" 2>&1 | tee -a "$TMP/$name.txt"; [ "${PIPESTATUS[0]}" -eq 0 ]; then
    ran+=("$name ($((SECONDS - t0)) s)")
  else
    failed+=("$name")
  fi
}

skip() {  # skip NAME REASON
  echo "=== $1: skipped ($2)" | tee "$TMP/$1.txt"
}

# -- rendered data shared by the suite's steps ----------------------------------------------------
STREET="$TMP/street"
SEQ="$STREET/sequences/00"
step render "$EVO" render --out "$STREET" --frames 100 --seed 0

# -- renderer and sample data (issue: data) ----------------------------------------------------
step bench_render "$PY" benchmarks/bench_render.py --frames 100 --seed 0 --exposure-jitter 0.05 --noise 1.0 --workers 2

# -- graph construction and matching (issue: matching and the epipolar graph) ------------------
step bench_graph "$PY" benchmarks/bench_graph.py --repeats 15 --threads 1
step bench_matching "$PY" benchmarks/bench_matching.py
step bench_matching_upscale2 "$PY" benchmarks/bench_matching.py --upscale 2

# -- network against RANSAC and MAGSAC++ (issue: network) --------------------------------------
step bench_network env OMP_NUM_THREADS=1 "$PY" benchmarks/bench_network.py --pairs 20 --batch 16 --threads 1
step bench_pairs env OMP_NUM_THREADS=1 "$EVO" bench-pairs --pairs 40 --json
step eval_validation "$PY" benchmarks/eval_validation.py --pairs 300
step bench_simulator env OMP_NUM_THREADS=1 "$PY" benchmarks/bench_simulator.py
if [ -d "$SCANNET" ]; then
  step bench_scannet "$PY" benchmarks/bench_scannet.py --models ransac,magsac
  step bench_scannet_loose "$PY" benchmarks/bench_scannet.py --models ransac,magsac --config benchmarks/scannet_loose.yaml
else
  skip bench_scannet "no $SCANNET: the ScanNet sample lives on the project machines only"
fi

# -- odometry pipeline and node (issue: odometry) ----------------------------------------------
for what in accuracy latency rss ba; do
  step "bench_odometry_$what" env OMP_NUM_THREADS=1 "$PY" benchmarks/bench_odometry.py "$what"
done

# -- real time at KITTI's size, and the GPU check (issue 15) ---------------------------------------
# KITTI 01 where the project machines have it (else the rendered drives only)
step bench_realtime env OMP_NUM_THREADS=1 "$PY" benchmarks/bench_realtime.py
# the ground plane's chance: each solver with five seeds of the road RANSAC (issue 13)
if [ -d "$KITTI01" ]; then
  step bench_ground_scale env OMP_NUM_THREADS=1 "$PY" benchmarks/bench_ground_scale.py --sequence "$KITTI01"
else
  skip bench_ground_scale "no $KITTI01: the real KITTI frames live on the project machines only"
fi
step bench_odometry_rss_1241 env OMP_NUM_THREADS=1 "$PY" benchmarks/bench_odometry.py rss --size 1241 376
if "$PY" -c "import torch, sys; sys.exit(not torch.cuda.is_available())" 2>/dev/null; then
  step gpu_check "$PY" benchmarks/gpu_check.py --out "$TMP/gpu_check.json"
else
  step gpu_check_cpu env OMP_NUM_THREADS=1 "$PY" benchmarks/gpu_check.py --device cpu --pairs 4 --replay-frames 20 --out "$TMP/gpu_check_cpu.json"
fi

# -- local bundle adjustment (issue: BA) -------------------------------------------------------
step bench_ba "$PY" benchmarks/bench_ba.py
step bench_ba_rendered "$PY" benchmarks/bench_ba_rendered.py --seed 0
step bench_ba_rendered_it2 "$PY" benchmarks/bench_ba_rendered.py --seed 0 --set max_iterations=2
step bench_ba_rendered_anchor1 "$PY" benchmarks/bench_ba_rendered.py --seed 0 --set max_iterations=2 --set anchor_keyframes=1

# -- evaluation suite (issue: evaluation suite) ------------------------------------------------
step eval_sequence "$EVO" eval-sequence --sequence "$SEQ" --spacing 0.1,0.5,1.0 --models all \
  --out "$TMP/eval" --no-progress
step match_stats "$EVO" match-stats --sequence "$SEQ" --spacing 0.1,0.5,1.0 --max-pairs 50 --no-progress

rm -rf "$STREET"  # regenerated from its seed; not worth keeping
{
  echo "ran: ${ran[*]:-none}"
  echo "failed: ${failed[*]:-none}"
} | tee "$TMP/summary.txt"
mv "$TMP" "$FINAL"
ln -sfn "$STAMP" "$BASE/latest"
echo "logs in $FINAL"
exit ${#failed[@]}
