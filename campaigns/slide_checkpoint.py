"""Ship the sliding block's short test: a checkpoint of the calibrated slide, taken a
little below its onset, that ``tests/calibration/test_calibrated_preset.py`` resumes.

    .venv/bin/python campaigns/slide_checkpoint.py            # campaigns/broccoli-standard

The slide block is calibrated by a secant on one bed (its ``common_seed``); the
calibrated substrate–steel friction is that of one of its runs. This script reruns that
stored run (the plan's slide settings, the run's parameters and seed) with a checkpoint
``--below`` degrees under the angle the store holds, checks that the rerun gives the
stored angle bit for bit, and writes into ``tests/data/slide-calibrated/`` the
checkpoint (compressed) and ``run.json`` (the run's key, parameters, seed, stored angle).
A standard slide is ≈ 40 min on one core; the resumed tilt is the last ``--below``
degrees and the slide past them.
"""

from __future__ import annotations

import argparse
import json
import math
import sqlite3
import sys
import tempfile
from pathlib import Path

import numpy as np

from plugdem.calibration import load_plan
from plugdem.calibration.plan import example_plans
from plugdem.experiments.base import get_experiment
from plugdem.paper import STUDY_FIGURES

ROOT = Path(__file__).resolve().parents[1]
DEST = ROOT / "tests/data/slide-calibrated"


def calibrated_run(campaign: Path) -> dict:
    """The stored slide run whose friction the campaign calibrated (its secant's best)."""
    with sqlite3.connect(f"file:{campaign / 'campaign.sqlite'}?mode=ro", uri=True) as db:
        rows = db.execute("select key, params, seed, responses from runs where block = "
                          "'slide' and stage = 'secant' and status = 'done'").fetchall()
    target = STUDY_FIGURES["sliding"].target  # 24.35°, the secant's target
    runs = [{"key": k, "params": json.loads(p), "seed": s,
             "sliding_angle_deg": json.loads(r)["sliding_angle_deg"]} for k, p, s, r in rows]
    if not runs:
        raise SystemExit(f"{campaign}: no finished slide secant run")
    return min(runs, key=lambda r: abs(r["sliding_angle_deg"] - target))


def compress(src: Path, dest: Path) -> None:
    with np.load(src, allow_pickle=False) as z:
        np.savez_compressed(dest, **{k: z[k] for k in z.files})


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--campaign", type=Path, default=ROOT / "campaigns/broccoli-standard")
    ap.add_argument("--below", type=float, default=1.5,
                    help="degrees below the stored onset to checkpoint at (default 1.5)")
    args = ap.parse_args()
    run = calibrated_run(args.campaign)
    at = math.floor(10 * (run["sliding_angle_deg"] - args.below)) / 10
    block = load_plan(example_plans()["broccoli"]).block("slide")
    with tempfile.TemporaryDirectory(prefix="plugdem-slide-ckpt-") as tmp:
        E = get_experiment("slide")(threads=1, progress=True, out_dir=tmp,
                                    checkpoint_angles_deg=[at], **block.settings)
        result = E.run(run["params"], run["seed"])
        angle = float(result["sliding_angle_deg"])
        same = angle == run["sliding_angle_deg"]
        print(f"rerun: {angle!r} deg, stored {run['sliding_angle_deg']!r} "
              f"({'bit for bit' if same else 'DIFFERS'})")
        if not same:
            return 1
        DEST.mkdir(parents=True, exist_ok=True)
        stem = Path(tmp) / f"slide-checkpoint-{at:g}deg"
        for old in DEST.glob("slide-checkpoint-*"):
            old.unlink()
        compress(Path(f"{stem}.npz"), DEST / f"{stem.name}.npz")
        compress(Path(f"{stem}.tilt.npz"), DEST / f"{stem.name}.tilt.npz")
        run.update({"checkpoint": f"{stem.name}.npz", "checkpoint_angle_deg": at,
                    "settings": block.settings, "wall_s": result.wall_time_s})
        (DEST / "run.json").write_text(json.dumps(run, indent=1) + "\n")
    print(f"wrote {DEST.relative_to(ROOT)}: checkpoint at {at:g} deg "
          f"({sum(f.stat().st_size for f in DEST.iterdir()) / 1e6:.1f} MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
