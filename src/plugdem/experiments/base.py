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

import fnmatch
import json
import math
import os
import re
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from numbers import Integral
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

import plugdem


@dataclass(frozen=True)
class Curve:
    """A declared curve of an experiment's Result: its unit and what it is."""

    unit: str
    description: str = ""


#: the bond-break log a bonded test's Result carries (:func:`break_curves` fills it)
BREAK_CURVES = {"break_time_s": Curve("s", "time of each bond break"),
                "break_mode": Curve("", "how each bond broke (text)")}


def break_curves(breaks, t0_s: float = 0.0) -> dict[str, np.ndarray]:
    """The :data:`BREAK_CURVES` of ``breaks`` (the engine's break records): each break's
    time since ``t0_s`` (s) and how it broke."""
    return {"break_time_s": np.array([b.time_s - t0_s for b in breaks]),
            "break_mode": np.array([b.mode for b in breaks], dtype=str)}


# a {placeholder} in a declared name: a key such as a normal stress (50, 12.5) or an index
_KEY = r"[A-Za-z0-9.+\-]+"


def _name_regex(pattern: str) -> re.Pattern:
    parts = re.split(r"\{[A-Za-z_]*\}", pattern)
    return re.compile("^" + _KEY.join(re.escape(p) for p in parts) + "$")


def declared_name(declared: Iterable[str], name: str) -> str | None:
    """The declaration (``"profile_{k}_r"`` or an exact name) that covers ``name``, or
    None. A ``{…}`` placeholder stands for one key without underscores (``50``, ``3``,
    ``12.5``)."""
    for d in declared:
        if d == name or ("{" in d and _name_regex(d).match(name)):
            return d
    return None


def _swapped_pair(path: str) -> str | None:
    keys = path.split(".")
    if len(keys) == 3 and keys[0] in ("interactions", "bonds") and keys[1].count("-") == 1:
        a, b = keys[1].split("-")
        return f"{keys[0]}.{b}-{a}.{keys[2]}"
    return None


def parameter_used(patterns: Iterable[str], path: str) -> bool:
    """Whether the dotted parameter ``path`` matches one of ``patterns`` (glob patterns
    such as ``interactions.substrate-substrate.*``); a material pair matches in either
    order (``interactions.steel-substrate.*`` covers ``interactions.substrate-steel.…``)."""
    paths = [path, *filter(None, [_swapped_pair(path)])]
    return any(fnmatch.fnmatchcase(p, pat) for pat in patterns for p in paths)


def wall_material(name: str) -> tuple[str, ...]:
    """The parameters of a wall material that act (elastic constants: walls have no
    mass, so the density does nothing)."""
    return tuple(f"materials.{name}.{f}" for f in ("poisson", "shear_modulus",
                                                    "youngs_modulus"))


# ---- checking an experiment's own settings (one message style for all) ---------------
def _interval(lo: float, hi: float, lo_open: bool, hi_open: bool) -> str:
    if hi == math.inf:
        return f"{'>' if lo_open else '≥'} {lo:g}"
    return f"in {'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"


def setting_number(experiment: str, name: str, value, lo: float = 0.0, hi: float = math.inf,
                   *, lo_open: bool = True, hi_open: bool = False, unit: str = "") -> float:
    """``value`` as a finite float inside the interval from ``lo`` to ``hi`` (open or
    closed at each end), or a ValueError naming the experiment, the setting, the allowed
    interval (with ``unit``, e.g. ``" m"``) and the value given."""
    allowed = _interval(lo, hi, lo_open, hi_open) + unit
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{experiment}: {name} must be a number {allowed}, "
                         f"got {value!r}") from None
    inside = (v > lo if lo_open else v >= lo) and (v < hi if hi_open else v <= hi)
    if not (math.isfinite(v) and inside):
        raise ValueError(f"{experiment}: {name} must be {allowed}, got {value!r}")
    return v


def setting_threads(experiment: str, threads) -> int | None:
    """numba threads for a run: None (the engine's choice) or a positive integer; not a
    setting of the test (results do not depend on it)."""
    if threads is not None and (isinstance(threads, bool) or not isinstance(threads, Integral)
                                or threads < 1):
        raise ValueError(f"{experiment}: threads must be a positive integer or None, "
                         f"got {threads!r}")
    return None if threads is None else int(threads)


def setting_plug_options(experiment: str, plug_options: Mapping | None) -> dict:
    """Extra settings of the composite an experiment builds
    (:func:`plugdem.build.composite.plug_settings`), less those the experiment owns."""
    out = dict(plug_options or {})
    if "quick" in out or "remove_cell" in out:
        raise ValueError(f"{experiment}: plug_options may not set 'quick' or 'remove_cell' "
                         "(use the experiment's quick flag)")
    return out


def check_output_dir(experiment: str, vtk: bool, plots: bool, out_dir) -> None:
    """VTK series and plots are files: they need a folder."""
    if (vtk or plots) and not out_dir:
        raise ValueError(f"{experiment}: vtk=True and plots=True write files: give out_dir "
                         "as well")


class UndeclaredOutputError(TypeError):
    """An experiment's Result carries a response or curve its class does not declare
    (a programming error in the experiment, not a user's input error)."""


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

    Subclasses implement ``_run(params, seed)`` returning a Result, accept ``quick:
    bool`` plus their own settings, and declare at class level what they offer:

    * ``responses``: name → unit of every response the Result may carry;
    * ``curves``: name → :class:`Curve` of every curve it may carry; a ``{k}`` in a
      name stands for a key (``profile_{k}_r``: one per sector);
    * ``parameters_used``: glob patterns of the dotted preset paths the test really
      applies from ``params`` (``interactions.substrate-substrate.*``). A campaign
      refuses a factor no experiment of its block uses (:func:`parameter_used`), and
      ``plugdem run --set`` a path the test does not use.

    :meth:`run` checks the Result against ``responses`` and ``curves``: anything
    undeclared raises :class:`UndeclaredOutputError`.
    """

    name: ClassVar[str] = "experiment"
    responses: ClassVar[dict[str, str]] = {}
    curves: ClassVar[dict[str, Curve]] = {}
    parameters_used: ClassVar[tuple[str, ...]] = ()

    @classmethod
    def uses_parameter(cls, path: str) -> bool:
        """Whether this test applies the parameter ``path`` (see ``parameters_used``); an
        alias (:data:`plugdem.presets.ALIASES`: ``X9``) when it sets a path it applies."""
        from plugdem.presets import ALIASES

        alias = ALIASES.get(path)
        return any(parameter_used(cls.parameters_used, p)
                   for p in (alias.paths if alias is not None else [path]))

    @classmethod
    def unused_parameters(cls, paths: Iterable[str]) -> list[str]:
        """A message for each of ``paths`` this test does not apply (empty: all used)."""
        return [f"parameter {p!r} is not used by the {cls.name} test, so it would change "
                f"nothing; {cls.name} uses: {', '.join(cls.parameters_used) or '(none)'}"
                for p in paths if not cls.uses_parameter(p)]

    def check_result(self, result: Result) -> None:
        """Raise :class:`UndeclaredOutputError` if ``result`` carries a response or curve
        this class does not declare, or a response in another unit than declared."""
        problems = []
        for n, r in result.responses.items():
            d = declared_name(self.responses, n)
            if d is None:
                problems.append(f"response {n!r} is not declared")
            elif r.unit != self.responses[d]:
                problems.append(f"response {n!r} is in {r.unit!r}, declared in "
                                f"{self.responses[d]!r}")
        problems += [f"curve {n!r} is not declared" for n in result.curves
                     if declared_name(self.curves, n) is None]
        if problems:
            where = f"{type(self).__module__}.{type(self).__qualname__}"
            raise UndeclaredOutputError(
                f"experiment {self.name!r}: " + "; ".join(problems) + f" (declare it in "
                f"{where}.responses / .curves; declared responses: "
                f"{', '.join(self.responses) or '(none)'}; curves: "
                f"{', '.join(self.curves) or '(none)'})")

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
        self.check_result(result)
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
