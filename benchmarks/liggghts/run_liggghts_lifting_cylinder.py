#!/usr/bin/env python3
"""Lifting-cylinder angle-of-repose pile with LIGGGHTS 3.8, dumped as .npz for plugdem.

    python benchmarks/liggghts/run_liggghts_lifting_cylinder.py \
        --out benchmarks/results/liggghts_lc_20k.npz

N substrate spheres (default 20,000, same size distribution and physics as the "pack"
benchmark: materials.in) are poured (fix insert/pack, then rest) into an open steel tube
of radius --radius standing on a steel floor; the tube (a fix mesh/surface from an STL
generated here) is then lifted with fix move/mesh linear at --lift-speed until its lower
edge is 3 mm + --lift-clear above the highest particle centre, removed, and the pile runs until
v_t = sqrt(2 KE_trans / M) < --vrms-stop (translational only; see the deck).
``--cohesion-energy-density K`` (J/m³) adds LIGGGHTS's ``cohesion sjkr`` to the
substrate–substrate pairs (pair style ``gran model hertz tangential history cohesion sjkr
rolling_friction cdt``, ``cohesionEnergyDensity`` K for types 1-1, 0 otherwise; the floor
and the tube keep their cohesionless wall model) from the lift on, as plugdem's repose
test applies the run's interactions when the tube lifts (its cached fill is cohesionless);
``--cohesion-from fill`` turns it on for the fill as well.
Output .npz: ``positions`` (N,3) m, ``radii`` (N,) m, ``velocities``, ``column_positions``
/ ``column_radii`` (the filled column just before the lift), ``floor_z`` = 0, ``axis_xy``
= (0, 0), ``cylinder_radius``, ``box_lo`` / ``box_hi`` (the simulation domain), ``density``
and ``info`` (JSON: parameters, phase timings, a rough angle estimate).

The angle belongs to plugdem's own measurement applied to these positions; the
``rough_angle_deg`` printed here (least-squares slope of the outer surface profile) is
only a sanity value.  stdlib + numpy; runs in a temporary directory that is removed.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import liggghts_common as lc  # noqa: E402


def write_tube_stl(path: Path, radius: float, height: float, nseg: int, facet_height: float) -> int:
    """ASCII STL of an open tube (no caps), axis z through the origin, z in [0, height]."""
    nz = max(1, int(math.ceil(height / facet_height)))
    th = np.linspace(0, 2 * math.pi, nseg + 1)
    zs = np.linspace(0.0, height, nz + 1)
    lines = ["solid tube"]
    ntri = 0
    for k in range(nz):
        for j in range(nseg):
            a = (radius * math.cos(th[j]), radius * math.sin(th[j]))
            b = (radius * math.cos(th[j + 1]), radius * math.sin(th[j + 1]))
            p00, p10 = (a[0], a[1], zs[k]), (b[0], b[1], zs[k])
            p01, p11 = (a[0], a[1], zs[k + 1]), (b[0], b[1], zs[k + 1])
            tm = 0.5 * (th[j] + th[j + 1])
            nrm = (-math.cos(tm), -math.sin(tm), 0.0)  # pointing inwards
            for tri in ((p00, p01, p10), (p10, p01, p11)):
                lines.append(f"  facet normal {nrm[0]:.9e} {nrm[1]:.9e} {nrm[2]:.9e}")
                lines.append("    outer loop")
                for v in tri:
                    lines.append(f"      vertex {v[0]:.9e} {v[1]:.9e} {v[2]:.9e}")
                lines.append("    endloop")
                lines.append("  endfacet")
                ntri += 1
    lines.append("endsolid tube")
    path.write_text("\n".join(lines) + "\n")
    return ntri


def rough_angle(pos: np.ndarray, rad: np.ndarray, dr: float = 0.002) -> dict:
    """Sanity-only repose angle: fit of the outer surface height vs radius.

    Surface height per radial ring (width dr) = max(z + r); the fit uses the rings whose
    height lies between 20 % and 80 % of the highest ring.
    """
    rho = np.hypot(pos[:, 0], pos[:, 1])
    top = pos[:, 2] + rad
    nb = int(rho.max() / dr) + 1
    ring = (rho / dr).astype(int)
    h = np.full(nb, np.nan)
    for k in range(nb):
        m = ring == k
        if m.sum() >= 3:
            h[k] = top[m].max()
    centres = (np.arange(nb) + 0.5) * dr
    hmax = np.nanmax(h)
    sel = np.isfinite(h) & (h > 0.2 * hmax) & (h < 0.8 * hmax)
    if sel.sum() < 3:
        return {"rough_angle_deg": float("nan"), "pile_height_m": float(hmax)}
    slope = np.polyfit(centres[sel], h[sel], 1)[0]
    return {
        "rough_angle_deg": float(math.degrees(math.atan(-slope))),
        "pile_height_m": float(hmax),
        "pile_radius_max_m": float(rho.max() + rad[np.argmax(rho)]),
    }


def phase_times(text: str) -> dict:
    """Sum LIGGGHTS loop times and steps per phase (markers PLUGDEM_PHASE ...)."""
    out = {}
    marks = [(m.start(), m.group(1)) for m in re.finditer(r"^PLUGDEM_PHASE (\w+)", text, re.M)]
    for k, (start, name) in enumerate(marks):
        end = marks[k + 1][0] if k + 1 < len(marks) else len(text)
        runs = lc.parse_runs(text[start:end])
        out[name] = {
            "steps": sum(r["steps"] for r in runs),
            "loop_time_s": sum(r["loop_time_s"] for r in runs),
            "rebuilds": sum(r["rebuilds"] or 0 for r in runs),
        }
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True, help="output .npz (e.g. under benchmarks/results/)")
    ap.add_argument("--n", type=int, default=20000, help="particles (default 20000)")
    ap.add_argument("--radius", type=float, default=0.015, help="tube radius, m (default 0.015)")
    ap.add_argument("--lift-speed", type=float, default=0.05, help="m/s (default 0.05)")
    ap.add_argument(
        "--lift-clear",
        type=float,
        default=0.003,
        help="lift by (highest particle centre + 3 mm + this), m (default 0.003)",
    )
    ap.add_argument(
        "--insert-fraction",
        type=float,
        default=0.25,
        help="solid fraction of the insertion cylinder (sets its height; default 0.25)",
    )
    ap.add_argument(
        "--vrms-stop",
        type=float,
        default=5e-4,
        help="rest criterion on v_t = sqrt(2 KE_trans / M), m/s (default 5e-4)",
    )
    ap.add_argument("--check-every", type=int, default=2000)
    ap.add_argument("--max-fill-time", type=float, default=1.0, help="s simulated")
    ap.add_argument("--rest-min-time", type=float, default=0.05, help="s simulated after the lift")
    ap.add_argument("--max-rest-time", type=float, default=1.0, help="s simulated after the lift")
    ap.add_argument("--nseg", type=int, default=48, help="tube facets around (default 48)")
    ap.add_argument(
        "--facet-height",
        type=float,
        default=0.01,
        help="height of the tube's facet rings, m (default 0.01; fewer facets = faster)",
    )
    ap.add_argument(
        "--cohesion-energy-density",
        type=float,
        default=0.0,
        metavar="K",
        help="substrate-substrate cohesion sjkr, J/m^3 (default 0: no cohesion model)",
    )
    ap.add_argument(
        "--cohesion-from",
        choices=("lift", "fill"),
        default="lift",
        help="cohesion from the lift on (default, as plugdem's repose) or from the fill",
    )
    ap.add_argument("--seed", type=int, default=10009)
    ap.add_argument("--np", type=int, default=2, dest="nproc")
    ap.add_argument("--grid", default=None, help="processor grid, e.g. 2x1x1 (default N x 1 x 1)")
    ap.add_argument("--dt", type=float, default=lc.DT)
    ap.add_argument("--keep-tmp", action="store_true")
    ap.add_argument("--json", default=None, help="also write the info JSON here")
    args = ap.parse_args(argv)
    if args.cohesion_energy_density < 0:
        ap.error("--cohesion-energy-density must be >= 0")
    coh = args.cohesion_energy_density
    coh_fill = coh if args.cohesion_from == "fill" else 0.0

    try:
        binary = lc.find_liggghts()
    except lc.LiggghtsError as exc:
        print(exc, file=sys.stderr)
        return 2
    mpirun = lc.find_mpirun()
    version = lc.liggghts_version(binary)

    d = np.array(lc.DIAMETERS)
    numfrac = np.array(lc.MASS_FRACTIONS) / d**3
    numfrac /= numfrac.sum()
    vmean = float(np.sum(numfrac * math.pi / 6 * d**3))
    R = args.radius
    rins = R - 0.0002
    zins0 = 0.001
    zins1 = zins0 + max(0.01, args.n * vmean / (math.pi * rins**2 * args.insert_fraction))
    tube_h = zins1 + 0.005
    ztop = tube_h + zins1 + args.lift_clear + 0.02  # the tube must stay inside the f f f box
    lbox = max(0.08, 4 * R + 0.02)
    fall = math.sqrt(2 * zins1 / 9.81)
    c = args.check_every
    fill_min = int(math.ceil((1.5 * fall + 0.02) / args.dt / c)) * c
    grid = args.grid or f"{args.nproc}x1x1"
    px, py, pz = (int(v) for v in grid.lower().split("x"))

    tmp = Path(tempfile.mkdtemp(prefix="plugdem_liggghts_lc_"))
    try:
        lc.copy_decks(tmp, "lifting_cylinder.in.template")
        ntri = write_tube_stl(tmp / "tube.stl", R, tube_h, args.nseg, args.facet_height)
        variables = dict(
            n=args.n,
            seed=args.seed,
            stlfile="tube.stl",
            rins=f"{rins:.6g}",
            zins0=zins0,
            zins1=f"{zins1:.6g}",
            lbox=f"{lbox:.6g}",
            ztop=f"{ztop:.6g}",
            dt=args.dt,
            px=px,
            py=py,
            pz=pz,
            check=c,
            vrms_stop=args.vrms_stop,
            fill_min_steps=fill_min,
            fill_max_steps=int(args.max_fill_time / args.dt),
            vlift=args.lift_speed,
            lift_clear=args.lift_clear,
            rest_min_steps=int(math.ceil(args.rest_min_time / args.dt / c)) * c,
            rest_max_steps=int(args.max_rest_time / args.dt),
            outfile="pile.dump",
            coh=f"{coh:.10g}",
            coh_fill=f"{coh_fill:.10g}",
        )
        print(
            f"LIGGGHTS {version}: lifting cylinder, {args.n} spheres, R = {R * 1e3:g} mm, tube "
            f"{tube_h * 1e3:.0f} mm ({ntri} facets), lift {args.lift_speed} m/s, "
            f"{args.nproc} process(es)"
            + (f", cohesion sjkr k = {coh:g} J/m^3 from the {args.cohesion_from}" if coh else ""),
            file=sys.stderr,
        )
        text, wall = lc.run_deck(
            binary,
            "lifting_cylinder.in.template",
            variables,
            tmp,
            args.nproc,
            mpirun,
            tag="lc",
            echo=True,
        )
        phases = phase_times(text)
        pile = lc.read_dump(tmp / "pile.dump")
        col = lc.read_dump(tmp / "column.dump")
        filled = re.search(
            r"^PLUGDEM_FILLED step (\d+) atoms (\d+) vrms (\S+) zmax (\S+)", text, re.M
        )
        rested = re.search(r"^PLUGDEM_RESTED step (\d+) atoms (\d+) vrms (\S+)", text, re.M)
    finally:
        if args.keep_tmp:
            print(f"work directory kept: {tmp}", file=sys.stderr)
        else:
            shutil.rmtree(tmp, ignore_errors=True)

    pos = np.column_stack([pile["x"], pile["y"], pile["z"]])
    rad = pile["radius"]
    vel = np.column_stack([pile["vx"], pile["vy"], pile["vz"]])
    cpos = np.column_stack([col["x"], col["y"], col["z"]])
    crad = col["radius"]
    angle = rough_angle(pos, rad)
    info = {
        "generator": "LIGGGHTS run_liggghts_lifting_cylinder.py",
        "liggghts_version": version,
        "n_requested": args.n,
        "n_particles": int(len(rad)),
        "n_inserted": int(len(crad)),
        "cylinder_radius_m": R,
        "tube_height_m": tube_h,
        "tube_facets": ntri,
        "lift_speed_m_s": args.lift_speed,
        "cohesion_energy_density_J_m3": coh,
        "cohesion_from": args.cohesion_from if coh else None,
        "pair_style": "gran model hertz tangential history "
        + ("cohesion sjkr " if coh else "")
        + "rolling_friction cdt",
        "column_top_m": float(filled.group(4)) if filled else None,  # highest particle centre
        "fill_v_t_m_s": float(filled.group(3)) if filled else None,
        "final_v_t_m_s": float(rested.group(3)) if rested else None,
        "vrms_stop": args.vrms_stop,
        "dt": args.dt,
        "processes": args.nproc,
        "grid": [px, py, pz],
        "phases": phases,
        "total_steps": sum(p["steps"] for p in phases.values()),
        "total_loop_time_s": sum(p["loop_time_s"] for p in phases.values()),
        "wall_s": wall,
        **angle,
    }
    lc.save_packing(
        args.out,
        pos,
        rad,
        np.array([-lbox, -lbox, 0.0]),
        np.array([lbox, lbox, ztop]),
        velocities=vel,
        column_positions=cpos,
        column_radii=crad,
        floor_z=0.0,
        axis_xy=np.zeros(2),
        cylinder_radius=R,
        density=lc.DENSITY,
        info=json.dumps(info),
    )
    if args.json:
        Path(args.json).write_text(json.dumps(info, indent=2) + "\n")

    print(
        f"wrote {args.out}: {len(rad)} of {len(crad)} particles left; column top (centre) "
        f"{info['column_top_m'] * 1e3:.1f} mm, pile height {angle['pile_height_m'] * 1e3:.1f} mm, "
        f"rough angle {angle['rough_angle_deg']:.1f} deg (sanity only)"
    )
    for name, p in phases.items():
        print(
            f"  {name:5s}: {p['steps']:7d} steps ({p['steps'] * args.dt:.3f} s simulated), "
            f"loop {p['loop_time_s']:.1f} s, {p['rebuilds']} rebuilds"
        )
    print(
        f"  total: {info['total_steps']} steps, loop {info['total_loop_time_s']:.1f} s, "
        f"wall {wall:.1f} s on {args.nproc} process(es)"
    )
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except lc.LiggghtsError as exc:
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(1)
