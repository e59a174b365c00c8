"""Run keys and seeds: what makes two runs "the same run".

A run's key is the SHA-256 of a canonical JSON document holding the experiment name,
its settings (``Experiment.settings_record()``, which includes the preset), every
parameter value (fixed ones included), the seed and the plugdem version. Equal keys mean equal
results (experiments are deterministic for equal inputs), so a finished run with the
same key is never repeated. Floats are written with ``repr`` (shortest round-trip form),
so the key changes when any input changes by one ulp and never otherwise.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Mapping
from typing import Any

import plugdem


def canonical_json(obj: Any) -> str:
    """JSON with sorted keys, no whitespace, NaN/inf as strings (stable across runs)."""
    return json.dumps(_canon(obj), sort_keys=True, separators=(",", ":"), allow_nan=False)


def _canon(o: Any) -> Any:
    if isinstance(o, Mapping):
        return {str(k): _canon(v) for k, v in o.items()}
    if isinstance(o, list | tuple):
        return [_canon(v) for v in o]
    if isinstance(o, bool) or o is None or isinstance(o, str):
        return o
    if isinstance(o, int):
        return o
    if isinstance(o, float):
        return o if math.isfinite(o) else repr(o)
    if hasattr(o, "tolist"):  # numpy scalars and arrays
        return _canon(o.tolist())
    return str(o)


def settings_hash(experiment: str, settings: Mapping[str, Any]) -> str:
    """Short hash of an experiment configuration (name + settings)."""
    doc = canonical_json({"experiment": experiment, "settings": settings})
    return hashlib.sha256(doc.encode()).hexdigest()[:16]


def run_key(experiment: str, settings: Mapping[str, Any], params: Mapping[str, float],
            seed: int, version: str | None = None) -> str:
    """SHA-256 hex key of (experiment, settings, params, seed, plugdem version)."""
    doc = canonical_json({
        "experiment": experiment,
        "settings": settings,
        "params": {k: float(v) for k, v in params.items()},
        "seed": int(seed),
        "plugdem_version": plugdem.__version__ if version is None else version,
    })
    return hashlib.sha256(doc.encode()).hexdigest()


def derive_seed(base_seed: int, *labels: object) -> int:
    """A seed in [0, 2³¹) from the plan's seed and labels (block, stage, point index).

    Every design point gets its own seed, so replicated points (centre points, the
    verification runs) are independent realisations, and the seed does not depend on
    the order in which runs execute.
    """
    text = ":".join(str(v) for v in (base_seed, *labels))
    return int.from_bytes(hashlib.sha256(text.encode()).digest()[:4], "big") & 0x7FFFFFFF
