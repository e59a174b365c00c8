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
from types import UnionType
from typing import Annotated, Any, ClassVar, Literal, TypeVar, Union, get_args, get_origin

import annotated_types
import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError
from pydantic.fields import FieldInfo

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


class ExperimentSettings(BaseModel):
    """Base of an experiment's settings model (``Experiment.settings``): unknown keys,
    inf and NaN are refused; a field with an ``alias`` (a keyword kept from before the
    name carried its unit) is given and recorded under the alias, or by its name."""

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False,
                              populate_by_name=True)


#: the unit a settings field's name ends in → how it is written (``""``: a pure number).
#: The rule (``tests/experiments/test_declarations.py``): a real-valued field's name ends
#: in one of these; booleans, ``Literal`` choices and integers (counts) are free; a pure
#: number whose name cannot end in a dimensionless word says so with ``DIMENSIONLESS``.
UNIT_SUFFIXES = {"_m": "m", "_mm": "mm", "_s": "s", "_m_s": "m/s", "_mm_s": "mm/s",
                 "_m_s2": "m/s²", "_deg": "deg", "_deg_s": "deg/s", "_pa": "Pa",
                 "_kpa": "kPa", "_n": "N", "_percent": "%", "_d": "mean diameters",
                 "_fraction": "", "_ratio": "", "_factor": "", "_scale": "",
                 "_damping": ""}
#: ``Field(json_schema_extra=DIMENSIONLESS)``: a pure number (a fraction, a parameter
#: value) whose name does not end in one of :data:`UNIT_SUFFIXES`
DIMENSIONLESS = {"unit": "1"}


def field_unit(name: str) -> str | None:
    """The unit :data:`UNIT_SUFFIXES` reads from a field's name (the longest suffix that
    fits), or None if the name ends in none."""
    fits = [s for s in UNIT_SUFFIXES if name.endswith(s)]
    return UNIT_SUFFIXES[max(fits, key=len)] if fits else None


def _bounds(info) -> tuple[float | None, float | None, bool, bool]:
    lo = hi = None
    lo_open = hi_open = False
    for m in info.metadata:
        if isinstance(m, annotated_types.Gt):
            lo, lo_open = m.gt, True
        elif isinstance(m, annotated_types.Ge):
            lo, lo_open = m.ge, False
        elif isinstance(m, annotated_types.Lt):
            hi, hi_open = m.lt, True
        elif isinstance(m, annotated_types.Le):
            hi, hi_open = m.le, False
    return lo, hi, lo_open, hi_open


def field_types(annotation) -> list:
    """The types of a field's annotation, ``None`` left out (``float | None`` → float)."""
    args = get_args(annotation) if get_origin(annotation) in (Union, UnionType) else ()
    return [a for a in (args or (annotation,)) if a is not type(None)]


def allowed_values(name: str, info) -> str:
    """What a settings field allows, in the words of :func:`validate_settings`'s messages:
    ``in (0, 5] m``, ``≥ 0``, ``an integer in [2, 12]``, ``one of ['a', 'b']``."""
    kinds = field_types(info.annotation)
    unit = field_unit(name)
    unit = f" {unit}" if unit else ""
    if len(kinds) == 1 and get_origin(kinds[0]) is Literal:
        return f"one of {list(get_args(kinds[0]))}"
    words = [list(get_args(k)) for k in kinds if get_origin(k) is Literal]
    if words and len(words) < len(kinds):  # a number or a word: ``≥ 1 or one of ['auto']``
        numbers = [k for k in kinds if get_origin(k) is not Literal]
        if len(numbers) == 1 and get_origin(numbers[0]) is Annotated:
            base, *meta = get_args(numbers[0])
            part = FieldInfo.from_annotation(Annotated[base, *meta])
            number = allowed_values(name, part)
        else:
            number = "a finite number" + unit
        return f"{number} or one of {[w for ws in words for w in ws]}"
    if kinds == [bool]:
        return "true or false"
    if len(kinds) == 1 and get_origin(kinds[0]) is tuple:
        items = get_args(kinds[0])
        return ("numbers" if Ellipsis in items else f"{len(items)} numbers") + unit
    lo, hi, lo_open, hi_open = _bounds(info)
    if lo is not None and hi is not None:
        interval = _interval(lo, hi, lo_open, hi_open)
    elif lo is not None:
        interval = f"{'>' if lo_open else '≥'} {lo:g}"
    elif hi is not None:
        interval = f"{'<' if hi_open else '≤'} {hi:g}"
    else:
        return ("an integer" if kinds == [int] else "a finite number") + unit
    return ("an integer " if kinds == [int] else "") + interval + unit


_NOT_A_NUMBER = {"float_parsing", "float_type", "int_parsing", "int_type", "int_from_float",
                 "finite_number"}

M = TypeVar("M", bound=BaseModel)


def validate_settings(experiment: str, model: type[M], values: Mapping[str, Any]) -> M:
    """``values`` (field names or their aliases) as ``model``, or one ValueError in the
    one style for every experiment: the experiment, each setting, what it allows and the
    value given (``drop: drop_height_m must be in (0, 5] m, got 0``); a check of the
    model's own (a ``ValueError`` in a validator) keeps its words."""
    values = dict(values)
    try:
        return model.model_validate(values)
    except ValidationError as exc:
        problems = [_problem(model, values, e) for e in exc.errors()]
        raise ValueError(f"{experiment}: " + "; ".join(dict.fromkeys(problems))) from None


def number_as_given(given, checked):
    """``given`` where it is a plain number equal to the validated ``checked`` (an ``int``
    stays an ``int``), else ``checked``: the settings records of earlier campaigns, and so
    their run keys, hold ``2`` where the caller wrote 2, not ``2.0``."""
    if (isinstance(given, int | float) and not isinstance(given, bool)
            and checked is not None and given == checked):
        return given
    return checked


def _problem(model: type[BaseModel], values: dict, e: dict) -> str:
    name = str(e["loc"][0]) if e["loc"] else ""
    if e["type"] == "value_error":  # the model's own check: its message as written
        msg = str(e["ctx"]["error"]) if "ctx" in e else e["msg"]
        return msg if not name or name in msg else f"{name}: {msg}"
    fields = {(i.alias or n): (n, i) for n, i in model.model_fields.items()}
    fields.update({n: (n, i) for n, i in model.model_fields.items()})
    if name not in fields:
        if e["type"] == "extra_forbidden":
            return (f"unknown setting {name!r}; settings: "
                    f"{', '.join(sorted(i.alias or n for n, i in model.model_fields.items()))}")
        return f"{name}: {e['msg']}".lstrip(": ")
    field_name, info = fields[name]
    if e["type"] == "missing" and len(e["loc"]) == 1:
        return f"{name} must be given ({allowed_values(field_name, info)})"
    value = values.get(name, values.get(field_name, e.get("input")))
    allowed = allowed_values(field_name, info)
    if e["type"] in _NOT_A_NUMBER and field_types(info.annotation) == [float] \
            and not allowed.startswith("a finite"):
        allowed = "a number " + allowed
    about = f" ({info.description})" if info.description else ""
    return f"{name} must be {allowed}, got {value!r}{about}"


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


def root_inertia_field(default: float | str = 1.0):
    """The ``root_inertia_scale`` setting of a quasi-static test on the plug composite:
    1 (off), a factor ≥ 1, or ``"auto"`` (:func:`scale_root_inertia`)."""
    return Field(default, json_schema_extra=DIMENSIONLESS, description=(
        "inertia scaling of the root spheres, weight kept (Simulation.scale_inertia): 1 "
        "off, a factor >= 1, or 'auto': the factor at which the root's own time-step "
        "limit is root_inertia_dt_fraction of the substrate's (docs/experiments/"
        "compression.md section 8)"))


RootInertiaScale = Annotated[float, Field(ge=1.0)] | Literal["auto"]


def root_dt_fraction_field(default: float):
    """The ``root_inertia_dt_fraction`` setting that goes with ``root_inertia_scale``."""
    return Field(default, gt=0.0, le=1.0, json_schema_extra=DIMENSIONLESS, description=(
        "with root_inertia_scale='auto': scale the root until its own time-step limit "
        "is this share of the rest's (1: the substrate sets dt; 0.5: dt half of that, "
        "for a quarter of the factor)"))


def scale_root_inertia(sim, root_ids, setting: float | str,
                       dt_fraction: float = 1.0) -> dict[str, float]:
    """Scale the inertia of the root spheres ``root_ids`` of ``sim`` before its first
    run (``setting``: 1 off, a factor, or ``"auto"``:
    ``Simulation.inertia_scale_for(root_ids, dt_fraction)``); returns what a result's
    info records: the factor and Δt without and with it."""
    dt0 = float(sim.dt)
    factor = (sim.inertia_scale_for(root_ids, dt_fraction) if setting == "auto"
              else float(setting))
    if len(root_ids):
        sim.scale_inertia(factor, root_ids)
    return {"root_inertia_scale": float(factor), "dt_unscaled_s": dt0,
            "dt_s": float(sim.dt)}


def set_rolling_stick(sim, on: bool) -> None:
    """Integrate the EDEM-standard rolling torque on ``sim`` with its static branch (``on``)
    or as the plain explicit law: ``ContactOptions.rolling_stick``, the setting of the
    tests that must see an unbonded substrate at rest (``docs/experiments/repose.md``
    §9). Set on the specimen's build and again on its run (a cached one included)."""
    sim.options = sim.options.model_copy(update={"rolling_stick": bool(on)})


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

    * ``settings``: the pydantic model (an :class:`ExperimentSettings`) of the test's own
      settings, each field with its bounds and a description; its name ends in its unit
      (:data:`UNIT_SUFFIXES`: ``tilt_rate_deg_s``, ``needle_diameter_m``) unless it is a
      boolean, a choice or a count. The constructor resolves the ``quick`` / standard
      defaults and validates once through it (:meth:`validate_settings`); the base
      class's arguments, ``threads`` (results do not depend on it) and ``plug_options``
      (the composite's own settings) are not fields;
    * ``responses``: name → unit of every response the Result may carry;
    * ``curves``: name → :class:`Curve` of every curve it may carry; a ``{k}`` in a
      name stands for a key (``profile_{k}_r``: one per sector);
    * ``parameters_used``: glob patterns of the dotted preset paths the test really
      applies from ``params`` (``interactions.substrate-substrate.*``). A campaign
      refuses a factor no experiment of its block uses (:func:`parameter_used`), and
      ``plugdem run --set`` a path the test does not use.

    :meth:`run` checks the Result against ``responses`` and ``curves``: anything
    undeclared raises :class:`UndeclaredOutputError`. :meth:`settings_record` is what
    makes a run key and goes into a Result's inputs.
    """

    name: ClassVar[str] = "experiment"
    settings: ClassVar[type[BaseModel]] = ExperimentSettings
    responses: ClassVar[dict[str, str]] = {}
    curves: ClassVar[dict[str, Curve]] = {}
    parameters_used: ClassVar[tuple[str, ...]] = ()

    @classmethod
    def validate_settings(cls, values: Mapping[str, Any]) -> BaseModel:
        """``values`` as this test's ``settings`` model, or a ValueError naming the
        test, each wrong setting, what it allows and the value (:func:`validate_settings`)."""
        return validate_settings(cls.name, cls.settings, values)

    def _keep_settings(self, cfg: BaseModel) -> None:
        """Keep the validated ``cfg`` (``self._cfg``) and set each of its fields as a
        public attribute, under its alias where it has one: the keys of
        :meth:`settings_record`."""
        for k, v in cfg.model_dump(by_alias=True).items():
            setattr(self, k, v)
        self._cfg = cfg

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

    def settings_record(self) -> dict[str, Any]:
        """The settings that define this experiment, as recorded: the preset, ``quick``
        and every public attribute the constructor set (run keys, the store's configs, a
        Result's inputs). Its keys and values are those of earlier campaigns: a resumed
        campaign finds its runs by them."""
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
        result.inputs = {"params": params, "settings": self.settings_record()}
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
