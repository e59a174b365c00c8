"""plugdem's half of the lifting-cylinder comparison with LIGGGHTS (docs/experiments/repose.md §7).

    NUMBA_NUM_THREADS=1 .venv/bin/python benchmarks/repose_side_by_side_plugdem.py cdt 0.5
    NUMBA_NUM_THREADS=1 .venv/bin/python benchmarks/repose_side_by_side_plugdem.py edem 0.5

Arguments: the rolling model (``cdt`` or ``edem`` for plugdem's EDEM standard default),
the longest rest after the lift (simulated s), optionally the number of spheres (10000).
The same geometry and substrate as `benchmarks/liggghts/run_liggghts_lifting_cylinder.py`
(tube radius 15 mm, lift 0.05 m/s). Prints one JSON line: angle, spread, height, wall time,
the rest report and the angle per sector.
"""

from __future__ import annotations

import json
import sys
import time

import plugdem  # noqa: F401 - sets the threading layer before numba loads
from plugdem.experiments.repose import Repose


def main() -> int:
    model = None if sys.argv[1] == "edem" else sys.argv[1]
    rest = float(sys.argv[2]) if len(sys.argv) > 2 else 0.5
    n = int(sys.argv[3]) if len(sys.argv) > 3 else 10000
    t0 = time.perf_counter()
    exp = Repose(method="lifting_cylinder", n_particles=n, cylinder_radius=0.015,
                 lift_speed=0.05, rolling_model=model, max_rest_time_s=rest,
                 rest_ke_ratio=1e-6)
    res = exp.run({}, seed=0)
    out = {"model": sys.argv[1], "n": n, "angle_deg": res["angle_of_repose_deg"],
           "sd_deg": res["angle_of_repose_sd_deg"], "height_mm": res["pile_height_mm"],
           "wall_s": time.perf_counter() - t0,
           "prep_cached": res.info["prep"].get("from_cache"), "rest": res.info["rest"],
           "test_time_s": res.info["test_time_s"], "lost": res.info["particles_lost_off_tray"],
           "sectors": res.info["sector_angles_deg"]}
    print(json.dumps(out, default=str))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
