#!/usr/bin/env python3
"""Where the memory probe's bytes per grain go, by allocation site.

Runs `colony bench --memory-probe N` (the child of `colony bench --memory N`) under valgrind's
massif heap profiler, takes the largest heap snapshot after the probe's scenario (its grain
list) is freed -- the probe's own peak is measured from there -- and attributes every live byte
to the innermost frame of a colony crate (and, for allocations made inside bevy_ecs, the
innermost bevy_ecs function). Prints a markdown table in bytes per grain.

    cargo build --release
    python3 docs/bench/memory_breakdown.py 1000000            # the loose lattice, about 15 s
    python3 docs/bench/memory_breakdown.py 100000 squeezed    # relaxed by interior_point

massif counts heap bytes requested, not resident pages: the total is a little under the probe's
resident figure (`docs/bench/memory.csv`), which also counts the allocator's overhead, the
binary and the stacks.
"""
import collections
import glob
import os
import re
import subprocess
import sys
import tempfile

NODE = re.compile(r"^( *)n(\d+): (\d+) (.*)$")
FRAME = re.compile(r"^0x[0-9A-F]+: (.*?) \((?:[^()]*/)?([A-Za-z0-9_]+\.rs):(\d+)\)$")


def function_name(text):
    """`a::b::C<T>::f<U>` -> `a::b::C::f` (generic arguments dropped)."""
    out, depth = [], 0
    for ch in text:
        if ch == "<":
            depth += 1
        elif ch == ">":
            depth -= 1
        elif depth == 0:
            out.append(ch)
    return "".join(out).replace("{closure#0}", "{closure}")


# Our source files by name (a generic system's frame is printed with its bare name and file).
HERE = os.path.dirname(os.path.abspath(__file__))
OURS = {}
for f in glob.glob(os.path.join(HERE, "..", "..", "crates", "*", "src", "**", "*.rs"), recursive=True):
    OURS.setdefault(os.path.basename(f), set()).add(f.split(os.sep + "crates" + os.sep)[1].split(os.sep)[0])


def label(path):
    """Innermost colony frame of an allocation's stack (allocator first), with the innermost
    bevy_ecs function below it."""
    bevy = None
    for desc in path:
        m = FRAME.match(desc)
        if not m:
            continue
        name, file, line = function_name(m.group(1)), m.group(2), m.group(3)
        if name.startswith("bevy_ecs::") and bevy is None:
            bevy = name.split("::", 1)[1]
        if name.startswith("colony_"):
            crate = name.split("::")[0].replace("_", "-")
        elif "::" not in name and len(OURS.get(file, ())) == 1:
            crate = next(iter(OURS[file]))
        else:
            continue
        where = f"{crate} {file}:{line} ({name.rsplit('::', 1)[-1]})"
        return where + (f" via {bevy}" if bevy else "")
    return "elsewhere"


def snapshots(text):
    """Yields (heap bytes, {site: bytes}, holds the scenario) for each detailed snapshot."""
    lines = text.split("\n")
    k, heap = 0, 0
    while k < len(lines):
        line = lines[k]
        if line.startswith("mem_heap_B="):
            heap = int(line.split("=")[1])
        if line.startswith("heap_tree=") and line != "heap_tree=empty":
            k += 1
            sites, stack, scenario = collections.Counter(), [], False
            while k < len(lines):
                m = NODE.match(lines[k])
                if not m:
                    break
                stack = stack[: len(m.group(1))]
                stack.append(m.group(4))
                if "colony_scenario::GrainSpec" in m.group(4):
                    scenario = True
                if int(m.group(2)) == 0:
                    sites[label(stack[1:])] += int(m.group(3))
                k += 1
            yield heap, sites, scenario
            continue
        k += 1


def main():
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 1_000_000
    squeezed = sys.argv[2:3] == ["squeezed"]
    exe = os.environ.get("COLONY", "target/release/colony")
    with tempfile.TemporaryDirectory() as tmp:
        out = os.path.join(tmp, "massif.out")
        subprocess.run(
            ["valgrind", "--tool=massif", f"--massif-out-file={out}", "--depth=60",
             "--threshold=0.1", "--detailed-freq=1", "--max-snapshots=400",
             exe, "bench", "--memory-probe", str(n)]
            + (["--memory-probe-squeezed"] if squeezed else []),
            check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        text = open(out).read()
    after = []
    seen_scenario = False
    for heap, sites, scenario in snapshots(text):
        seen_scenario |= scenario
        if seen_scenario and not scenario:
            after.append((heap, sites))
    if not after:
        sys.exit("no snapshot after the scenario was freed")
    heap, sites = max(after, key=lambda s: s[0])
    lattice = "squeezed lattice, interior_point" if squeezed else "loose lattice, pgs"
    print(f"{n} grains, {lattice}: heap peak after set-up {heap / n:.0f} bytes per grain "
          f"(massif, {exe})\n")
    print("| bytes per grain | allocated at |")
    print("|---|---|")
    small = 0
    for site, b in sorted(sites.items(), key=lambda kv: -kv[1]):
        if b / n < 1.0 or site == "elsewhere":
            small += b
            continue
        print(f"| {b / n:.1f} | {site} |")
    print(f"| {small / n:.1f} | everything under 1 byte per grain |")


if __name__ == "__main__":
    main()
