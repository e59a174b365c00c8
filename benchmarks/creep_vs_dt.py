#!/usr/bin/env python3
"""Does the filled column's slow creep depend on the time step? (issue 17, 24 Dec 2026)

    NUMBA_NUM_THREADS=1 python benchmarks/creep_vs_dt.py 1.0   # Δt as chosen by the engine
    NUMBA_NUM_THREADS=1 python benchmarks/creep_vs_dt.py 0.5   # Δt / 2
    NUMBA_NUM_THREADS=1 python benchmarks/creep_vs_dt.py 1.0 epsd   # one switch changed

Variants (second argument): ``noreversal`` (ContactOptions(rolling_limit_reversal=False)),
``stick`` (ContactOptions(rolling_stick=True)),
``project`` (history_rotation="project"), ``epsd`` or ``cdt`` (that rolling model on
substrate–substrate and substrate–steel).

Builds (or loads from the specimen cache) the lifting-cylinder fill of
``benchmarks/repose_side_by_side_plugdem.py --n 5000 --radius 0.010``: 5,000 substrate
spheres of the broccoli preset settled for 2 s in a 10 mm meshed steel tube. Then runs it
0.4 s more with the time step × FACTOR and prints, every 0.05 s, the kinetic-energy ratio
and how far the column has sunk (mean over all spheres and over the top 10 %). A
physical creep would not depend on Δt; a numerical one shrinks with it.
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np

from plugdem.build.settle import energy_scale
from plugdem.experiments.repose import Repose
from plugdem.materials import ContactOptions

PAIRS = (("substrate", "substrate"), ("substrate", "steel"))


def _vary(sim, variant: str) -> None:
    if variant == "noreversal":
        sim.options = ContactOptions(rolling_limit_reversal=False)
    elif variant == "stick":
        sim.options = ContactOptions(rolling_stick=True)
    elif variant == "project":
        sim.options = ContactOptions(history_rotation="project")
    elif variant in ("epsd", "cdt"):
        for pair in PAIRS:
            inter = sim.interactions.get(pair) or sim.interactions[pair[::-1]]
            sim.set_interaction(pair, inter.model_copy(update={"rolling_model": variant}))
    elif variant != "base":
        raise SystemExit(f"unknown variant {variant!r}: "
                         "base, noreversal, stick, project, epsd, cdt")


def main(argv: list[str]) -> int:
    factor = float(argv[0]) if argv else 1.0
    variant = argv[1] if len(argv) > 1 else "base"
    exp = Repose(method="lifting_cylinder", n_particles=5000, cylinder_radius=0.010,
                 lift_speed=0.05)
    sim, _ = exp._prepare(0)
    if factor != 1.0:
        sim._set_dt(sim.dt * factor)
    _vary(sim, variant)
    scale = energy_scale(sim)
    p = sim.particles
    z0 = p.positions[:, 2].copy()
    top = z0 > np.quantile(z0, 0.9)
    t_start, w0 = sim.time, time.perf_counter()
    for _ in range(8):
        sim.run(duration=0.05)
        dz = p.positions[:, 2] - z0
        print(json.dumps({"t_s": round(sim.time - t_start, 3),
                          "ke_ratio": sim.kinetic_energy() / scale,
                          "mean_sink_um": float(-dz.mean() * 1e6),
                          "top_sink_um": float(-dz[top].mean() * 1e6)}), flush=True)
    print(json.dumps({"dt_factor": factor, "variant": variant, "dt_s": sim.dt,
                      "wall_s": time.perf_counter() - w0}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
