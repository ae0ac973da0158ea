"""The stress scene scenarios/stress/dense_packing.json: 300 discs of radius 0.4-0.6 at uniform
random centres (seeded) in a square filled to packing fraction 0.9, so that they overlap
heavily, relaxed by `fire` in one step to 1e-3 (docs/stability.md).

    python3 docs/bench/dense_packing.py > scenarios/stress/dense_packing.json
"""
import json
import math
import random

random.seed(11)
N = 300
radii = [round(random.uniform(0.4, 0.6), 6) for _ in range(N)]
side = math.sqrt(sum(math.pi * r * r for r in radii) / 0.9)
points = [[round(random.uniform(0.0, side), 6), round(random.uniform(0.0, side), 6)]
          for _ in range(N)]
print(json.dumps({
    "name": "stress-dense-packing",
    "dimension": 2,
    "time": {"dt": 1.0, "t_end": 1.0},
    "grains": [{"position": p, "radius": r} for p, r in zip(points, radii)],
    "relaxation": {"solver": "fire", "tolerance": 1e-3, "max_iterations": 100000},
}, indent=1))
