"""The virtual laboratory's common parts: ``Experiment``, ``Result``, the registry.

An experiment is configured by its constructor (validated settings, a ``quick`` or
``standard`` configuration) and run with ``run(params, seed) -> Result``. ``params`` maps
parameter names (the names a calibration varies, e.g. ``"substrate-substrate.restitution"``)
to values; everything not given comes from the preset. Same settings, params and seed →
the same Result, bit for bit.

A :class:`Result` holds named responses with units, curves (arrays), the exact inputs,
seed, plugdem version and wall time, and saves itself as JSON + NPZ (+ optional PNG and
VTK written by the experiment).
"""

from __future__ import annotations

import json
import math
import os
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

import plugdem


@dataclass
class Response:
    value: float
    unit: str
    description: str = ""


@dataclass
class Result:
    """The outcome of one virtual test."""

    experiment: str
    responses: dict[str, Response]
    curves: dict[str, np.ndarray] = field(default_factory=dict)
    inputs: dict[str, Any] = field(default_factory=dict)
    seed: int = 0
    version: str = plugdem.__version__
    wall_time_s: float = 0.0
    info: dict[str, Any] = field(default_factory=dict)
    files: dict[str, str] = field(default_factory=dict)

    def __getitem__(self, name: str) -> float:
        return self.responses[name].value

    def values(self) -> dict[str, float]:
        return {k: r.value for k, r in self.responses.items()}

    def to_dict(self) -> dict:
        return {
            "experiment": self.experiment,
            "responses": {k: {"value": _num(r.value), "unit": r.unit,
                              "description": r.description}
                          for k, r in self.responses.items()},
            "inputs": _jsonable(self.inputs),
            "seed": self.seed,
            "plugdem_version": self.version,
            "wall_time_s": self.wall_time_s,
            "info": _jsonable(self.info),
            "curves": sorted(self.curves),
            "files": self.files,
        }

    def save(self, directory: str | os.PathLike, stem: str | None = None) -> dict[str, str]:
        """Write ``<stem>.json`` and ``<stem>.npz`` (curves) atomically; returns paths."""
        d = Path(directory)
        d.mkdir(parents=True, exist_ok=True)
        stem = stem or self.experiment
        paths = {"json": str(d / f"{stem}.json"), "npz": str(d / f"{stem}.npz")}
        self.files.update(paths)
        tmp = d / f".{stem}.npz.tmp"
        with open(tmp, "wb") as fh:
            np.savez(fh, **{k: np.asarray(v) for k, v in self.curves.items()})
        os.replace(tmp, paths["npz"])
        tmp = d / f".{stem}.json.tmp"
        tmp.write_text(json.dumps(self.to_dict(), indent=2))
        os.replace(tmp, paths["json"])
        return paths

    @classmethod
    def load(cls, json_path: str | os.PathLike) -> Result:
        data = json.loads(Path(json_path).read_text())
        curves = {}
        npz = Path(json_path).with_suffix(".npz")
        if npz.exists():
            with np.load(npz) as z:
                curves = {k: z[k] for k in z.files}
        return cls(experiment=data["experiment"],
                   responses={k: Response(v["value"], v["unit"], v.get("description", ""))
                              for k, v in data["responses"].items()},
                   curves=curves, inputs=data["inputs"], seed=data["seed"],
                   version=data["plugdem_version"], wall_time_s=data["wall_time_s"],
                   info=data.get("info", {}), files=data.get("files", {}))


def _num(x):
    x = float(x)
    return None if math.isnan(x) else x


def _jsonable(o):
    if isinstance(o, Mapping):
        return {str(k): _jsonable(v) for k, v in o.items()}
    if isinstance(o, list | tuple):
        return [_jsonable(v) for v in o]
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if hasattr(o, "model_dump"):
        return o.model_dump()
    return o


class Experiment:
    """Base class of the virtual tests (see the module docstring).

    Subclasses set ``name`` and ``responses`` (name → unit), implement ``_run(params,
    seed)`` returning a Result, and accept ``quick: bool`` plus their own settings.
    """

    name: ClassVar[str] = "experiment"
    responses: ClassVar[dict[str, str]] = {}

    def __init__(self, *, preset: str | dict = "broccoli", quick: bool = False,
                 out_dir: str | None = None, vtk: bool = False, plots: bool = False,
                 progress: bool = False):
        self.preset = preset
        self.quick = bool(quick)
        self.out_dir = out_dir
        self.vtk = vtk
        self.plots = plots
        self.progress = progress

    def settings(self) -> dict[str, Any]:
        """The settings that define this experiment (for run keys and records)."""
        out = {}
        for k, v in vars(self).items():
            if k.startswith("_") or k in ("out_dir", "vtk", "plots", "progress"):
                continue
            out[k] = _jsonable(v)
        return out

    def run(self, params: Mapping[str, float] | None = None, seed: int = 0) -> Result:
        params = dict(params or {})
        t0 = time.perf_counter()
        result = self._run(params, int(seed))
        result.wall_time_s = time.perf_counter() - t0
        result.seed = int(seed)
        result.inputs = {"params": params, "settings": self.settings()}
        if self.out_dir:
            result.save(self.out_dir)
        return result

    def _run(self, params: dict[str, float], seed: int) -> Result:  # pragma: no cover
        raise NotImplementedError


_REGISTRY: dict[str, Callable[..., Experiment]] = {}


def register(name: str):
    """Class decorator: make an experiment available by name (CLI, campaigns)."""

    def deco(cls):
        _REGISTRY[name] = cls
        cls.name = name
        return cls

    return deco


def get_experiment(name: str) -> Callable[..., Experiment]:
    _load_builtin()
    try:
        return _REGISTRY[name]
    except KeyError:
        raise ValueError(f"unknown experiment {name!r}; available: {sorted(_REGISTRY)}") from None


def available() -> list[str]:
    _load_builtin()
    return sorted(_REGISTRY)


def _load_builtin() -> None:
    import importlib

    for mod in ("repose", "slide", "direct_shear", "compression", "root_shear", "drop",
                "standin", "transplant"):
        try:
            importlib.import_module(f"plugdem.experiments.{mod}")
        except ModuleNotFoundError as exc:
            if exc.name != f"plugdem.experiments.{mod}":
                raise
