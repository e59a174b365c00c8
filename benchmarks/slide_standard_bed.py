#!/usr/bin/env python3
"""Build (into the specimen cache) the standard sliding bed that the shipped plan's slide
block tilts at every secant point (its ``common_seed``): 40 × 40 × 10 mm, the study's
sizes, the block's settings. One JSON line: wall time, spheres, the fill's record.

    NUMBA_NUM_THREADS=1 .venv/bin/python benchmarks/slide_standard_bed.py
"""
import json
import os
import time

from plugdem.build.cache import cache_root, cached
from plugdem.calibration import load_plan
from plugdem.calibration.plan import example_plans
from plugdem.experiments.base import get_experiment
from plugdem.experiments.slide import run_preset
from plugdem.runner import derive_seed

plan = load_plan(example_plans()["broccoli"])
block = plan.block("slide")
seed = derive_seed(plan.seed, "slide", "secant", "common")
E = get_experiment("slide")(threads=1, **block.settings)
base, pre = run_preset(E.preset, dict(plan.fixed))
t = time.perf_counter()
sim, info, hit = cached("slide-bed", E.specimen_settings(base, pre), seed,
                        lambda: E._build(base, pre, seed))
print(json.dumps({
    "case": "standard sliding bed, the plan's slide block, common seed", "seed": seed,
    "from_cache": hit, "wall_s": round(time.perf_counter() - t, 1),
    "spheres": len(sim.particles.radii),
    "build": {k: v for k, v in info.items() if isinstance(v, (int, float, str, bool))},
    "cache": str(cache_root()), "load_average": os.getloadavg()}), flush=True)
