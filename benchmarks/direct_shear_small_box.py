#!/usr/bin/env python3
"""The quick shear box (Ø 24 × 12 mm) filled with the study's particle sizes
(``particle_scale`` 1), the static branch, Δt 0.1 T_R, the pile's γ 0.003 and the
preset's bonds: a 9-minute look at the standard-size substrate's φ and c
(docs/calibration-study.md §6). One JSON line; the run of 24 Dec is kept in
``records/direct_shear_small_box.jsonl``.

    NUMBA_NUM_THREADS=1 .venv/bin/python benchmarks/direct_shear_small_box.py
"""
import json
import time

from plugdem.experiments.base import get_experiment

E = get_experiment("direct_shear")(quick=True, threads=1, particle_scale=1.0, rolling_stick=True,
                                   dt_rayleigh_fraction=0.1)
t = time.perf_counter()
r = E.run({"interactions.substrate-substrate.surface_energy": 0.003}, seed=0)
info = {k: {kk: vv for kk, vv in v.items() if isinstance(vv, (int, float, str, bool))}
        for k, v in r.info["per_normal_stress"].items()}
print(json.dumps({"case": "quick box, standard sizes, stick, 0.1 T_R, gamma 0.003",
                  "wall_s": round(time.perf_counter() - t, 1), "responses": r.values(),
                  "per_normal_stress": info}), flush=True)
