"""plugdem's lifting-cylinder pile started from LIGGGHTS's filled column (a diagnostic).

    NUMBA_NUM_THREADS=1 .venv/bin/python benchmarks/repose_plugdem_from_liggghts_column.py \
        benchmarks/results/liggghts_lc_5k_r10_k15000.npz --cohesion-energy-density 15000 \
        --rest 0.16 --json benchmarks/results/plugdem_from_liggghts_column_k15000.json

Separates the two halves of a side-by-side difference (docs/liggghts.md, "Cohesive pile"):
the filled column each code makes, and what each code does with a column. plugdem's
repose test (`Repose(method="lifting_cylinder")`, the same options as
`repose_side_by_side_plugdem.py`) is run with its filled tube replaced by the column
that `benchmarks/liggghts/run_liggghts_lifting_cylinder.py` saved (``column_positions``,
``column_radii``: the spheres at rest in the tube just before the lift; the tube radius
must be the same). The column is put into plugdem's tube at rest, without contact history,
and settled for ``--settle`` s with the preset's (fill) interactions; then the run's
interactions (``cdt`` rolling, ``--cohesion-energy-density`` on substrate–substrate) are
set, the tube is lifted and the pile measured exactly as in the repose test. Prints one
JSON line (and ``--json``).

``--friction-bound total --history-rotation project --no-rolling-limit`` switch plugdem's
global contact options (``plugdem.ContactOptions``) to LIGGGHTS's algorithms: the Coulomb
limit μ|F_ne + F_damp| (LIGGGHTS 3.8 ``tangential history``; with cohesion plugdem's
``total`` bound also holds the cohesive force, i.e. LIGGGHTS's ``tangential_reduce on``,
not its default), the plain projection of the tangential history, and a ``cdt`` torque
that may reverse a spin within a step.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import time

import numpy as np

import plugdem  # noqa: F401 - sets the threading layer before numba loads
from plugdem.experiments.repose import Repose
from plugdem.materials import ContactOptions
from plugdem.presets import apply_params, load_preset


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("liggghts_npz", help="output of run_liggghts_lifting_cylinder.py")
    ap.add_argument("--model", default="cdt", choices=("cdt", "edem", "epsd", "none"))
    ap.add_argument("--cohesion-energy-density", type=float, default=0.0, metavar="K")
    ap.add_argument("--rest", type=float, default=0.5, help="longest rest, simulated s")
    ap.add_argument("--settle", type=float, default=0.02,
                    help="settling of the transplanted column before the lift, s (0.02)")
    ap.add_argument("--lift-speed", type=float, default=0.05)
    ap.add_argument("--friction-bound", choices=("elastic", "total"), default="elastic")
    ap.add_argument("--history-rotation", choices=("project_keep_norm", "project"),
                    default="project_keep_norm")
    ap.add_argument("--no-rolling-limit", action="store_true",
                    help="rolling_limit_reversal off (as LIGGGHTS's cdt)")
    ap.add_argument("--json", default=None)
    args = ap.parse_args()

    with np.load(args.liggghts_npz) as z:
        cpos = np.array(z["column_positions"])
        crad = np.array(z["column_radii"])
        radius = float(z["cylinder_radius"])
    params = {}
    if args.cohesion_energy_density > 0:
        params["interactions.substrate-substrate.cohesion_energy_density"] = \
            args.cohesion_energy_density
    model = None if args.model == "edem" else args.model
    exp = Repose(method="lifting_cylinder", n_particles=len(crad), cylinder_radius=radius,
                 lift_speed=args.lift_speed, rolling_model=model, max_rest_time_s=args.rest,
                 rest_ke_ratio=1e-6, require_rest=False)
    load0 = os.getloadavg()
    started = datetime.datetime.now().astimezone().isoformat(timespec="seconds")
    t0 = time.perf_counter()
    pre = apply_params(load_preset(exp.preset) if isinstance(exp.preset, str) else exp.preset,
                       params)
    sim, info = exp._prepare(0, pre)  # plugdem's own filled tube (cached): its walls, set-up
    sim.options = ContactOptions(**{**sim.options.model_dump(),
                                    "friction_bound": args.friction_bound,
                                    "history_rotation": args.history_rotation,
                                    "rolling_limit_reversal": not args.no_rolling_limit})
    own_top = float((sim.particles.positions[:, 2] + sim.particles.radii).max())
    sim.remove_particles(sim.particles.ids)
    sim.removed_ids.clear()
    sim.add_particles(cpos, crad, material="substrate")
    s0 = sim.step_count
    sim.run(duration=args.settle)
    ke_after_settle = sim.kinetic_energy()
    info = {**info, "column": "liggghts", "plugdem_own_column_top_m": own_top,
            "liggghts_column_top_m": float((cpos[:, 2] + crad).max()),
            "settle_s": args.settle, "settle_steps": sim.step_count - s0,
            "ke_after_settle_J": ke_after_settle}
    exp._prepare = lambda seed, run_preset=None: (sim, info)
    res = exp.run(params, seed=0)
    out = {"source": args.liggghts_npz, "model": args.model, "n": len(crad),
           "cylinder_radius_m": radius,
           "cohesion_energy_density_J_m3": args.cohesion_energy_density,
           "contact_options": sim.options.model_dump(),
           "angle_deg": res["angle_of_repose_deg"], "sd_deg": res["angle_of_repose_sd_deg"],
           "height_mm": res["pile_height_mm"], "wall_s": time.perf_counter() - t0,
           "started": started, "loadavg_before": load0, "loadavg_after": os.getloadavg(),
           "numba_threads": os.environ.get("NUMBA_NUM_THREADS"), "prep": info,
           "rest": res.info["rest"], "test_time_s": res.info["test_time_s"],
           "steps_total": res.info["steps"], "particles_on_tray": res.info["particles_on_tray"],
           "lost": res.info["particles_lost_off_tray"], "measurement": res.info["measurement"],
           "sectors": res.info["sector_angles_deg"]}
    print(json.dumps(out, default=str))
    if args.json:
        with open(args.json, "w") as fh:
            fh.write(json.dumps(out, indent=2, default=str) + "\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
