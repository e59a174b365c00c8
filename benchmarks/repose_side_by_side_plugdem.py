"""plugdem's half of the lifting-cylinder comparison with LIGGGHTS (docs/experiments/repose.md §7).

    NUMBA_NUM_THREADS=1 .venv/bin/python benchmarks/repose_side_by_side_plugdem.py cdt 0.5
    NUMBA_NUM_THREADS=1 .venv/bin/python benchmarks/repose_side_by_side_plugdem.py edem 0.5
    # a cohesive (simplified JKR, as LIGGGHTS `cohesion sjkr`) 5k pile in a 10 mm tube
    NUMBA_NUM_THREADS=1 .venv/bin/python benchmarks/repose_side_by_side_plugdem.py cdt 1.0 5000 \
        --radius 0.010 --cohesion-energy-density 15000 --json benchmarks/results/x.json

Arguments: the rolling model (``cdt`` or ``edem`` for plugdem's EDEM standard default),
the longest rest after the lift (simulated s), optionally the number of spheres (10000).
The same geometry and substrate as `benchmarks/liggghts/run_liggghts_lifting_cylinder.py`
(tube radius ``--radius``, default 15 mm, lift ``--lift-speed``, default 0.05 m/s).
``--cohesion-energy-density K`` (J/m³) sets ``interactions.substrate-substrate.
cohesion_energy_density`` (plugdem's SJKR law, F = k × the area of the circle in which two
spheres intersect) for the run — applied, like every run parameter of the repose test,
when the tube lifts (the cached fill is cohesionless); the substrate–steel pair keeps no
cohesion. ``--no-require-rest`` reports a pile that was not at rest by the longest rest
(``measurement.valid`` false) instead of stopping with ReposeMeasurementError.
Prints one JSON line (and writes it to ``--json``): angle, spread, height, wall time,
steps, the rest report, the angle per sector, the date and the load average before and
after; ``--npz`` also saves the pile (positions, radii).
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import socket
import time

import numpy as np

import plugdem  # noqa: F401 - sets the threading layer before numba loads
from plugdem.experiments.repose import Repose


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("model", choices=("cdt", "edem", "epsd", "none"),
                    help="rolling model (edem: plugdem's EDEM standard default)")
    ap.add_argument("rest", nargs="?", type=float, default=0.5,
                    help="longest rest after the lift, simulated s (default 0.5)")
    ap.add_argument("n", nargs="?", type=int, default=10000, help="spheres (default 10000)")
    ap.add_argument("--radius", type=float, default=0.015, help="tube radius, m (0.015)")
    ap.add_argument("--lift-speed", type=float, default=0.05, help="m/s (0.05)")
    ap.add_argument("--cohesion-energy-density", type=float, default=0.0, metavar="K",
                    help="substrate-substrate SJKR cohesion, J/m^3 (default 0: none)")
    ap.add_argument("--rest-ke-ratio", type=float, default=1e-6)
    ap.add_argument("--no-require-rest", action="store_true")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--json", default=None, help="also write the JSON here")
    ap.add_argument("--npz", default=None, help="save the pile (positions, radii) here")
    args = ap.parse_args()

    model = None if args.model == "edem" else args.model
    params = {}
    if args.cohesion_energy_density > 0:
        params["interactions.substrate-substrate.cohesion_energy_density"] = \
            args.cohesion_energy_density
    load0 = os.getloadavg()
    started = datetime.datetime.now().astimezone().isoformat(timespec="seconds")
    t0 = time.perf_counter()
    exp = Repose(method="lifting_cylinder", n_particles=args.n,
                 cylinder_radius=args.radius, lift_speed=args.lift_speed,
                 rolling_model=model, max_rest_time_s=args.rest,
                 rest_ke_ratio=args.rest_ke_ratio,
                 require_rest=not args.no_require_rest)
    res = exp.run(params, seed=args.seed)
    wall = time.perf_counter() - t0
    out = {"model": args.model, "n": args.n, "cylinder_radius_m": args.radius,
           "lift_speed_m_s": args.lift_speed,
           "cohesion_energy_density_J_m3": args.cohesion_energy_density,
           "params": params,
           "angle_deg": res["angle_of_repose_deg"],
           "sd_deg": res["angle_of_repose_sd_deg"], "height_mm": res["pile_height_mm"],
           "wall_s": wall, "started": started, "host": socket.gethostname(),
           "loadavg_before": load0, "loadavg_after": os.getloadavg(),
           "numba_threads": os.environ.get("NUMBA_NUM_THREADS"),
           "prep_cached": res.info["prep"].get("from_cache"), "prep": res.info["prep"],
           "rest": res.info["rest"], "test_time_s": res.info["test_time_s"],
           "steps_total": res.info["steps"],
           "particles_on_tray": res.info["particles_on_tray"],
           "lost": res.info["particles_lost_off_tray"],
           "measurement": res.info["measurement"],
           "sectors": res.info["sector_angles_deg"]}
    line = json.dumps(out, default=str)
    print(line)
    if args.json:
        with open(args.json, "w") as fh:
            fh.write(json.dumps(out, indent=2, default=str) + "\n")
    if args.npz:
        np.savez_compressed(args.npz, positions=res.curves["positions"],
                            radii=res.curves["radii"], info=line)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
