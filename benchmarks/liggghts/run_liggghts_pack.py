#!/usr/bin/env python3
"""Time LIGGGHTS 3.8 on plugdem's "pack" engine benchmark: a settled packing, fixed steps.

    python benchmarks/liggghts/run_liggghts_pack.py \
        --packing benchmarks/results/liggghts_pack_20k.npz
    python benchmarks/liggghts/run_liggghts_pack.py --packing P.npz --steps 5000 --repeats 3 \
        --json out.json

The packing .npz holds ``positions`` (N,3) and ``radii`` (N,) in metres, optionally
``box_lo`` / ``box_hi`` (3,) giving the steel plane walls x = box_lo[0], x = box_hi[0],
y = box_lo[1], y = box_hi[1] and the floor z = box_lo[2] (box_hi[2] = top of the open
domain; default box 0..0.04 x 0..0.04 x 0..0.1 m) and ``density`` (default 541.87).
It is written as a LIGGGHTS data file and pack.in.template runs --steps steps from rest
(zero velocities, no contact history, as plugdem's engine starts from the same file),
with 1 and with 2 MPI processes, --repeats times each.  Reported: LIGGGHTS's own
"Loop time", particle-steps/s = N * steps / loop time (median over the repeats), the
neighbours per particle of its half list and the neighbour-list rebuilds.

stdlib + numpy only; the work happens in a temporary directory that is removed.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import liggghts_common as lc  # noqa: E402


def parse_grid(text: str, nproc: int) -> tuple[int, int, int]:
    g = tuple(int(v) for v in text.lower().split("x"))
    if len(g) != 3 or g[0] * g[1] * g[2] != nproc:
        raise SystemExit(f"grid {text!r} does not multiply to {nproc} processes")
    return g


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--packing", required=True, help="packing .npz (positions, radii[, box_lo, box_hi])"
    )
    ap.add_argument("--steps", type=int, default=5000, help="timed steps (default 5000)")
    ap.add_argument("--repeats", type=int, default=3, help="runs per process count (default 3)")
    ap.add_argument("--procs", default="1,2", help="comma-separated process counts (default 1,2)")
    ap.add_argument(
        "--grid",
        action="append",
        default=[],
        help="processor grid for a process count, e.g. 2x1x1 (default: N x 1 x 1); repeatable",
    )
    ap.add_argument(
        "--warmup", type=int, default=0, help="untimed steps before the timed ones (default 0)"
    )
    ap.add_argument("--dt", type=float, default=lc.DT, help="time step, s (default 7.8e-6)")
    ap.add_argument(
        "--order",
        choices=("file", "spatial", "shuffled"),
        default="file",
        help="particle order in the data file: as in the npz (default), sorted by "
        "3.5 mm bins, or randomly shuffled",
    )
    ap.add_argument(
        "--sort-every",
        type=int,
        default=1000,
        help="LIGGGHTS atom_modify sort frequency: its own default 1000 (sorts at setup "
        "and every 1000 steps at a rebuild, bins of half the neighbour cutoff); 0 = off",
    )
    ap.add_argument("--neigh-every", type=int, default=1, help="neigh_modify every (default 1)")
    ap.add_argument("--neigh-check", choices=("yes", "no"), default="yes")
    ap.add_argument(
        "--mpi-arg", action="append", default=[], help="extra mpirun argument; repeatable"
    )
    ap.add_argument(
        "--json",
        default=None,
        metavar="PATH",
        help="write the results as JSON to PATH ('-' = stdout; the table then goes to stderr)",
    )
    ap.add_argument("--keep-tmp", action="store_true", help="keep the LIGGGHTS work directory")
    args = ap.parse_args(argv)

    out = sys.stderr if args.json == "-" else sys.stdout
    try:
        binary = lc.find_liggghts()
    except lc.LiggghtsError as exc:
        print(exc, file=sys.stderr)
        return 2
    mpirun = lc.find_mpirun()
    version = lc.liggghts_version(binary)

    pk = lc.load_packing(args.packing)
    n = len(pk["radii"])
    procs = [int(p) for p in args.procs.split(",") if p.strip()]
    grids = {}
    for g in args.grid:
        t = tuple(int(v) for v in g.lower().split("x"))
        grids[t[0] * t[1] * t[2]] = parse_grid(g, t[0] * t[1] * t[2])
    for p in procs:
        grids.setdefault(p, (p, 1, 1))

    tmp = Path(tempfile.mkdtemp(prefix="plugdem_liggghts_pack_"))
    results = []
    try:
        lc.copy_decks(tmp, "pack.in.template")
        lo, hi = lc.write_data_file(
            tmp / "pack.data",
            pk["positions"],
            pk["radii"],
            pk["density"],
            pk["box_lo"],
            pk["box_hi"],
            order=args.order,
        )
        base = dict(
            datafile="pack.data",
            dt=args.dt,
            steps=args.steps,
            warmup=args.warmup,
            x0=pk["box_lo"][0],
            x1=pk["box_hi"][0],
            y0=pk["box_lo"][1],
            y1=pk["box_hi"][1],
            z0=pk["box_lo"][2],
            nevery=args.neigh_every,
            ncheck=args.neigh_check,
            sortfreq=args.sort_every,
        )
        print(f"LIGGGHTS {version}; {lc.mpi_version(mpirun)}", file=out)
        print(
            f"packing {args.packing}: {n} particles, {args.steps} steps of dt {args.dt:g} s, "
            f"order={args.order}, sort every {args.sort_every}, neigh every {args.neigh_every} "
            f"check {args.neigh_check}",
            file=out,
        )
        for p in procs:
            px, py, pz = grids[p]
            reps = []
            for k in range(args.repeats):
                load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
                text, wall = lc.run_deck(
                    binary,
                    "pack.in.template",
                    {**base, "px": px, "py": py, "pz": pz},
                    tmp,
                    p,
                    mpirun,
                    args.mpi_arg,
                    tag=f"np{p}_{k}",
                )
                run = lc.timed_run(text)
                if run["atoms"] != n:
                    raise lc.LiggghtsError(f"{n - run['atoms']} particles lost during the run")
                run["wall_s"] = wall
                run["loadavg_1min_before"] = load
                reps.append(run)
                print(
                    f"  np={p} grid {px}x{py}x{pz} repeat {k + 1}: "
                    f"loop {run['loop_time_s']:.3f} s, "
                    f"{n * args.steps / run['loop_time_s'] / 1e6:.2f} M particle-steps/s "
                    f"(load before {load:.2f})",
                    file=out,
                )
            loops = [r["loop_time_s"] for r in reps]
            med = lc.median(loops)
            mid = min(reps, key=lambda r: abs(r["loop_time_s"] - med))
            results.append(
                {
                    "processes": p,
                    "grid": [px, py, pz],
                    "loop_time_s": med,
                    "particle_steps_per_s": n * args.steps / med,
                    "neighbors_per_particle": mid["neighbors_per_particle"],
                    "total_neighbors": mid["total_neighbors"],
                    "contacts_start": (mid.get("thermo_first") or {}).get("contacts"),
                    "contacts_end": (mid.get("thermo_last") or {}).get("contacts"),
                    "v_eq_end_m_s": (mid.get("thermo_last") or {}).get("veq"),
                    "rebuilds": mid["rebuilds"],
                    "dangerous_builds": mid["dangerous_builds"],
                    "time_breakdown_s": mid["time_breakdown_s"],
                    "repeat_loop_times_s": loops,
                    "fastest_loop_time_s": min(loops),
                    "fastest_particle_steps_per_s": n * args.steps / min(loops),
                    "repeat_loadavg_1min_before": [r["loadavg_1min_before"] for r in reps],
                }
            )
    finally:
        if args.keep_tmp:
            print(f"work directory kept: {tmp}", file=sys.stderr)
        else:
            shutil.rmtree(tmp, ignore_errors=True)

    best = max(r["particle_steps_per_s"] for r in results)
    report = {
        "liggghts_version": version,
        "liggghts_binary": binary,
        "mpi": lc.mpi_version(mpirun),
        "packing": str(args.packing),
        "n_particles": n,
        "steps": args.steps,
        "warmup_steps": args.warmup,
        "dt": args.dt,
        "repeats": args.repeats,
        "statistic": "median over repeats of LIGGGHTS 'Loop time' (fastest_* = minimum)",
        "order": args.order,
        "sort_every": args.sort_every,
        "neigh_modify": f"delay 0 every {args.neigh_every} check {args.neigh_check}",
        "simulation_box": {"lo": [float(v) for v in lo], "hi": [float(v) for v in hi]},
        "runs": results,
        "best_particle_steps_per_s": best,
    }

    print("", file=out)
    print(
        f"{'procs':>5} {'grid':>6} {'loop s (median)':>16} {'M p-steps/s':>12} {'neigh/part':>11} "
        f"{'rebuilds':>9} {'dangerous':>9}  {'repeats (s)'}",
        file=out,
    )
    for r in results:
        g = "x".join(str(v) for v in r["grid"])
        nb = r["neighbors_per_particle"]
        nb = nb if nb is not None else float("nan")
        print(
            f"{r['processes']:>5} {g:>6} {r['loop_time_s']:>16.3f} "
            f"{r['particle_steps_per_s'] / 1e6:>12.2f} {nb:>11.3f} "
            f"{r['rebuilds']:>9} {r['dangerous_builds']:>9}  "
            + ", ".join(f"{t:.3f}" for t in r["repeat_loop_times_s"]),
            file=out,
        )
    print(f"best: {best / 1e6:.2f} M particle-steps/s", file=out)
    r0 = results[0]
    if r0["contacts_end"] is not None:
        print(
            f"particle-particle contacts: {r0['contacts_start']:.0f} at the start, "
            f"{r0['contacts_end']:.0f} at the end; listed pairs {r0['total_neighbors']} "
            f"({r0['processes']} process(es)); "
            f"v_eq at the end {r0['v_eq_end_m_s']:.2e} m/s",
            file=out,
        )

    if args.json == "-":
        json.dump(report, sys.stdout, indent=2)
        print()
    elif args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(report, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except lc.LiggghtsError as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(1)
