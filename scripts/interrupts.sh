#!/usr/bin/env bash
# Makes docs/bench/soak/interrupts.csv: SIGTERM sent to `colony resume` of the soak run's 10^5-grain checkpoint (step 260) at several delays, with how long the process took to exit and whether the checkpoint it wrote is the original byte for byte.
# Usage: scripts/interrupts.sh [OUT_DIR] [RUN_DIR] after scripts/soak.sh (same defaults).
set -euo pipefail
cd "$(dirname "$0")/.."
out=${1:-docs/bench/soak}
run=${2:-target/soak-run}
source_cp="$run/checkpoints/checkpoint_00000260.json"
work=$(mktemp -d)
echo "delay_s,exit_code,exit_after_s,checkpoint_bytes,checkpoint_s,identical" >"$out/interrupts.csv"
for delay in 3 5 8 11 15 20 30; do
  target/release/colony -v resume "$source_cp" --out "$work/run" 2>"$work/log" &
  pid=$!
  sleep "$delay"
  sent=$(date +%s.%N)
  kill -TERM "$pid"
  code=0
  wait "$pid" || code=$?
  after=$(printf '%.3f' "$(echo "$(date +%s.%N) - $sent" | bc)")
  written=$(ls "$work/run/checkpoints/")
  line=$(grep "checkpoint .*$written" "$work/log" | tail -n 1)
  bytes=$(echo "$line" | sed -n 's/.* \([0-9]*\) bytes in .*/\1/p')
  seconds=$(echo "$line" | sed -n 's/.* bytes in \([0-9.]*\) s.*/\1/p')
  same=no
  cmp -s "$work/run/checkpoints/$written" "$run/checkpoints/$written" && same=yes
  echo "$delay,$code,$after,$bytes,$seconds,$same" >>"$out/interrupts.csv"
  rm -rf "$work/run"
done
rm -rf "$work"
cat "$out/interrupts.csv"
