"""What happens when a run fails: the error, and the checkpoint of the last good state.

Before every chunk of compiled steps the state the steps change is kept
(:class:`Snapshot`); when a kernel reports a NaN, an escape or a runaway speed,
:meth:`FailureGuard.fail` writes that state as a checkpoint and raises
:class:`SimulationError` naming the step, the particle, its position and velocity, the
cause and the checkpoint.
"""

from __future__ import annotations

import itertools
import os
import tempfile
import warnings
from typing import TYPE_CHECKING

import numpy as np

from plugdem.engine import integrate as I

if TYPE_CHECKING:
    from plugdem.engine.simulation import Simulation


class SimulationError(RuntimeError):
    """A simulation stopped because its state became invalid.

    Attributes: ``step``, ``time``, ``particle_id``, ``cause`` (``nan``, ``escape``,
    ``speed``) and ``checkpoint``: the path of a checkpoint of the last good state (the
    start of the failing chunk, in the format of :meth:`Simulation.save`; restart or
    inspect it with ``Simulation.load(path)``), or None if it could not be written.
    """

    def __init__(self, message, *, step, time, particle_id, cause, checkpoint=None):
        super().__init__(message)
        self.step = step
        self.time = time
        self.particle_id = particle_id
        self.cause = cause
        self.checkpoint = checkpoint


CAUSES = {I.STATUS_NAN: "nan", I.STATUS_ESCAPE: "escape", I.STATUS_SPEED: "speed"}

# the arrays the compiled step (or a rebuild) changes in place, by group of
# Simulation._capture (a dict of arrays, or a record); the others are only ever
# replaced, so a snapshot keeps references to them
INPLACE = tuple(
    [("particles", k) for k in ("x", "v", "w", "f", "t", "roll_s")]
    + [("pairs", k) for k in ("hist", "rhist", "pf", "pt", "pr", "pact")]
    + [("wall_slots", k) for k in ("whist", "wrhist", "wforce", "wtorque", "sgeom", "sstate",
                                   "wdist0")]
    + [("wall_arrays", k) for k in ("prims", "wall_center", "wall_rot", "wall_disp", "wall_f",
                                    "wall_t")]
    + [("bonds", k) for k in ("state", "status")])
_failure_counter = itertools.count()


def _get(group, k):
    if group is None:
        return None
    return group.get(k) if isinstance(group, dict) else getattr(group, k)


class Snapshot:
    """The state at the start of a chunk, kept so a failure can save its last good state.

    Taken before every chunk of compiled steps. The arrays the steps change in place
    (:data:`INPLACE`) are copied, all float64 ones into one flat buffer and the one-byte
    ones into another, with one ``np.concatenate`` each (buffers reused from chunk to
    chunk, grown by a quarter when too small); everything else — only ever replaced, by
    rebuilds and removals, never changed in place — is kept by reference. The copy is
    memory bandwidth (about 0.05–0.1 of one step's time for thousands of particles),
    once per chunk; the few dozen Python operations around it cost some 20 µs.
    """

    def __init__(self):
        self._fbuf = np.empty(0)
        self._bbuf = np.empty(0, dtype=np.uint8)
        self._data: dict | None = None
        self._src: list = []  # the arrays of the last layout (kept alive: ids stay unique)
        self._ids: tuple = ()
        self._items: list = []
        self._floats: list = []
        self._raw: list = []

    def _layout(self, arrays: list) -> None:
        """Where each array goes in the buffers (redone when an array was replaced)."""
        items, floats, raw = [], [], []
        fo = bo = 0
        for (group, k), a in zip(INPLACE, arrays, strict=True):
            if a is None or a.size == 0:
                continue
            if a.dtype == np.float64:
                floats.append(a.reshape(-1))
                items.append((group, k, a.shape, a.dtype, 0, fo))
                fo += a.size
            else:
                raw.append(a.reshape(-1).view(np.uint8))
                items.append((group, k, a.shape, a.dtype, 1, bo))
                bo += a.nbytes
        if self._fbuf.shape[0] < fo:
            self._fbuf = np.empty(fo + fo // 4 + 64)
        if self._bbuf.shape[0] < bo:
            self._bbuf = np.empty(bo + bo // 4 + 64, dtype=np.uint8)
        self._fview, self._bview = self._fbuf[:fo], self._bbuf[:bo]
        self._src, self._items, self._floats, self._raw = arrays, items, floats, raw

    def take(self, sim: Simulation) -> None:
        data = sim._capture()
        arrays = [_get(data[g], k) for g, k in INPLACE]
        ids = tuple(map(id, arrays))  # unique: the last layout keeps its arrays alive
        if ids != self._ids:
            self._layout(arrays)
            self._ids = ids
        if self._floats:
            np.concatenate(self._floats, out=self._fview)
        if self._raw:
            np.concatenate(self._raw, out=self._bview)
        self._data = data

    def state(self) -> dict | None:
        """The snapshot as a :meth:`Simulation._capture` (copied arrays as views of the
        buffers: valid until the next ``take``)."""
        if self._data is None:
            return None
        out = {k: (dict(v) if isinstance(v, dict) else v) for k, v in self._data.items()}
        copies: dict[str, dict] = {}
        for group, k, shape, dtype, kind, off in self._items:
            if kind == 0:
                a = self._fbuf[off:off + int(np.prod(shape))].reshape(shape)
            else:
                n = int(np.prod(shape)) * dtype.itemsize
                a = self._bbuf[off:off + n].view(dtype).reshape(shape)
            if isinstance(out[group], dict):
                out[group][k] = a
            else:
                copies.setdefault(group, {})[k] = a
        for group, fields in copies.items():
            out[group] = out[group]._replace(**fields)
        return out


class FailureGuard:
    """Keeps the last good state of a simulation (``Simulation._guard``) and turns a
    kernel's failure status into a :class:`SimulationError` with its checkpoint."""

    def __init__(self):
        self.snapshot = Snapshot()  # the state at the start of the current chunk

    def take(self, sim: Simulation) -> None:
        """Keep the state at the start of a chunk."""
        self.snapshot.take(sim)

    def fail(self, sim: Simulation, status: int, culprit: int, why: str | None = None):
        """Raise the :class:`SimulationError` of kernel status ``status`` (``STATUS_*``)
        caused by particle slot ``culprit``, after writing the last good state."""
        st = sim._state
        pid = int(st.ids[culprit])
        cause = CAUSES.get(int(status), "unknown")
        pos = st.x[culprit].tolist()
        vel = st.v[culprit].tolist()
        why = why or {
            "nan": "its state became NaN/inf (unstable time step or invalid parameters)",
            "escape": f"it left the domain lo={sim._lo.tolist()} hi={sim._hi.tolist()}",
            "speed": f"its speed exceeded max_speed={sim.max_speed} m/s (runaway energy: "
                     "time step too large for the stiffness, or overlapping insertion)",
        }[cause]
        path, good_step = self.write_state(sim)
        saved = (f"The last good state (step {good_step}, the start of the failing chunk) "
                 f"is saved in the checkpoint {path}; load it with Simulation.load(path)"
                 if path else "No checkpoint could be written (see failure_dir)")
        raise SimulationError(
            f"simulation stopped at step {sim.step_count} (t={sim.time:.6g} s): particle "
            f"id {pid} at {pos} with velocity {vel}: {why}. {saved}",
            step=sim.step_count, time=sim.time, particle_id=pid, cause=cause, checkpoint=path)

    def write_state(self, sim: Simulation) -> tuple[str | None, int | None]:
        """Save the state at the start of the failing chunk as a checkpoint.

        The file, ``failure-step{N}-{pid}-{k}.npz`` in ``sim.failure_dir`` (N the
        failing step, k a counter of this process), is a checkpoint like
        ``Simulation.save``'s: load it with ``Simulation.load``. A name is never reused
        (claimed with an exclusive create). The simulation itself stays in its failed
        state. Returns (path, step of the saved state), or (None, None) when it cannot
        be written.
        """
        snap = self.snapshot.state()
        if snap is None:
            return None, None
        folder = sim.failure_dir or os.path.join(tempfile.gettempdir(), "plugdem-failures")
        path = None
        try:
            os.makedirs(folder, exist_ok=True)
            while True:
                path = os.path.join(folder, f"failure-step{sim.step_count}-{os.getpid()}-"
                                            f"{next(_failure_counter)}.npz")
                try:
                    os.close(os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
                    break
                except FileExistsError:
                    continue
            failed = sim._capture()
            sim._install(snap)
            try:
                sim.save(path)
            finally:
                sim._install(failed)
            return path, int(snap["sim"]["step_count"])
        except Exception as exc:  # never hide the simulation's own error behind this one
            warnings.warn(f"the failure checkpoint could not be written to {folder}: {exc!r}",
                          stacklevel=4)
            if path is not None and os.path.exists(path) and os.path.getsize(path) == 0:
                os.remove(path)
            return None, None
