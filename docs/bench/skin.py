#!/usr/bin/env python3
"""Runs one scene with each solver and skin, and prints the wall times as a Markdown table.

Writes each variant of the scene (its `relaxation.solver` and `contacts.skin` set) to a
temporary file, runs it with the release binary (`cargo build --release` first), and reads the
run's `summary.json`: wall time, and relaxation iterations (factorisations for
`interior_point`) over the whole run; and from its `final.json` the packing fraction, by the
formula of `colony_kernel::geometry::packing_fraction` (the grains' volume over the ball of the
same radius of gyration).

    python3 docs/bench/skin.py scenarios/yeast_colony_2d.json interior_point,apgd 0.25,0.5,1,2
"""
import json
import math
import os
import subprocess
import sys
import tempfile


def packing_fraction(final, dimension):
    """The grains' volume over the volume of the ball with their radius of gyration."""
    grains = final["grains"]
    unit = math.pi if dimension == 2 else 4.0 / 3.0 * math.pi
    v = [unit * g["radius"] ** dimension for g in grains]
    total = sum(v)
    c = [sum(vk * g["position"][a] for vk, g in zip(v, grains)) / total for a in range(dimension)]
    rg2 = sum(
        vk * sum((g["position"][a] - c[a]) ** 2 for a in range(dimension))
        for vk, g in zip(v, grains)
    ) / total
    big = math.sqrt((dimension + 2) / dimension * rg2)
    return total / (unit * big**dimension)


def main(scene, solvers, skins):
    with open(scene) as f:
        base = json.load(f)
    print("| solver | skin | wall (s) | relaxation iterations | grains | packing fraction |")
    print("|---|---|---|---|---|---|")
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
                with open(os.path.join(out, "final.json")) as f:
                    phi = packing_fraction(json.load(f), s["dimension"])
                print(
                    f"| `{solver}` | {skin} | {s['wall_time_s']:.1f} "
                    f"| {s['relaxation_iterations']} | {s['grains']} | {phi:.4f} |"
                )


if __name__ == "__main__":
    if len(sys.argv) != 4:
        sys.exit(__doc__)
    main(*sys.argv[1:])
