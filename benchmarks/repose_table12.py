#!/usr/bin/env python3
"""The study's Table 12 design, point by point, with plugdem's standard funnel pile.

    NUMBA_NUM_THREADS=1 .venv/bin/python benchmarks/repose_table12.py corners centre
    NUMBA_NUM_THREADS=1 .venv/bin/python benchmarks/repose_table12.py optimum --gamma 0.003
    .venv/bin/python benchmarks/repose_table12.py --table      # print what is recorded

Points: ``corners`` (the 8 factorial points, coded ±1), ``centre`` (0, 0, 0), ``optimum``
(the study's (0.25, 0.85, 0.14)), or ``run:N`` (run N of Table 12, corrected run 20).
Coded levels are decoded with ±1 = the ends of the plan's ranges (Table 6's, rolling
friction widened to 0.02–0.20 as in ``data/plans/broccoli.toml``): restitution 0.15–0.55,
static friction 0.20–1.16, rolling friction 0.02–0.20. The study does not print its
decoding; this one puts its optimum at coded (−0.50, 0.35, 0.33), where Eq. (2) predicts
45.22° — the study's target 45.19° — which is how it was chosen.

Each finished point is appended as one JSON line to
``benchmarks/records/repose_table12.jsonl`` (committed: a campaign that cannot finish
in one session resumes from it; a point already measured with the same settings is
skipped, a refused one is run again). A record holds the parameters, the coded point,
Eq. (2)'s prediction, the study's simulated angle at that point (Table 12), plugdem's
angle ± sector spread, the pile height, whether it was at rest, the wall time, load
average and commit. A pile the
test refuses (``ReposeMeasurementError``: clogged, not at rest, no cone) is recorded
with its reason and no angle.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import subprocess
import time
from pathlib import Path

import plugdem  # noqa: F401 - sets the threading layer before numba loads
from plugdem.doe.paper import repose_ccd
from plugdem.experiments.repose import Repose, ReposeMeasurementError

RECORDS = Path(__file__).parent / "records" / "repose_table12.jsonl"
PAIR = "interactions.substrate-substrate"
RANGES = {"restitution": (0.15, 0.55), "static_friction": (0.20, 1.16),
          "rolling_friction": (0.02, 0.20)}
OPTIMUM = {"restitution": 0.25, "static_friction": 0.85, "rolling_friction": 0.14}


def eq2(x1: float, x2: float, x3: float) -> float:
    """The study's Eq. (2): angle of repose (deg) at a coded point."""
    return (43.85 - 0.21 * x1 + 2.02 * x2 + 2.87 * x3 - 0.42 * x1 * x2 + 1.23 * x1 * x3
            + 0.93 * x2 * x3 - 0.64 * x1**2 - 1.09 * x2**2 - 0.81 * x3**2)


def decode(coded: tuple[float, float, float]) -> dict[str, float]:
    return {k: round(0.5 * (lo + hi) + 0.5 * (hi - lo) * c, 6)
            for (k, (lo, hi)), c in zip(RANGES.items(), coded, strict=True)}


def encode(values: dict[str, float]) -> tuple[float, ...]:
    return tuple((values[k] - 0.5 * (lo + hi)) / (0.5 * (hi - lo)) for k, (lo, hi) in
                 RANGES.items())


def points(names: list[str]) -> list[tuple[str, tuple[float, ...], float | None]]:
    """(label, coded point, the study's simulated angle there or None)."""
    t12 = repose_ccd(corrected=True)
    rows = [(int(r.run), (r.X1_restitution, r.X2_static_friction, r.X3_rolling_friction),
             float(r.angle_of_repose_deg)) for r in t12.itertuples()]
    out = []
    for name in names:
        if name == "corners":
            out += [(f"run {n}", c, a) for n, c, a in rows
                    if all(abs(abs(v) - 1) < 1e-9 for v in c)]
        elif name == "centre":
            centre = [a for n, c, a in rows if all(v == 0 for v in c)]
            out.append(("centre", (0.0, 0.0, 0.0), sum(centre) / len(centre)))
        elif name == "optimum":
            out.append(("optimum", encode(OPTIMUM), 44.08))
        elif name.startswith("run:"):
            n = int(name[4:])
            out += [(f"run {m}", c, a) for m, c, a in rows if m == n]
        else:
            raise SystemExit(f"unknown point {name!r}: corners, centre, optimum, run:N")
    return out


def _commit() -> str:
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True,
                              text=True, cwd=Path(__file__).parent, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def _recorded() -> list[dict]:
    if not RECORDS.exists():
        return []
    return [json.loads(line) for line in RECORDS.read_text().splitlines() if line.strip()]


def _table() -> None:
    recs = _recorded()
    print(f"{'point':10} {'config':40} {'e':>5} {'mu_s':>5} {'mu_r':>5} {'Eq.2':>6} "
          f"{'study':>6} {'plugdem':>16} {'h mm':>5} {'wall':>7}")
    for r in recs:
        p = r["params_substrate"]
        ang = (f"{r['angle_deg']:.2f} ± {r['sd_deg']:.2f}" if r.get("angle_deg") is not None
               else "refused")
        study = f"{r['study_deg']:.2f}" if r.get("study_deg") is not None else "-"
        h = f"{r['height_mm']:.1f}" if r.get("height_mm") is not None else "-"
        print(f"{r['point']:10} {r['config']:40} {p['restitution']:5.2f} "
              f"{p['static_friction']:5.2f} {p['rolling_friction']:5.2f} {r['eq2_deg']:6.2f} "
              f"{study:>6} {ang:>16} {h:>5} {r['wall_s'] / 60:6.1f}m")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("points", nargs="*", default=[])
    ap.add_argument("--gamma", type=float, default=0.0,
                    help="substrate-substrate JKR surface energy, J/m^2 (default 0; "
                         "given to every run, whatever the preset's)")
    ap.add_argument("--quick", action="store_true", help="the quick pile (code check only)")
    ap.add_argument("--table", action="store_true", help="print the recorded points")
    args = ap.parse_args()
    if args.table:
        _table()
        return 0
    drop_mm = Repose(quick=args.quick).geometry["drop_height"] * 1e3
    config = (f"{'quick' if args.quick else 'standard'} funnel (drop {drop_mm:g} mm), "
              f"gamma={args.gamma:g}")
    done = {(r["point"], r["config"]) for r in _recorded() if r.get("angle_deg") is not None}
    for label, coded, study in points(args.points):
        if (label, config) in done:
            print(f"{label} ({config}): recorded, skipped")
            continue
        sub = decode(coded) if label != "optimum" else dict(OPTIMUM)
        params = {f"{PAIR}.{k}": v for k, v in sub.items()}
        params[f"{PAIR}.surface_energy"] = args.gamma  # explicit: the preset carries one
        load0 = os.getloadavg()
        started = datetime.datetime.now().astimezone().isoformat(timespec="seconds")
        t0 = time.perf_counter()
        rec = {"point": label, "config": config, "coded": [round(c, 4) for c in coded],
               "params_substrate": sub, "gamma_J_m2": args.gamma,
               "eq2_deg": round(eq2(*coded), 3), "study_deg": study, "started": started,
               "commit": _commit(), "numba_threads": os.environ.get("NUMBA_NUM_THREADS")}
        try:
            res = Repose(quick=args.quick).run(params, seed=0)
            rec.update(angle_deg=res["angle_of_repose_deg"], sd_deg=res["angle_of_repose_sd_deg"],
                       height_mm=res["pile_height_mm"], rest=res.info["rest"],
                       measurement=res.info["measurement"],
                       sectors=res.info["sector_angles_deg"],
                       on_tray=res.info["particles_on_tray"],
                       substrate_model=res.info.get("substrate_model"))
        except ReposeMeasurementError as exc:
            rec.update(angle_deg=None, refused=str(exc))
        rec.update(wall_s=round(time.perf_counter() - t0, 1), loadavg_before=load0,
                   loadavg_after=os.getloadavg())
        RECORDS.parent.mkdir(parents=True, exist_ok=True)
        with RECORDS.open("a") as fh:
            fh.write(json.dumps(rec, default=str) + "\n")
        print(json.dumps(rec, default=str), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
