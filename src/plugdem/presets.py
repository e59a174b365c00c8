"""Presets: named, shipped parameter sets (TOML) that runs start from and users override.

A preset holds materials, pair interactions, bonds, size distributions, the cell and
root geometry and the gripper, in SI units. The study's broccoli seedling ships as
``broccoli``; ``plugdem calibrate`` writes new presets in the same format. The guide is
``docs/campaigns.md`` ("Presets and parameter paths").

:class:`Preset` is the typed preset: every section is a record whose fields carry their
unit and physical bounds (pydantic ``Field`` metadata); an unknown key is an error naming
it and the keys allowed. :meth:`Preset.with_params` is the one place a parameter path
(``interactions.substrate-steel.static_friction``) or an alias of the study's tables
(:data:`ALIASES`: ``X9``, ``bonding_stiffness_n_per_m3``…) is resolved, checked against
those bounds and applied. The functions below it (:func:`load_preset`,
:func:`apply_params`, :func:`resolve_param`…) are the dict-shaped views older code uses.
"""

from __future__ import annotations

import copy
import difflib
import importlib
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Annotated, Any

from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, ValidationError, model_validator

from plugdem.materials import (
    BondSpec,
    Bounds,
    Interaction,
    Material,
    field_bounds,
    integer_fields,
    numeric_fields,
)

#: the preset tables whose entries are parameter records, and the record of each
RECORD_TABLES: dict[str, type[BaseModel]] = {
    "materials": Material, "interactions": Interaction, "bonds": BondSpec}
_WHAT = {"materials": "a material", "interactions": "an interaction (material pair)",
         "bonds": "a bond (material pair)"}
_KIND = {"materials": "material", "interactions": "interaction", "bonds": "bond"}
_EXAMPLE = {"materials": "materials.substrate.shear_modulus",
            "interactions": "interactions.substrate-steel.static_friction",
            "bonds": "bonds.substrate-substrate.critical_normal_stress"}
# two fields that give one quantity: setting one drops the other from its table
_ALTERNATIVES = {("materials", "shear_modulus"): "youngs_modulus",
                 ("materials", "youngs_modulus"): "shear_modulus",
                 ("bonds", "disk_radius"): "disk_radius_scale",
                 ("bonds", "disk_radius_scale"): "disk_radius",
                 ("root", "fibrous_length_m"): "spread_width_m",
                 ("root", "spread_width_m"): "fibrous_length_m"}
#: where to see every parameter path of a preset
LIST_HINT = "`plugdem params --preset {preset}` lists every parameter path"


# ---- errors ---------------------------------------------------------------------------
class PresetError(ValueError):
    """A preset that cannot be used (bad records, unknown materials in a pair…)."""


class PresetKeyError(KeyError, ValueError):
    """A table or pair that a run needs and the preset lacks. Both a ``KeyError`` (code
    that catches one keeps working) and a ``ValueError`` (bad input: exit code 2)."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


class ParameterError(ValueError):
    """A parameter path or value that is refused. ``path``, ``value`` and ``reason``
    (the message without the leading ``parameter 'path':``) say what and why."""

    def __init__(self, path: str, reason: str, value: object = None):
        self.path = path
        self.reason = reason
        self.value = value
        super().__init__(f"parameter {path!r}: {reason}")


def _edits(a: str, b: str) -> int:
    """Optimal-string-alignment distance: insertions, deletions, substitutions and
    swaps of two neighbours, one edit each (difflib's ratio misses swaps: 'roo-troot'
    scores 0.44 against 'root-root')."""
    d = [[i + j if i * j == 0 else 0 for j in range(len(b) + 1)] for i in range(len(a) + 1)]
    for i in range(1, len(a) + 1):
        for j in range(1, len(b) + 1):
            d[i][j] = min(d[i - 1][j] + 1, d[i][j - 1] + 1,
                          d[i - 1][j - 1] + (a[i - 1] != b[j - 1]))
            if i > 1 and j > 1 and a[i - 1] == b[j - 2] and a[i - 2] == b[j - 1]:
                d[i][j] = min(d[i][j], d[i - 2][j - 2] + 1)
    return d[len(a)][len(b)]


def _did_you_mean(word: str, options, extra: str = "") -> str:
    """``"; did you mean 'x'?"`` for the closest option, or ``""``: difflib's closest,
    else an option one or two edits away (a letter missing, extra, wrong or swapped)."""
    options = [str(o) for o in options]
    match = difflib.get_close_matches(word, options, n=1, cutoff=0.55)
    if not match:
        near = sorted((_edits(word, o), o) for o in options)
        match = [near[0][1]] if near and near[0][0] <= 2 else []
    if not match:
        return ""
    return f"; did you mean {match[0]!r}{extra}?"


def _then(text: str, hint: str, tail: str) -> str:
    """``text`` + a did-you-mean ``hint`` (may be empty) + ``tail`` as one message."""
    if hint:
        return f"{text}{hint} {tail[:1].upper()}{tail[1:]}"
    return f"{text}; {tail}"


def _toml_key(key: str) -> str:
    return key if key.replace("_", "").isalnum() else f'"{key}"'


def _is_number(v: object) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


# ---- the sections' records ------------------------------------------------------------
class _Section(BaseModel):
    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)


#: contact radius / physical radius of a material's spheres (decides which pairs bond)
ContactRadiusScale = Annotated[float, Field(gt=0.0, le=10.0, allow_inf_nan=False,
                                            description="contact radius / particle radius "
                                                        "(decides bonding)")]


class SizeDistribution(_Section):
    """A discrete particle size distribution: diameters (m) and their mass fractions,
    which sum to 1 within 1e-3 (as :class:`plugdem.build.psd.DiscretePSD` takes them)."""

    diameters: list[Annotated[float, Field(gt=0.0, le=1.0)]] = Field(
        min_length=1, description="sphere diameters, m")
    mass_fractions: list[Annotated[float, Field(ge=0.0, le=1.0)]] = Field(
        min_length=1, description="mass fraction of each diameter")

    @model_validator(mode="after")
    def _shape(self) -> SizeDistribution:
        if len(self.diameters) != len(self.mass_fractions):
            raise ValueError(f"diameters ({len(self.diameters)}) and mass_fractions "
                             f"({len(self.mass_fractions)}) must have the same length")
        total = sum(self.mass_fractions)
        if abs(total - 1.0) > 1e-3:
            raise ValueError(f"mass_fractions must sum to 1 (within 1e-3), got {total:g}")
        return self


class CellGeometry(_Section):
    """A tray cell as a truncated square pyramid (m), widening upwards."""

    top_side: float = Field(gt=0.0, le=1.0, description="side of the cell's top, m")
    bottom_side: float = Field(gt=0.0, le=1.0, description="side of the cell's bottom, m")
    depth: float = Field(gt=0.0, le=1.0, description="depth of the cell, m")

    @model_validator(mode="after")
    def _widens_upwards(self) -> CellGeometry:
        if self.top_side < self.bottom_side:
            raise ValueError(f"top_side ({self.top_side!r}) must be ≥ bottom_side "
                             f"({self.bottom_side!r}): the cell widens upwards")
        return self


class StandinParameters(_Section):
    """The three parameters of the analytic stand-in experiment
    (:mod:`plugdem.experiments.standin`), dimensionless."""

    a: float = Field(0.0, description="stand-in parameter a")
    b: float = Field(0.0, description="stand-in parameter b")
    c: float = Field(0.0, description="stand-in parameter c")


#: sections whose record is declared here: section → record
SECTION_RECORDS: dict[str, type[BaseModel]] = {"cell": CellGeometry, "x": StandinParameters}
#: sections whose record belongs to the code that uses it (section → module, class);
#: imported when a preset holding the section is checked. Their bounds are that record's.
OWNED_SECTIONS: dict[str, tuple[str, str]] = {
    "root": ("plugdem.build.root", "RootArchitecture"),
    "transplant": ("plugdem.experiments.transplant", "TransplantSettings")}
#: tables that hold no parameters (text, provenance)
_TEXT_TABLES = ("notes", "calibration")


def section_record(name: str) -> type[BaseModel] | None:
    """The record of a preset section (``cell``, ``root``, ``transplant``, ``x``), or None."""
    if name in SECTION_RECORDS:
        return SECTION_RECORDS[name]
    if name in OWNED_SECTIONS:
        module, cls = OWNED_SECTIONS[name]
        return getattr(importlib.import_module(module), cls)
    return None


# ---- aliases --------------------------------------------------------------------------
@dataclass(frozen=True)
class Alias:
    """A name that sets several parameter paths: each ``path = multiplier × value``."""

    name: str
    targets: tuple[tuple[str, float], ...]
    source: str = ""        # where the name comes from (the study's table, a plan factor)
    description: str = ""

    @property
    def paths(self) -> list[str]:
        return [p for p, _ in self.targets]


def _alias(name: str, *paths: str, source: str, description: str) -> Alias:
    return Alias(name, tuple((p, 1.0) for p in paths), source, description)


_T9, _T16 = "the study's Table 9", "the study's Table 16"
#: the study's names of its factors → dotted paths (SI units: X2 in Pa, X9 in N/m³, X10
#: in Pa, X11 in m; the study prints MPa, GN/m³, MPa, mm). "Bonding stiffness" sets both
#: stiffnesses per area, "critical stress" both critical stresses.
#: (name, description, paths) of each alias, by the table of the study it comes from
_STUDY_NAMES: dict[str, tuple[tuple[str, str, tuple[str, ...]], ...]] = {
    _T9: (
        ("X1", "root Poisson ratio", ("materials.root.poisson",)),
        ("X2", "root shear modulus, Pa", ("materials.root.shear_modulus",)),
        ("X3", "root-root restitution", ("interactions.root-root.restitution",)),
        ("X4", "root-root static friction", ("interactions.root-root.static_friction",)),
        ("X5", "root-root rolling friction (the study's 'dynamic')",
         ("interactions.root-root.rolling_friction",)),
        ("X6", "root-steel restitution", ("interactions.root-steel.restitution",)),
        ("X7", "root-steel static friction", ("interactions.root-steel.static_friction",)),
        ("X8", "root-steel rolling friction", ("interactions.root-steel.rolling_friction",)),
        ("X9", "root bonding stiffness, N/m³", ("bonds.root-root.normal_stiffness_per_area",
                                                "bonds.root-root.shear_stiffness_per_area")),
        ("X10", "root bond critical stress, Pa", ("bonds.root-root.critical_normal_stress",
                                                  "bonds.root-root.critical_shear_stress")),
        ("X11", "root bond radius, m", ("bonds.root-root.disk_radius",)),
    ),
    _T16: (
        ("static_friction", "root-substrate static friction",
         ("interactions.root-substrate.static_friction",)),
        ("bonding_stiffness_n_per_m3", "root-substrate bonding stiffness, N/m³",
         ("bonds.root-substrate.normal_stiffness_per_area",
          "bonds.root-substrate.shear_stiffness_per_area")),
        ("critical_stress_pa", "root-substrate bond critical stress, Pa",
         ("bonds.root-substrate.critical_normal_stress",
          "bonds.root-substrate.critical_shear_stress")),
    ),
}
ALIASES: dict[str, Alias] = {
    name: _alias(name, *paths, source=source, description=description)
    for source, rows in _STUDY_NAMES.items() for name, description, paths in rows}


def expand_aliases(params: Mapping[str, object], ties: Mapping[str, Alias] | None = None,
                   declared: bool = True) -> dict[str, object]:
    """``params`` with every alias replaced by the paths it sets (× their multipliers).

    The aliases are :data:`ALIASES` (unless ``declared`` is false) and ``ties`` (a
    plan's factors with ``also``: :attr:`plugdem.calibration.specs.FactorSpec.alias`).
    A path an alias sets overrides the same path given plainly (a tie is the more
    specific statement); two aliases setting one path to different values are refused.
    """
    return _expand(params, ties, declared)[0]


def _expand(params: Mapping[str, object], ties: Mapping[str, Alias] | None,
            declared: bool = True) -> tuple[dict[str, object], dict[str, str]]:
    """(:func:`expand_aliases`, the alias that set each path)."""
    table = {**(ALIASES if declared else {}), **(ties or {})}
    out: dict[str, object] = {k: v for k, v in params.items() if k not in table}
    by: dict[str, str] = {}
    for name, value in params.items():
        alias = table.get(name)
        if alias is None:
            continue
        for path, mult in alias.targets:
            v = value if mult == 1.0 or not _is_number(value) else float(mult) * float(value)
            if path in by and out[path] != v:
                raise ParameterError(path, f"set to {out[path]!r} by {by[path]!r} and to "
                                     f"{v!r} by {name!r}; give one of them")
            out[path] = v
            by[path] = name
    return out, by


# ---- the preset -----------------------------------------------------------------------
_PAIR_TABLES = ("interactions", "bonds")


def _problems_of(record: type[BaseModel], data: Mapping, what: str) -> list[str]:
    """Problems of ``record(**data)``, each naming the key, the value and what is allowed."""
    try:
        record(**data)
    except ValidationError as exc:
        fields = [f for f in record.model_fields if f != "name"]
        out = []
        for err in exc.errors():
            loc = ".".join(str(p) for p in err["loc"])
            msg = str(err["msg"]).removeprefix("Value error, ")
            if err["type"] == "missing":
                out.append(f"{loc!r} is missing")
            elif err["type"] == "extra_forbidden":
                out.append(f"unknown key {loc!r}" + _did_you_mean(loc, fields)
                           + f" ({what} has: {', '.join(fields)})")
            else:
                shown = "" if err["type"].startswith("value_error") else \
                    f" (got {err.get('input')!r})"
                out.append(f"{loc + ': ' if loc else ''}{msg}{shown}")
        return out
    except TypeError as exc:
        return [str(exc)]
    return []


def _record_problems(table: str, key: str, vals: Mapping) -> list[str]:
    data = {"name": key, **vals} if table == "materials" else dict(vals)
    return _problems_of(RECORD_TABLES[table], data, _WHAT[table])


def check_preset(preset: Mapping) -> list[str]:
    """Every problem of a preset's tables (none: an empty list): unknown tables or keys,
    records that are not valid, pairs that are not ``a-b`` of known materials."""
    problems: list[str] = []
    allowed = [k for k in Preset.model_fields]
    for key in preset:
        if str(key).startswith("_"):
            continue
        if key not in allowed:
            problems.append(f"unknown table or key {key!r}" + _did_you_mean(str(key), allowed)
                            + f" (a preset has: {', '.join(allowed)})")
    for key in ("name", "description"):
        if key in preset and not isinstance(preset[key], str):
            problems.append(f"{key} must be a string, got {preset[key]!r}")
    materials = preset.get("materials")
    names = list(materials) if isinstance(materials, Mapping) else []
    for table in RECORD_TABLES:
        entries = preset.get(table)
        if entries is None:
            continue
        if not isinstance(entries, Mapping):
            problems.append(f"[{table}] must be a table of tables, got {entries!r}")
            continue
        for key, vals in entries.items():
            where = f"[{table}.{_toml_key(key)}]"
            if not isinstance(vals, Mapping):
                problems.append(f"{where} must be a table, got {vals!r}")
                continue
            if table in _PAIR_TABLES:
                parts = key.split("-")
                if len(parts) != 2:
                    problems.append(f"{where}: a pair is written 'materialA-materialB'")
                    continue
                unknown = [p for p in parts if p not in names]
                if unknown:
                    problems.append(f"{where}: no material {unknown[0]!r} in [materials] "
                                    f"(materials: {', '.join(names) or 'none'})"
                                    + _did_you_mean(unknown[0], names))
                    continue
            problems += [f"{where}: {p}" for p in _record_problems(table, key, vals)]
    scales = preset.get("contact_radius_scale")
    if scales is not None:
        if not isinstance(scales, Mapping):
            problems.append(f"[contact_radius_scale] must be a table, got {scales!r}")
        else:
            bounds = _SCALE_BOUNDS
            for m, v in scales.items():
                if m not in names:
                    problems.append(f"[contact_radius_scale] {m}: no material {m!r} in "
                                    f"[materials] (materials: {', '.join(names) or 'none'})"
                                    + _did_you_mean(str(m), names))
                elif not _is_number(v) or v not in bounds:
                    problems.append(f"[contact_radius_scale] {m}: {v!r} is not a number in "
                                    f"{bounds}")
    for name in (*SECTION_RECORDS, *OWNED_SECTIONS, "substrate_psd"):
        vals = preset.get(name)
        if vals is None:
            continue
        if not isinstance(vals, Mapping):
            problems.append(f"[{name}] must be a table, got {vals!r}")
            continue
        record = SizeDistribution if name == "substrate_psd" else section_record(name)
        problems += [f"[{name}] {p}" for p in _problems_of(record, dict(vals),
                                                           f"[{name}]")]
    for name in _TEXT_TABLES:
        if name in preset and not isinstance(preset[name], Mapping):
            problems.append(f"[{name}] must be a table, got {preset[name]!r}")
    return problems


def _plain(data: Mapping) -> dict:
    """``data`` as plain nested dicts, private (``_``) keys dropped."""
    return {k: _plain(v) if isinstance(v, Mapping) else copy.deepcopy(v)
            for k, v in data.items() if not str(k).startswith("_")}


class Preset(BaseModel):
    """A typed preset (SI units): every section is a record with its fields' units and
    physical bounds; unknown keys are errors naming the key and what is allowed.

    Attributes are the typed records (``preset.materials["substrate"]`` is a
    :class:`~plugdem.materials.Material`); indexing gives the preset's TOML tables as
    written, read-only (``preset["cell"]["top_side"]``), so code written for the dict
    keeps working. :meth:`with_params` returns a new preset with parameters set.

    Example:
        >>> pre = Preset.load("broccoli")
        >>> new = pre.with_params({"interactions.substrate-steel.static_friction": 0.9})
        >>> new.interactions["substrate-steel"].static_friction, \\
        ...     pre.interactions["substrate-steel"].static_friction
        (0.9, 1.06)
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    name: str = Field("", description="the preset's name")
    description: str = Field("", description="one line on what it models")
    materials: dict[str, Material] = Field(default_factory=dict,
                                           description="[materials.<name>]: solids")
    interactions: dict[str, Interaction] = Field(
        default_factory=dict, description='[interactions."a-b"]: contact parameters')
    bonds: dict[str, BondSpec] = Field(default_factory=dict,
                                       description='[bonds."a-b"]: bond parameters')
    contact_radius_scale: dict[str, ContactRadiusScale] = Field(
        default_factory=dict, description="[contact_radius_scale]: per material")
    substrate_psd: SizeDistribution | None = Field(
        None, description="[substrate_psd]: the substrate's size distribution")
    cell: CellGeometry | None = Field(None, description="[cell]: the tray cell")
    root: dict[str, Any] | None = Field(
        None, description="[root]: the root's architecture (plugdem.build.root."
                          "RootArchitecture)")
    transplant: dict[str, Any] | None = Field(
        None, description="[transplant]: the gripper (plugdem.experiments.transplant."
                          "TransplantSettings)")
    x: StandinParameters | None = Field(None, description="[x]: the analytic stand-in's "
                                                          "parameters")
    notes: dict[str, str] = Field(default_factory=dict, description="[notes]: text")
    calibration: dict[str, Any] | None = Field(
        None, description="[calibration]: where calibrated values came from (written by "
                          "plugdem calibrate)")

    _raw: dict = PrivateAttr(default_factory=dict)
    _source: str = PrivateAttr("")

    # ---- making one
    @classmethod
    def from_dict(cls, data: Mapping, source: str = "") -> Preset:
        """The preset of a TOML table (private ``_`` keys ignored); every problem at once
        in a :class:`PresetError` naming ``source``."""
        raw = _plain(data)
        label = source or (f"preset {raw['name']!r}" if isinstance(raw.get("name"), str)
                           and raw.get("name") else "the preset")
        problems = check_preset(raw)
        if problems:
            raise PresetError(f"{label}: " + (problems[0] if len(problems) == 1 else
                                              f"{len(problems)} problems\n- "
                                              + "\n- ".join(problems)))
        typed = dict(raw)
        typed["materials"] = {k: {"name": k, **v} for k, v in raw.get("materials", {}).items()}
        try:
            out = cls.model_validate(typed)
        except ValidationError as exc:  # check_preset missed it: still name the source
            raise PresetError(f"{label}: {exc}") from None
        out._raw = raw
        out._source = label
        return out

    @classmethod
    def load(cls, name_or_path: str | Path = "broccoli") -> Preset:
        """A shipped preset by name, or a ``.toml`` file."""
        path = preset_path(name_or_path)
        with open(path, "rb") as fh:
            try:
                data = tomllib.load(fh)
            except tomllib.TOMLDecodeError as exc:
                raise ValueError(f"preset {path}: not valid TOML: {exc}") from None
        out = cls.from_dict(data, f"preset {data.get('name', path.stem)!r} ({path})")
        out._path = str(path)
        return out

    _path: str = PrivateAttr("")

    # ---- views
    @property
    def source(self) -> str:
        """``preset 'broccoli' (/…/broccoli.toml)``: what messages call it."""
        return self._source

    @property
    def path(self) -> str:
        """The file it was loaded from ("" if it was made from a dict)."""
        return self._path

    def to_dict(self) -> PresetTable:
        """A mutable copy of the preset's TOML tables (as written, records not expanded),
        every table a :class:`PresetTable` that names what is missing."""
        return wrap_preset(copy.deepcopy(self._raw), self._source)

    def __getitem__(self, key: str):
        if key not in self._raw:
            raise PresetKeyError(_missing_message(self._source, "", key, list(self._raw)))
        v = self._raw[key]
        if isinstance(v, Mapping):
            return wrap_preset(copy.deepcopy(v), self._source, key)
        return copy.deepcopy(v)

    def get(self, key: str, default=None):
        return self[key] if key in self._raw else default

    def __contains__(self, key: object) -> bool:
        return key in self._raw

    def __iter__(self):  # the tables' names, like a dict (not pydantic's (field, value))
        return iter(self._raw)

    def __len__(self) -> int:
        return len(self._raw)

    def keys(self):
        return self._raw.keys()

    def items(self):
        return [(k, self[k]) for k in self._raw]

    def values(self):
        return [self[k] for k in self._raw]

    def section(self, name: str) -> BaseModel:
        """A section as its record (``preset.section("root")`` → RootArchitecture), the
        record's defaults where the preset leaves a field out."""
        record = section_record(name)
        if record is None:
            raise KeyError(f"{name!r} is not a section with a record; sections: "
                           f"{', '.join([*SECTION_RECORDS, *OWNED_SECTIONS])}")
        return record(**self._raw.get(name, {}))

    # ---- parameters
    def parameter(self, path: str) -> Parameter:
        """The parameter at ``path`` (or an alias of :data:`ALIASES`): where it is, its
        bounds, its value here. A wrong path is a :class:`ParameterError` naming the part
        that is wrong, with a "did you mean" and what is there."""
        return _resolve(self, path)

    def parameters(self) -> list[Parameter]:
        """Every parameter path this preset accepts (record fields it leaves at their
        defaults included), in the preset's order, then the aliases (:data:`ALIASES`)
        whose paths it has."""
        out: list[Parameter] = []
        for k, v in self._raw.items():
            if k in RECORD_TABLES:
                for owner in v:
                    out += [self.parameter(f"{k}.{owner}.{f}")
                            for f in numeric_fields(RECORD_TABLES[k])]
            elif section_record(k) is not None:
                out += [self.parameter(f"{k}.{f}") for f in numeric_fields(section_record(k))]
        out += [self.parameter(f"contact_radius_scale.{m}") for m in self._raw.get(
            "materials", {})]
        for name in ALIASES:
            try:
                out.append(self.parameter(name))
            except ParameterError:  # a path this preset lacks (no root in the stand-in)
                pass
        return out

    def with_params(self, params: Mapping[str, object],
                    ties: Mapping[str, Alias] | None = None) -> Preset:
        """A new preset with ``params`` (dotted paths or aliases) set; this one unchanged.

        Aliases (:data:`ALIASES` and ``ties``) are expanded first. Every path and value
        is checked (the bounds of the field's metadata) before anything is set: a wrong
        one is a :class:`ParameterError` naming the parameter, the value and what is
        allowed (all of them, when several are wrong). A record's field may be set when
        the preset leaves it at its default; setting one of two equivalent fields
        (``youngs_modulus`` / ``shear_modulus``, ``disk_radius`` / ``disk_radius_scale``,
        ``fibrous_length_m`` / ``spread_width_m``) drops the other. The preset is then
        validated as a whole (e.g. a cell still widens upwards)."""
        flat, by = _expand(params, ties)
        errors: list[ParameterError] = []
        resolved: list[tuple[Parameter, float]] = []
        for path, value in flat.items():
            try:
                p = self.parameter(path)
                resolved.append((p, p.check(value)))
            except ParameterError as exc:
                if path in by and by[path] != path:
                    exc = ParameterError(exc.path, f"{exc.reason} (set by {by[path]!r} = "
                                         f"{params[by[path]]!r})", exc.value)
                errors.append(exc)
        if errors:
            if len(errors) == 1:
                raise errors[0]
            raise ParameterError(", ".join(e.path for e in errors),
                                 "\n- " + "\n- ".join(str(e) for e in errors))
        raw = copy.deepcopy(self._raw)
        touched: dict[tuple[str, ...], list[str]] = {}
        for p, v in resolved:
            node = raw
            for k in p.keys[:-1]:
                node = node.setdefault(k, {})  # contact_radius_scale for a new material
            node[p.keys[-1]] = int(round(v)) if p.integer else v
            touched.setdefault(p.keys[:-1], []).append(p.keys[-1])
        for where, fields in touched.items():
            node = raw
            for k in where:
                node = node[k]
            for f in fields:
                other = _ALTERNATIVES.get((where[0], f))
                if other and other in node and other not in fields:
                    del node[other]
            if where[0] in RECORD_TABLES and len(where) == 2:
                problems = _record_problems(where[0], where[1], node)
                if problems:
                    paths = ", ".join(".".join((*where, f)) for f in fields)
                    raise ParameterError(paths, f"[{where[0]}.{_toml_key(where[1])}] is not "
                                         f"valid with the new value{'s' if len(fields) > 1 else ''}"
                                         ": " + "; ".join(problems))
        try:
            out = Preset.from_dict(raw, self._source)
        except PresetError as exc:
            paths = ", ".join(p.path for p, _ in resolved)
            raise ParameterError(paths, "the preset is not valid with the new value"
                                 f"{'s' if len(resolved) > 1 else ''}: "
                                 + str(exc).removeprefix(f"{self._source}: ")) from None
        out._path = self._path
        return out


Mapping.register(Preset)


def as_preset(preset: str | Path | Mapping | Preset) -> Preset:
    """A :class:`Preset` from a shipped name, a ``.toml`` path, a preset's dict (as
    :func:`load_preset` gives) or a Preset (returned as it is)."""
    if isinstance(preset, Preset):
        return preset
    if isinstance(preset, str | Path):
        return Preset.load(preset)
    if isinstance(preset, Mapping):
        return Preset.from_dict(preset, _label(preset))
    raise TypeError(f"a preset is a name, a .toml path, a dict or a Preset; got "
                    f"{type(preset).__name__}")


def load_preset(name_or_path: str | Path = "broccoli") -> dict[str, Any]:
    """The preset as a mutable dict (its TOML tables as :class:`PresetTable`, the file in
    ``"_path"``), checked by :class:`Preset` (a bad one is a :class:`PresetError` naming
    the file and every problem)."""
    pre = Preset.load(name_or_path)
    out = pre.to_dict()
    out["_path"] = pre.path
    return out


# ---- loading --------------------------------------------------------------------------
def preset_path(name_or_path: str | Path) -> Path:
    p = Path(name_or_path)
    if p.suffix == ".toml" and p.exists():
        return p
    if p.suffix == ".toml" or len(p.parts) > 1:
        raise ValueError(f"preset file {str(name_or_path)!r} does not exist")
    ref = resources.files("plugdem") / "data" / "presets" / f"{name_or_path}.toml"
    if not ref.is_file():
        known = sorted(q.name[:-5] for q in (resources.files("plugdem") / "data" / "presets")
                       .iterdir() if q.name.endswith(".toml"))
        raise ValueError(f"unknown preset {str(name_or_path)!r}: give a .toml file or one of "
                         f"{known}" + _did_you_mean(str(name_or_path), known))
    return Path(str(ref))


class PresetTable(dict):
    """A table of a loaded preset. A missing key raises :class:`PresetKeyError` naming
    the table, the key, what the table holds and the preset file (``source``)."""

    def __init__(self, data: Mapping = (), where: str = "", source: str = ""):
        super().__init__(data)
        self.where = where
        self.source = source

    def __missing__(self, key):
        raise PresetKeyError(_missing_message(self.source, self.where, key, list(self)))


def _missing_message(source: str, where: str, key, present: list) -> str:
    shown = [k for k in present if not str(k).startswith("_")]
    if where:
        what = f"[{where}.{_toml_key(str(key))}]"
        has = f"[{where}] holds: {', '.join(map(str, shown)) or '(nothing)'}"
    else:
        what = f"[{key}] table"
        has = f"its tables: {', '.join(str(k) for k in shown if k not in ('name', 'description'))}"
    return f"{source or 'the preset'} has no {what}, which this run needs; {has}"


class PairTable(dict):
    """Records keyed by material pair ``(a, b)``; ``(b, a)`` finds the same pair, and a
    pair the preset lacks raises :class:`PresetKeyError` naming the preset."""

    def __init__(self, data: Mapping = (), where: str = "", source: str = ""):
        super().__init__(data)
        self.where = where
        self.source = source

    def __missing__(self, key):
        if isinstance(key, tuple) and len(key) == 2 and (key[1], key[0]) in self:
            return self[(key[1], key[0])]
        name = "-".join(key) if isinstance(key, tuple) else str(key)
        raise PresetKeyError(_missing_message(self.source, self.where, name,
                                              ["-".join(k) for k in self]))


def _label(preset: Mapping) -> str:
    """``preset 'broccoli' (/…/broccoli.toml)`` for messages."""
    if isinstance(preset, Preset):
        return preset.source or "the preset"
    if isinstance(preset, PresetTable) and preset.source:
        return preset.source
    name, path = preset.get("name"), preset.get("_path")
    if not path:  # a copy without the private keys: its tables still know the file
        for v in preset.values():
            if isinstance(v, PresetTable) and v.source:
                return v.source
    return ((f"preset {name!r}" if name else "the preset")
            + (f" ({path})" if path else ""))


def wrap_preset(data: Mapping, source: str = "", where: str = "") -> PresetTable:
    """``data`` with every table a :class:`PresetTable` (missing keys named clearly)."""
    return PresetTable({k: wrap_preset(v, source, f"{where}.{_toml_key(k)}" if where else k)
                        if isinstance(v, Mapping) else v for k, v in data.items()},
                       where, source)


def _table(preset: Mapping, name: str) -> Mapping:
    table = preset.get(name)
    if not isinstance(table, Mapping):
        raise PresetKeyError(_missing_message(_label(preset), "", name, list(preset)))
    return table


def materials_from(preset: Mapping) -> list[Material]:
    table = _table(preset, "materials")
    if isinstance(preset, Preset):
        return list(preset.materials.values())
    return [Material(name=name, **vals) for name, vals in table.items()]


def _pairs(preset: Mapping, table: str) -> PairTable:
    out = PairTable(where=table, source=_label(preset))
    typed = getattr(preset, table) if isinstance(preset, Preset) else None
    for key, vals in _table(preset, table).items():
        parts = key.split("-")
        if len(parts) != 2:
            raise PresetError(f"{_label(preset)}: [{table}.{_toml_key(key)}]: a pair is "
                              "written 'materialA-materialB'")
        out[(parts[0], parts[1])] = typed[key] if typed is not None else \
            RECORD_TABLES[table](**vals)
    return out


def interactions_from(preset: Mapping) -> dict[tuple[str, str], Interaction]:
    return _pairs(preset, "interactions")


def bond_specs_from(preset: Mapping) -> dict[tuple[str, str], Any]:
    if preset.get("bonds") is None:
        return PairTable(where="bonds", source=_label(preset))
    return _pairs(preset, "bonds")


# ---- parameter paths ------------------------------------------------------------------
@dataclass(frozen=True)
class Parameter:
    """A resolved parameter path: where it is, its bounds, its preset value."""

    path: str
    keys: tuple[str, ...]
    table: str | None  # materials / interactions / bonds for a record's field
    bounds: Bounds
    value: float | None  # in the preset (None: not given there; the record's default)
    description: str = ""
    integer: bool = False  # an int field: the value must be a whole number

    def check(self, value: object) -> float:
        """``value`` as a float inside the bounds, else a :class:`ParameterError`."""
        return check_value(self, value)

    @property
    def allowed(self) -> str:
        return (f"a {'whole ' if self.integer else ''}number in {self.bounds}"
                + (f" ({self.description})" if self.description else ""))


def _annotated_bounds(annotated) -> Bounds:
    """The bounds of an ``Annotated[float, Field(...)]`` type (through a one-field model)."""
    model = type("_Probe", (BaseModel,), {"__annotations__": {"v": annotated}})
    return field_bounds(model, "v")


_SCALE_BOUNDS = _annotated_bounds(ContactRadiusScale)
_SCALE_DESCRIPTION = "contact radius / particle radius (decides bonding)"


def _intersect(a: Bounds, b: Bounds) -> Bounds:
    low, low_open = max((a.low, a.low_open), (b.low, b.low_open))
    high, high_open = min((a.high, not a.high_open), (b.high, not b.high_open))
    return Bounds(low, high, low_open, not high_open)


def _scaled(b: Bounds, mult: float) -> Bounds:
    """The values v with ``mult × v`` inside ``b``."""
    if mult > 0:
        return Bounds(b.low / mult, b.high / mult, b.low_open, b.high_open)
    if mult < 0:
        return Bounds(b.high / mult, b.low / mult, b.high_open, b.low_open)
    return Bounds()


def _path_bounds(keys: tuple[str, ...]) -> tuple[Bounds, str, bool] | None:
    """(bounds, description, integer) of a parameter path from the records' metadata,
    or None when the path names no record field."""
    head = keys[0]
    record = RECORD_TABLES.get(head)
    if record is None and len(keys) == 2 and head in (*SECTION_RECORDS, *OWNED_SECTIONS):
        record = section_record(head)
    if record is not None and len(keys) == (3 if head in RECORD_TABLES else 2):
        if keys[-1] in numeric_fields(record):
            info = record.model_fields[keys[-1]]
            return (field_bounds(record, keys[-1]), info.description or "",
                    keys[-1] in integer_fields(record))
        return None
    if head == "contact_radius_scale" and len(keys) == 2:
        return _SCALE_BOUNDS, _SCALE_DESCRIPTION, False
    return None


def parameter_bounds(path: str) -> Bounds:
    """The physical bounds of a parameter path or alias (no preset needed), from the
    ``Field`` metadata of the record that holds it (:func:`plugdem.materials.field_bounds`):
    ``interactions.*.static_friction`` → [0, 10], ``cell.depth`` → (0, 1],
    ``transplant.insertion_angle_deg`` → [0, 45]. An alias has the bounds all its paths
    allow. A path that names no record field is unbounded here (resolving it against a
    preset refuses it)."""
    alias = ALIASES.get(path)
    if alias is not None:
        out = Bounds()
        for p, mult in alias.targets:
            out = _intersect(out, _scaled(parameter_bounds(p), mult))
        return out
    found = _path_bounds(tuple(path.split("."))) if isinstance(path, str) else None
    return found[0] if found else Bounds()


def _resolve(preset: Preset, path: str) -> Parameter:
    if not isinstance(path, str) or not path or any(not k for k in path.split(".")):
        raise ParameterError(str(path), "a parameter is a dotted path such as "
                             "'interactions.substrate-steel.static_friction'")
    alias = ALIASES.get(path)
    if alias is not None:
        targets = [(preset.parameter(p), m) for p, m in alias.targets]
        first, m0 = targets[0]
        return Parameter(path, (path,), None, parameter_bounds(path),
                         None if first.value is None or not m0 else first.value / m0,
                         f"{alias.source} {alias.name}: {alias.description}; sets "
                         + ", ".join(p for p, _ in alias.targets))
    raw = preset._raw
    keys = tuple(path.split("."))
    label = preset.source or "the preset"
    params_tables = [k for k in raw if k in RECORD_TABLES or k == "contact_radius_scale"
                     or section_record(k) is not None]
    head = keys[0]
    record = RECORD_TABLES.get(head)
    if record is not None:
        table = raw.get(head)
        if not isinstance(table, Mapping):
            raise ParameterError(path, f"{label} has no [{head}] table; its tables: "
                                 f"{', '.join(params_tables) or '(none)'}")
        fields = numeric_fields(record)
        if len(keys) != 3:
            raise ParameterError(path, f"{_WHAT[head]}'s parameter is written "
                                 f"{head}.<name>.<field>, e.g. {_EXAMPLE[head]}; fields: "
                                 f"{', '.join(fields)}")
        owner, leaf = keys[1], keys[2]
        if owner not in table:
            owners = list(table)
            swapped = "-".join(reversed(owner.split("-")))
            if swapped != owner and swapped in table:
                hint = f"; did you mean {swapped!r}? (the order the preset writes the pair in)"
            else:
                hint = _did_you_mean(owner, owners)
            raise ParameterError(path, _then(
                f"no table [{head}.{_toml_key(owner)}] in {label}", hint,
                f"its {head}: {', '.join(owners) or '(none)'}"))
        if leaf not in fields:
            if leaf in record.model_fields:
                why, hint = f"{leaf!r} is a setting of {_WHAT[head]}, not a number", ""
            else:
                why = f"{_WHAT[head]} has no parameter {leaf!r}"
                hint = _did_you_mean(leaf, fields)
            raise ParameterError(path, _then(why, hint, f"{_KIND[head]} parameters: "
                                             f"{', '.join(fields)}"))
        bounds, description, integer = _path_bounds(keys)
        current = table[owner].get(leaf)
        return Parameter(path, keys, head, bounds,
                         float(current) if _is_number(current) else None, description,
                         integer)
    if head == "contact_radius_scale" and len(keys) == 2:
        names = list(raw.get("materials", {}))
        scales = raw.get(head, {})
        if keys[1] not in names:
            raise ParameterError(path, _then(f"no material {keys[1]!r} in {label}",
                                             _did_you_mean(keys[1], names),
                                             f"materials: {', '.join(names) or '(none)'}"))
        current = scales.get(keys[1])
        return Parameter(path, keys, None, _SCALE_BOUNDS,
                         float(current) if _is_number(current) else 1.0, _SCALE_DESCRIPTION)
    section = section_record(head) if head in raw else None
    if section is None:
        hint = _did_you_mean(head, [*params_tables, *ALIASES])
        raise ParameterError(path, _then(
            f"no parameter table {head!r} in {label}" if len(keys) > 1 else
            f"{head!r} is neither a dotted path nor an alias", hint,
            f"its parameter tables: {', '.join(params_tables) or '(none)'}; aliases: "
            f"{', '.join(ALIASES)}"))
    fields = numeric_fields(section)
    if len(keys) != 2 or keys[1] not in fields:
        leaf = ".".join(keys[1:])
        why = (f"{leaf!r} is a setting of [{head}], not a number"
               if leaf in section.model_fields else f"[{head}] has no parameter {leaf!r}")
        hint = "" if leaf in section.model_fields else _did_you_mean(leaf, fields)
        raise ParameterError(path, _then(why, hint, f"[{head}] parameters: "
                                         f"{', '.join(fields)}"))
    bounds, description, integer = _path_bounds(keys)
    current = raw[head].get(keys[1])
    return Parameter(path, keys, None, bounds,
                     float(current) if _is_number(current) else None, description, integer)


def resolve_param(preset: Mapping, path: str) -> Parameter:
    """:meth:`Preset.parameter` of ``preset`` (a Preset or its dict)."""
    return as_preset(preset).parameter(path)


def check_value(param: Parameter, value: object) -> float:
    """``value`` as a float inside ``param``'s bounds, else a :class:`ParameterError`
    naming the path, the value and the allowed range."""
    if isinstance(value, str):
        try:
            value = float(value)
        except ValueError:
            raise ParameterError(param.path, f"{value!r} is not a number; allowed: "
                                 f"{param.allowed}", value) from None
    if not _is_number(value):
        raise ParameterError(param.path, f"{value!r} is not a number; allowed: "
                             f"{param.allowed}", value)
    v = float(value)
    if not math.isfinite(v):
        raise ParameterError(param.path, f"{v} is not a finite number; allowed: "
                             f"{param.allowed}", value)
    if v not in param.bounds:
        raise ParameterError(param.path, f"{v:g} is outside the allowed range "
                             f"{param.bounds} of {param.path}"
                             + (f" ({param.description})" if param.description else ""), v)
    if param.integer and v != round(v):
        raise ParameterError(param.path, f"{v:g} is not a whole number; allowed: "
                             f"{param.allowed}", v)
    return v


def check_param(preset: Mapping, path: str, value: object) -> float:
    """Resolve ``path`` and check ``value``: the float to set, or a ParameterError."""
    return check_value(resolve_param(preset, path), value)


def parameters(preset: Mapping) -> list[Parameter]:
    """:meth:`Preset.parameters` of ``preset`` (a Preset or its dict)."""
    return as_preset(preset).parameters()


def apply_params(preset: Mapping, params: Mapping[str, object],
                 ties: Mapping[str, Alias] | None = None):
    """:meth:`Preset.with_params` for a Preset (a new Preset) or a preset's dict (a new
    dict, as :func:`load_preset` gives); the input is unchanged."""
    if isinstance(preset, Preset):
        return preset.with_params(params, ties)
    out = as_preset(preset).with_params(params, ties).to_dict()
    if preset.get("_path"):
        out["_path"] = preset["_path"]
    return out


def simulation_from(preset: Mapping, **kwargs):
    """A Simulation with the preset's materials, interactions and bond specs."""
    from plugdem.engine.simulation import Simulation

    return Simulation(materials_from(preset), interactions_from(preset),
                      bonds=bond_specs_from(preset), **kwargs)


def contact_radius_scale(preset: Mapping, material: str) -> float:
    return float((preset.get("contact_radius_scale") or {}).get(material, 1.0))
