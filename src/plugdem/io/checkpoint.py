"""Checkpoints: the whole simulation in one file, restartable bit for bit.

A checkpoint is a NumPy ``.npz`` archive holding a simulation's :meth:`state
<plugdem.engine.simulation.Simulation.state>`: its configuration (JSON, under the key
``config``, with this module's format number and the plugdem version that wrote it) and
its arrays — every particle array, the neighbour lists with their contact and bond
history, each wall's pose, motion and recorded history — each under its own name. It is
written to a temporary name in the same folder and then renamed (``os.replace``), so a
process killed mid-write never leaves a half-written checkpoint under the final name.

This module is the file format only: it knows nothing of ``Simulation`` (which imports
it, in ``save`` / ``load``, and rebuilds itself with ``Simulation.from_state``). Reading
brings a file written in an earlier layout up to the current one (:func:`_upgrade`).

A run of 2N steps and a run of N steps + save + load + N steps end with identical arrays.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import numpy as np

FORMAT_VERSION = 1


def _plugdem_version() -> str:
    try:
        return version("plugdem")
    except PackageNotFoundError:  # running from a source tree without installation
        return "0.0.0+unknown"


def _json_default(o):
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(f"not JSON serialisable: {type(o)}")


def write_checkpoint(path: str | os.PathLike, config: Mapping,
                     arrays: Mapping[str, np.ndarray]) -> Path:
    """Write a state ``(config, arrays)`` to ``path`` (``.npz`` added when missing),
    atomically; returns the path."""
    path = Path(path)
    if path.suffix != ".npz":
        path = path.with_suffix(path.suffix + ".npz") if path.suffix else path.with_suffix(".npz")
    path.parent.mkdir(parents=True, exist_ok=True)
    if "config" in arrays:
        raise ValueError("checkpoint: 'config' is the configuration's key, not an array's")
    header = {"format": FORMAT_VERSION, "plugdem_version": _plugdem_version(), **config}
    out = dict(arrays)
    out["config"] = np.array(json.dumps(header, default=_json_default))
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    with open(tmp, "wb") as fh:
        np.savez(fh, **out)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, path)
    return path


def read_checkpoint(path: str | os.PathLike) -> tuple[dict, dict[str, np.ndarray]]:
    """The state ``(config, arrays)`` saved in ``path``, in the current layout (for
    ``Simulation.from_state``)."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"checkpoint {path} does not exist")
    try:
        z = np.load(path, allow_pickle=False)
        config = json.loads(str(z["config"]))
    except Exception as exc:
        raise ValueError(f"checkpoint {path} is not a readable plugdem checkpoint: {exc}") from None
    with z:
        if config.get("format") != FORMAT_VERSION:
            raise ValueError(f"checkpoint {path}: format {config.get('format')} is not "
                             f"supported (this plugdem reads format {FORMAT_VERSION})")
        arrays = {k: z[k] for k in z.files if k != "config"}
    config.pop("format")
    config.pop("plugdem_version", None)
    _upgrade(config, arrays)
    return config, arrays


def _upgrade(config: dict, arrays: dict[str, np.ndarray]) -> None:
    """Bring a state read from a file of an earlier layout up to the current one, in
    place (a file of the current layout is left as it is). Bonds that kept a full
    parameter row each are regrouped by ``BondSet.from_saved``."""
    for key, default in (("bond_specs", []), ("bond_time", None), ("bond_pairs", None),
                         ("bond_every", None), ("bond_until", None)):
        config.setdefault(key, default)  # written before bonds could be scheduled
    # written before the default domain's initial size was kept: it has not grown yet
    config.setdefault("domain0", None)
    for cfg in config["walls"]:
        # written before a wall's motion kept its update step: updated afresh
        cfg.setdefault("motion_applied", False)
        cfg.setdefault("motion_step", None)
    if "lists/wprim" in arrays and "lists/wdist0" not in arrays:
        # written before wall slots kept their rebuild distance: 0 disables the shortcut
        arrays["lists/wdist0"] = np.zeros(len(arrays["lists/wprim"]))
    if "bonds/pair_bond" not in arrays and "lists/nbr" in arrays:
        # written before bonds were evaluated with their list pairs: no pair is bonded
        # in the saved list; bonds, if any, are indexed afresh at a rebuild before the
        # next step (the contact history is carried over)
        arrays["bonds/pair_bond"] = np.full(len(arrays["lists/nbr"]), -1, dtype=np.int32)
        if len(arrays.get("bonds/bi", ())):
            config["scalars"]["_lists_valid"] = False
