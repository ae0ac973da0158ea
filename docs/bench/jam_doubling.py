"""The stress scenes scenarios/stress/jam_doubling.json and jam_doubling_3d.json: a jammed
lattice of touching grains of radius 0.5 whose radii all jump to 1 in one step
(docs/stability.md). In 2-D, SIDE x SIDE discs on a hexagonal lattice, relaxed by
`interior_point`; in 3-D, SIDE^3 cubic cells of a face-centred cubic lattice (4 spheres each),
relaxed by `apgd`, each dimension's colony solver. The least-displacement answer is the lattice
dilated twofold about its centre of mass (docs/closed_form.md), every neighbour pair exactly
touching.

    python3 docs/bench/jam_doubling.py > scenarios/stress/jam_doubling.json
    python3 docs/bench/jam_doubling.py 6 3 > scenarios/stress/jam_doubling_3d.json
    python3 docs/bench/jam_doubling.py 100 > /tmp/jam_10k.json     # 10^4 discs
"""
import json
import math
import sys

DIM = int(sys.argv[2]) if len(sys.argv) > 2 else 2
SIDE = int(sys.argv[1]) if len(sys.argv) > 1 else (32 if DIM == 2 else 6)
if DIM == 2:
    centres = [[col + 0.5 * (row % 2), row * math.sqrt(3) / 2]
               for row in range(SIDE) for col in range(SIDE)]
else:
    # Nearest neighbours of the face-centred cubic lattice of cube side a are a / sqrt(2) apart.
    a = math.sqrt(2)
    basis = [(0, 0, 0), (0.5, 0.5, 0), (0.5, 0, 0.5), (0, 0.5, 0.5)]
    centres = [[a * (i + b[0]), a * (j + b[1]), a * (k + b[2])]
               for i in range(SIDE) for j in range(SIDE) for k in range(SIDE) for b in basis]
print(json.dumps({
    "name": "stress-jam-doubling" + ("" if DIM == 2 else "-3d"),
    "dimension": DIM,
    "time": {"dt": 0.05, "t_end": 0.1},
    "grains": [
        {"position": c, "radius": 0.5,
         "growth": {"birth_time": 0.05, "mature_time": 0.0, "max_radius": 1.0}}
        for c in centres
    ],
    "relaxation": {"solver": "interior_point" if DIM == 2 else "apgd", "tolerance": 5e-7,
                   "max_iterations": 100000},
}, indent=1))
