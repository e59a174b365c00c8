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
