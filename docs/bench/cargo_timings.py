#!/usr/bin/env python3
"""Where a build's compile time goes, from the HTML reports of `cargo ... --timings`.

    CI_TIMINGS=1 bash .ci/run                     # on a clean clone: reports in target/cargo-timings/
    python3 docs/bench/cargo_timings.py target/cargo-timings/cargo-timing-2*.html

For each report (one per cargo command: clippy's first, then the test build's): the number of
units, the sum of their durations in CPU-seconds (each unit is one rustc process; on 2 cores the
wall time is about half the sum), the share of units built only for the host (proc macros and
the crates they are built from, which `[profile.dev.package]` in `Cargo.toml` sets to opt-level
0, and the build scripts, which it leaves to `package."*"`), and the slowest units.
"""
import json
import re
import sys


def units(path):
    text = open(path, encoding="utf-8").read()
    match = re.search(r"const UNIT_DATA = (\[.*?\]);\n", text, re.S)
    if match is None:
        sys.exit(f"{path}: no UNIT_DATA (not a cargo --timings report?)")
    return json.loads(match.group(1))


def main(paths):
    if not paths:
        sys.exit(__doc__)
    for path in paths:
        data = units(path)
        total = sum(u["duration"] for u in data)
        checked = {u["name"] for u in data if "(check)" in u["target"]}
        built = {u["name"] for u in data if u["target"] == ""}
        # In clippy's report the run-time dependencies are checked, so a unit compiled in full
        # is a host one; in the test build everything is compiled and this share is not told.
        host = sum(
            u["duration"]
            for u in data
            if checked
            and "(check)" not in u["target"]
            and not u["name"].startswith("colony")
            and (u["name"] not in checked or "build-script" in u["target"])
        )
        print(f"{path}: {len(data)} units, {total:.0f} CPU-s", end="")
        print(f", host-only {host:.0f} CPU-s" if checked else "", end="")
        print(f" ({len(built)} crates compiled in full)")
        for u in sorted(data, key=lambda u: -u["duration"])[:15]:
            print(f"  {u['duration']:7.1f}  {u['name']} {u['version']}{u['target']}")


if __name__ == "__main__":
    main(sys.argv[1:])
