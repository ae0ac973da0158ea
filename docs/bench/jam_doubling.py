"""The stress scene scenarios/stress/jam_doubling.json: a jammed hexagonal patch of SIDE x SIDE
touching discs of radius 0.5 whose radii all jump to 1 in one step (docs/stability.md). The
least-displacement answer is the patch dilated twofold about its centre of mass
(docs/closed_form.md), which every pair ends exactly touching.

    python3 docs/bench/jam_doubling.py > scenarios/stress/jam_doubling.json
    python3 docs/bench/jam_doubling.py 100 > /tmp/jam_10k.json     # 10^4 discs
"""
import json
import math
import sys

SIDE = int(sys.argv[1]) if len(sys.argv) > 1 else 32
grains = [
    {
        "position": [col + 0.5 * (row % 2), row * math.sqrt(3) / 2],
        "radius": 0.5,
        "growth": {"birth_time": 0.05, "mature_time": 0.0, "max_radius": 1.0},
    }
    for row in range(SIDE)
    for col in range(SIDE)
]
print(json.dumps({
    "name": "stress-jam-doubling",
    "dimension": 2,
    "time": {"dt": 0.05, "t_end": 0.1},
    "grains": grains,
    "relaxation": {"solver": "interior_point", "tolerance": 5e-7, "max_iterations": 100000},
}, indent=1))
