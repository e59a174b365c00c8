"""Engine benchmarks: throughput (particle-steps per second), memory, scaling.

Case ``pack``: the demo's substrate bed, settled in a 40 mm × 40 mm steel box (20,000
particles by default), Δt = 7.8e-6 s. The default bed (20,000 particles, seed 0) ships
with the package (``plugdem/data/packs``), so a fresh machine starts timing at once;
another size is settled once (minutes, with a progress bar on stderr) and cached
(``~/.cache/plugdem/packs`` or ``$PLUGDEM_CACHE``). Each timing starts from the bed's
positions at rest, runs ``warmup`` steps, then times ``steps`` steps. Medians over
``repeats``.
"""

from __future__ import annotations

import os
import resource
import statistics
import time
import tracemalloc
from pathlib import Path

import numba
import numpy as np

import plugdem
from plugdem.build.box import add_box_walls, box_bed
from plugdem.build.settle import settle
from plugdem.engine.simulation import Simulation
from plugdem.presets import bond_specs_from, interactions_from, load_preset, materials_from

PACK_DT = 7.8e-6
PACK_SIDE = 0.04
MESH_EDGE = 2e-3  # gives a 10,092-triangle open box for the mesh benchmark


def cache_dir() -> Path:
    root = os.environ.get("PLUGDEM_CACHE") or os.path.join(Path.home(), ".cache", "plugdem")
    p = Path(root) / "packs"
    p.mkdir(parents=True, exist_ok=True)
    return p


SHIPPED_PACKS = Path(__file__).resolve().parent / "data" / "packs"


def shipped_pack_path(n_particles: int, seed: int) -> Path:
    return SHIPPED_PACKS / f"pack-n{n_particles}-s{seed}.npz"


def settled_pack(n_particles: int = 20_000, seed: int = 0, progress: bool = False,
                 log=None) -> dict:
    """Positions and radii of the settled ``pack`` bed: the shipped one, a cached one,
    or one settled now (then cached). ``log(message)`` is told which (e.g. stderr)."""
    def say(msg: str) -> None:
        if log is not None:
            log(msg)

    data = None
    for path in (shipped_pack_path(n_particles, seed),
                 cache_dir() / f"pack-n{n_particles}-s{seed}-v{plugdem.__version__}.npz"):
        if path.exists():
            with np.load(path) as z:
                data = {k: z[k] for k in z.files}
            say(f"bed: {n_particles} particles from {path}")
            return data
    say(f"bed: settling {n_particles} particles once (cached in {cache_dir()}; the shipped "
        "bed has 20000, seed 0)")
    sim, _ = box_bed(n_particles, seed=seed, dt=PACK_DT)
    rep = settle(sim, max_time_s=3.0, progress=progress)
    data = {"positions": sim.particles.positions, "radii": sim.particles.radii,
            "box_lo": np.zeros(3), "box_hi": np.array([PACK_SIDE, PACK_SIDE, 0.1]),
            "settle_time_s": np.array(rep.time_s), "settle_wall_s": np.array(rep.wall_time_s)}
    tmp = path.with_suffix(".tmp.npz")
    np.savez(tmp, **data)
    os.replace(tmp, path)
    say(f"bed: settled in {rep.wall_time_s:.0f} s, cached as {path}")
    return data


def tile_pack(pack: dict, tiles_x: int, tiles_y: int) -> dict:
    """Repeat a settled pack side by side (for scaling runs at constant local structure)."""
    x, r = pack["positions"], pack["radii"]
    xs, rs = [], []
    for i in range(tiles_x):
        for j in range(tiles_y):
            xs.append(x + np.array([i * PACK_SIDE, j * PACK_SIDE, 0.0]))
            rs.append(r)
    return {"positions": np.concatenate(xs), "radii": np.concatenate(rs),
            "side_x": PACK_SIDE * tiles_x, "side_y": PACK_SIDE * tiles_y}


def quarter_pack(pack: dict) -> dict:
    x, r = pack["positions"], pack["radii"]
    half = PACK_SIDE / 2
    keep = (x[:, 0] + r <= half) & (x[:, 1] + r <= half)
    return {"positions": x[keep], "radii": r[keep], "side_x": half, "side_y": half}


#: contact radius scale of the bonded pack: 1.0 bonds exactly the touching pairs (the
#: issue's "every touching pair bonded"); 1.05 also bonds pairs with gaps under 5 % of
#: the radii (about a third more bonds)
BONDED_CONTACT_SCALE = 1.0


def pack_simulation(positions, radii, side_x=PACK_SIDE, side_y=PACK_SIDE, walls="planes",
                    mesh_edge=None, skin=None, threads=None, rolling_model=None,
                    bonded=False, bond_scale=BONDED_CONTACT_SCALE) -> Simulation:
    pre = load_preset("broccoli")
    inter = interactions_from(pre)
    if rolling_model:
        inter = {k: v.model_copy(update={"rolling_model": rolling_model}) for k, v in inter.items()}
    top = float((positions[:, 2] + radii).max()) + 0.02
    sim = Simulation(materials_from(pre), inter, dt=PACK_DT, skin=skin, threads=threads,
                     domain=((-0.005, -0.005, -0.005), (side_x + 0.005, side_y + 0.005, top)))
    if bonded:  # every touching pair bonded with the broccoli substrate's bond parameters
        sim.add_particles(positions, radii, material="substrate",
                          contact_radii=np.asarray(radii) * bond_scale)
        sim.set_bond_spec(("substrate", "substrate"),
                          bond_specs_from(pre)[("substrate", "substrate")])
        sim.create_bonds()
    else:
        sim.add_particles(positions, radii, material="substrate")
    add_box_walls(sim, side_x, side_y, top, walls=walls, mesh_edge=mesh_edge)
    return sim


def _rss_bytes() -> int:
    with open("/proc/self/statm") as fh:
        return int(fh.read().split()[1]) * resource.getpagesize()


def _build(positions, radii, *, warmup, track_memory, threads=None, side_x=PACK_SIDE,
           side_y=PACK_SIDE, walls="planes", mesh_edge=None, skin=None, rolling_model=None,
           bonded=False, bond_scale=BONDED_CONTACT_SCALE):
    """A fresh case, run ``warmup`` steps; with its memory (traced peak, RSS growth)."""
    if track_memory:
        rss0 = _rss_bytes()
        tracemalloc.start()
    sim = pack_simulation(positions, radii, side_x, side_y, walls, mesh_edge, skin, threads,
                          rolling_model, bonded, bond_scale)
    sim.run(steps=warmup, progress=False)
    mem = None
    if track_memory:
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        rss1 = _rss_bytes()
        mem = {"traced_peak_bytes": peak, "traced_peak_bytes_per_particle": peak / len(radii),
               "rss_growth_bytes": rss1 - rss0,
               "rss_growth_bytes_per_particle": (rss1 - rss0) / len(radii)}
    return sim, mem


def _summary(runs: list[dict], n_particles: int, steps: int, threads, walls: str) -> dict:
    med = statistics.median(r["particle_steps_per_s"] for r in runs)
    return {"particles": int(n_particles), "steps": steps, "dt_s": PACK_DT,
            "threads": threads or numba.get_num_threads(), "walls": walls,
            "particle_steps_per_s_median": med,
            "particle_steps_per_s_runs": [r["particle_steps_per_s"] for r in runs],
            "rebuilds": runs[-1]["rebuilds"], "pairs_listed": runs[-1]["pairs_listed"],
            "contacts": runs[-1]["contacts"], "bonds": runs[-1]["bonds"],
            "memory": runs[0]["memory"]}


def time_case(positions, radii, *, steps=5000, warmup=500, repeats=3, threads=None,
              **case) -> dict:
    """Median throughput of ``repeats`` fresh runs of ``steps`` steps (after ``warmup``);
    ``case``: the keywords of :func:`pack_simulation` (walls, bonded, …)."""
    return time_cases(positions, radii, {"case": case}, steps=steps, warmup=warmup,
                      repeats=repeats, threads=threads)["case"]


def time_cases(positions, radii, cases: dict[str, dict], *, steps=5000, warmup=500,
               repeats=3, threads=None, chunk=250, log=None) -> dict[str, dict]:
    """Several cases timed side by side. Each repeat builds every case afresh, then runs
    them in turns of ``chunk`` steps until each has run ``steps``, timing each turn: a
    slow spell of a shared machine (they last seconds) then falls on all the cases alike
    and the ratios between them hold. Memory is traced while each case is built and
    warmed up in the first repeat, after the kernels were loaded by a small run."""
    if repeats < 1 or steps < 1 or chunk < 1:
        raise ValueError(f"repeats, steps and chunk must be ≥ 1, got {repeats}, {steps}, "
                         f"{chunk}")
    for case in cases.values():  # load (or compile) every kernel the cases use
        small = np.arange(min(len(radii), 500))
        sim = pack_simulation(positions[small], radii[small], threads=threads,
                              **{k: v for k, v in case.items() if k not in ("side_x", "side_y")})
        sim.run(steps=5, progress=False)
    runs: dict[str, list] = {name: [] for name in cases}
    for rep in range(repeats):
        built = {name: _build(positions, radii, warmup=warmup, track_memory=rep == 0,
                              threads=threads, **case) for name, case in cases.items()}
        spent = dict.fromkeys(cases, 0.0)
        r0 = {name: sim.rebuild_count for name, (sim, _) in built.items()}
        done = 0
        while done < steps:
            k = min(chunk, steps - done)
            for name, (sim, _) in built.items():
                t0 = time.perf_counter()
                sim.run(steps=k, progress=False)
                spent[name] += time.perf_counter() - t0
            done += k
        for name, (sim, mem) in built.items():
            runs[name].append({"seconds": spent[name],
                               "particle_steps_per_s": len(radii) * steps / spent[name],
                               "rebuilds": sim.rebuild_count - r0[name],
                               "pairs_listed": sim.n_pairs_listed,
                               "contacts": len(sim.contact_pairs()["overlap"]),
                               "bonds": int(sim.bonds.n_intact()), "memory": mem})
        del built
        if log is not None:
            log(f"repeat {rep + 1}/{repeats}: " + ", ".join(
                f"{name} {runs[name][-1]['particle_steps_per_s'] / 1e6:.2f} M"
                for name in cases) + " particle-steps/s")
    return {name: _summary(runs[name], len(radii), steps, threads,
                           cases[name].get("walls", "planes")) for name in cases}


_COMPILE_SNIPPET = """
import time
t0 = time.perf_counter()
from plugdem import Interaction, Material, Simulation
m = Material(name="m", density=1000, shear_modulus=1e6, poisson=0.3)
sim = Simulation([m], {("m", "m"): Interaction(restitution=0.5, static_friction=0.5,
                                                 rolling_friction=0.1)})
sim.add_particles([[0, 0, 0.001], [0, 0, 0.0031]], [0.001, 0.001], material="m")
sim.add_plane([0, 0, 0], [0, 0, 1], material="m")
sim.run(steps=10, progress=False)
print(time.perf_counter() - t0)
"""


def compile_time() -> dict:
    """Seconds to import plugdem and run a first tiny simulation in a fresh process:
    once with an empty numba cache (full compile), once more with that cache filled."""
    import subprocess
    import sys
    import tempfile

    out = {}
    with tempfile.TemporaryDirectory() as d:
        env = dict(os.environ, NUMBA_CACHE_DIR=d)
        for label in ("empty_cache_s", "warm_cache_s"):
            res = subprocess.run([sys.executable, "-c", _COMPILE_SNIPPET], env=env,
                                 capture_output=True, text=True, check=True)
            out[label] = float(res.stdout.strip().splitlines()[-1])
    return out


def peak_rss_bytes() -> int:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024
