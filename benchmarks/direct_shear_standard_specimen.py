#!/usr/bin/env python3
"""Build (into the specimen cache) the standard direct-shear specimen that the shipped
plan's shear block shears at every secant point (its ``common_seed``): the study's box
(Ø 61.8 × 20 mm) and particle sizes, the block's settings. Prints one JSON line: the
wall time, the sphere count and what the fill and the preparation hold took.

    NUMBA_NUM_THREADS=1 .venv/bin/python benchmarks/direct_shear_standard_specimen.py

With ``PLUGDEM_CACHE=DIR`` the specimen lands in ``DIR/specimens`` (a campaign resumed
with the same ``PLUGDEM_CACHE`` finds it there).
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
block = plan.block("shear")
seed = derive_seed(plan.seed, "shear", "secant", "common")
E = get_experiment("direct_shear")(threads=1, progress=True, **block.settings)
base, pre = run_preset(E.preset, dict(plan.fixed))
t = time.perf_counter()
sim, info, hit = cached("direct-shear", E.specimen_settings(base, pre), seed,
                        lambda: E._build(base, pre, seed))
hold = info.get("preparation_hold", {})
print(json.dumps({
    "case": "standard direct-shear specimen, the plan's shear block, common seed",
    "seed": seed, "from_cache": hit, "wall_s": round(time.perf_counter() - t, 1),
    "spheres": len(sim.particles.radii),
    "dt_s": info.get("dt_s"), "fill": {k: v for k, v in info.get("fill", {}).items()
                                       if isinstance(v, (int, float, str, bool))},
    "preparation_hold": {k: v for k, v in hold.items() if isinstance(v, (int, float, str, bool))},
    "cache": str(cache_root()), "load_average": os.getloadavg()}), flush=True)
