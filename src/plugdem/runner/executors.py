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

import heapq
import itertools
import os
import signal
import socket
import sys
import threading
import time
import traceback
from collections.abc import Callable, Iterable, Iterator
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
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
    # lower goes first where runs wait for a worker (a campaign: the block's index, so
    # that an earlier block's runs are not queued behind a later one's)
    priority: int = 0
    # where the campaign needs it (written to the run's record file, for a store rebuild)
    block: str = ""
    stage: str = ""
    point: int = -1
    settings_hash: str = ""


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
    """Limit numba to ``n`` threads in this process (capped at the thread pool numba
    launches, ``numba.config.NUMBA_NUM_THREADS``).

    Only :func:`numba.set_num_threads`: ``NUMBA_NUM_THREADS`` is never written to
    ``os.environ`` here. numba re-reads its configuration from the environment at every
    compile and raises ``RuntimeError: Cannot set NUMBA_NUM_THREADS to a different value
    once the threads have been launched`` when the value changed after its threads
    started. A worker that must start with a given thread count gets it in the
    environment it is spawned with (:func:`_worker_environment`), before it imports numba.
    """
    if not n:
        return
    try:
        import numba

        numba.set_num_threads(max(1, min(int(n), numba.config.NUMBA_NUM_THREADS)))
    except Exception:  # noqa: BLE001 - threads are a performance hint only
        pass


@contextmanager
def _worker_environment(values: dict[str, str]) -> Iterator[None]:
    """Set ``values`` in ``os.environ`` while worker processes are spawned, then restore
    the parent's: a spawned child starts from this environment, and imports numba (the
    spawn start method imports the parent's main module and the pool's initializer, both
    of which import plugdem, before any initializer runs) with these values. The parent
    compiles nothing while the window is open (the pool is fed from one thread), so its
    own numba never sees the changed values."""
    saved = {k: os.environ.get(k) for k in values}
    os.environ.update(values)
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


#: a campaign folder's specimens shipped with it (searched after the specimen cache)
SPECIMENS_DIR = "specimens"


def execute_run(spec: RunSpec) -> RunOutcome:
    """Build the experiment, run it, save its Result; capture any error as text."""
    import math

    from plugdem.build.cache import specimens_from
    from plugdem.experiments.base import get_experiment

    started = now()
    t0 = time.perf_counter()
    worker = f"{socket.gethostname()}:{os.getpid()}"
    try:
        _set_threads(spec.threads)
        run_dir = Path(spec.run_dir)
        run_dir.mkdir(parents=True, exist_ok=True)
        experiment = get_experiment(spec.experiment)(**spec.settings, out_dir=str(run_dir))
        # specimens shipped with the campaign (its specimens/ folder) before building
        shipped = Path(spec.campaign_dir) / SPECIMENS_DIR if spec.campaign_dir else None
        with specimens_from(shipped):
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
        outcome = RunOutcome(spec.key, True, responses, None, time.perf_counter() - t0,
                             artefacts, worker, started, now())
    except Exception as exc:  # noqa: BLE001 - a failed run is data, not a crash
        text = f"{type(exc).__name__}: {exc}\n" + "".join(traceback.format_exc(limit=8))
        outcome = RunOutcome(spec.key, False, None, text, time.perf_counter() - t0, {},
                             worker, started, now())
    _write_run_record(spec, outcome)
    return outcome


RUN_RECORD = "run_record.json"


def _write_run_record(spec: RunSpec, outcome: RunOutcome) -> None:
    """``<run folder>/run_record.json``: the run's row of the store (where it was needed,
    parameters, outcome), so a lost or damaged store can be rebuilt from the run folders
    (:func:`plugdem.runner.rebuild.rebuild_store`). Written atomically; best effort."""
    if not spec.campaign_dir:
        return
    import json

    import plugdem

    doc = {"key": spec.key, "block": spec.block, "stage": spec.stage, "point": spec.point,
           "experiment": spec.experiment, "settings_hash": spec.settings_hash,
           "params": spec.params, "seed": spec.seed, "plugdem_version": plugdem.__version__,
           "status": "done" if outcome.ok else "failed", "responses": outcome.responses,
           "error": outcome.error, "wall_s": outcome.wall_s, "artefacts": outcome.artefacts,
           "worker": outcome.worker, "started_at": outcome.started_at,
           "finished_at": outcome.finished_at}
    try:
        folder = Path(spec.run_dir)
        folder.mkdir(parents=True, exist_ok=True)
        tmp = folder / f".{RUN_RECORD}.tmp"
        tmp.write_text(json.dumps(doc, indent=1, default=float))
        os.replace(tmp, folder / RUN_RECORD)
    except (OSError, TypeError, ValueError):
        pass


class Executor:
    """Interface: ``map_unordered(specs)`` yields a RunOutcome per spec; ``close()``."""

    name = "executor"
    #: whether runs submitted from several threads at once run side by side (a campaign
    #: runs independent blocks in parallel only then)
    concurrent = False

    def map_unordered(self, specs: Iterable[RunSpec]) -> Iterator[RunOutcome]:
        raise NotImplementedError

    def describe(self) -> str:
        return self.name

    def close(self) -> None:
        pass

    def abort(self) -> None:
        """Stop at once, without waiting for runs in flight (the coordinator was
        interrupted). By default the same as :meth:`close`."""
        self.close()

    def threaded(self) -> None:
        """Runs will be submitted from several threads (a campaign's parallel blocks)."""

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


def kernel_cache_is_cold() -> bool:
    """True when numba's cache holds none of the engine's kernels (a fresh machine, a new
    ``NUMBA_CACHE_DIR``, sources changed since the last compile); False when any is
    there or the cache cannot be inspected."""
    try:
        from plugdem.engine import forces, integrate

        paths = [Path(d._cache._cache_file._index_path)
                 for m in (forces, integrate) for d in vars(m).values()
                 if getattr(d, "_cache", None) is not None and hasattr(d, "py_func")
                 and hasattr(d._cache, "_cache_file")]
    except Exception:  # noqa: BLE001 - numba internals moved: assume warm
        return False
    return bool(paths) and not any(p.exists() for p in paths)


class Interrupted(BaseException):
    """The coordinator was told to stop (``SIGTERM``, ``SIGINT``): raised in its main
    thread by :func:`interrupt_on_signals`. A ``BaseException``, like
    ``KeyboardInterrupt``, so that no ``except Exception`` (a run's error capture
    included) swallows it."""

    def __init__(self, signum: int):
        self.signum = signum
        try:
            self.signame = signal.Signals(signum).name
        except ValueError:
            self.signame = f"signal {signum}"
        super().__init__(f"interrupted by {self.signame}")

    @property
    def exit_code(self) -> int:
        return 128 + self.signum  # the shell's convention (SIGTERM 143, SIGINT 130)


@contextmanager
def interrupt_on_signals(signums: Iterable[int] = (signal.SIGTERM, signal.SIGINT)
                         ) -> Iterator[None]:
    """While active, the first of ``signums`` raises :class:`Interrupted` in the main
    thread; later ones are ignored (the coordinator is cleaning up). Outside the main
    thread it does nothing (Python delivers signals to the main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    fired: list[int] = []

    def handler(signum, frame):
        if fired:
            return
        fired.append(signum)
        raise Interrupted(signum)

    previous = {s: signal.signal(s, handler) for s in signums}
    try:
        yield
    finally:
        for s, h in previous.items():
            signal.signal(s, h)


_PR_SET_PDEATHSIG = 1  # linux/prctl.h


def _die_with_parent(parent_pid: int, poll_s: float = 1.0, *,
                     death_signal: bool = True) -> None:
    """Make this worker end when its coordinator ends, however it ends (``SIGKILL``
    included): on Linux the kernel sends ``SIGKILL`` at the parent's death
    (``PR_SET_PDEATHSIG``); everywhere a daemon thread exits the process when the
    parent pid changes (the worker was re-parented), within ``poll_s``. The kernel's
    signal comes when the parent *thread* that spawned the worker ends: a pool whose
    workers may be spawned by short-lived threads (a campaign's parallel blocks) goes
    without it (``death_signal=False``), on the watchdog alone."""
    if death_signal and sys.platform.startswith("linux"):
        try:
            import ctypes

            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
        except Exception:  # noqa: BLE001 - the watchdog below still covers it
            pass
    if os.getppid() != parent_pid:  # the parent died before the death signal was set
        os._exit(1)

    def watch() -> None:
        while True:
            time.sleep(poll_s)
            if os.getppid() != parent_pid:
                os._exit(1)

    threading.Thread(target=watch, name="plugdem-parent-watch", daemon=True).start()


def _init_worker(threads: int, parent_pid: int | None = None,
                 death_signal: bool = True) -> None:
    if parent_pid is not None:
        _die_with_parent(parent_pid, death_signal=death_signal)
    _set_threads(threads)


class LocalExecutor(Executor):
    """A process pool on this machine (see :func:`default_layout` for the defaults).

    Workers are started with ``NUMBA_NUM_THREADS`` and ``OMP_NUM_THREADS`` set to
    ``threads_per_worker`` in their environment (the parent's environment is restored
    once they are spawned), so numba launches that many threads in each worker.

    ``warm_up`` (default on): when the campaign starts on an empty numba cache
    (:func:`kernel_cache_is_cold`), the first run of each experiment goes alone, and the
    batch's other runs follow once it has compiled the kernels into the cache (measured
    on the 2-core machine: 87–123 s instead of 308–441 s for two cold runs of the root
    shear test). With a warm cache nothing changes.

    Workers die with the coordinator (``PR_SET_PDEATHSIG`` on Linux, and a thread that
    watches the parent pid everywhere), however it ends; :meth:`abort` kills them at
    once (the coordinator's ``SIGTERM`` handling).
    """

    name = "local"

    def __init__(self, workers: int | None = None, threads_per_worker: int | None = None,
                 *, warm_up: bool = True, reserve_s: float = 3.0):
        self.workers, self.threads_per_worker = default_layout(workers, threads_per_worker)
        self.warm_up = warm_up
        self._cold_start: bool | None = None
        self._warmed: set[str] = set()  # experiments whose first run has gone
        self._pool: ProcessPoolExecutor | None = None
        # submissions from several threads (a campaign's parallel blocks): one at a time
        # (the pool is made on demand and the workers' environment set around it)
        self._lock = threading.RLock()
        self._threaded = False
        # runs waiting for a worker, lowest (priority, arrival) first; at most `workers`
        # runs are in the pool at once, so a queued run of an earlier block goes before
        # the rest of a later block's batch
        self._waiting: list[tuple[int, int, RunSpec, Future]] = []
        self._arrivals = itertools.count()
        self._in_pool = 0
        # threaded: workers held for a while for the block whose run just ended
        # (expiry, priority), and the start's hold (see _dispatch)
        self.reserve_s = reserve_s
        self._reserved: list[tuple[float, int]] = []
        self._hold_until: float | None = None

    @property
    def concurrent(self) -> bool:
        return self.workers > 1

    def threaded(self) -> None:
        """Runs will be submitted from several threads that may end before the pool
        does: its workers (spawned on demand, in the submitting thread) then end with the
        coordinator by the parent-pid watchdog, not by the kernel's parent-death signal,
        which would kill them with the thread that spawned them."""
        with self._lock:
            if not self._threaded:
                self._threaded = True
                self.close()  # a pool made before gets its successor on the next submit

    def _get_pool(self) -> ProcessPoolExecutor:
        if self._pool is None:
            import multiprocessing

            self._pool = ProcessPoolExecutor(
                max_workers=self.workers, mp_context=multiprocessing.get_context("spawn"),
                initializer=_init_worker,
                initargs=(self.threads_per_worker, os.getpid(), not self._threaded))
        return self._pool

    def worker_environment(self) -> dict[str, str]:
        """The variables a worker process is spawned with."""
        n = str(self.threads_per_worker)
        return {"NUMBA_NUM_THREADS": n, "OMP_NUM_THREADS": n}

    def submit(self, fn: Callable[..., Any], *args: Any) -> Future:
        """Submit ``fn(*args)`` to the pool. The pool spawns its workers on demand, in
        ``submit``: here, inside :func:`_worker_environment`."""
        with self._lock:
            pool = self._get_pool()
            with _worker_environment(self.worker_environment()):
                return pool.submit(fn, *args)

    def map_unordered(self, specs):
        specs = list(specs)
        if not specs:
            return
        with self._lock:
            if self._cold_start is None:  # decided once, at the first batch
                self._cold_start = (self.warm_up and self.workers > 1
                                    and kernel_cache_is_cold())
            first = specs[0].experiment
            alone = self._cold_start and len(specs) > 1 and first not in self._warmed
            if not alone:
                self._warmed.update(s.experiment for s in specs)
        if alone:
            # one run alone first: it compiles the experiment's kernels (and builds its
            # specimen) once, and the other workers load them from the caches instead
            # of each compiling the same kernels at the same time
            yield from self._map(specs[:1])
            specs = specs[1:]
            with self._lock:
                self._warmed.update(s.experiment for s in specs)
                self._warmed.add(first)
        yield from self._map(specs)

    def _queue(self, spec: RunSpec) -> Future:
        """A future for ``spec``'s outcome; the run waits in the priority queue until a
        worker is free."""
        outer: Future = Future()
        with self._lock:
            if self._threaded and self._hold_until is None:
                # the first runs of a threaded campaign: every block thread gets
                # reserve_s to submit its first batch before any worker is handed out
                self._hold_until = time.monotonic() + self.reserve_s
                self._redispatch_at(self._hold_until)
            heapq.heappush(self._waiting, (spec.priority, next(self._arrivals), spec, outer))
            self._dispatch()
        return outer

    def _dispatch(self) -> None:
        """Hand waiting runs to the pool, best (priority, arrival) first, while it has
        fewer than ``workers`` (under the lock). Submitted from several threads
        (:meth:`threaded`), a worker freed by a run is kept ``reserve_s`` for runs of that
        run's priority or better: its block's thread decides its next runs from that
        outcome, and without the reservation the worker would go to a later block's
        queued run first (runs are not preempted: it would hold the worker to its end)."""
        now = time.monotonic()
        if self._hold_until is not None and now < self._hold_until:
            return
        self._reserved = [r for r in self._reserved if r[0] > now]
        while self._waiting and self._in_pool < self.workers:
            priority = self._waiting[0][0]
            free = self.workers - self._in_pool
            if free <= len(self._reserved):  # every free worker is held for a block
                held = [r for r in self._reserved if priority <= r[1]]
                if not held:
                    break
                self._reserved.remove(held[0])
            _, _, spec, outer = heapq.heappop(self._waiting)
            if not outer.set_running_or_notify_cancel():
                continue
            try:
                inner = self.submit(execute_run, spec)
            except BaseException as exc:  # noqa: BLE001 - a pool shut down by abort()
                outer.set_exception(exc)
                continue
            self._in_pool += 1
            inner.add_done_callback(
                lambda f, outer=outer, spec=spec: self._done(f, outer, spec))
        if self._waiting and self._reserved:
            self._redispatch_at(min(r[0] for r in self._reserved))

    def _redispatch_at(self, when: float) -> None:
        timer = threading.Timer(max(when - time.monotonic(), 0.0) + 0.01, self._redispatch)
        timer.daemon = True
        timer.start()

    def _redispatch(self) -> None:
        with self._lock:
            self._dispatch()

    def _done(self, inner: Future, outer: Future, spec: RunSpec) -> None:
        if inner.cancelled():
            outer.set_exception(BrokenProcessPool("the run was cancelled (pool stopped)"))
        elif inner.exception() is not None:
            outer.set_exception(inner.exception())
        else:
            outer.set_result(inner.result())
        with self._lock:
            self._in_pool -= 1
            if self._threaded:
                self._reserved.append((time.monotonic() + self.reserve_s, spec.priority))
            self._dispatch()

    def _map(self, specs):
        futures = {self._queue(s): s for s in specs}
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
            with self._lock:
                if self._pool is not None:
                    self._pool.shutdown(wait=False, cancel_futures=True)
                    self._pool = None

    def describe(self) -> str:
        return (f"local process pool: {self.workers} worker(s) × "
                f"{self.threads_per_worker} thread(s)")

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None

    def abort(self) -> None:
        """Stop now: kill the workers (their runs are lost, the coordinator marks them
        for a rerun) and drop the pool without waiting for queued runs."""
        with self._lock:
            waiting, self._waiting = self._waiting, []
        for *_, outer in waiting:
            outer.cancel()
        pool, self._pool = self._pool, None
        if pool is None:
            return
        procs = list((getattr(pool, "_processes", None) or {}).values())
        for p in procs:
            try:
                p.kill()
            except (OSError, ValueError):  # already gone / closed
                pass
        pool.shutdown(wait=False, cancel_futures=True)
        for p in procs:
            try:
                p.join(timeout=10)
            except (OSError, ValueError, AssertionError):
                pass


class DaskExecutor(Executor):
    """Submit runs to a ``dask.distributed`` scheduler.

    ``address`` is ``tcp://host:port``, a ``distributed.LocalCluster`` or an existing
    ``Client``. ``threads_per_task`` sets numba's threads inside each run (default:
    leave the worker's setting; start workers with ``--nthreads 1`` and
    ``NUMBA_NUM_THREADS`` to choose).
    """

    name = "dask"
    concurrent = True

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
        # every call's futures, so that abort() cancels those of every thread's batch
        self._futures = [f for f in getattr(self, "_futures", []) if not f.done()] + \
            list(futures)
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

    def abort(self) -> None:
        """Cancel this executor's tasks still queued or running, then close."""
        try:
            self.client.cancel(getattr(self, "_futures", []))
        except Exception:  # noqa: BLE001 - the scheduler may be gone already
            pass
        self.close()
