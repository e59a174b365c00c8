#!/usr/bin/env python3
"""One unbonded slide with JKR cohesion on the substrate (docs/experiments/slide.md §8a).

    NUMBA_NUM_THREADS=1 .venv/bin/python benchmarks/slide_cohesion.py NAME GAMMA \
        [L W H RATE [bonded]] [--set KEY=VALUE ...]
    # the standard bed at the preset's gamma: 40 x 40 x 10 mm, 5 deg/s (41 min on one thread)
    NUMBA_NUM_THREADS=1 .venv/bin/python benchmarks/slide_cohesion.py std 0.0007 40 40 10 5
    # the small bed of the sweep: 20 x 20 x 6 mm, 10 deg/s (4 min)
    NUMBA_NUM_THREADS=1 .venv/bin/python benchmarks/slide_cohesion.py small 0.0015

``--start-angle DEG`` turns the plate to DEG at 30 °/s and holds it 0.1 s before the
tilt (the ``start_angle_deg`` acceleration, slide.md §8c). ``--set KEY=VALUE``
(repeatable) changes any other preset value for the run, e.g.
``--set interactions.substrate-steel.rolling_friction=0.05``.

GAMMA (J/m²) is ``interactions.substrate-substrate.surface_energy`` for the run (0: none);
the bed is made of the study's sizes (``particle_scale`` 1) and is unbonded unless the
last argument is ``bonded``; every other value is the preset's. Prints one JSON line:
the sliding angle, the bed, the run's info and its wall time (the lines of the runs
quoted in docs/experiments/slide.md §8b are kept in ``records/slide_cohesion.jsonl``).
"""

import argparse
import json
import time

from plugdem.experiments.slide import Slide


def _key_value(text: str) -> tuple[str, float]:
    key, sep, value = text.partition("=")
    if not sep:
        raise argparse.ArgumentTypeError(f"--set wants KEY=VALUE, got {text!r}")
    return key, float(value)


ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("name")
ap.add_argument("gamma", type=float, help="substrate-substrate JKR surface energy, J/m^2")
ap.add_argument("bed", nargs="*", help="L W H RATE (mm, mm, mm, deg/s) [bonded]; "
                "default the small bed 20 20 6 10")
ap.add_argument("--start-angle", type=float, default=0.0, metavar="DEG",
                help="turn the plate to DEG at 30 deg/s and hold 0.1 s before the tilt "
                "(start_angle_deg; 0: tilt from the horizontal)")
ap.add_argument("--set", dest="extra", type=_key_value, action="append", default=[],
                metavar="KEY=VALUE", help="any other preset value for the run (repeatable)")
args = ap.parse_args()
name, gamma, extra = args.name, args.gamma, dict(args.extra)
bonded = args.bed[4:5] == ["bonded"]
if len(args.bed) not in (0, 4, 5) or (len(args.bed) == 5 and not bonded):
    ap.error(f"bed: give L W H RATE [bonded], got {args.bed}")
L, W, H, rate = (float(x) for x in (args.bed[:4] or (20, 20, 6, 10)))
t0 = time.perf_counter()
exp = Slide(bed_length_mm=L, bed_width_mm=W, bed_height_mm=H, particle_scale=1.0,
            tilt_rate_deg_s=rate, bonded=bonded, start_angle_deg=args.start_angle, threads=1)
params = {"interactions.substrate-substrate.surface_energy": gamma, **extra}
r = exp.run(params, seed=0)
out = {"name": name, "gamma": gamma, "bed_mm": [L, W, H], "tilt_deg_s": rate, "bonded": bonded,
       "start_angle_deg": args.start_angle,
       "set": extra,
       "sliding_angle_deg": r["sliding_angle_deg"],
       "info": {k: v for k, v in r.info.items() if isinstance(v, int | float | str | bool)},
       "wall_s": time.perf_counter() - t0}
print(json.dumps(out, default=str))
