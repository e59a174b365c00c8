"""The lifting-cylinder pile of ~20k substrate spheres in plugdem and in LIGGGHTS 3.8.

    .venv/bin/python benchmarks/repose_vs_liggghts.py [--n 20000] [--json OUT.json]
        [--liggghts-npz benchmarks/results/liggghts_lc_20k.npz] [--skip-liggghts] [--np 1]

plugdem uses all numba threads; NUMBA_NUM_THREADS=1 in the environment runs it on one
core, as LIGGGHTS with --np 1.

Same geometry (tube radius 15 mm on a steel floor, lifted at 0.05 m/s), same substrate
parameters (the study's calibrated e/μs/μr), same measurement
(`plugdem.experiments.pile.measure_repose_angle`) applied to both particle sets:

* LIGGGHTS `hertz tangential history rolling_friction cdt` (its pile from
  `benchmarks/liggghts/run_liggghts_lifting_cylinder.py`, run here unless an npz is given);
* plugdem with its `cdt` rolling model;
* plugdem with its default, EDEM standard rolling friction.

Prints the three angles and the run times.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=20000)
    ap.add_argument("--liggghts-npz", default=None)
    ap.add_argument("--skip-liggghts", action="store_true")
    ap.add_argument("--json", default=None)
    ap.add_argument("--np", type=int, default=1, help="LIGGGHTS MPI processes (default 1; "
                    "on a shared 2-core machine two busy-polling MPI ranks slow it down)")
    args = ap.parse_args()

    from plugdem.experiments.pile import measure_repose_angle
    from plugdem.experiments.repose import Repose

    out: dict = {"n": args.n}
    if not args.skip_liggghts:
        npz = args.liggghts_npz
        if npz is None:
            npz = str(HERE / "results" / f"liggghts_lc_{args.n}.npz")
            t0 = time.perf_counter()
            subprocess.run([sys.executable, str(HERE / "liggghts" /
                                                "run_liggghts_lifting_cylinder.py"),
                            "--out", npz, "--n", str(args.n), "--np", str(args.np)],
                           check=True)
            out["liggghts_wall_s"] = time.perf_counter() - t0
        with np.load(npz) as z:
            a = measure_repose_angle(z["positions"], z["radii"], center_xy=(0.0, 0.0))
        out["liggghts_cdt_deg"] = a.angle_deg
        out["liggghts_cdt_sd_deg"] = a.std_deg
        if "info" in np.load(npz).files:
            info = json.loads(str(np.load(npz)["info"]))
            out["liggghts_info"] = {k: info[k] for k in info if "time" in k or "steps" in k}
    for label, model in (("plugdem_cdt", "cdt"), ("plugdem_edem_standard", None)):
        exp = Repose(method="lifting_cylinder", n_particles=args.n, cylinder_radius=0.015,
                     lift_speed=0.05, rolling_model=model, progress=True)
        t0 = time.perf_counter()
        res = exp.run({}, seed=0)
        out[f"{label}_deg"] = res["angle_of_repose_deg"]
        out[f"{label}_sd_deg"] = res["angle_of_repose_sd_deg"]
        out[f"{label}_wall_s"] = time.perf_counter() - t0
        out[f"{label}_prep_cached"] = res.info["prep"].get("from_cache")
    for k, v in out.items():
        print(f"{k:32s} {v}")
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2, default=str))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
