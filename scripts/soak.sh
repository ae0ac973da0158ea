#!/usr/bin/env bash
# Makes docs/bench/soak/ (rss.csv, checkpoints.csv, sizes.csv): the 100k scene run with ParaView output every step and a checkpoint every 20 steps, its resident memory sampled every second.
# Usage: scripts/soak.sh [OUT_DIR] [RUN_DIR]; needs `cargo build --release` first. The run's own outputs (about 2 GB) go to RUN_DIR.
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-docs/bench/soak}
run=${2:-target/soak-run}
mkdir -p "$out"
scene=$(mktemp --suffix=.json)
python3 - "$scene" <<'PY'
import json, sys
s = json.load(open("scenarios/yeast_colony_2d_100k.json"))
s["output"] = {"every": 1, "vtk": True, "checkpoint_every": 20}
json.dump(s, open(sys.argv[1], "w"))
PY
log=$(mktemp)
start=$(date +%s.%N)
target/release/colony -v run "$scene" --out "$run" --force 2>"$log" &
pid=$!
echo "seconds,rss_kib,step" >"$out/rss.csv"
while kill -0 "$pid" 2>/dev/null; do
  rss=$(awk '/^VmRSS/ {print $2}' "/proc/$pid/status" 2>/dev/null || true)
  last=$(ls "$run/vtk" 2>/dev/null | tail -n 1 | tr -dc '0-9' || true)
  [ -n "$rss" ] && printf '%.3f,%s,%d\n' "$(echo "$(date +%s.%N) - $start" | bc)" "$rss" "$((10#${last:-0}))" >>"$out/rss.csv"
  sleep 1
done
wait "$pid"
# The checkpoints the log reports: path, grains, bytes, seconds.
echo "checkpoint,grains,bytes,seconds" >"$out/checkpoints.csv"
sed -n 's/.*checkpoint .*\/\(checkpoint_[0-9]*\.json\): \([0-9]*\) grains, \([0-9]*\) bytes in \([0-9.]*\) s.*/\1,\2,\3,\4/p' "$log" >>"$out/checkpoints.csv"
{
  echo "output,bytes"
  for f in summary.json final.json series.csv colony.png series.png colony.pvd vtk checkpoints; do
    echo "$f,$(du -sb "$run/$f" | cut -f1)"
  done
  echo "total,$(du -sb "$run" | cut -f1)"
} >"$out/sizes.csv"
grep -E '"(grains|steps|wall_time_s|status)"' "$run/summary.json"
rm -f "$scene" "$log"
