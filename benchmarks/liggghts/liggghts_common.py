"""Shared helpers for the LIGGGHTS reference benchmarks (stdlib + numpy only).

Nothing here is LIGGGHTS code: we only write its input files, run the
``liggghts`` executable (Debian package ``liggghts``) and read its log.
"""

from __future__ import annotations

import math
import os
import re
import shutil
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent

# --- the study's substrate ("pack" case) -------------------------------------------
DENSITY = 541.87  # kg/m^3, substrate
DT = 7.8e-6  # s
DIAMETERS = (0.001, 0.002, 0.003)  # m
MASS_FRACTIONS = (0.6066, 0.2486, 0.1448)
BOX_XY = 0.04  # m, pack box side
DOMAIN_TOP = 0.1  # m, default top of the simulation domain (open box, no wall there)

INSTALL_HINT = (
    "LIGGGHTS is not installed (no 'liggghts' executable on PATH). On Debian/Ubuntu:\n"
    "    apt-get install -y liggghts      # LIGGGHTS-PUBLIC 3.8.0, brings Open MPI\n"
    "or point LIGGGHTS_BIN at the executable (e.g. a self-built lmp_auto)."
)


class LiggghtsError(RuntimeError):
    pass


# --- finding and identifying the executables ---------------------------------------
def find_liggghts() -> str:
    env = os.environ.get("LIGGGHTS_BIN")
    if env:
        path = shutil.which(env) or (env if os.access(env, os.X_OK) else None)
        if not path:
            raise LiggghtsError(f"LIGGGHTS_BIN={env!r} is not an executable.\n" + INSTALL_HINT)
        return path
    for name in ("liggghts", "lmp_auto", "lmp_ubuntu", "lmp_fedora"):
        path = shutil.which(name)
        if path:
            return path
    raise LiggghtsError(INSTALL_HINT)


def find_mpirun() -> str | None:
    for name in ("mpirun", "mpiexec"):
        path = shutil.which(name)
        if path:
            # Open MPI derives its prefix from the path; /bin/mpirun on merged-/usr fails
            return os.path.realpath(path)
    return None


def liggghts_version(binary: str) -> str:
    """'LIGGGHTS-PUBLIC 3.8.0 (Debian 3.8.0+repack1-9+b2)' or whatever can be found."""
    version = "unknown"
    try:
        out = subprocess.run(
            [binary, "-h"], stdin=subprocess.DEVNULL, capture_output=True, text=True, timeout=60
        ).stdout
        m = re.search(r"LIGGGHTS \(Version ([^,)]+)", out)
        if m:
            version = m.group(1).strip()
    except (OSError, subprocess.SubprocessError):
        pass
    if shutil.which("dpkg-query"):
        try:
            deb = subprocess.run(
                ["dpkg-query", "-W", "-f=${Version}", "liggghts"],
                capture_output=True,
                text=True,
                timeout=30,
            ).stdout.strip()
            if deb:
                version += f" (Debian package liggghts {deb})"
        except (OSError, subprocess.SubprocessError):
            pass
    return version


def mpi_version(mpirun: str | None) -> str:
    if not mpirun:
        return "none"
    try:
        out = subprocess.run([mpirun, "--version"], capture_output=True, text=True, timeout=30)
        return (out.stdout or out.stderr).strip().splitlines()[0]
    except (OSError, subprocess.SubprocessError, IndexError):
        return "unknown"


# --- running ------------------------------------------------------------------------
def liggghts_command(
    binary: str, nproc: int, mpirun: str | None, extra_mpi: list[str]
) -> list[str]:
    if nproc == 1:
        return [binary]
    if not mpirun:
        raise LiggghtsError(
            f"{nproc} processes need mpirun (Open MPI); apt-get install -y openmpi-bin"
        )
    cmd = [mpirun]
    if hasattr(os, "geteuid") and os.geteuid() == 0:
        cmd.append("--allow-run-as-root")
    if nproc > (os.cpu_count() or 1):
        cmd.append("--oversubscribe")
    cmd += list(extra_mpi) + ["-np", str(nproc), binary]
    return cmd


def run_deck(
    binary: str,
    deck: str,
    variables: dict[str, object],
    workdir: Path,
    nproc: int = 1,
    mpirun: str | None = None,
    extra_mpi: list[str] | None = None,
    tag: str = "run",
    timeout: float | None = None,
    echo: bool = False,
) -> tuple[str, float]:
    """Run ``deck`` (a file in ``workdir``) and return (log text, wall seconds).

    Screen output goes to a file rather than ``-screen none``: the Debian build
    segfaults in Region::reset_random (fix insert/pack) when the screen is closed.
    """
    cmd = liggghts_command(binary, nproc, mpirun, extra_mpi or [])
    log = workdir / f"log.{tag}"
    cmd += ["-in", deck, "-log", log.name, "-nocite"]
    for key, value in variables.items():
        cmd += ["-var", key, str(value)]
    screen = workdir / f"screen.{tag}"
    t0 = time.perf_counter()
    with open(screen, "w") as fh:
        if echo:
            print("  $ " + " ".join(cmd), file=sys.stderr)
        try:
            proc = subprocess.run(
                cmd,
                cwd=workdir,
                stdin=subprocess.DEVNULL,
                stdout=fh,
                stderr=subprocess.STDOUT,
                timeout=timeout,
            )
        except subprocess.TimeoutExpired as exc:
            raise LiggghtsError(f"LIGGGHTS ({tag}) ran past {timeout} s") from exc
    wall = time.perf_counter() - t0
    text = log.read_text(errors="replace") if log.exists() else ""
    if proc.returncode != 0 or "ERROR" in text:
        tail = screen.read_text(errors="replace")[-3000:]
        raise LiggghtsError(
            f"LIGGGHTS ({tag}) failed with exit code {proc.returncode}:\n  {' '.join(cmd)}\n{tail}"
        )
    return text, wall


def copy_decks(workdir: Path, *names: str) -> None:
    for name in ("materials.in",) + names:
        shutil.copy(HERE / name, workdir / name)


# --- LIGGGHTS log parsing -----------------------------------------------------------
_LOOP = re.compile(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms")


def parse_runs(text: str) -> list[dict]:
    """One dict per ``run`` command in a LIGGGHTS log, in order."""
    runs = []
    matches = list(_LOOP.finditer(text))
    for k, m in enumerate(matches):
        end = matches[k + 1].start() if k + 1 < len(matches) else len(text)
        block = text[m.end() : end]
        run = {
            "loop_time_s": float(m.group(1)),
            "processes": int(m.group(2)),
            "steps": int(m.group(3)),
            "atoms": int(m.group(4)),
        }

        def grab(pattern, conv=float, block=block):
            mm = re.search(pattern, block)
            return conv(mm.group(1)) if mm else None

        run["total_neighbors"] = grab(r"Total # of neighbors = (\d+)", int)
        run["neighbors_per_particle"] = grab(r"Ave neighs/atom = ([0-9.eE+-]+)")
        run["rebuilds"] = grab(r"Neighbor list builds = (\d+)", int)
        run["dangerous_builds"] = grab(r"Dangerous builds = (\d+)", int)
        breakdown = {}
        for part in ("Pair", "Neigh", "Comm", "Outpt", "Other", "Modify"):
            mm = re.search(part + r"\s+time \(%\) = ([0-9.eE+-]+) \(([0-9.eE+-]+)\)", block)
            if mm:
                breakdown[part.lower()] = float(mm.group(1))
        run["time_breakdown_s"] = breakdown
        runs.append(run)
    return runs


def thermo_rows(text: str) -> list[dict]:
    """Thermo rows (by column name) of every thermo block in ``text``."""
    rows = []
    header = None
    for line in text.splitlines():
        parts = line.split()
        if parts and parts[0] == "Step":
            header = parts
            continue
        if header and len(parts) == len(header):
            try:
                vals = [float(v) for v in parts]
            except ValueError:
                header = None
                continue
            rows.append(dict(zip(header, vals, strict=True)))
        elif header and not line.strip():
            continue
        else:
            header = None
    return rows


def timed_run(text: str) -> dict:
    """The run between the PLUGDEM_TIMED_RUN_BEGIN / _END markers of a deck."""
    start = text.find("PLUGDEM_TIMED_RUN_BEGIN")
    if start < 0:
        raise LiggghtsError("timed-run marker not found in the LIGGGHTS log")
    runs = parse_runs(text[start:])
    if not runs:
        raise LiggghtsError("no 'Loop time' line after the timed-run marker")
    run = runs[0]
    rows = thermo_rows(text[start : text.find("Loop time", start)])
    if rows:
        run["thermo_first"], run["thermo_last"] = rows[0], rows[-1]
    return run


# --- packings -----------------------------------------------------------------------
def load_packing(path: str | Path) -> dict:
    with np.load(path, allow_pickle=False) as z:
        if "positions" not in z or "radii" not in z:
            raise LiggghtsError(f"{path}: needs arrays 'positions' (N,3) and 'radii' (N,)")
        pos = np.asarray(z["positions"], dtype=float)
        rad = np.asarray(z["radii"], dtype=float).reshape(-1)
        if pos.ndim != 2 or pos.shape[1] != 3 or pos.shape[0] != rad.shape[0]:
            raise LiggghtsError(f"{path}: positions {pos.shape} / radii {rad.shape} mismatch")
        box_lo = np.asarray(z["box_lo"], float) if "box_lo" in z else np.zeros(3)
        box_hi = (
            np.asarray(z["box_hi"], float)
            if "box_hi" in z
            else np.array([BOX_XY, BOX_XY, DOMAIN_TOP])
        )
        density = float(z["density"]) if "density" in z else DENSITY
    return {"positions": pos, "radii": rad, "box_lo": box_lo, "box_hi": box_hi, "density": density}


def save_packing(path: str | Path, positions, radii, box_lo, box_hi, **extra) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(
        path,
        positions=np.asarray(positions, float),
        radii=np.asarray(radii, float),
        box_lo=np.asarray(box_lo, float),
        box_hi=np.asarray(box_hi, float),
        **extra,
    )


def spatial_order(positions: np.ndarray, cell: float) -> np.ndarray:
    """Permutation sorting particles by row-major bins of size ``cell`` (z, y, x)."""
    lo = positions.min(axis=0)
    idx = np.floor((positions - lo) / cell).astype(np.int64)
    return np.lexsort((idx[:, 0], idx[:, 1], idx[:, 2]))


def write_data_file(path: Path, positions, radii, density, box_lo, box_hi, order="spatial"):
    """LIGGGHTS data file, atom_style sphere: ``id type diameter density x y z``.

    The simulation box is the wall box grown by 1 mm on the sides and below, and up to
    max(box_hi z, highest particle top + 5 mm) above; boundary f f f is set by the deck.
    ``order``: 'file' keeps the npz order, 'spatial' sorts by bins of the largest diameter
    + skin (row-major z, y, x), 'shuffled' permutes randomly (to show what order costs when
    LIGGGHTS's own atom sorting is switched off; with it on, as by default, LIGGGHTS
    re-sorts at setup anyway).
    """
    pos = np.asarray(positions, float)
    rad = np.asarray(radii, float)
    if order == "spatial":
        perm = spatial_order(pos, 2 * rad.max() + 0.0005)
        pos, rad = pos[perm], rad[perm]
    elif order == "shuffled":
        perm = np.random.default_rng(12345).permutation(len(rad))
        pos, rad = pos[perm], rad[perm]
    elif order != "file":
        raise ValueError(order)
    margin = 0.001
    lo = np.array(box_lo, float) - margin
    hi = np.array(box_hi, float)
    hi[:2] += margin
    hi[2] = max(hi[2], float((pos[:, 2] + rad).max()) + 0.005)
    lo = np.minimum(lo, (pos - rad[:, None]).min(axis=0) - margin)
    hi = np.maximum(hi, (pos + rad[:, None]).max(axis=0) + margin)
    dens = np.broadcast_to(np.asarray(density, float), rad.shape)
    n = len(rad)
    with open(path, "w") as fh:
        fh.write(
            "plugdem pack benchmark packing (atom_style sphere: id type diameter density x y z)\n\n"
        )
        fh.write(f"{n} atoms\n2 atom types\n\n")
        for k, ax in enumerate("xyz"):
            fh.write(f"{lo[k]:.10g} {hi[k]:.10g} {ax}lo {ax}hi\n")
        fh.write("\nAtoms\n\n")
        data = np.column_stack([np.arange(1, n + 1), np.ones(n), 2 * rad, dens, pos])
        np.savetxt(fh, data, fmt=["%d", "%d", "%.10g", "%.10g", "%.12g", "%.12g", "%.12g"])
    return lo, hi


def read_dump(path: Path) -> dict:
    """Read a LIGGGHTS ``write_dump ... custom`` text file into arrays by column name."""
    lines = Path(path).read_text().splitlines()
    for k, line in enumerate(lines):
        if line.startswith("ITEM: ATOMS"):
            cols = line.split()[2:]
            body = lines[k + 1 :]
            break
    else:
        raise LiggghtsError(f"{path}: no 'ITEM: ATOMS' section")
    arr = np.loadtxt(body, ndmin=2) if body else np.zeros((0, len(cols)))
    return {c: arr[:, j] for j, c in enumerate(cols)}


# --- packing measures ---------------------------------------------------------------
def _cap_volume(r, h):
    """Volume of the part of a sphere of radius r below height h above its bottom (0..2r)."""
    h = np.clip(h, 0.0, 2 * r)
    return math.pi * h * h * (3 * r - h) / 3.0


def packing_stats(positions, radii, box_lo, box_hi, density=DENSITY, cell=0.003) -> dict:
    """Densities of a settled box packing, with the definitions spelled out.

    * ``top_height_m`` H: the x-y cross-section is cut into square cells of ``cell``
      (3 mm = the largest diameter); in each cell the highest particle top z + r is
      taken, H is the mean of those maxima (z measured from the floor).
    * ``bulk_density_kg_m3`` = total particle mass / (Lx * Ly * H).
    * ``solid_fraction_slab``: solid volume inside the horizontal slab
      d_max <= z - z0 <= H - 2 d_max (exact sphere/slab intersections) / slab volume,
      over the whole cross-section (side-wall layers included).
    * ``solid_fraction_core``: the same slab, only x, y at least d_max from the side
      walls (voxel count on a 0.1 mm grid, about 0.5 % uncertain).
    """
    pos = np.asarray(positions, float)
    rad = np.asarray(radii, float)
    lo = np.asarray(box_lo, float)
    hi = np.asarray(box_hi, float)
    lx, ly = hi[0] - lo[0], hi[1] - lo[1]
    z = pos[:, 2] - lo[2]
    nx, ny = max(1, int(round(lx / cell))), max(1, int(round(ly / cell)))
    ix = np.clip(((pos[:, 0] - lo[0]) / lx * nx).astype(int), 0, nx - 1)
    iy = np.clip(((pos[:, 1] - lo[1]) / ly * ny).astype(int), 0, ny - 1)
    tops = np.full(nx * ny, -np.inf)
    np.maximum.at(tops, ix * ny + iy, z + rad)
    tops = tops[np.isfinite(tops)]
    height = float(tops.mean())
    mass = float(np.sum(density * 4.0 / 3.0 * math.pi * rad**3))
    bulk = mass / (lx * ly * height)

    dmax = 2 * float(rad.max())
    za, zb = dmax, height - 2 * dmax
    stats = {
        "n_particles": int(len(rad)),
        "mass_kg": mass,
        "top_height_m": height,
        "top_height_max_m": float((z + rad).max()),
        "bulk_density_kg_m3": bulk,
        "solid_fraction_bulk": bulk / density,
        "slab_z_m": [za, zb],
    }
    if zb > za:
        vol = _cap_volume(rad, zb - (z - rad)) - _cap_volume(rad, za - (z - rad))
        stats["solid_fraction_slab"] = float(vol.sum() / (lx * ly * (zb - za)))
        stats["solid_fraction_core"] = _core_fraction(pos - lo, rad, lx, ly, za, zb, dmax)
    number = np.array([np.sum(np.isclose(2 * rad, d, rtol=1e-3)) for d in DIAMETERS])
    stats["number_by_diameter_mm"] = {
        f"{d * 1e3:g}": int(c) for d, c in zip(DIAMETERS, number, strict=True)
    }
    return stats


def _core_fraction(pos, rad, lx, ly, za, zb, margin, h=1e-4) -> float:
    x0, x1, y0, y1 = margin, lx - margin, margin, ly - margin
    nxv, nyv, nzv = (int((x1 - x0) / h), int((y1 - y0) / h), int((zb - za) / h))
    if min(nxv, nyv, nzv) <= 0:
        return float("nan")
    grid = np.zeros((nxv, nyv, nzv), dtype=bool)
    org = np.array([x0, y0, za])
    sel = (
        (pos[:, 0] + rad > x0)
        & (pos[:, 0] - rad < x1)
        & (pos[:, 1] + rad > y0)
        & (pos[:, 1] - rad < y1)
        & (pos[:, 2] + rad > za)
        & (pos[:, 2] - rad < zb)
    )
    shape = np.array(grid.shape)
    for c, r in zip(pos[sel], rad[sel], strict=True):
        a = np.maximum(np.floor((c - r - org) / h).astype(int), 0)
        b = np.minimum(np.ceil((c + r - org) / h).astype(int) + 1, shape)
        gx = org[0] + (np.arange(a[0], b[0]) + 0.5) * h - c[0]
        gy = org[1] + (np.arange(a[1], b[1]) + 0.5) * h - c[1]
        gz = org[2] + (np.arange(a[2], b[2]) + 0.5) * h - c[2]
        inside = (gx[:, None, None] ** 2 + gy[None, :, None] ** 2 + gz[None, None, :] ** 2) <= r * r
        grid[a[0] : b[0], a[1] : b[1], a[2] : b[2]] |= inside
    return float(grid.mean())


def median(values):
    return statistics.median(values) if values else float("nan")
