#!/usr/bin/env python3
"""Runs one scene with each solver and skin, and prints the wall times as a Markdown table.

Writes each variant of the scene (its `relaxation.solver` and `contacts.skin` set) to a
temporary file, runs it with the release binary (`cargo build --release` first), and reads the
run's `summary.json`: wall time, and relaxation iterations (factorisations for
`interior_point`) over the whole run.

    python3 docs/bench/skin.py scenarios/yeast_colony_2d.json interior_point,apgd 0.25,0.5,1,2
"""
import json
import os
import subprocess
import sys
import tempfile


def main(scene, solvers, skins):
    with open(scene) as f:
        base = json.load(f)
    print("| solver | skin | wall (s) | relaxation iterations | grains |")
    print("|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as tmp:
        for solver in solvers.split(","):
            for skin in skins.split(","):
                variant = json.loads(json.dumps(base))
                variant.setdefault("relaxation", {})["solver"] = solver
                variant.setdefault("contacts", {})["skin"] = float(skin)
                out = os.path.join(tmp, f"{solver}_{skin}")
                variant["output"]["dir"] = out
                path = os.path.join(tmp, "scene.json")
                with open(path, "w") as f:
                    json.dump(variant, f)
                subprocess.run(
                    ["target/release/colony", "run", path, "--force"],
                    check=True,
                    stdout=subprocess.DEVNULL,
                )
                with open(os.path.join(out, "summary.json")) as f:
                    s = json.load(f)
                print(
                    f"| `{solver}` | {skin} | {s['wall_time_s']:.1f} "
                    f"| {s['relaxation_iterations']} | {s['grains']} |"
                )


if __name__ == "__main__":
    if len(sys.argv) != 4:
        sys.exit(__doc__)
    main(*sys.argv[1:])
