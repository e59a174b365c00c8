"""Executors: where runs execute.

A run is a :class:`RunSpec` (experiment name, constructor settings, parameters, seed,
artefact folder); :func:`execute_run` turns it into a :class:`RunOutcome` and never
raises: an experiment's exception becomes ``ok=False`` with the error text, so one
failing run never stops the others. The executors only decide where that function
runs:

* :class:`SerialExecutor` — in this process, one after another (debugging, tests).
* :class:`LocalExecutor` — a ``concurrent.futures.ProcessPoolExecutor`` of ``workers``
  processes (``spawn`` start method: a forked child of a process with live OpenMP
  threads can hang), each limited to ``threads_per_worker`` numba threads.
* :class:`DaskExecutor` — a ``dask.distributed`` cluster (``tcp://host:8786``). Every
  worker needs the same plugdem installed; artefacts are written on the worker, so the
  campaign folder must be on a filesystem the workers share if you want them there
  (the responses always come back to the coordinator).

Each executor's :meth:`map_unordered` submits every spec at once and yields outcomes
as they finish.
"""

from __future__ import annotations

import os
import socket
import time
import traceback
from collections.abc import Iterable, Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from plugdem.runner.store import now


@dataclass(frozen=True)
class RunSpec:
    """Everything a worker needs to execute one run (picklable)."""

    key: str
    experiment: str
    settings: dict[str, Any]  # constructor keyword arguments
    params: dict[str, float]
    seed: int
    run_dir: str  # absolute folder for the run's artefacts
    campaign_dir: str = ""  # artefact paths are reported relative to this
    threads: int | None = None  # numba threads for this run (None: leave as is)


@dataclass
class RunOutcome:
    key: str
    ok: bool
    responses: dict[str, float] | None = None
    error: str | None = None
    wall_s: float = 0.0
    artefacts: dict[str, str] = field(default_factory=dict)
    worker: str = ""
    started_at: str | None = None
    finished_at: str | None = None


def _set_threads(n: int | None) -> None:
    if not n:
        return
    os.environ["NUMBA_NUM_THREADS"] = str(n)
    os.environ["OMP_NUM_THREADS"] = str(n)
    try:
        import numba

        numba.set_num_threads(min(int(n), numba.config.NUMBA_NUM_THREADS))
    except Exception:  # noqa: BLE001 - threads are a performance hint only
        pass


def execute_run(spec: RunSpec) -> RunOutcome:
    """Build the experiment, run it, save its Result; capture any error as text."""
    import math

    from plugdem.experiments.base import get_experiment

    started = now()
    t0 = time.perf_counter()
    worker = f"{socket.gethostname()}:{os.getpid()}"
    try:
        _set_threads(spec.threads)
        run_dir = Path(spec.run_dir)
        run_dir.mkdir(parents=True, exist_ok=True)
        experiment = get_experiment(spec.experiment)(**spec.settings, out_dir=str(run_dir))
        result = experiment.run(dict(spec.params), int(spec.seed))
        if "json" not in result.files:
            result.save(run_dir)
        responses = {k: float(v) for k, v in result.values().items()}
        bad = sorted(k for k, v in responses.items() if not math.isfinite(v))
        if bad:
            raise ValueError(f"response(s) {', '.join(bad)} not finite: "
                             f"{ {k: responses[k] for k in bad} }")
        base = Path(spec.campaign_dir) if spec.campaign_dir else None
        artefacts = {}
        for kind, path in result.files.items():
            p = Path(path)
            try:
                artefacts[kind] = str(p.resolve().relative_to(base.resolve())) if base else str(p)
            except ValueError:
                artefacts[kind] = str(p)
        return RunOutcome(spec.key, True, responses, None, time.perf_counter() - t0,
                          artefacts, worker, started, now())
    except Exception as exc:  # noqa: BLE001 - a failed run is data, not a crash
        text = f"{type(exc).__name__}: {exc}\n" + "".join(traceback.format_exc(limit=8))
        return RunOutcome(spec.key, False, None, text, time.perf_counter() - t0, {}, worker,
                          started, now())


class Executor:
    """Interface: ``map_unordered(specs)`` yields a RunOutcome per spec; ``close()``."""

    name = "executor"

    def map_unordered(self, specs: Iterable[RunSpec]) -> Iterator[RunOutcome]:
        raise NotImplementedError

    def describe(self) -> str:
        return self.name

    def close(self) -> None:
        pass

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class SerialExecutor(Executor):
    """Runs every spec in this process, in order (debugging; deterministic logs)."""

    name = "serial"

    def __init__(self, threads: int | None = None):
        self.threads = threads

    def map_unordered(self, specs):
        for spec in specs:
            yield execute_run(_with_threads(spec, self.threads))

    def describe(self) -> str:
        return "serial (in-process)"


def _with_threads(spec: RunSpec, threads: int | None) -> RunSpec:
    if threads is None or spec.threads is not None:
        return spec
    from dataclasses import replace

    return replace(spec, threads=threads)


def default_layout(workers: int | None = None, threads_per_worker: int | None = None,
                   cpu_count: int | None = None) -> tuple[int, int]:
    """(workers, threads per worker) that fit the machine.

    Design points are independent, so processes scale better than threads: by default
    one single-threaded worker per core. Given one of the two, the other fills the
    cores (``workers × threads ≤ cpu_count``, at least 1 each).
    """
    cpus = max(1, cpu_count or os.cpu_count() or 1)
    if workers is not None and workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if threads_per_worker is not None and threads_per_worker < 1:
        raise ValueError(f"threads_per_worker must be >= 1, got {threads_per_worker}")
    if workers is None and threads_per_worker is None:
        return cpus, 1
    if workers is None:
        return max(1, cpus // threads_per_worker), threads_per_worker
    if threads_per_worker is None:
        return workers, max(1, cpus // workers)
    return workers, threads_per_worker


def _init_worker(threads: int) -> None:
    _set_threads(threads)


class LocalExecutor(Executor):
    """A process pool on this machine (see :func:`default_layout` for the defaults)."""

    name = "local"

    def __init__(self, workers: int | None = None, threads_per_worker: int | None = None):
        self.workers, self.threads_per_worker = default_layout(workers, threads_per_worker)
        self._pool: ProcessPoolExecutor | None = None

    def _get_pool(self) -> ProcessPoolExecutor:
        if self._pool is None:
            import multiprocessing

            self._pool = ProcessPoolExecutor(
                max_workers=self.workers, mp_context=multiprocessing.get_context("spawn"),
                initializer=_init_worker, initargs=(self.threads_per_worker,))
        return self._pool

    def map_unordered(self, specs):
        specs = list(specs)
        if not specs:
            return
        pool = self._get_pool()
        futures = {pool.submit(execute_run, s): s for s in specs}
        broken = False
        for fut in as_completed(futures):
            spec = futures[fut]
            try:
                yield fut.result()
            except BrokenProcessPool as exc:
                broken = True
                yield RunOutcome(spec.key, False, None,
                                 f"BrokenProcessPool: a worker process died ({exc}); the run "
                                 "may not be at fault (memory limit, signal, crash in a "
                                 "kernel); rerun with --retry-failed", 0.0, {}, "", None, now())
        if broken:  # a dead pool cannot be reused: start a fresh one next time
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = None

    def describe(self) -> str:
        return (f"local process pool: {self.workers} worker(s) × "
                f"{self.threads_per_worker} thread(s)")

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


class DaskExecutor(Executor):
    """Submit runs to a ``dask.distributed`` scheduler.

    ``address`` is ``tcp://host:port``, a ``distributed.LocalCluster`` or an existing
    ``Client``. ``threads_per_task`` sets numba's threads inside each run (default:
    leave the worker's setting; start workers with ``--nthreads 1`` and
    ``NUMBA_NUM_THREADS`` to choose).
    """

    name = "dask"

    def __init__(self, address: Any, threads_per_task: int | None = None,
                 timeout_s: float = 30.0):
        try:
            from distributed import Client
        except ImportError as exc:  # pragma: no cover - dask is a dependency
            raise RuntimeError("the Dask executor needs dask[distributed]: "
                               "pip install 'dask[distributed]'") from exc
        self._own_client = False
        if isinstance(address, Client):
            self.client = address
        else:
            try:
                self.client = Client(address, timeout=timeout_s)
            except OSError as exc:
                raise ValueError(f"cannot reach the Dask scheduler at {address!r}: {exc}") \
                    from exc
            self._own_client = True
        self.threads_per_task = threads_per_task

    def map_unordered(self, specs):
        import uuid

        from distributed import as_completed as dask_as_completed

        specs = [_with_threads(s, self.threads_per_task) for s in specs]
        if not specs:
            return
        token = uuid.uuid4().hex[:8]
        futures = {self.client.submit(execute_run, s, pure=False,
                                      key=f"plugdem-run-{s.key[:16]}-{token}"): s
                   for s in specs}
        for fut in dask_as_completed(list(futures)):
            spec = futures[fut]
            try:
                yield fut.result()
            except Exception as exc:  # noqa: BLE001 - lost worker, cancelled task
                yield RunOutcome(spec.key, False, None,
                                 f"{type(exc).__name__}: the Dask task failed outside the "
                                 f"experiment ({exc})", 0.0, {}, "", None, now())
            finally:
                fut.release()

    def describe(self) -> str:
        info = self.client.scheduler_info()
        workers = info.get("workers", {})
        return f"dask scheduler {self.client.scheduler.address} ({len(workers)} worker(s))"

    def close(self) -> None:
        if self._own_client:
            self.client.close()
