#!/usr/bin/env python3
"""Summarises the stderr of a run traced with docs/bench/experiments/ip_start_trace.patch
applied (`COLONY_TRACE=1 COLONY_TRACE2=1 target/release/colony run CUT --force --out DIR 2> LOG`,
docs/performance.md, "What limits the interior steps"): one line for each solve of a list of
more than 90 000 pairs that made at least 5 factorisations, with its step, pairs and
factorisations; the share of pairs overlapping at the interior steps' start, their median, 99th
percentile and largest overlap; how many interior steps were cut below 0.7 of the direction; the
median step; and the median count of pairs whose slack or multiplier would cross zero on a full
step. Usage: python3 docs/bench/ip_trace.py LOG"""
import re
import statistics as st
import sys

step = None
solves = []
cur = None
for line in open(sys.argv[1]):
    if line.startswith("trace step="):
        step = int(line.split("=")[1])
    elif line.startswith("ipstart"):
        d = dict(re.findall(r"(\w+)=([^ ]+)", line))
        cur = {"step": step, "np": None, "over": int(d["overlapping"]), "q50": float(d["q50"]),
               "q99": float(d["q99"]), "max": float(d["max"]), "a": [], "blk": []}
        solves.append(cur)
    elif line.startswith("ipblock") and cur is not None:
        m = re.match(r"ipblock s<1:(\d+) l<1:(\d+)", line)
        cur["blk"].append(int(m[1]) + int(m[2]))
    elif line.startswith("ip k=") and cur is not None:
        cur["a"].append(float(dict(re.findall(r"(\w+)=([^ ]+)", line))["a"]))
    elif line.startswith("trace lin") and cur is not None:
        d = dict(re.findall(r"(\w+)=([^ ]+)", line))
        cur["np"], cur["fact"] = int(d["np"]), int(d["fact"])
        cur = None
print("step pairs factorisations overlapping q50 q99 max steps<0.7 of median_step median_blockers")
for s in solves:
    if s["np"] is None or s["fact"] < 5 or not s["a"]:
        continue
    a, b = s["a"], s["blk"]
    print(s["step"], s["np"], s["fact"], f"{s['over'] / s['np']:.2f}", f"{s['q50']:.1e}",
          f"{s['q99']:.1e}", f"{s['max']:.2f}", sum(x < 0.7 for x in a), len(a),
          f"{st.median(a):.2f}", int(st.median(b)))
