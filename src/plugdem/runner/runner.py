"""The runner: turns design points into recorded runs.

:class:`ExperimentConfig` is one experiment with its constructor settings (built once
here to validate them and to read ``Experiment.settings_record()`` for the run keys).
:meth:`Runner.run` takes the runs a stage needs, looks each key up in the store, skips
the finished ones, records the others (``pending`` → ``running``) *before* handing them
to the executor, and records each outcome as it arrives. It returns one record per
requested run, in the order asked, read back from the store, so a stage sees exactly the
same numbers whether its runs were executed now or in an earlier, interrupted session.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from contextlib import AbstractContextManager, nullcontext
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from plugdem.runner.executors import Executor, RunSpec, SerialExecutor
from plugdem.runner.keys import run_key, settings_hash
from plugdem.runner.store import UNPLACED, RunRecord, Store


@dataclass(frozen=True)
class ExperimentConfig:
    """An experiment name with the keyword arguments its constructor gets."""

    experiment: str
    kwargs: dict[str, Any]
    settings: dict[str, Any]  # Experiment.settings_record() of the constructed instance
    settings_hash: str

    @classmethod
    def build(cls, experiment: str, kwargs: Mapping[str, Any]) -> ExperimentConfig:
        """Construct the experiment once (raises the constructor's own error if the
        settings are wrong) and record its settings."""
        from plugdem.experiments.base import get_experiment

        instance = get_experiment(experiment)(**dict(kwargs))
        settings = instance.settings_record()
        return cls(experiment, dict(kwargs), settings, settings_hash(experiment, settings))


@dataclass(frozen=True)
class PlannedRun:
    block: str
    stage: str
    point: int
    config: ExperimentConfig
    params: dict[str, float]
    seed: int
    priority: int = 0  # where runs wait for a worker, lower first (the block's index)

    @property
    def key(self) -> str:
        return run_key(self.config.experiment, self.config.settings, self.params, self.seed)


RunCallback = Callable[[RunRecord, bool], None]  # (record, executed now?)


class NeedsNewRuns(RuntimeError):
    """A runner in stored-only mode was asked for runs the store does not hold
    finished (``plugdem calibrate --from-store``): ``n`` of them, nothing submitted."""

    def __init__(self, n: int):
        self.n = n
        super().__init__(f"{n} run(s) the store does not hold finished")


class Runner:
    """Record, submit, and update runs (see the module docstring). With
    ``stored_only`` it submits nothing: a request that needs a run the store does not
    hold finished raises :class:`NeedsNewRuns` before anything is recorded. ``waiting``
    (a context manager factory) is entered around each wait for the executor."""

    def __init__(self, store: Store, executor: Executor | None, campaign_dir: str | Path,
                 *, retry_failed: bool = False, stored_only: bool = False,
                 waiting: Callable[[], AbstractContextManager[None]] | None = None):
        self.store = store
        # entered around every wait for the executor's next outcome (a campaign running
        # blocks in parallel lets its coordinator lock go there)
        self.waiting = waiting or nullcontext
        self.executor = executor or SerialExecutor()
        self.campaign_dir = Path(campaign_dir).resolve()
        self.retry_failed = retry_failed
        self.stored_only = stored_only
        self.executed = 0  # runs executed by this runner (not skipped)

    def run_dir(self, key: str) -> Path:
        return self.campaign_dir / "runs" / key[:2] / key

    def run(self, planned: Sequence[PlannedRun],
            on_record: RunCallback | None = None) -> list[RunRecord]:
        keys = [p.key for p in planned]
        unique: dict[str, PlannedRun] = {}
        for k, p in zip(keys, planned, strict=True):
            unique.setdefault(k, p)
        for p in unique.values():
            self.store.add_config(p.config.settings_hash, p.config.experiment,
                                  p.config.settings)
        existing = self.store.get_many(unique)
        # runs a store rebuild recovered without their place (no run record): now known
        unplaced = [(k, unique[k].block, unique[k].stage, unique[k].point)
                    for k, r in existing.items() if r.block == UNPLACED]
        if unplaced:
            self.store.place(unplaced)
            existing = self.store.get_many(unique)
        todo = [k for k in unique
                if k not in existing or existing[k].status in ("pending", "running")
                or (existing[k].status == "failed" and self.retry_failed)]
        if todo and self.stored_only:
            raise NeedsNewRuns(len(todo))
        for k in unique:
            if k not in todo and on_record is not None:
                on_record(existing[k], False)
        if todo:
            self.store.add_pending([
                {"key": k, "block": unique[k].block, "stage": unique[k].stage,
                 "point": unique[k].point, "experiment": unique[k].config.experiment,
                 "settings_hash": unique[k].config.settings_hash,
                 "params": unique[k].params, "seed": unique[k].seed,
                 "retry": self.retry_failed} for k in todo])
            specs = [RunSpec(key=k, experiment=unique[k].config.experiment,
                             settings=unique[k].config.kwargs, params=unique[k].params,
                             seed=unique[k].seed, run_dir=str(self.run_dir(k)),
                             campaign_dir=str(self.campaign_dir), block=unique[k].block,
                             stage=unique[k].stage, point=unique[k].point,
                             settings_hash=unique[k].config.settings_hash,
                             priority=unique[k].priority) for k in todo]
            self.store.mark_running(todo)
            outcomes = iter(self.executor.map_unordered(specs))
            while True:
                with self.waiting():
                    outcome = next(outcomes, None)
                if outcome is None:
                    break
                self.store.mark_finished(
                    outcome.key, ok=outcome.ok, responses=outcome.responses,
                    error=outcome.error, wall_s=outcome.wall_s, artefacts=outcome.artefacts,
                    worker=outcome.worker, started_at=outcome.started_at,
                    finished_at=outcome.finished_at)
                self.executed += 1
                if on_record is not None:
                    on_record(self.store.get(outcome.key), True)
        records = self.store.get_many(unique)
        return [records[k] for k in keys]
