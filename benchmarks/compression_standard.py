"""One standard compression run (the study-faithful composite) and its record.

The driver of the measurements in docs/experiments/compression.md §8 and
docs/calibration-study.md: the root's inertia scaling, the platen speed and a one-factor
screening, each a run of ``Compression(quick=False, ...)`` on one thread, seed 0.
Prints one JSON line (responses, Δt, steps, wall time, the force at 1..8 mm) and
appends it to ``--record`` (default benchmarks/records/compression_standard.jsonl).

    NUMBA_NUM_THREADS=1 python benchmarks/compression_standard.py base --speed 0.1
    python benchmarks/compression_standard.py unscaled --speed 0.1 --scale 1
    python benchmarks/compression_standard.py strength-half --speed 0.1 \\
        --set bonds.substrate-substrate.critical_normal_stress=13.08e3 \\
        --set bonds.substrate-substrate.critical_shear_stress=5.795e3
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from plugdem.experiments.base import get_experiment

RECORD = Path(__file__).parent / "records" / "compression_standard.jsonl"


def _scale(text: str) -> float | str:
    return text if text == "auto" else float(text)


def _param(text: str) -> tuple[str, float]:
    key, sep, value = text.partition("=")
    if not sep or not key:
        raise argparse.ArgumentTypeError(f"--set wants KEY=VALUE, got {text!r}")
    try:
        return key, float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"--set {key}: {value!r} is not a number") from None


def main(argv=None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("name", help="the record's name")
    ap.add_argument("--speed", type=float, default=None, help="platen speed, m/s "
                    "(default: the standard 0.01)")
    ap.add_argument("--scale", type=_scale, default="auto", help="root_inertia_scale: "
                    "'auto' (default) or a factor >= 1")
    ap.add_argument("--dt-fraction", type=float, default=0.5,
                    help="root_inertia_dt_fraction for 'auto' (default 0.5)")
    ap.add_argument("--set", dest="params", type=_param, action="append", default=[],
                    help="a parameter, dotted preset path or Table 16 name (repeatable)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--out", default=None, help="folder for the Result and plots")
    ap.add_argument("--record", default=str(RECORD), help="JSON-lines file to append to")
    a = ap.parse_args(argv)
    params = dict(a.params)
    exp = get_experiment("compression")(
        quick=False, platen_speed_m_s=a.speed, root_inertia_scale=a.scale,
        root_inertia_dt_fraction=a.dt_fraction, threads=1, out_dir=a.out,
        plots=a.out is not None)
    t0 = time.perf_counter()
    res = exp.run(params, seed=a.seed)
    wall = time.perf_counter() - t0
    if a.out:
        res.save(a.out)
    d, f = res.curves["displacement_mm"], res.curves["force_n"]
    rec = {"name": a.name, "speed_m_s": exp.platen_speed_m_s, "params": params,
           "seed": a.seed, "wall_s": round(wall, 1), "responses": res.values(),
           "inertia": res.info["inertia"], "steps": res.info["steps"],
           "particles": res.info["particles"], "bonds_initial": res.info["bonds_initial"],
           "bonds_broken": res.info["bonds_broken"], "peak_force_n": res.info["peak_force_n"],
           "F_at_mm": {str(x): round(float(np.interp(x, d, f)), 4) for x in range(1, 9)}}
    print(json.dumps(rec), flush=True)
    Path(a.record).parent.mkdir(parents=True, exist_ok=True)
    with open(a.record, "a") as fh:
        fh.write(json.dumps(rec) + "\n")
    return rec


if __name__ == "__main__":
    main()
