"""Presets: named, shipped parameter sets (TOML) that runs start from and users override.

A preset holds materials, pair interactions and builder settings in SI units. The
study's broccoli seedling ships as ``broccoli``; ``plugdem calibrate`` writes new
presets in the same format.
"""

from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path
from typing import Any

from plugdem.materials import Interaction, Material


def preset_path(name_or_path: str | Path) -> Path:
    p = Path(name_or_path)
    if p.suffix == ".toml" and p.exists():
        return p
    ref = resources.files("plugdem") / "data" / "presets" / f"{name_or_path}.toml"
    if not ref.is_file():
        known = sorted(q.name[:-5] for q in (resources.files("plugdem") / "data" / "presets")
                       .iterdir() if q.name.endswith(".toml"))
        raise ValueError(f"unknown preset {str(name_or_path)!r}: give a .toml file or one of "
                         f"{known}")
    return Path(str(ref))


def load_preset(name_or_path: str | Path = "broccoli") -> dict[str, Any]:
    """The preset as a dict (raw TOML), with ``materials`` and ``interactions`` parsed."""
    path = preset_path(name_or_path)
    with open(path, "rb") as fh:
        try:
            data = tomllib.load(fh)
        except tomllib.TOMLDecodeError as exc:
            raise ValueError(f"preset {path}: not valid TOML: {exc}") from None
    data["_path"] = str(path)
    return data


def materials_from(preset: dict[str, Any]) -> list[Material]:
    return [Material(name=name, **vals) for name, vals in preset["materials"].items()]


def interactions_from(preset: dict[str, Any]) -> dict[tuple[str, str], Interaction]:
    out = {}
    for key, vals in preset["interactions"].items():
        parts = key.split("-")
        if len(parts) != 2:
            raise ValueError(f"preset interaction key {key!r} must be 'materialA-materialB'")
        out[(parts[0], parts[1])] = Interaction(**vals)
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


def apply_params(preset: dict[str, Any], params: dict[str, float]) -> dict[str, Any]:
    """A copy of ``preset`` with dotted-path parameters replaced (or added under an
    existing table). Unknown tables are an error naming the path and the valid names."""
    import copy

    out = copy.deepcopy(preset)
    for path, value in params.items():
        keys = path.split(".")
        node = out
        for k in keys[:-1]:
            if not isinstance(node, dict) or k not in node:
                raise ValueError(f"parameter {path!r}: no table {k!r} in preset "
                                 f"{preset.get('name')!r}; valid parameters: "
                                 f"{parameter_names(preset)}")
            node = node[k]
        if not isinstance(node, dict):
            raise ValueError(f"parameter {path!r}: {keys[-2]!r} is not a table")
        old = node.get(keys[-1])
        if old is not None and not isinstance(old, int | float):
            raise ValueError(f"parameter {path!r}: the preset value {old!r} is not a number")
        node[keys[-1]] = float(value)
    return out


def bond_specs_from(preset: dict[str, Any]) -> dict[tuple[str, str], Any]:
    from plugdem.materials import BondSpec

    out = {}
    for key, vals in preset.get("bonds", {}).items():
        parts = key.split("-")
        if len(parts) != 2:
            raise ValueError(f"preset bond key {key!r} must be 'materialA-materialB'")
        out[(parts[0], parts[1])] = BondSpec(**vals)
    return out


def simulation_from(preset: dict[str, Any], **kwargs):
    """A Simulation with the preset's materials, interactions and bond specs."""
    from plugdem.engine.simulation import Simulation

    return Simulation(materials_from(preset), interactions_from(preset),
                      bonds=bond_specs_from(preset), **kwargs)


def contact_radius_scale(preset: dict[str, Any], material: str) -> float:
    return float(preset.get("contact_radius_scale", {}).get(material, 1.0))
