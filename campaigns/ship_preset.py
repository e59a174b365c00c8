"""Write the shipped ``broccoli-calibrated`` preset from the committed standard campaign.

    .venv/bin/python campaigns/ship_preset.py            # campaigns/broccoli-standard
    .venv/bin/python campaigns/ship_preset.py --check    # exit 1 if the shipped one differs

The preset is what the campaign's stored runs give (``replay_preset``: the store copied
and replayed ``--from-store``, nothing run): the full calibrated preset once every block
is done, the partial one until then (its ``[calibration]`` table names the blocks done
and those still to run). ``tests/calibration/test_calibrated_preset.py`` checks that the
shipped file is what the committed store gives.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from plugdem.calibration import load_plan
from plugdem.calibration.campaign import replay_preset
from plugdem.calibration.plan import example_plans
from plugdem.calibration.preset_out import dumps_toml

ROOT = Path(__file__).resolve().parents[1]
CAMPAIGN = "campaigns/broccoli-standard"
DEST = ROOT / "src/plugdem/data/presets/broccoli-calibrated.toml"


def shipped_preset(campaign: Path = ROOT / CAMPAIGN) -> tuple[dict, str]:
    """The preset (paths in its provenance made repository-relative) and its file text."""
    preset = replay_preset(campaign, load_plan(example_plans()["broccoli"]))
    preset = {k: v for k, v in preset.items() if not k.startswith("_")}  # load_preset's
    cal = preset["calibration"]
    cal["campaign"] = CAMPAIGN
    cal["plan_file"] = "plugdem/data/plans/broccoli.toml (standard, not --quick)"
    cal.pop("written_at", None)  # the file changes only when the values do
    preset["name"] = "broccoli-calibrated"
    done = ", ".join(cal.get("blocks_done", [])) or "every block"
    todo = ", ".join(cal.get("blocks_to_run", []))
    preset["description"] = (
        "The broccoli plug seedling calibrated by plugdem's standard campaign "
        f"({CAMPAIGN}): blocks done: {done}"
        + (f"; still the study's values for the blocks not yet run: {todo}" if todo else ""))
    comment = ("The study-faithful calibration of the broccoli seedling, written by\n"
               "campaigns/ship_preset.py from the committed standard campaign's store\n"
               f"({CAMPAIGN}); the [calibration] table says where each value came from"
               + (f".\nPARTIAL: the blocks {todo} have not run; their parameters are the "
                  "base preset's." if todo else "."))
    return preset, dumps_toml(preset, comment)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true",
                    help="compare with the shipped file instead of writing it")
    args = ap.parse_args()
    _, text = shipped_preset()
    if args.check:
        same = DEST.is_file() and DEST.read_text() == text
        print(f"{DEST.relative_to(ROOT)}: {'up to date' if same else 'DIFFERS'}")
        return 0 if same else 1
    DEST.write_text(text)
    print(f"wrote {DEST.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
