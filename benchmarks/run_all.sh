#!/usr/bin/env bash
# `make bench`: regenerate every figure of docs/BENCHMARKS.md on rendered data, one log per step.
#
#   bash benchmarks/run_all.sh [OUT]        (default OUT=out/bench)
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
STAMP=$(date +%Y%m%d-%H%M%S)
TMP="$BASE/.$STAMP.partial"
FINAL="$BASE/$STAMP"
mkdir -p "$TMP"
trap 'echo "interrupted: nothing kept" >&2; rm -rf "$TMP"; exit 130' INT TERM

failed=()
ran=()

step() {  # step NAME COMMAND... : run it, keep its output as NAME.txt
  local name=$1; shift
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

have() { [ -f "benchmarks/$1" ]; }

# -- rendered data shared by the sequence-level steps ------------------------------------------
STREET="$TMP/street"
step render "$EVO" render --out "$STREET" --frames 100 --seed 0
SEQ="$STREET/sequences/00"

# -- renderer and sample data (issue: data) ----------------------------------------------------
if have bench_render.py; then step bench_render "$PY" benchmarks/bench_render.py --frames 100 --seed 0
else skip bench_render "benchmarks/bench_render.py not there"; fi

# -- graph construction (issue: matching and the epipolar graph) -------------------------------
if have bench_graph.py; then step bench_graph "$PY" benchmarks/bench_graph.py
else skip bench_graph "benchmarks/bench_graph.py not there"; fi

# -- network against RANSAC and MAGSAC++ (issue: network) --------------------------------------
step bench_pairs "$EVO" bench-pairs --pairs 50 --json
if have bench_network.py; then step bench_network "$PY" benchmarks/bench_network.py --pairs 20 --threads 1
else skip bench_network "benchmarks/bench_network.py not there"; fi
if have bench_simulator.py; then step bench_simulator env OMP_NUM_THREADS=1 "$PY" benchmarks/bench_simulator.py --pairs 500
else skip bench_simulator "benchmarks/bench_simulator.py not there"; fi
if [ -d "$SCANNET" ] && have bench_scannet.py; then
  step bench_scannet "$PY" benchmarks/bench_scannet.py --data "$SCANNET" --models all
else skip bench_scannet "no $SCANNET (project machines only) or no script"; fi

# -- odometry pipeline and node (issue: odometry) ----------------------------------------------
if have bench_odometry.py; then
  for what in accuracy latency rss; do step "bench_odometry_$what" "$PY" benchmarks/bench_odometry.py "$what"; done
else skip bench_odometry "benchmarks/bench_odometry.py not there"; fi

# -- local bundle adjustment (issue: BA) -------------------------------------------------------
if have bench_ba.py; then step bench_ba "$PY" benchmarks/bench_ba.py --keyframes 40 --window 10
else skip bench_ba "benchmarks/bench_ba.py not there"; fi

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
