"""What the report reads from a campaign folder (layout in ``docs/campaigns.md``).

:class:`CampaignData` opens the store read-only in spirit (it never writes), decodes the
plan it was run with (``meta.plan_text``; the folder's ``plan.toml`` as a fallback), and
gives each block's stages in plan order with their stored result, or none for a stage
that has not run. Fitted models are loaded from their ``model_files`` on demand.
"""

from __future__ import annotations

import json
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from plugdem.runner.store import STORE_NAME, RunRecord, Store


@dataclass
class StageInfo:
    label: str
    type: str
    spec: Any | None  # the plan's stage model, when the plan loads
    row: dict[str, Any] | None  # the stages table row (result decoded), None: not run

    @property
    def status(self) -> str:
        return self.row["status"] if self.row else "not run"

    @property
    def result(self) -> dict[str, Any] | None:
        return self.row["result"] if self.row and self.row.get("result") else None


@dataclass
class BlockInfo:
    label: str
    experiment: str
    spec: Any | None  # CalibrationBlock
    stages: list[StageInfo] = field(default_factory=list)

    def stage(self, label: str) -> StageInfo | None:
        return next((s for s in self.stages if s.label == label), None)

    def response_units(self, name: str) -> str:
        if self.spec is not None:
            try:
                u = self.spec.response_spec(name).units
            except KeyError:
                u = ""
            if u:
                return u
        return _declared_units(self.experiment).get(name, "")

    def factor_units(self, name: str) -> str:
        if self.spec is not None:
            try:
                return self.spec.factor(name).units
            except KeyError:
                return ""
        return ""

    def response_spec(self, name: str):
        if self.spec is None:
            return None
        try:
            return self.spec.response_spec(name)
        except KeyError:
            return None


def _declared_units(experiment: str) -> dict[str, str]:
    try:
        from plugdem.experiments.base import get_experiment

        return dict(getattr(get_experiment(experiment), "responses", {}) or {})
    except Exception:  # noqa: BLE001 - an unknown experiment has no declared units
        return {}


class CampaignData:
    """A campaign folder as the report sees it."""

    def __init__(self, folder: str | Path):
        self.folder = Path(folder)
        path = self.folder / STORE_NAME
        if not path.is_file():
            raise FileNotFoundError(f"{self.folder} has no campaign store ({STORE_NAME}); "
                                    "give the folder `plugdem calibrate --out` wrote")
        with Store(path, read_only=True) as store:  # never writes (archived folders)
            self.meta = store.meta()
            self.stage_rows = {(s["block"], s["stage"]): s for s in store.stages()}
            self.runs = store.runs()
            self.calibrated = store.calibrated()
            self.counts = store.counts()
        self.runs_by_key: dict[str, RunRecord] = {r.key: r for r in self.runs}
        self.plan, self.plan_error = self._load_plan()
        self.summary = self._json(self.folder / "summary.json")
        self.blocks = self._blocks()
        self._models: dict[str, Any] = {}

    @staticmethod
    def _json(path: Path) -> dict[str, Any] | None:
        try:
            return json.loads(path.read_text())
        except (OSError, ValueError):
            return None

    def _load_plan(self):
        from plugdem.calibration.plan import parse_plan

        text = self.meta.get("plan_text") or ""
        if not text and (self.folder / "plan.toml").is_file():
            text = (self.folder / "plan.toml").read_text()
        if not text:
            return None, "the store holds no plan text"
        try:
            return parse_plan(tomllib.loads(text), self.meta.get("plan_path", "plan"),
                              text, quick=self.meta.get("quick") == "true"), None
        except Exception as exc:  # noqa: BLE001 - report what the store has
            return None, f"the plan no longer loads ({str(exc).splitlines()[0]})"

    def _blocks(self) -> list[BlockInfo]:
        out: list[BlockInfo] = []
        seen: set[tuple[str, str]] = set()
        if self.plan is not None:
            for b in self.plan.calibration:
                info = BlockInfo(b.label, b.experiment, b)
                for s in b.stages:
                    row = self.stage_rows.get((b.label, s.label))
                    info.stages.append(StageInfo(s.label, s.type, s, row))
                    seen.add((b.label, s.label))
                out.append(info)
        for (b, s), row in self.stage_rows.items():  # stages the plan does not list
            if (b, s) in seen:
                continue
            block = next((x for x in out if x.label == b), None)
            if block is None:
                exp = next((r.experiment for r in self.runs if r.block == b), "?")
                block = BlockInfo(b, exp, None)
                out.append(block)
            block.stages.append(StageInfo(s, row["type"], None, row))
        return out

    # ---- access -----------------------------------------------------------------------
    def records(self, result: dict[str, Any] | None) -> list[RunRecord | None]:
        """The stored runs listed in a stage result's ``runs`` (None for unknown keys)."""
        if not result:
            return []
        return [self.runs_by_key.get(r["key"]) for r in result.get("runs", [])]

    def model(self, result: dict[str, Any] | None, name: str):
        """The fitted :class:`~plugdem.doe.ResponseSurface` of ``name`` in a stage result
        (from ``model_files``), or None."""
        from plugdem.doe import ResponseSurface

        rel = ((result or {}).get("model_files") or {}).get(name)
        if not rel:
            return None
        path = self.folder / rel
        if str(path) not in self._models:
            try:
                self._models[str(path)] = ResponseSurface.load(path)
            except (OSError, ValueError, KeyError):
                self._models[str(path)] = None
        return self._models[str(path)]

    def artefact(self, rel: str | None) -> Path | None:
        if not rel:
            return None
        p = Path(rel)
        p = p if p.is_absolute() else self.folder / p
        return p if p.exists() else None

    @property
    def title(self) -> str:
        return self.meta.get("plan_name") or self.folder.name
