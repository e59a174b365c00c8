"""Campaign fixtures: plans over the stand-in experiment written to temporary folders."""

from __future__ import annotations

from pathlib import Path

import pytest

from plugdem.calibration.plan import example_plans

PRESET = example_plans()["standin"].parent / "presets" / "standin.toml"

# Block "angle" of the shipped example: screening -> ascent -> CCD -> optimise -> verify
ANGLE = """
name = "{name}"
preset = "{preset}"
seed = 3
{policy}

[[calibration]]
name = "angle"
experiment = "standin"
settings = {{ noise = 0.05, sleep_s = {sleep}{extra} }}

[calibration.response]
name = "y1"
target = 48.0
spread = 0.3

[[calibration.factors]]
name = "x.a"
low = -0.6
high = 0.2

[[calibration.factors]]
name = "x.b"
low = -0.6
high = 0.2

[[calibration.factors]]
name = "x.c"
low = -0.5
high = 0.5

[[calibration.stages]]
type = "screening"
runs = 8
centre_points = 2
top_k = 2

[[calibration.stages]]
type = "ascent"
step = 0.5
max_steps = 12
batch = 2

[[calibration.stages]]
type = "rsm"
centre_points = 5

[[calibration.stages]]
type = "optimise"

[[calibration.stages]]
type = "verify"
replicates = 3
tolerance_percent = 1.0
"""


def write_plan(folder: Path, text: str, name: str = "plan.toml") -> Path:
    path = Path(folder) / name
    path.write_text(text)
    return path


def angle_plan(folder: Path, *, sleep: float = 0.0, policy: str = "", extra: str = "",
               name: str = "angle") -> Path:
    return write_plan(folder, ANGLE.format(name=name, preset=PRESET, sleep=sleep,
                                           policy=policy, extra=extra))


def store_snapshot(folder: Path) -> dict:
    """The store contents that must not depend on how the campaign was executed."""
    from plugdem.runner import Store

    with Store.in_folder(folder) as store:
        runs = sorted((r.key, r.block, r.stage, r.point, tuple(sorted(r.params.items())),
                       r.seed, r.status, tuple(sorted((r.responses or {}).items())))
                      for r in store.runs())
        stages = [(s["block"], s["stage"], s["type"], s["status"], s["result"])
                  for s in store.stages()]
        calibrated = store.calibrated()
    return {"runs": runs, "stages": stages, "calibrated": calibrated}


@pytest.fixture()
def angle_plan_file(tmp_path):
    return angle_plan(tmp_path)
