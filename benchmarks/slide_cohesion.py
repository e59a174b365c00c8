#!/usr/bin/env python3
"""One unbonded slide with JKR cohesion on the substrate (docs/experiments/slide.md §8a).

    NUMBA_NUM_THREADS=1 .venv/bin/python benchmarks/slide_cohesion.py NAME GAMMA \
        [L W H RATE [bonded]]
    # the standard bed at the preset's gamma: 40 x 40 x 10 mm, 5 deg/s (41 min on one thread)
    NUMBA_NUM_THREADS=1 .venv/bin/python benchmarks/slide_cohesion.py std 0.0007 40 40 10 5
    # the small bed of the sweep: 20 x 20 x 6 mm, 10 deg/s (4 min)
    NUMBA_NUM_THREADS=1 .venv/bin/python benchmarks/slide_cohesion.py small 0.0015

GAMMA (J/m²) is ``interactions.substrate-substrate.surface_energy`` for the run (0: none);
the bed is made of the study's sizes (``particle_scale`` 1) and is unbonded unless the
last argument is ``bonded``; every other value is the preset's. Prints one JSON line:
the sliding angle, the bed, the run's info and its wall time.
"""

import json
import sys
import time

from plugdem.experiments.slide import Slide

name, gamma = sys.argv[1], float(sys.argv[2])
L, W, H, rate = (float(x) for x in (sys.argv[3:7] if len(sys.argv) > 6 else (20, 20, 6, 10)))
bonded = len(sys.argv) > 7 and sys.argv[7] == "bonded"
t0 = time.perf_counter()
exp = Slide(bed_length_mm=L, bed_width_mm=W, bed_height_mm=H, particle_scale=1.0,
            tilt_rate_deg_s=rate, bonded=bonded, threads=1)
params = {"interactions.substrate-substrate.surface_energy": gamma}
r = exp.run(params, seed=0)
out = {"name": name, "gamma": gamma, "bed_mm": [L, W, H], "tilt_deg_s": rate, "bonded": bonded,
       "sliding_angle_deg": r["sliding_angle_deg"],
       "info": {k: v for k, v in r.info.items() if isinstance(v, int | float | str | bool)},
       "wall_s": time.perf_counter() - t0}
print(json.dumps(out, default=str))
