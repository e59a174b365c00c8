"""``plugdem demo`` and ``plugdem bench``: the engine's demonstration and benchmark."""

from __future__ import annotations

import json
import statistics
import time

import typer
from rich.console import Console
from rich.table import Table

console = Console(stderr=False)


def _emit(data: dict, as_json: bool, title: str, rows: list[tuple[str, str]]) -> None:
    if as_json:
        typer.echo(json.dumps(data, indent=2, default=float))
        return
    table = Table(title=title, show_header=False)
    table.add_column("quantity")
    table.add_column("value", justify="right")
    for k, v in rows:
        table.add_row(k, v)
    console.print(table)


def demo(
    particles: int = typer.Option(5000, min=10, help="number of substrate spheres"),
    seed: int = typer.Option(0, help="random seed of the size sampling and insertion"),
    threads: int = typer.Option(None, min=1, help="numba threads (default: all cores)"),
    vtk: str = typer.Option(None, help="write the settled bed as VTK into this folder"),
    as_json: bool = typer.Option(False, "--json", help="print a JSON object"),
) -> None:
    """Fill a 40 mm × 40 mm steel box with the study's substrate, settle it, print packing.

    Substrate: spheres of 1/2/3 mm by mass 60.66/24.86/14.48 % (Table 4), ρ 541.87 kg/m³,
    G 1 MPa, ν 0.37; e/μs/μr 0.25/0.85/0.14 between particles and 0.42/1.06/0.17 with steel.

    Example: ``plugdem demo --particles 2000 --json``
    """
    from plugdem.build.box import box_bed
    from plugdem.build.settle import packing_figures, settle

    t0 = time.perf_counter()
    sim, info = box_bed(particles, seed=seed, threads=threads)
    if not as_json:
        console.print(f"[bold]plugdem demo[/]: {particles} substrate spheres into a 40 × 40 mm "
                      f"box (insertion height {info['insert_height_m'] * 1e3:.1f} mm), "
                      f"Δt = {sim.dt:.3e} s; settling (the first run compiles the kernels)…")
    rep = settle(sim, max_time_s=3.0, progress=not as_json)
    fig = packing_figures(sim, (0.0, 0.0, 0.0), (0.04, 0.04, 1.0))
    total = time.perf_counter() - t0
    data = {**fig, "settled": rep.settled, "settle_time_s": rep.time_s, "steps": rep.steps,
            "ke_ratio": rep.ke_ratio, "wall_time_s": total, "settle_wall_time_s": rep.wall_time_s,
            "dt_s": sim.dt, "rebuilds": sim.rebuild_count,
            "particle_steps_per_s": particles * rep.steps / rep.wall_time_s,
            "realised_mass_fractions": info["realised_mass_fractions"]}
    if vtk:
        from pathlib import Path

        from plugdem.io.vtk import write_particles_vtu

        Path(vtk).mkdir(parents=True, exist_ok=True)
        path = Path(vtk) / "demo_bed.vtu"
        p = sim.particles
        write_particles_vtu(path, p.positions, p.radii, {
            "velocity": p.velocities, "angular_velocity": p.angular_velocities,
            "id": p.ids, "material": p.material_indices})
        data["vtk"] = str(path)
    rows = [
        ("particles", f"{fig['particles']}"),
        ("settled", f"{rep.settled} (KE ratio {rep.ke_ratio:.1e} after {rep.time_s:.3f} s)"),
        ("bed height", f"{fig['surface_height_m'] * 1e3:.2f} mm"),
        ("bulk density", f"{fig['bulk_density_kg_m3']:.1f} kg/m³"),
        ("solid fraction (whole bed / core)",
         f"{fig['solid_fraction']:.3f} / {fig['solid_fraction_core']:.3f}"),
        ("coordination number (all / no rattlers)",
         f"{fig['coordination_number']:.2f} / {fig['coordination_number_no_rattlers']:.2f}"),
        ("steps, rebuilds", f"{rep.steps}, {sim.rebuild_count}"),
        ("throughput", f"{data['particle_steps_per_s'] / 1e6:.2f} M particle-steps/s"),
        ("time taken", f"{total:.1f} s (settling {rep.wall_time_s:.1f} s)"),
    ]
    _emit(data, as_json, "settled substrate bed", rows)
    if not rep.settled:
        raise typer.Exit(1)


def bench(
    case: str = typer.Argument("pack", help="benchmark case: pack"),
    particles: int = typer.Option(20_000, min=100, help="particles in the settled pack"),
    steps: int = typer.Option(5000, min=1, help="timed steps per run"),
    repeats: int = typer.Option(3, min=1, help="runs; the median is reported"),
    threads: int = typer.Option(None, min=1, help="numba threads (default: all cores)"),
    walls: str = typer.Option("planes", help="planes | mesh | both (mesh: a 10k-triangle box)"),
    scaling: bool = typer.Option(False, help="also run 1/4, 1× and 4× the pack (tiled)"),
    bonded: bool = typer.Option(False, help="also time the pack with every touching pair "
                                "bonded (broccoli substrate bonds), beside the unbonded one"),
    bond_scale: float = typer.Option(1.0, min=1.0, max=1.5,
                                     help="contact-radius scale deciding which pairs bond "
                                     "(1.0: the touching pairs; 1.05: also gaps < 5 % of R)"),
    compile_: bool = typer.Option(False, "--compile", help="also time a cold-cache compile"),
    as_json: bool = typer.Option(False, "--json", help="print a JSON object"),
) -> None:
    """Time the settled ``pack`` bed: particle-steps per second, rebuilds, memory.

    The cases asked for (planes, mesh, bonded) are timed side by side: their repeats
    alternate, so ratios between them hold on a shared, noisy machine.

    Example: ``plugdem bench pack --steps 2000 --repeats 3 --walls both --bonded --json``
    """
    from plugdem import benchmarking as B

    if case != "pack":
        typer.echo(f"unknown case {case!r}; available: pack", err=True)
        raise typer.Exit(2)
    if walls not in ("planes", "mesh", "both"):
        typer.echo(f"--walls must be planes, mesh or both, got {walls!r}", err=True)
        raise typer.Exit(2)
    out: dict = {"case": case}
    if compile_:
        out["compile"] = B.compile_time()
    def log(msg: str) -> None:  # stderr: --json keeps stdout a single JSON object
        typer.echo(msg, err=True)

    pack = B.settled_pack(particles, progress=True, log=log)
    kinds = ["planes", "mesh"] if walls == "both" else [walls]
    if bonded and "planes" not in kinds:
        kinds.insert(0, "planes")
    cases = {k: {"walls": k, "mesh_edge": B.MESH_EDGE} for k in kinds}
    if bonded:
        cases["bonded"] = {"walls": "planes", "bonded": True, "bond_scale": bond_scale}
        kinds.append("bonded")
    log(f"timing {', '.join(kinds)}: {repeats} repeat(s) of {steps} steps each, side by "
        "side")
    out.update(B.time_cases(pack["positions"], pack["radii"], cases, steps=steps,
                            repeats=repeats, threads=threads, log=log))
    def per_repeat(a: str, b: str) -> list[float]:
        return [x / y for x, y in zip(out[a]["particle_steps_per_s_runs"],
                                      out[b]["particle_steps_per_s_runs"], strict=True)]

    # ratios: the median of the repeats' ratios (each repeat times its cases side by side)
    if bonded:
        out["bonded_contact_scale"] = bond_scale
        out["bonded_throughput_ratio_runs"] = per_repeat("bonded", "planes")
        out["bonded_throughput_ratio"] = statistics.median(out["bonded_throughput_ratio_runs"])
    if "planes" in out and "mesh" in out:
        out["mesh_cost_ratio_runs"] = per_repeat("planes", "mesh")
        out["mesh_cost_ratio"] = statistics.median(out["mesh_cost_ratio_runs"])
    if scaling:
        sc = []
        for label, p in (("quarter", B.quarter_pack(pack)), ("tiled_2x2", B.tile_pack(pack, 2, 2))):
            r = B.time_case(p["positions"], p["radii"], steps=steps, repeats=repeats,
                            threads=threads, side_x=p["side_x"], side_y=p["side_y"])
            r["label"] = label
            sc.append(r)
        out["scaling"] = sc
    out["peak_rss_bytes"] = B.peak_rss_bytes()
    rows = []
    for kind in kinds:
        r = out[kind]
        rows += [(f"{kind}: particles, steps", f"{r['particles']}, {r['steps']}"),
                 (f"{kind}: throughput (median of {repeats})",
                  f"{r['particle_steps_per_s_median'] / 1e6:.2f} M particle-steps/s"),
                 (f"{kind}: runs", ", ".join(f"{v / 1e6:.2f}" for v in
                                              r["particle_steps_per_s_runs"])),
                 (f"{kind}: contacts / pairs listed", f"{r['contacts']} / {r['pairs_listed']}"),
                 (f"{kind}: intact bonds", f"{r['bonds']}"),
                 (f"{kind}: rebuilds in timed steps", f"{r['rebuilds']}"),
                 (f"{kind}: threads", f"{r['threads']}"),
                 (f"{kind}: memory (traced peak / RSS growth)",
                  f"{r['memory']['traced_peak_bytes_per_particle']:.0f} / "
                  f"{r['memory']['rss_growth_bytes_per_particle']:.0f} B per particle")]
    if "mesh_cost_ratio" in out:
        rows.append(("mesh / planes cost per step (median; repeats)",
                     f"{out['mesh_cost_ratio']:.3f}; "
                     + ", ".join(f"{v:.3f}" for v in out["mesh_cost_ratio_runs"])))
    if "bonded_throughput_ratio" in out:
        rows.append(("bonded / unbonded throughput (median; repeats)",
                     f"{out['bonded_throughput_ratio']:.3f}; "
                     + ", ".join(f"{v:.3f}" for v in out["bonded_throughput_ratio_runs"])))
    for r in out.get("scaling", []):
        rows.append((f"scaling {r['label']} ({r['particles']} particles)",
                     f"{r['particle_steps_per_s_median'] / 1e6:.2f} M particle-steps/s"))
    if compile_:
        rows.append(("compile: empty cache / warm cache",
                     f"{out['compile']['empty_cache_s']:.1f} s / "
                     f"{out['compile']['warm_cache_s']:.2f} s"))
    rows.append(("peak RSS of this process", f"{out['peak_rss_bytes'] / 2**20:.0f} MiB"))
    _emit(out, as_json, f"benchmark {case}", rows)


def register(app: typer.Typer) -> None:
    app.command()(demo)
    app.command()(bench)
