"""A campaign: a plan executed block by block, stage by stage, into a campaign folder.

:class:`Campaign` resolves the preset and each block's experiment configuration (once,
before anything runs, so a wrong setting or parameter name is an input error), then
runs the stages of :mod:`plugdem.calibration.stages` in order, giving them a context
whose ``run`` sends design points to the :class:`~plugdem.runner.Runner`. Stage
results go to the store's ``stages`` table (models also as JSON files under
``models/``); the calibrated set goes to the ``calibrated`` table and to
``calibrated_preset.toml``. While blocks are still to run, every finished block also
rewrites ``partial_preset.toml``: the base preset with the values calibrated so far,
its ``[calibration]`` table naming the blocks done and those still to run (a campaign
run in several goes gives a usable preset after each; the full preset replaces it, and
it removes a full preset left by an earlier go).
With ``from_store`` (``plugdem calibrate --from-store``) nothing is run: the stages
conclude what the stored runs allow and the campaign stops at the first that needs a
new run.

With ``parallel_blocks`` (``plugdem calibrate --parallel-blocks``) and an executor of
several workers, a block starts as soon as the blocks it depends on are done (those in
its ``use_calibrated``; every earlier block for ``use_calibrated = "all"`` or a
``joint`` stage), so that independent blocks share the workers: a verify stage's one
run no longer leaves the other workers idle. Each block runs in a thread of the
coordinator, but only one of them at a time does anything but wait for its runs (one
coordinator lock, released only while a thread waits for an executor), so the store,
the reporter and the campaign's state see one writer. What a block concludes depends
only on its runs, and its runs only on the blocks it depends on: the stages, the
calibrated set and the presets are those of the sequential campaign, whatever the order
in which the runs finish (tested).

Every run's parameters are, in increasing priority: the plan's ``[fixed]``, the
calibrated values of the blocks named in ``use_calibrated``, the block's ``fixed``,
the held values of inactive factors, and the design point itself.

Exit codes carried by the result and the errors: 0 done; 1 stopped by a failure
policy, a stage that cannot conclude, or a verification beyond its tolerance; 2 bad
plan or input (:class:`CampaignInputError`).
"""

from __future__ import annotations

import json
import math
import threading
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import plugdem
from plugdem.calibration import stages as st
from plugdem.calibration.checks import source_stage
from plugdem.calibration.plan import CalibrationBlock, Plan
from plugdem.calibration.preset_out import calibrated_preset, write_toml
from plugdem.runner import (
    Executor,
    ExperimentConfig,
    NeedsNewRuns,
    PlannedRun,
    Runner,
    RunRecord,
    SerialExecutor,
    Store,
    derive_seed,
)
from plugdem.runner.executors import Interrupted
from plugdem.runner.lock import CampaignLock, CampaignLocked
from plugdem.runner.store import (
    STORE_NAME,
    StoreError,
    dumps,
    folder_is_read_only,
    now,
    read_only_message,
)

PRESET_NAME = "calibrated_preset.toml"
PARTIAL_PRESET_NAME = "partial_preset.toml"


class CampaignInputError(ValueError):
    """Bad input found before running (exit code 2)."""

    exit_code = 2


class PolicyStop(RuntimeError):
    """A stage's failed runs exceed the plan's failure policy (exit code 1)."""

    exit_code = 1


class Reporter:
    """Progress hooks (the CLI draws rich progress bars with them). All optional."""

    def campaign_started(self, campaign: Campaign) -> None: ...

    def stage_started(self, block: str, stage: str, type_: str) -> None: ...

    def runs_planned(self, block: str, stage: str, n: int) -> None: ...

    def run_recorded(self, record: RunRecord, executed: bool, block: str = "",
                     stage: str = "") -> None:
        """A run of stage ``block``/``stage`` finished now (``executed``) or was
        found in the store (the record's own block and stage are where the run was
        first asked for)."""

    def stage_finished(self, block: str, stage: str, status: str, line: str) -> None: ...


@dataclass
class CalibratedValue:
    param: str
    value: float
    block: str
    stage: str
    method: str


@dataclass
class BlockOutcome:
    label: str
    experiment: str
    calibrated: dict[str, CalibratedValue] = field(default_factory=dict)
    verification: dict[str, Any] | None = None  # the last verify/check stage's result
    passed: bool | None = None
    status: str = "not started"  # done | stopped | failed | not started
    message: str = ""
    # stage type → stage label → what the block keeps of it (the types with a summary)
    summaries: dict[str, dict[str, dict[str, Any]]] = field(default_factory=dict)


@dataclass
class CampaignResult:
    plan: str
    out_dir: Path
    blocks: list[BlockOutcome]
    calibrated: dict[str, CalibratedValue]
    preset_path: Path | None
    exit_code: int
    message: str
    executed: int
    quick: bool

    def to_dict(self) -> dict[str, Any]:
        return {
            "plan": self.plan, "out_dir": str(self.out_dir), "exit_code": self.exit_code,
            "message": self.message, "executed_runs": self.executed, "quick": self.quick,
            "calibrated_preset": str(self.preset_path) if self.preset_path else None,
            "calibrated": {p: {"value": c.value, "block": c.block, "stage": c.stage,
                               "method": c.method} for p, c in self.calibrated.items()},
            "blocks": [{"name": b.label, "experiment": b.experiment, "status": b.status,
                        "passed": b.passed,
                        "verification": ({k: v for k, v in b.verification.items()
                                          if k != "runs"} if b.verification else None),
                        **{name: b.summaries.get(name, {})
                           for name, t in st.STAGE_TYPES.items() if t.summary},
                        "message": b.message,
                        "calibrated": {p: c.value for p, c in b.calibrated.items()}}
                       for b in self.blocks],
        }


class _Context:
    """What a stage function sees (:class:`~plugdem.calibration.stages.StageContext`)."""

    def __init__(self, campaign: Campaign, block_index: int, block: CalibrationBlock):
        self.campaign = campaign
        self.plan = campaign.plan
        self.block = block
        self.block_index = block_index
        self.quick = campaign.quick
        self.outputs: dict[str, st.StageOutput] = {}
        self.base = campaign.base_params(block)
        self.outcome = BlockOutcome(block.label, block.experiment)  # this block's so far
        self._failures: dict[str, list[RunRecord]] = {}

    def params(self, hold: dict[str, float], values: dict[str, float]) -> dict[str, float]:
        merged = self.block.tie({**self.base, **hold, **values})
        return {k: float(v) for k, v in merged.items()}

    def seed(self, *labels: object) -> int:
        return derive_seed(self.plan.seed, self.block.label, *labels)

    def block_params(self, label: str) -> dict[str, float]:
        """Parameters another (earlier) block's runs used, plus its calibrated values."""
        block = self.plan.block(label)
        out = dict(self.campaign.base_params(block))
        done = (self.outcome if label == self.block.label
                else self.campaign.block_results[label])
        out.update({p: c.value for p, c in done.calibrated.items()})
        return out

    def config_of(self, label: str) -> ExperimentConfig:
        return self.campaign.configs[label]

    def calibrated_value(self, param: str) -> float | None:
        cur = self.outcome.calibrated.get(param)
        if cur is not None:
            return cur.value
        for b in reversed(self.campaign.done_before(self.block_index)):
            if param in b.calibrated:
                return b.calibrated[param].value
        v = self.base.get(param)
        return None if v is None else float(v)

    def stage_records(self, labels: Sequence[str]) -> list[RunRecord]:
        """Stored runs of this block's earlier stages ``labels`` (each key once, in stage
        order), read back from the store."""
        keys: list[str] = []
        for label in labels:
            out = self.outputs.get(label)
            if out is None:
                continue
            keys += [r["key"] for r in out.result.get("runs", [])]
        keys = list(dict.fromkeys(keys))
        found = self.campaign.store.get_many(keys)
        return [found[k] for k in keys if k in found]

    def artefact_dir(self, stage_label: str) -> Path:
        """``bayes/<block>/<stage>/`` in the campaign folder (created)."""
        folder = self.campaign.out_dir / "bayes" / _safe(self.block.label) / _safe(stage_label)
        folder.mkdir(parents=True, exist_ok=True)
        return folder

    def run(self, stage, points: Sequence[dict[str, float]], start_index: int = 0,
            configs: Sequence[ExperimentConfig] | None = None,
            point_of: Callable[[int], int] | None = None) -> list[RunRecord]:
        cfg = self.campaign.configs[self.block.label]
        planned = []
        for i, p in enumerate(points):
            point = point_of(start_index + i) if point_of else start_index + i
            planned.append(PlannedRun(
                block=self.block.label, stage=stage.label, point=point,
                config=configs[i] if configs is not None else cfg,
                params={k: float(v) for k, v in p.items()},
                # common random numbers: one seed (one specimen) for every point
                seed=self.seed(stage.label, "common") if getattr(stage, "common_seed", False)
                else self.seed(stage.label, point),
                priority=self.block_index))
        rep = self.campaign.reporter
        rep.runs_planned(self.block.label, stage.label, len(planned))
        records = self.campaign.runner.run(planned, lambda rec, executed: rep.run_recorded(
            rec, executed, block=self.block.label, stage=stage.label))
        seen = self._failures.setdefault(stage.label, [])
        seen += records
        self._check_policy(stage, seen)
        return records

    def _check_policy(self, stage, records: list[RunRecord]) -> None:
        unique = {r.key: r for r in records}
        failed = [r for r in unique.values() if r.status == "failed"]
        if not failed:
            return
        max_n, max_frac = self.plan.policy(self.block, stage)
        n = len(unique)
        over = (max_n is not None and len(failed) > max_n) or \
            (max_frac is not None and len(failed) > max_frac * n)
        if over:
            rule = (f"max_failures = {max_n}" if max_n is not None else
                    f"max_failure_fraction = {max_frac:g}")
            first = (failed[0].error or "").splitlines()[0]
            raise PolicyStop(
                f"{self.block.label}/{stage.label}: {len(failed)} of {n} runs failed, more "
                f"than the failure policy allows ({rule}); first error (point "
                f"{failed[0].point}): {first}. The store keeps every finished run: fix the "
                "cause and rerun with --resume (add --retry-failed to run the failed ones "
                "again)")


class Campaign:
    """Run a plan into ``out_dir`` (see the module docstring)."""

    def __init__(self, plan: Plan, out_dir: str | Path, executor: Executor | None = None,
                 *, quick: bool = False, resume: bool = False, retry_failed: bool = False,
                 reporter: Reporter | None = None, from_store: bool = False,
                 parallel_blocks: bool = False):
        self.plan = plan
        self.out_dir = Path(out_dir)
        self.executor = executor or SerialExecutor()
        self.quick = quick
        self.resume = resume
        self.retry_failed = retry_failed
        self.from_store = from_store
        self.reporter = reporter or Reporter()
        self.configs: dict[str, ExperimentConfig] = {}
        self.block_results: dict[str, BlockOutcome] = {}
        self.blocks_done: list[BlockOutcome] = []
        self.parallel_blocks = parallel_blocks
        # parallel blocks: one block thread at a time holds it, except while it waits
        # for runs; the coordinator waits on its condition for blocks to finish
        self._turn = threading.Condition(threading.Lock())
        self._stopping = False
        self.preset: dict[str, Any] = {}
        self.store: Store | None = None
        self.runner: Runner | None = None
        self.interrupt_message = ""

    # ---- set-up -----------------------------------------------------------------------
    def base_params(self, block: CalibrationBlock) -> dict[str, float]:
        out = dict(self.plan.fixed)
        used = ([b.label for b in self.plan.calibration[: self.plan.calibration.index(block)]]
                if block.use_calibrated == "all" else block.use_calibrated)
        for label in used:
            res = self.block_results.get(label)
            if res is not None:
                out.update({p: c.value for p, c in res.calibrated.items()})
        out.update(block.fixed)
        return {k: float(v) for k, v in out.items()}

    def depends_on(self, block: CalibrationBlock) -> list[str]:
        """The blocks that must be done before ``block`` starts: those whose calibrated
        values its runs use (``use_calibrated``), and every earlier block where it uses
        them all or has a ``joint`` stage (which reads the other blocks' values)."""
        earlier = [b.label for b in self.plan.calibration[: self.plan.calibration.index(block)]]
        if block.use_calibrated == "all" or any(s.type == "joint" for s in block.stages):
            return earlier
        return [b for b in earlier if b in block.use_calibrated]

    def done_before(self, block_index: int) -> list[BlockOutcome]:
        """The finished blocks before ``block_index`` in the plan, in plan order."""
        order = {b.label: i for i, b in enumerate(self.plan.calibration)}
        return sorted((o for o in self.blocks_done if order[o.label] < block_index),
                      key=lambda o: order[o.label])

    def prepare(self) -> None:
        """Resolve the preset and experiment configurations; check parameter names.
        Raises :class:`CampaignInputError`."""
        from plugdem.presets import load_preset, resolve_param

        try:
            self.preset = load_preset(self.plan.preset_location())
        except ValueError as exc:
            raise CampaignInputError(f"preset: {exc}") from None
        preset_doc = {k: v for k, v in self.preset.items() if not k.startswith("_")}
        for i, block in enumerate(self.plan.calibration):
            where = f"calibration[{i}] ({block.label})"
            kwargs = dict(block.settings)
            if self.quick:
                kwargs.update(block.quick)
                kwargs["quick"] = True
            kwargs.setdefault("preset", preset_doc)
            try:
                self.configs[block.label] = ExperimentConfig.build(block.experiment, kwargs)
            except (TypeError, ValueError) as exc:
                table = "settings" + (" / quick" if self.quick and block.quick else "")
                raise CampaignInputError(f"{where}.{table}: experiment {block.experiment!r} "
                                         f"rejects its settings: {exc}") from None
            names = {**self.plan.fixed, **block.fixed,
                     **{f.name: f.low for f in block.factors},
                     **{p: 1.0 for f in block.factors for p in f.also}}
            for s in block.stages:
                for n in getattr(s, "factors", None) or []:
                    names.setdefault(n, 0.0)
            # paths only: the plan check has refused values outside the records' bounds,
            # and a joint stage's factor has no value here
            for n in names:
                try:
                    resolve_param(preset_doc, n)
                except ValueError as exc:
                    raise CampaignInputError(f"{where}: {exc}") from None
        unused = self._unused_parameters()
        if unused:
            raise CampaignInputError(
                unused[0] if len(unused) == 1 else
                f"{len(unused)} parameters no experiment of their block uses:\n- "
                + "\n- ".join(unused))

    def _unused_parameters(self) -> list[str]:
        """Factors, fixed parameters and ``also`` targets that no experiment of their
        block applies (per its ``parameters_used``): each would pass every check and
        change nothing. The plan's ``[fixed]`` needs one experiment of the plan that
        uses it. (A joint stage's factors are factors of its blocks: checked there.)"""
        from plugdem.experiments.base import get_experiment

        def refused(where: str, what: str, path: str, labels: list[str]) -> str | None:
            names = list(dict.fromkeys(self.plan.block(lb).experiment for lb in labels))
            if any(get_experiment(n).uses_parameter(path) for n in names):
                return None
            if len(names) == 1:
                used = ", ".join(get_experiment(names[0]).parameters_used) or "(nothing)"
                return (f"{where}: {what} {path!r} is not used by experiment {names[0]!r}, "
                        f"so it would change nothing; {names[0]!r} uses {used}")
            return (f"{where}: {what} {path!r} is used by none of the plan's experiments "
                    f"({', '.join(names)}), so it would change nothing; each lists what it "
                    "uses in its parameters_used (docs/experiments/)")

        out = []
        labels = [b.label for b in self.plan.calibration]
        for p in self.plan.fixed:
            out.append(refused("[fixed]", "fixed parameter", p, labels))
        for i, block in enumerate(self.plan.calibration):
            where = f"calibration[{i}] ({block.label})"
            for f in block.factors:
                out.append(refused(where, "factor", f.name, [block.label]))
                for p in f.also:
                    out.append(refused(where, f"factor {f.name!r} ties (also)", p,
                                       [block.label]))
            for p in block.fixed:
                out.append(refused(where, "fixed parameter", p, [block.label]))
        return [m for m in out if m is not None]

    def _open_store(self) -> Store:
        path = self.out_dir / STORE_NAME
        existed = path.exists()
        lost = CampaignInputError(
            f"{self.out_dir} holds run folders (runs/) but no campaign store: the store "
            f"was lost or emptied; rebuild it from the run folders with `plugdem status "
            f"{self.out_dir} --rebuild-store`, then rerun with --resume")
        has_runs = any(d.is_dir() for d in (self.out_dir / "runs").glob("*/*"))
        if not existed and has_runs:
            raise lost
        try:
            store = Store(path)
        except StoreError as exc:
            raise CampaignInputError(str(exc)) from None
        meta = store.meta()
        if "plan_name" not in meta and has_runs and not store.counts():
            store.close()
            raise lost
        if existed and "plan_name" in meta:
            if not self.resume:
                n = sum(sum(c.values()) for c in store.counts().values())
                store.close()
                raise CampaignInputError(
                    f"{self.out_dir} already holds campaign {meta['plan_name']!r} ({n} runs "
                    "recorded); pass --resume to continue it, or choose another --out")
            if meta.get("quick") in ("true", "false") and \
                    meta["quick"] != str(self.quick).lower():
                store.close()
                was = "with" if meta.get("quick") == "true" else "without"
                raise CampaignInputError(
                    f"{self.out_dir} was run {was} --quick; resume it the same way "
                    "(quick and standard runs do not mix in one campaign)")
        store.set_meta({"plan_name": self.plan.name, "plan_path": self.plan.source,
                        "plan_text": self.plan.text, "quick": str(self.quick).lower(),
                        "plugdem_version": plugdem.__version__, "state": "running",
                        "message": "", "executor": self.describe_executor()})
        return store

    def describe_executor(self) -> str:
        if self.from_store:
            return "from the store: nothing is run"
        return self.executor.describe()

    # ---- running ----------------------------------------------------------------------
    def run(self) -> CampaignResult:
        """Run the plan. One coordinator per folder: the folder's lock
        (:class:`~plugdem.runner.lock.CampaignLock`) is held until this returns, and a
        second coordinator gets :class:`CampaignInputError` at once."""
        self.prepare()
        if self.out_dir.exists() and folder_is_read_only(self.out_dir):
            raise CampaignInputError(read_only_message(self.out_dir))
        self.out_dir.mkdir(parents=True, exist_ok=True)
        lock = CampaignLock(self.out_dir)
        try:
            lock.acquire()
        except CampaignLocked as exc:
            raise CampaignInputError(str(exc)) from None
        try:
            return self._run()
        except (Interrupted, KeyboardInterrupt) as exc:
            self._interrupted(exc)
            raise
        finally:
            lock.release()

    def _interrupted(self, exc: BaseException) -> None:
        """Stopped by a signal: kill the workers, put the runs in flight back to
        ``pending`` (``--resume`` reruns them), record the state, close the store."""
        name = getattr(exc, "signame", "SIGINT")
        self.executor.abort()
        n = 0
        if self.store is not None:
            try:
                n = self.store.requeue_running(f"interrupted ({name}) before it finished; "
                                               "--resume runs it again")
                self.interrupt_message = (
                    f"{self.out_dir}: interrupted by {name}; {n} run(s) in flight were "
                    "stopped and marked pending, every finished run is kept: rerun with "
                    "--resume to continue")
                self.store.set_meta({"state": "interrupted",
                                     "message": self.interrupt_message,
                                     "finished_at": now()})
            finally:
                self.store.close()
                self.store = None
        else:
            self.interrupt_message = f"{self.out_dir}: interrupted by {name} before any run"

    def _run(self) -> CampaignResult:
        self.store = self._open_store()
        if self.plan.text:
            (self.out_dir / "plan.toml").write_text(self.plan.text)
        parallel = (self.parallel_blocks and not self.from_store
                    and self.executor.concurrent and len(self.plan.calibration) > 1)
        self.runner = Runner(self.store, self.executor, self.out_dir,
                             retry_failed=self.retry_failed, stored_only=self.from_store,
                             waiting=self._waiting if parallel else None)
        self.reporter.campaign_started(self)
        exit_code, message = 0, ""
        if parallel:
            outcomes = self._run_blocks_in_parallel()
        else:
            outcomes = []
            for bi, block in enumerate(self.plan.calibration):
                outcomes.append(self._run_block(bi, block))
                if outcomes[-1].status != "done":
                    break
            for block in self.plan.calibration[len(outcomes):]:
                outcomes.append(BlockOutcome(block.label, block.experiment))
        stopped = next((o for o in outcomes if o.status in ("stopped", "failed")), None)
        if stopped is not None:
            exit_code, message = 1, stopped.message
        calibrated: dict[str, CalibratedValue] = {}
        for o in outcomes:
            calibrated.update(o.calibrated)
        preset_path = None
        if exit_code == 0:
            preset_path = self._write_preset(calibrated, outcomes)
            (self.out_dir / PARTIAL_PRESET_NAME).unlink(missing_ok=True)
            failed = [o.label for o in outcomes if o.passed is False]
            if failed:
                exit_code = 1
                message = (f"verification beyond tolerance in {', '.join(failed)}; the "
                           f"calibrated preset was written all the same ({preset_path})")
            else:
                message = f"calibrated preset written to {preset_path}"
        self.store.set_calibrated([(c.param, c.value, c.block, c.stage, c.method)
                                   for c in calibrated.values()])
        state = "done" if exit_code == 0 else ("verification_failed" if preset_path
                                               else "stopped")
        self.store.set_meta({"state": state, "message": message, "finished_at": now()})
        result = CampaignResult(self.plan.name, self.out_dir, outcomes, calibrated,
                                preset_path, exit_code, message, self.runner.executed,
                                self.quick)
        (self.out_dir / "summary.json").write_text(dumps(result.to_dict()))
        self.store.close()
        return result

    # ---- blocks in parallel -----------------------------------------------------------
    @contextmanager
    def _waiting(self) -> Iterator[None]:
        """Around a block thread's wait for its executor: the coordinator lock is let go
        and taken back; a campaign told to stop meanwhile ends the thread here, before it
        records anything (the runs in flight go back to pending)."""
        self._turn.release()
        try:
            yield
        finally:
            self._turn.acquire()
            if self._stopping:
                raise _BlockStopped

    def _run_blocks_in_parallel(self) -> list[BlockOutcome]:
        """Start every block whose dependencies are done, each in its own thread, until
        all are done or one did not conclude (then no new block starts and the running
        ones finish); a signal stops them all (their runs in flight go back to pending).
        """
        blocks = self.plan.calibration
        deps = {b.label: self.depends_on(b) for b in blocks}
        self.executor.threaded()
        results: dict[str, BlockOutcome] = {}
        errors: list[BaseException] = []
        threads: dict[str, threading.Thread] = {}
        ended: set[str] = set()

        def work(bi: int, block: CalibrationBlock) -> None:
            with self._turn:
                try:
                    results[block.label] = self._run_block(bi, block)
                except _BlockStopped:
                    pass
                except BaseException as exc:  # noqa: BLE001 - re-raised by the coordinator
                    errors.append(exc)
                finally:
                    ended.add(block.label)
                    self._turn.notify_all()

        with self._turn:
            try:
                while True:
                    if errors:  # a block raised (not a stage's failure: a bug, the disk)
                        raise errors[0]
                    halted = any(o.status != "done" for o in results.values())
                    if not halted:
                        for bi, block in enumerate(blocks):
                            if block.label not in threads and all(
                                    results.get(d) is not None and results[d].status == "done"
                                    for d in deps[block.label]):
                                threads[block.label] = threading.Thread(
                                    target=work, args=(bi, block), daemon=True,
                                    name=f"plugdem-block-{block.label}")
                                threads[block.label].start()
                    running = [lb for lb in threads if lb not in ended]
                    if not running and (halted or len(threads) == len(blocks)
                                        or not self._startable(threads, results, deps)):
                        break
                    self._turn.wait(timeout=0.5)
            except BaseException as exc:
                # interrupted, or a block raised: no thread records anything from now on,
                # and the runs in flight go back to pending (a signal's handler does it
                # with its own message)
                self._stopping = True
                self.executor.abort()
                if not isinstance(exc, (Interrupted, KeyboardInterrupt)):
                    self.store.requeue_running(
                        f"stopped when a block raised {type(exc).__name__}; --resume runs "
                        "it again")
                raise
            finally:
                if self._stopping:
                    self._turn.release()
                    for t in threads.values():
                        t.join(timeout=30)
                    self._turn.acquire()
        return [results.get(b.label) or BlockOutcome(b.label, b.experiment) for b in blocks]

    @staticmethod
    def _startable(threads, results, deps) -> bool:
        """Whether a block not yet started could still start (its dependencies done)."""
        done = {lb for lb, o in results.items() if o.status == "done"}
        return any(lb not in threads and set(d) <= done for lb, d in deps.items())

    def _run_block(self, bi: int, block: CalibrationBlock) -> BlockOutcome:
        ctx = _Context(self, bi, block)
        outcome = ctx.outcome
        hold: dict[str, float] = {}
        point: dict[str, float] | None = None
        point_stage, point_method, hold_stage = "", "", ""
        adopted: dict[str, Any] | None = None  # an adopted bayes posterior mode
        for si, stage in enumerate(block.stages):
            self.store.start_stage(block.label, stage.label, stage.type, bi, si)
            self.reporter.stage_started(block.label, stage.label, stage.type)
            try:
                out = self._dispatch(stage, ctx, hold, point)
            except NeedsNewRuns as exc:  # --from-store: the stage is left as it was
                outcome.status = "stopped"
                outcome.message = (f"{block.label}/{stage.label} needs {exc.n} new run(s); "
                                   "--from-store runs none (resume without it to run them)")
                self.reporter.stage_finished(block.label, stage.label, "stopped",
                                             outcome.message)
                self.block_results[block.label] = outcome
                return outcome
            except (PolicyStop, st.StageError) as exc:
                status = "stopped" if isinstance(exc, PolicyStop) else "failed"
                self.store.finish_stage(block.label, stage.label, status, None, str(exc))
                self.reporter.stage_finished(block.label, stage.label, status, str(exc))
                outcome.status, outcome.message = status, str(exc)
                self.block_results[block.label] = outcome
                return outcome
            result = dict(out.result)
            if out.models:
                result["model_files"] = self._save_models(block.label, stage.label,
                                                          out.models)
            if out.files:
                result["files"] = {k: _relative(v, self.out_dir) for k, v in out.files.items()}
            self.store.finish_stage(block.label, stage.label, "done", result)
            self.reporter.stage_finished(block.label, stage.label, "done",
                                         _stage_line(out))
            ctx.outputs[stage.label] = out
            kind = st.stage_type(out.type)  # what the type declares about its output
            if out.region is not None and kind.holds:
                hold, hold_stage = dict(out.region.hold), stage.label
            uses = kind.point
            if out.point is not None and uses == st.POINT_POSTERIOR:
                if out.adopt:
                    # the posterior mode replaces the calibrated values of its factors
                    adopted = {"values": dict(out.point), "stage": stage.label,
                               "method": out.method}
                    if point is None:
                        point, point_stage, point_method = {}, stage.label, out.method
            elif out.point is not None and (
                    uses in (st.POINT_CALIBRATED, st.POINT_VERIFIED)
                    or (uses == st.POINT_IF_ADOPTED and out.adopt)):
                point, point_stage, point_method = dict(out.point), stage.label, out.method
                if uses == st.POINT_VERIFIED:  # the value comes from the stage it verified
                    point_stage = block.stages[source_stage(block, si)].label
                else:
                    adopted = None
            if kind.verification is not None:
                outcome.verification = kind.verification(out, outcome.verification)
            if out.passed is not None:
                outcome.passed = (outcome.passed is not False) and out.passed
            if kind.summary is not None:
                outcome.summaries.setdefault(kind.name, {})[stage.label] = kind.summary(out)
            outcome.calibrated = self._calibrated(block, hold, hold_stage, point,
                                                  point_stage, point_method)
            if adopted:
                outcome.calibrated.update(self._adopted(block, adopted, outcome.calibrated))
        outcome.status = "done"
        self.block_results[block.label] = outcome
        self.blocks_done.append(outcome)
        if len(self.blocks_done) < len(self.plan.calibration):
            self._write_partial_preset()
        return outcome

    def _write_partial_preset(self) -> Path:
        """``partial_preset.toml`` and the store's ``calibrated`` table: the values of
        the blocks finished so far (see the module docstring)."""
        calibrated: dict[str, CalibratedValue] = {}
        done_blocks = self.done_before(len(self.plan.calibration))  # in plan order
        for o in done_blocks:
            calibrated.update(o.calibrated)
        self.store.set_calibrated([(c.param, c.value, c.block, c.stage, c.method)
                                   for c in calibrated.values()])
        done = [o.label for o in done_blocks]
        extra = {"complete": False, "blocks_done": done,
                 "blocks_to_run": [b.label for b in self.plan.calibration
                                   if b.label not in done]}
        # a full preset from an earlier go (another plan, perhaps) is no longer the state
        (self.out_dir / PRESET_NAME).unlink(missing_ok=True)
        return self._write_preset(calibrated, done_blocks, PARTIAL_PRESET_NAME, extra)

    def _dispatch(self, stage, ctx, hold, point) -> st.StageOutput:
        return st.stage_type(stage.type).run(stage, ctx, hold, point)

    @staticmethod
    def _adopted(block, adopted: dict[str, Any], current: dict[str, CalibratedValue]
                 ) -> dict[str, CalibratedValue]:
        out = {p: CalibratedValue(p, float(v), block.label, adopted["stage"],
                                  adopted["method"]) for p, v in adopted["values"].items()}
        values = block.tie({**{p: c.value for p, c in current.items()},
                            **{p: c.value for p, c in out.items()}})
        for f in block.factors:
            if f.name in out:
                for p in f.also:
                    out[p] = CalibratedValue(p, values[p], block.label, adopted["stage"],
                                             f"tied to {f.name} (× {f.also[p]:g})")
        return out

    @staticmethod
    def _calibrated(block, hold, hold_stage, point, point_stage, method
                    ) -> dict[str, CalibratedValue]:
        out: dict[str, CalibratedValue] = {}
        if point is None:
            return out
        for p, v in hold.items():
            out[p] = CalibratedValue(p, float(v), block.label, hold_stage,
                                     "held at the centre of its range (not an active factor)")
        for p, v in point.items():
            out[p] = CalibratedValue(p, float(v), block.label, point_stage, method)
        values = block.tie({p: c.value for p, c in out.items()})
        for f in block.factors:
            for p in f.also:
                if f.name in out:
                    out[p] = CalibratedValue(p, values[p], block.label, out[f.name].stage,
                                             f"tied to {f.name} (× {f.also[p]:g})")
        return out

    def _save_models(self, block: str, stage: str, models: dict) -> dict[str, str]:
        folder = self.out_dir / "models" / _safe(block) / _safe(stage)
        folder.mkdir(parents=True, exist_ok=True)
        files = {}
        for name, rs in models.items():
            path = folder / f"{_safe(name)}.json"
            tmp = path.with_name(f".{path.name}.tmp")
            rs.save(tmp)
            tmp.replace(path)
            files[name] = str(path.relative_to(self.out_dir))
        return files

    def _write_preset(self, calibrated: dict[str, CalibratedValue],
                      outcomes: list[BlockOutcome], name: str = PRESET_NAME,
                      extra: dict[str, Any] | None = None) -> Path:
        params = {}
        for p, c in calibrated.items():
            entry = {"value": c.value, "block": c.block, "stage": c.stage, "method": c.method}
            ver = next((o.verification for o in outcomes if o.label == c.block), None)
            if ver and "responses" in ver:
                entry["verification"] = {
                    r: {k: v for k, v in row.items() if k in ("mean", "std", "n", "target",
                                                             "relative_error_percent")
                        and v is not None and not (isinstance(v, float) and math.isnan(v))}
                    for r, row in ver["responses"].items()}
            params[p] = entry
        provenance = {
            "plan": self.plan.name, "plan_file": self.plan.source,
            "campaign": str(self.out_dir.resolve()), "base_preset": self.plan.preset,
            "plugdem_version": plugdem.__version__, "written_at": now(),
            "quick": self.quick, **(extra or {"complete": True}), "parameters": params,
        }
        # the plan's [fixed] values are what every run used: the preset carries them
        provenance["fixed"] = dict(self.plan.fixed)
        values = {**self.plan.fixed, **{p: c.value for p, c in calibrated.items()}}
        data = calibrated_preset(self.preset, values, json.loads(dumps(provenance)))
        comment = (f"Calibrated preset written by `plugdem calibrate` from plan "
                   f"{self.plan.name!r}\n(base preset {self.plan.preset!r}); the "
                   "[calibration] table says where each value came from.")
        if extra:
            comment += ("\nPARTIAL: the blocks " + ", ".join(extra["blocks_to_run"])
                        + " have not run; their parameters are the base preset's.")
        return write_toml(self.out_dir / name, data, comment)


class _BlockStopped(BaseException):
    """Ends a block thread of a campaign told to stop (see :meth:`Campaign._waiting`)."""


def _relative(path: str, base: Path) -> str:
    try:
        return str(Path(path).resolve().relative_to(base.resolve()))
    except ValueError:
        return str(path)


def _safe(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in name)


def _stage_line(out: st.StageOutput) -> str:
    return st.stage_type(out.type).line(out)


def replay_preset(folder: str | Path, plan: Plan, *, quick: bool = False
                  ) -> dict[str, Any]:
    """The preset a campaign folder's stored runs give, without running anything and
    without touching the folder: its store is copied (an SQLite online backup, safe
    beside a running coordinator) into a temporary folder and the plan replayed there
    ``from_store``. Returns the full calibrated preset if every block concludes, else
    the partial one; :class:`CampaignInputError` if not even the first block does."""
    import sqlite3
    import tempfile

    from plugdem.presets import load_preset

    src = Path(folder) / STORE_NAME
    if not src.is_file():
        raise CampaignInputError(f"{folder} holds no campaign store ({STORE_NAME})")
    with tempfile.TemporaryDirectory(prefix="plugdem-replay-") as tmp:
        out = Path(tmp) / "campaign"
        out.mkdir()
        with sqlite3.connect(f"file:{src}?mode=ro", uri=True) as live, \
                sqlite3.connect(out / STORE_NAME) as copy:
            live.backup(copy)
        live.close()
        copy.close()
        result = Campaign(plan, out, SerialExecutor(), quick=quick, resume=True,
                          from_store=True).run()
        for name in (PRESET_NAME, PARTIAL_PRESET_NAME):
            if (out / name).is_file():
                return load_preset(out / name)
    raise CampaignInputError(f"{folder}: no block concludes from the stored runs "
                             f"({result.message})")
