"""plugdem and LIGGGHTS 3.8 on the same settled 20k `pack` bed, side by side, in one run.

    .venv/bin/python benchmarks/bench_vs_liggghts.py [--steps 5000] [--repeats 3]
        [--particles 20000] [--json OUT.json]

1. builds (or loads from the cache) plugdem's settled pack and writes it as the npz that
   `benchmarks/liggghts/run_liggghts_pack.py` reads;
2. alternates plugdem (2 threads, then 1) and LIGGGHTS (1 and 2 MPI processes) runs of
   the same number of timed steps, `--repeats` times, so both see the same machine load;
3. prints the medians, the best of LIGGGHTS's 1 and 2 processes, and the ratio.

Physics on both sides: Hertz-Mindlin with tangential history; plugdem with its
`cdt` rolling model for the comparison (LIGGGHTS `rolling_friction cdt`) and also with its
default EDEM standard model; Δt 7.8e-6 s; the packing starts at rest with no history.
Needs `apt-get install liggghts`.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=5000)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--particles", type=int, default=20000)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()

    from plugdem import benchmarking as B

    pack = B.settled_pack(args.particles)
    tmp = Path(tempfile.mkdtemp(prefix="plugdem-vs-liggghts-"))
    npz = tmp / "pack.npz"
    np.savez(npz, positions=pack["positions"], radii=pack["radii"],
             box_lo=np.zeros(3), box_hi=np.array([0.04, 0.04, 0.1]))
    rows: dict[str, list[float]] = {}
    for _rep in range(args.repeats):
        for threads, model in ((2, "cdt"), (1, "cdt"), (2, None)):
            r = B.time_case(pack["positions"], pack["radii"], steps=args.steps, repeats=1,
                            threads=threads, rolling_model=model)
            key = f"plugdem {threads} thread(s), {'cdt' if model else 'EDEM standard'}"
            rows.setdefault(key, []).append(r["particle_steps_per_s_median"])
        out = subprocess.run(
            [sys.executable, str(HERE / "liggghts" / "run_liggghts_pack.py"), "--packing",
             str(npz), "--steps", str(args.steps), "--repeats", "1", "--json", "-"],
            capture_output=True, text=True)
        if out.returncode != 0:
            print(out.stderr, file=sys.stderr)
            return 2
        lj = json.loads(out.stdout[out.stdout.index("{"):])
        for run in lj["runs"]:
            rows.setdefault(f"LIGGGHTS {run['processes']} process(es)", []).append(
                run["particle_steps_per_s"])
    med = {k: statistics.median(v) for k, v in rows.items()}
    lig_best = max(v for k, v in med.items() if k.startswith("LIGGGHTS"))
    ours = med["plugdem 2 thread(s), cdt"]
    result = {"steps": args.steps, "repeats": args.repeats, "particles": int(len(pack["radii"])),
              "median_particle_steps_per_s": med, "runs": rows,
              "liggghts_best": lig_best, "ratio_plugdem_cdt_2threads_to_liggghts_best":
              ours / lig_best, "loadavg": os.getloadavg()}
    for k, v in med.items():
        print(f"{k:40s} {v / 1e6:7.2f} M particle-steps/s   runs: "
              + ", ".join(f"{x / 1e6:.2f}" for x in rows[k]))
    print(f"ratio plugdem (2 threads, cdt) / LIGGGHTS best = {ours / lig_best:.2f}")
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
