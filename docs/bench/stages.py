#!/usr/bin/env python3
"""Summarises a `colony bench` growth CSV (colony.csv) by colony size.

For each solver and each grain count N from 1024 up: the wall time since the start when N grains
are first present, and the wall time spent in steps that end with N grains (the relaxation of
the doubling step and of the growth that follows it). Prints a Markdown table, then a second:
the median relaxation iterations per step over the steps with any (factorisations for
`interior_point`), and the wall time per iteration in those steps (ms).

    python3 docs/bench/stages.py docs/bench/colony_100k/colony.csv
"""
import collections
import csv
import statistics
import sys


def main(path):
    first = collections.defaultdict(dict)
    spent = collections.defaultdict(lambda: collections.defaultdict(float))
    complete = collections.defaultdict(set)
    last = {}
    finished = set()
    work = collections.defaultdict(lambda: collections.defaultdict(list))
    with open(path) as f:
        for row in csv.reader(f):
            if row and row[0].startswith("# ") and row[0].endswith(": completed"):
                finished.add(row[0][2:-len(": completed")])
            if not row or row[0].startswith("#") or row[0] == "solver":
                continue
            solver, grains, wall, total = row[0], int(row[2]), float(row[4]), float(row[5])
            first[solver].setdefault(grains, total)
            spent[solver][grains] += wall
            if int(row[3]) > 0:
                work[solver][grains].append((int(row[3]), wall))
            if solver in last and last[solver] != grains:
                complete[solver].add(last[solver])
            last[solver] = grains
    sizes = sorted({n for s in first.values() for n in s if n >= 1024})
    print("| solver | " + " | ".join(f"{n:,}" for n in sizes) + " |")
    print("|---|" + "---|" * len(sizes))
    for solver in first:
        cells = []
        for n in sizes:
            if n not in first[solver]:
                cells.append("—")
                continue
            at_size = f"{spent[solver][n]:.1f}"
            if n not in complete[solver] and solver not in finished:
                at_size += " (cut)"
            cells.append(f"{first[solver][n]:.1f} / {at_size}")
        print(f"| `{solver}` | " + " | ".join(cells) + " |")
    print()
    print("| solver | " + " | ".join(f"{n:,}" for n in sizes) + " |")
    print("|---|" + "---|" * len(sizes))
    for solver in first:
        cells = []
        for n in sizes:
            steps = work[solver].get(n)
            if not steps:
                cells.append("—")
                continue
            median = statistics.median(i for i, _ in steps)
            per = 1e3 * sum(w for _, w in steps) / sum(i for i, _ in steps)
            cells.append(f"{median:g} / {per:.3g} ms")
        print(f"| `{solver}` | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main(sys.argv[1])
