#!/usr/bin/env python3
"""Consolidate (into the specimen cache) the standard direct-shear specimen under the
given normal stresses, as the shipped plan's shear block does at every secant point (its
``common_seed``): the block's settings, the plan's ``[fixed]`` values and the calibrated
values of the blocks it uses (``use_calibrated``), read from a campaign folder's
``partial_preset.toml``. The shear block's secant points differ only in the bonds, made
after consolidation, so every point shears these four consolidated specimens; one
process per normal stress consolidates them side by side (a campaign run consolidates
them one after another). Prints one JSON line per normal stress.

    NUMBA_NUM_THREADS=1 .venv/bin/python benchmarks/direct_shear_standard_consolidate.py \\
        campaigns/broccoli-standard 50 100 &
    NUMBA_NUM_THREADS=1 .venv/bin/python benchmarks/direct_shear_standard_consolidate.py \\
        campaigns/broccoli-standard 150 200

The specimen itself is built first if missing (``direct_shear_standard_specimen.py``
builds it alone; the cache's lock makes a second process wait for the first's build).
"""
import argparse
import json
import os
import time
import tomllib
from pathlib import Path

from plugdem.build.cache import cached, specimen_key
from plugdem.calibration import load_plan
from plugdem.calibration.plan import example_plans
from plugdem.experiments.base import get_experiment
from plugdem.experiments.slide import run_preset
from plugdem.runner import derive_seed

ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
ap.add_argument("campaign", type=Path, help="campaign folder with partial_preset.toml")
ap.add_argument("stresses", type=float, nargs="+", help="normal stresses (kPa)")
args = ap.parse_args()

plan = load_plan(example_plans()["broccoli"])
block = plan.block("shear")
table = tomllib.loads((args.campaign / "partial_preset.toml").read_text())["calibration"]
missing = [b for b in block.use_calibrated if b not in table["blocks_done"]]
if missing:
    raise SystemExit(f"{args.campaign}: the shear block uses {missing}, not calibrated yet")
params = dict(plan.fixed)
params.update({p: v["value"] for p, v in table["parameters"].items()
               if v["block"] in block.use_calibrated})
params.update(block.fixed)
seed = derive_seed(plan.seed, "shear", "secant", "common")
E = get_experiment("direct_shear")(threads=1, progress=False, **block.settings)
base, pre = run_preset(E.preset, params)
for sigma in args.stresses:
    t = time.perf_counter()
    settings = E.consolidation_settings(base, pre, sigma)
    sim, info, hit = cached("direct-shear-consolidated", settings, seed,
                            lambda s=sigma: E._consolidate(base, pre, seed, s, None))
    print(json.dumps({
        "case": "standard direct-shear specimen consolidated, the plan's shear block",
        "normal_stress_kpa": sigma, "seed": seed, "from_cache": hit,
        "key": specimen_key("direct-shear-consolidated", settings, seed),
        "wall_s": round(time.perf_counter() - t, 1),
        "specimen_build_wall_s": info.get("specimen_build_wall_s"),
        "consolidation": {k: v for k, v in info.get("consolidation", {}).items()
                          if isinstance(v, (int, float, str, bool))},
        "particles_lost": info.get("particles_lost"),
        "load_average": os.getloadavg()}), flush=True)
