#!/usr/bin/env python3
"""Settle the plugdem "pack" benchmark packing with LIGGGHTS itself and save it as .npz.

    python benchmarks/liggghts/settle_liggghts_pack.py \
        --out benchmarks/results/liggghts_pack_20k.npz

N spheres (default 20,000; d = 1/2/3 mm at mass fractions 60.66/24.86/14.48 %, substrate
physics of materials.in) are placed without overlap (fix insert/pack) in a slab above
the floor of the 40 x 40 mm steel box and fall under gravity until
v_eq = sqrt(2 (KE_trans + KE_rot) / M) < --vrms-stop.  The .npz holds ``positions``
(N,3) m, ``radii`` (N,) m, ``box_lo`` = (0,0,0) and ``box_hi`` = (0.04, 0.04, 0.1)
(x/y walls, floor, top of the open domain), plus ``velocities``, ``density`` and
``info`` (a JSON string with the settling parameters and packing measures).

stdlib + numpy; works in a temporary directory and leaves nothing else behind.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import liggghts_common as lc  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True, help="output .npz (e.g. under benchmarks/results/)")
    ap.add_argument("--n", type=int, default=20000, help="number of particles (default 20000)")
    ap.add_argument("--seed", type=int, default=10007, help="insertion seed, prime > 10000")
    ap.add_argument("--np", type=int, default=2, dest="nproc", help="MPI processes (default 2)")
    ap.add_argument("--grid", default=None, help="processor grid, e.g. 2x1x1 (default N x 1 x 1)")
    ap.add_argument(
        "--insert-fraction",
        type=float,
        default=0.2,
        help="solid fraction of the insertion slab (sets its height; default 0.2)",
    )
    ap.add_argument(
        "--vrms-stop", type=float, default=5e-4, help="rest criterion on v_eq, m/s (default 5e-4)"
    )
    ap.add_argument("--check-every", type=int, default=2000, help="steps between rest tests")
    ap.add_argument(
        "--max-time", type=float, default=1.5, help="give up after this simulated time, s"
    )
    ap.add_argument("--dt", type=float, default=lc.DT)
    ap.add_argument("--keep-tmp", action="store_true", help="keep the LIGGGHTS work directory")
    ap.add_argument("--json", default=None, help="also write the packing measures as JSON here")
    args = ap.parse_args(argv)

    try:
        binary = lc.find_liggghts()
    except lc.LiggghtsError as exc:
        print(exc, file=sys.stderr)
        return 2
    mpirun = lc.find_mpirun()

    # insertion slab: mean sphere volume of the mass-based distribution -> slab height
    d = np.array(lc.DIAMETERS)
    numfrac = np.array(lc.MASS_FRACTIONS) / d**3
    numfrac /= numfrac.sum()
    vmean = float(np.sum(numfrac * math.pi / 6 * d**3))
    lx = ly = lc.BOX_XY
    zins0 = 0.001
    # at least 10 mm: with all_in yes a 3 mm sphere needs room for its centre
    zins1 = zins0 + max(0.01, args.n * vmean / (lx * ly * args.insert_fraction))
    ztop = max(lc.DOMAIN_TOP, zins1 + 0.005)
    fall = math.sqrt(2 * zins1 / 9.81)
    tmin_steps = int(math.ceil((1.5 * fall + 0.02) / args.dt / args.check_every)) * args.check_every
    max_steps = int(args.max_time / args.dt)
    grid = args.grid or f"{args.nproc}x1x1"
    px, py, pz = (int(v) for v in grid.lower().split("x"))

    tmp = Path(tempfile.mkdtemp(prefix="plugdem_liggghts_settle_"))
    try:
        lc.copy_decks(tmp, "settle.in.template")
        variables = dict(
            n=args.n,
            seed=args.seed,
            lx=lx,
            ly=ly,
            zins0=zins0,
            zins1=f"{zins1:.6g}",
            ztop=f"{ztop:.6g}",
            dt=args.dt,
            px=px,
            py=py,
            pz=pz,
            tmin_steps=tmin_steps,
            check=args.check_every,
            max_steps=max_steps,
            vrms_stop=args.vrms_stop,
            outfile="settled.dump",
        )
        print(
            f"LIGGGHTS {lc.liggghts_version(binary)}: settling {args.n} spheres, "
            f"{args.nproc} process(es), insertion slab z = {zins0 * 1e3:.0f}..{zins1 * 1e3:.1f} mm",
            file=sys.stderr,
        )
        text, wall = lc.run_deck(
            binary,
            "settle.in.template",
            variables,
            tmp,
            args.nproc,
            mpirun,
            tag="settle",
            echo=True,
        )
        runs = lc.parse_runs(text)
        steps = sum(r["steps"] for r in runs)
        loop = sum(r["loop_time_s"] for r in runs)
        dump = lc.read_dump(tmp / "settled.dump")
        done = [ln for ln in text.splitlines() if ln.startswith("SETTLE_DONE")]
        veq = float(done[-1].split()[-1]) if done else float("nan")
    finally:
        if args.keep_tmp:
            print(f"work directory kept: {tmp}", file=sys.stderr)
        else:
            import shutil

            shutil.rmtree(tmp, ignore_errors=True)

    pos = np.column_stack([dump["x"], dump["y"], dump["z"]])
    rad = dump["radius"]
    vel = np.column_stack([dump["vx"], dump["vy"], dump["vz"]])
    box_lo, box_hi = np.zeros(3), np.array([lx, ly, lc.DOMAIN_TOP])
    stats = lc.packing_stats(pos, rad, box_lo, box_hi)
    info = {
        "generator": "LIGGGHTS settle_liggghts_pack.py",
        "liggghts_version": lc.liggghts_version(binary),
        "n_requested": args.n,
        "n_particles": int(len(rad)),
        "seed": args.seed,
        "dt": args.dt,
        "processes": args.nproc,
        "settle_steps": steps,
        "settle_time_s_simulated": steps * args.dt,
        "settle_loop_time_s": loop,
        "settle_wall_s": wall,
        "final_v_eq_m_s": veq,
        "vrms_stop": args.vrms_stop,
        "insertion_slab_z_m": [zins0, zins1],
        "packing": stats,
    }
    if steps >= max_steps and not (veq < args.vrms_stop):
        print(f"WARNING: hit --max-time before v_eq < {args.vrms_stop}", file=sys.stderr)
    lc.save_packing(
        args.out,
        pos,
        rad,
        box_lo,
        box_hi,
        velocities=vel,
        density=lc.DENSITY,
        info=json.dumps(info),
    )
    if args.json:
        Path(args.json).write_text(json.dumps(info, indent=2) + "\n")

    print(
        f"wrote {args.out}: {len(rad)} particles, settled in {steps} steps "
        f"({steps * args.dt:.3f} s simulated, {wall:.0f} s wall), v_eq = {veq:.2e} m/s"
    )
    s = stats
    print(
        f"  top height H = {s['top_height_m'] * 1e3:.2f} mm "
        f"(highest top {s['top_height_max_m'] * 1e3:.2f} mm)"
    )
    print(
        f"  bulk density mass/(0.04*0.04*H) = {s['bulk_density_kg_m3']:.1f} kg/m^3 "
        f"(solid fraction {s['solid_fraction_bulk']:.4f})"
    )
    if "solid_fraction_slab" in s:
        za, zb = s["slab_z_m"]
        print(
            f"  solid fraction of slab z = {za * 1e3:.1f}..{zb * 1e3:.1f} mm: "
            f"{s['solid_fraction_slab']:.4f} "
            f"(whole cross-section), {s['solid_fraction_core']:.4f} (core, 3 mm off the walls)"
        )
    print(f"  numbers by diameter (mm): {s['number_by_diameter_mm']}")
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except lc.LiggghtsError as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(1)
