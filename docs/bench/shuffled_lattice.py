"""A scenario of 448 x 448 = 200 704 touching discs on a jittered hexagonal lattice, listed in a
random order (seeded), relaxed by Jacobi for one step: what the kernel order is worth in a run.

    python3 docs/bench/shuffled_lattice.py > /tmp/shuffled.json
    cargo run --release -- run /tmp/shuffled.json --out /tmp/shuffled --force

(docs/performance.md, "The simulation's grain order").
"""
import json
import random

random.seed(7)
SIDE = 448
points = []
for row in range(SIDE):
    for col in range(SIDE):
        x = col * 1.0 + (0.5 if row % 2 else 0.0) + random.uniform(-0.02, 0.02)
        y = row * 0.8660254 + random.uniform(-0.02, 0.02)
        points.append([round(x, 6), round(y, 6)])
random.shuffle(points)
print(json.dumps({
    "name": "shuffled_lattice_200k",
    "dimension": 2,
    "time": {"dt": 0.01, "t_end": 0.01},
    "grains": [{"position": p, "radius": 0.5} for p in points],
    "relaxation": {"solver": "jacobi", "factor": 0.5, "tolerance": 1e-6,
                   "max_iterations": 100000},
    "contacts": {"detection": "grid"},
    "output": {"dir": "out/shuffled_lattice_200k", "every": 1},
}))
