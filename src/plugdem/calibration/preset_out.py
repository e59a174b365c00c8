"""Write the calibrated parameter set as a preset TOML file.

The file is the base preset with the calibrated values substituted (``apply_params``),
plus a ``[calibration]`` table saying where each value came from (block, stage,
method, verification). It loads with :func:`plugdem.presets.load_preset` like any
preset. The small TOML writer here covers what presets hold (tables, numbers, strings,
booleans, arrays, arrays of tables); it is checked by round trip through ``tomllib``.
"""

from __future__ import annotations

import json
import math
import os
import re
from pathlib import Path
from typing import Any

_BARE = re.compile(r"^[A-Za-z0-9_-]+$")


def _key(k: str) -> str:
    return k if _BARE.match(k) else json.dumps(k, ensure_ascii=False)


def _value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v, ensure_ascii=False)
    if isinstance(v, list | tuple):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_key(str(k))} = {_value(x)}" for k, x in v.items()
                               if x is not None) + "}"
    if hasattr(v, "tolist"):
        return _value(v.tolist())
    raise TypeError(f"cannot write {type(v).__name__} to TOML")


def _is_table_array(v: Any) -> bool:
    return isinstance(v, list) and bool(v) and all(isinstance(x, dict) for x in v)


def _emit(lines: list[str], path: list[str], table: dict[str, Any], header: bool) -> None:
    scalars = [(k, v) for k, v in table.items()
               if v is not None and not isinstance(v, dict) and not _is_table_array(v)]
    tables = [(k, v) for k, v in table.items() if isinstance(v, dict)]
    arrays = [(k, v) for k, v in table.items() if _is_table_array(v)]
    if header and path and (scalars or not (tables or arrays)):
        lines += ["", f"[{'.'.join(_key(p) for p in path)}]"]
    lines += [f"{_key(k)} = {_value(v)}" for k, v in scalars]
    for k, v in tables:
        _emit(lines, [*path, k], v, True)
    for k, items in arrays:
        for item in items:
            lines += ["", f"[[{'.'.join(_key(p) for p in [*path, k])}]]"]
            _emit(lines, [*path, k], item, False)


def dumps_toml(data: dict[str, Any], comment: str = "") -> str:
    """TOML text of a nested dict (``None`` values are left out: TOML has no null)."""
    lines = [f"# {line}".rstrip() for line in comment.splitlines()] if comment else []
    _emit(lines, [], data, True)
    text = "\n".join(lines).lstrip("\n") + "\n"
    return re.sub(r"\n{3,}", "\n\n", text)


def calibrated_preset(base: dict[str, Any], values: dict[str, float],
                      provenance: dict[str, Any]) -> dict[str, Any]:
    """The base preset (leading-underscore keys dropped) with ``values`` substituted and a
    ``calibration`` table (``provenance``) replacing any earlier one."""
    from plugdem.presets import apply_params

    clean = {k: v for k, v in base.items() if not k.startswith("_") and k != "calibration"}
    out = apply_params(clean, values)
    out["calibration"] = provenance
    return out


def write_toml(path: str | Path, data: dict[str, Any], comment: str = "") -> Path:
    """Write atomically (temporary name, then rename)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(dumps_toml(data, comment))
    os.replace(tmp, path)
    return path
