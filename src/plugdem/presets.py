"""Presets: named, shipped parameter sets (TOML) that runs start from and users override.

A preset holds materials, pair interactions and builder settings in SI units. The
study's broccoli seedling ships as ``broccoli``; ``plugdem calibrate`` writes new
presets in the same format.

**Parameter paths.** A run's parameters are dotted paths into the preset:
``materials.<material>.<field>``, ``interactions.<a>-<b>.<field>``,
``bonds.<a>-<b>.<field>`` (the fields of :class:`~plugdem.materials.Material`,
:class:`~plugdem.materials.Interaction` and :class:`~plugdem.materials.BondSpec`),
``contact_radius_scale.<material>``, and any other number the preset holds (e.g.
``cell.top_side``). :func:`resolve_param` is the one place where a path is resolved and
a value checked against the physical bounds of its field (the records' ``Field``
metadata, :func:`plugdem.materials.field_bounds`); the plan check, :func:`apply_params`
and ``plugdem run --set`` all call it. A wrong path is a :class:`ParameterError` naming
the part that is wrong, with a "did you mean" and what is there; ``plugdem params
--preset NAME`` lists every path.

**Missing tables.** :func:`load_preset` checks the preset's records (every material,
interaction and bond is valid and names known materials) and returns its tables as
:class:`PresetTable`: looking up a table or pair the preset lacks (``pre["interactions"]
["substrate-steel"]``) raises a :class:`PresetKeyError` (a ``KeyError`` and a
``ValueError``) naming what is missing, what the preset has and the preset file.
"""

from __future__ import annotations

import copy
import difflib
import math
import tomllib
from collections.abc import Mapping
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

from pydantic import BaseModel, ValidationError

from plugdem.materials import (
    BondSpec,
    Bounds,
    Interaction,
    Material,
    field_bounds,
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
# two fields that give one quantity: setting one drops the other from the record
_ALTERNATIVES = {("materials", "shear_modulus"): "youngs_modulus",
                 ("materials", "youngs_modulus"): "shear_modulus",
                 ("bonds", "disk_radius"): "disk_radius_scale",
                 ("bonds", "disk_radius_scale"): "disk_radius"}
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


def _did_you_mean(word: str, options, extra: str = "") -> str:
    """``"; did you mean 'x'?"`` for the closest option, or ``""``."""
    match = difflib.get_close_matches(word, [str(o) for o in options], n=1, cutoff=0.55)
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


def load_preset(name_or_path: str | Path = "broccoli") -> dict[str, Any]:
    """The preset as a dict (raw TOML, tables as :class:`PresetTable`), its records
    checked (:func:`check_preset`; a bad one is a :class:`PresetError` naming the file)."""
    path = preset_path(name_or_path)
    with open(path, "rb") as fh:
        try:
            data = tomllib.load(fh)
        except tomllib.TOMLDecodeError as exc:
            raise ValueError(f"preset {path}: not valid TOML: {exc}") from None
    label = f"preset {data.get('name', path.stem)!r} ({path})"
    problems = check_preset(data)
    if problems:
        raise PresetError(f"{label}: " + (problems[0] if len(problems) == 1 else
                                          f"{len(problems)} problems\n- "
                                          + "\n- ".join(problems)))
    data["_path"] = str(path)
    return wrap_preset(data, label)


def check_preset(preset: Mapping) -> list[str]:
    """Problems of a preset's records: each material, interaction and bond must be a
    valid record, pairs must be ``a-b`` of known materials."""
    problems: list[str] = []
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
            if table != "materials":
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
            problems += [f"{where}: {m}" for m in _record_problems(table, key, vals)]
    return problems


def _record_problems(table: str, key: str, vals: Mapping) -> list[str]:
    record = RECORD_TABLES[table]
    data = {"name": key, **vals} if table == "materials" else dict(vals)
    try:
        record(**data)
    except ValidationError as exc:
        out = []
        for err in exc.errors():
            loc = ".".join(str(p) for p in err["loc"])
            msg = str(err["msg"]).removeprefix("Value error, ")
            if err["type"] == "missing":
                out.append(f"{loc!r} is missing")
            elif err["type"] == "extra_forbidden":
                fields = [f for f in record.model_fields if f != "name"]
                out.append(f"unknown key {loc!r}" + _did_you_mean(loc, fields)
                           + f" ({_WHAT[table]} has: {', '.join(fields)})")
            else:
                shown = "" if err["type"].startswith("value_error") else \
                    f" (got {err.get('input')!r})"
                out.append(f"{loc + ': ' if loc else ''}{msg}{shown}")
        return out
    except TypeError as exc:
        return [str(exc)]
    return []


def _table(preset: Mapping, name: str) -> Mapping:
    table = preset.get(name)
    if not isinstance(table, Mapping):
        raise PresetKeyError(_missing_message(_label(preset), "", name, list(preset)))
    return table


def materials_from(preset: dict[str, Any]) -> list[Material]:
    return [Material(name=name, **vals) for name, vals in _table(preset, "materials").items()]


def _pairs(preset: Mapping, table: str) -> PairTable:
    out = PairTable(where=table, source=_label(preset))
    for key, vals in _table(preset, table).items():
        parts = key.split("-")
        if len(parts) != 2:
            raise PresetError(f"{_label(preset)}: [{table}.{_toml_key(key)}]: a pair is "
                              "written 'materialA-materialB'")
        out[(parts[0], parts[1])] = RECORD_TABLES[table](**vals)
    return out


def interactions_from(preset: dict[str, Any]) -> dict[tuple[str, str], Interaction]:
    return _pairs(preset, "interactions")


def bond_specs_from(preset: dict[str, Any]) -> dict[tuple[str, str], Any]:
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

    def check(self, value: object) -> float:
        """``value`` as a float inside the bounds, else a :class:`ParameterError`."""
        return check_value(self, value)

    @property
    def allowed(self) -> str:
        return f"a number in {self.bounds}" + (f" ({self.description})"
                                               if self.description else "")


# word in a path outside the records → the record field whose bounds it takes
_LIKE_FIELD = [("restitution", Interaction, "restitution"),
               ("poisson", Material, "poisson"),
               ("friction", Interaction, "static_friction"),
               ("stiffness", BondSpec, "normal_stiffness_per_area"),
               ("modulus", Material, "shear_modulus"),
               ("density", Material, "density"),
               ("stress", BondSpec, "critical_normal_stress"),
               ("strength", BondSpec, "critical_normal_stress"),
               ("radius", BondSpec, "disk_radius")]
_POSITIVE = Bounds(0.0, math.inf, low_open=True)
_LENGTH_WORDS = ("diameter", "length", "width", "depth", "side", "height")


def parameter_bounds(path: str) -> Bounds:
    """The physical bounds of a parameter path (no preset needed).

    A record's field (``interactions.*.static_friction``) has the bounds of its
    ``Field`` (:func:`plugdem.materials.field_bounds`). Outside the records, a leaf
    named like a record field takes that field's bounds (``x.restitution`` → [0, 1]),
    ``contact_radius_scale.*`` and lengths (``…diameter…``, ``…side…``) are positive,
    anything else is unbounded."""
    keys = path.split(".")
    leaf = keys[-1].lower()
    record = RECORD_TABLES.get(keys[0])
    if record is not None and len(keys) == 3 and keys[2] in numeric_fields(record):
        return field_bounds(record, keys[2])
    if keys[0] == "contact_radius_scale":
        return _POSITIVE
    for rec in RECORD_TABLES.values():
        if leaf in numeric_fields(rec):
            return field_bounds(rec, leaf)
    for word, rec, fname in _LIKE_FIELD:
        if word in leaf:
            return field_bounds(rec, fname)
    if any(w in leaf for w in _LENGTH_WORDS):
        return _POSITIVE
    return Bounds()


def _is_number(v: object) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


def resolve_param(preset: Mapping, path: str) -> Parameter:
    """Resolve a dotted parameter path against ``preset``; raises :class:`ParameterError`
    naming the part of the path that is wrong, with a "did you mean" and what is there."""
    if not isinstance(path, str) or not path or any(not k for k in path.split(".")):
        raise ParameterError(str(path), "a parameter is a dotted path such as "
                             "'interactions.substrate-steel.static_friction'")
    keys = tuple(path.split("."))
    label = _label(preset)
    tables = [k for k, v in preset.items() if isinstance(v, Mapping) and not k.startswith("_")]
    head = keys[0]
    record = RECORD_TABLES.get(head)
    if record is not None:
        table = preset.get(head)
        if not isinstance(table, Mapping):
            raise ParameterError(path, f"{label} has no [{head}] table; its tables: "
                                 f"{', '.join(tables) or '(none)'}")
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
        info = record.model_fields[leaf]
        current = table[owner].get(leaf) if isinstance(table[owner], Mapping) else None
        return Parameter(path, keys, head, field_bounds(record, leaf),
                         float(current) if _is_number(current) else None,
                         info.description or "")
    if head == "contact_radius_scale" and len(keys) == 2:
        materials = preset.get("materials")
        names = list(materials) if isinstance(materials, Mapping) else []
        scales = preset.get(head) if isinstance(preset.get(head), Mapping) else {}
        if keys[1] not in names and keys[1] not in scales:
            raise ParameterError(path, _then(f"no material {keys[1]!r} in {label}",
                                             _did_you_mean(keys[1], names),
                                             f"materials: {', '.join(names) or '(none)'}"))
        current = scales.get(keys[1])
        return Parameter(path, keys, None, _POSITIVE,
                         float(current) if _is_number(current) else 1.0,
                         "contact radius / particle radius (decides bonding)")
    node: Any = preset
    for i, k in enumerate(keys[:-1]):
        sub = node.get(k) if isinstance(node, Mapping) else None
        if not isinstance(sub, Mapping):
            here = [n for n, v in node.items() if isinstance(v, Mapping)
                    and not str(n).startswith("_")]
            where = ".".join(keys[:i]) or "the preset"
            raise ParameterError(path, _then(f"no table {k!r} in {label}",
                                             _did_you_mean(k, here),
                                             f"tables in {where}: "
                                             f"{', '.join(here) or '(none)'}"))
        node = sub
    leaf = keys[-1]
    numbers = [n for n, v in node.items() if _is_number(v) and not str(n).startswith("_")]
    if leaf not in node:
        where = ".".join(keys[:-1]) or "the preset's top level"
        raise ParameterError(path, _then(f"no parameter {leaf!r} in [{where}] of {label}",
                                         _did_you_mean(leaf, numbers),
                                         f"numbers there: {', '.join(numbers) or '(none)'}"))
    if not _is_number(node[leaf]):
        raise ParameterError(path, f"the preset's value {node[leaf]!r} is not a number "
                             f"(a parameter sets a number)")
    return Parameter(path, keys, None, parameter_bounds(path), float(node[leaf]))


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
    return v


def check_param(preset: Mapping, path: str, value: object) -> float:
    """Resolve ``path`` and check ``value``: the float to set, or a ParameterError."""
    return check_value(resolve_param(preset, path), value)


def parameter_problems(preset: Mapping, params: Mapping[str, object]) -> list[ParameterError]:
    """Every path or value of ``params`` that is refused (none: an empty list)."""
    out = []
    for path, value in params.items():
        try:
            check_param(preset, path, value)
        except ParameterError as exc:
            out.append(exc)
    return out


def parameters(preset: Mapping) -> list[Parameter]:
    """Every parameter path ``preset`` accepts (record fields the preset leaves at their
    defaults included), in the preset's order."""
    out: list[Parameter] = []

    def walk(node: Mapping, prefix: tuple[str, ...]) -> None:
        for k, v in node.items():
            if str(k).startswith("_"):
                continue
            keys = (*prefix, str(k))
            if not prefix and k in RECORD_TABLES and isinstance(v, Mapping):
                for owner in v:
                    for f in numeric_fields(RECORD_TABLES[k]):
                        out.append(resolve_param(preset, f"{k}.{owner}.{f}"))
            elif not prefix and k == "contact_radius_scale" and isinstance(v, Mapping):
                continue
            elif isinstance(v, Mapping):
                walk(v, keys)
            elif _is_number(v):
                out.append(resolve_param(preset, ".".join(keys)))

    walk(preset, ())
    materials = preset.get("materials")
    for m in (materials if isinstance(materials, Mapping) else {}):
        out.append(resolve_param(preset, f"contact_radius_scale.{m}"))
    return out


def parameter_names(preset: dict[str, Any], prefix: str = "") -> list[str]:
    """Every numeric parameter of a preset as a dotted path, e.g.
    ``interactions.substrate-substrate.restitution``."""
    out = []
    for k, v in preset.items():
        if k.startswith("_"):
            continue
        path = f"{prefix}{k}"
        if isinstance(v, dict):
            out += parameter_names(v, path + ".")
        elif isinstance(v, int | float) and not isinstance(v, bool):
            out.append(path)
    return out


def apply_params(preset: dict[str, Any], params: Mapping[str, float]) -> dict[str, Any]:
    """A copy of ``preset`` with dotted-path parameters set.

    Every path and value is checked first (:func:`resolve_param`, :func:`check_value`):
    a wrong one is a :class:`ParameterError` naming it (all of them, when several are
    wrong), before anything is built. A record's field may be set when the preset leaves
    it at its default; setting one of two equivalent fields (``youngs_modulus`` /
    ``shear_modulus``, ``disk_radius`` / ``disk_radius_scale``) drops the other. The
    records changed are validated as a whole (e.g. a bond needs one disk radius)."""
    errors: list[ParameterError] = []
    resolved: list[tuple[Parameter, float]] = []
    for path, value in params.items():
        try:
            p = resolve_param(preset, path)
            resolved.append((p, check_value(p, value)))
        except ParameterError as exc:
            errors.append(exc)
    if errors:
        if len(errors) == 1:
            raise errors[0]
        raise ParameterError(", ".join(e.path for e in errors),
                             "\n- " + "\n- ".join(str(e) for e in errors))
    out = copy.deepcopy(preset)
    touched: dict[tuple[str, str], list[str]] = {}
    for p, v in resolved:
        node = out
        for k in p.keys[:-1]:
            if k not in node:  # contact_radius_scale for a material without one
                node[k] = PresetTable(where=k, source=_label(preset))
            node = node[k]
        node[p.keys[-1]] = v
        if p.table is not None:
            touched.setdefault((p.table, p.keys[1]), []).append(p.keys[2])
    for (table, owner), fields in touched.items():
        vals = out[table][owner]
        for f in fields:
            other = _ALTERNATIVES.get((table, f))
            if other and other in vals and other not in fields:
                del vals[other]
        problems = _record_problems(table, owner, vals)
        if problems:
            paths = ", ".join(f"{table}.{owner}.{f}" for f in fields)
            raise ParameterError(paths, f"[{table}.{_toml_key(owner)}] is not valid with "
                                 f"the new value{'s' if len(fields) > 1 else ''}: "
                                 + "; ".join(problems))
    return wrap_preset(out, _label(preset))


def simulation_from(preset: dict[str, Any], **kwargs):
    """A Simulation with the preset's materials, interactions and bond specs."""
    from plugdem.engine.simulation import Simulation

    return Simulation(materials_from(preset), interactions_from(preset),
                      bonds=bond_specs_from(preset), **kwargs)


def contact_radius_scale(preset: dict[str, Any], material: str) -> float:
    return float(preset.get("contact_radius_scale", {}).get(material, 1.0))
