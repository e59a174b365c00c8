"""Prescribed and controlled wall motion.

A motion object sets a wall's velocity V (of its reference point) and angular velocity
Ω every ``every`` steps; between updates the compiled loop moves the wall rigidly with
those rates. Profiles are sampled at the middle of each update interval, so the
displacement of a linear ramp is integrated exactly.

Attach with ``wall.motion = Translate(...)`` (or ``sim.set_motion(name, motion)``).
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np


def _vec(v, what):
    a = np.asarray(v, dtype=float).reshape(3)
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{what} must be a finite 3-vector, got {a.tolist()}")
    return a


def trapezoid(t: float, start: float, stop: float, ramp: float) -> float:
    """Speed factor in [0, 1]: 0 before ``start`` and after ``stop``, linear ramps of
    ``ramp`` seconds at both ends, 1 in between."""
    if t < start or t > stop:
        return 0.0
    if ramp <= 0.0:
        return 1.0
    return min(1.0, (t - start) / ramp, (stop - t) / ramp)


class Motion:
    """Base class: ``apply(wall, sim)`` sets the wall's V and Ω for the next interval."""

    every: int = 10

    def apply(self, wall, sim) -> None:  # pragma: no cover - interface
        raise NotImplementedError

    @staticmethod
    def _mid_time(sim) -> float:
        return sim.time + 0.5 * sim.dt * sim._next_chunk_steps


class Fixed(Motion):
    """The wall does not move."""

    def apply(self, wall, sim) -> None:
        wall.velocity = np.zeros(3)
        wall.angular_velocity = np.zeros(3)


class Translate(Motion):
    """Translation at ``velocity`` (m/s) from ``start`` to ``stop`` (s), with linear speed
    ramps of ``ramp`` seconds. Alternatively give ``distance`` (m) instead of ``stop``."""

    def __init__(self, velocity, start: float = 0.0, stop: float = math.inf, ramp: float = 0.0,
                 distance: float | None = None, every: int = 10):
        self.velocity = _vec(velocity, "velocity")
        speed = float(np.linalg.norm(self.velocity))
        if ramp < 0 or start < 0:
            raise ValueError(f"Translate: start and ramp must be ≥ 0, got {start}, {ramp}")
        if distance is not None:
            if not (distance > 0 and speed > 0):
                raise ValueError("Translate: distance needs a positive distance and speed")
            stop = start + distance / speed + ramp  # trapezoid area = distance
        if stop <= start:
            raise ValueError(f"Translate: stop ({stop}) must be after start ({start})")
        self.start, self.stop, self.ramp, self.every = float(start), float(stop), float(ramp), every

    def apply(self, wall, sim) -> None:
        f = trapezoid(self._mid_time(sim), self.start, self.stop, self.ramp)
        wall.velocity = f * self.velocity
        wall.angular_velocity = np.zeros(3)


class Rotate(Motion):
    """Rotation about the axis through ``point`` at ``rate`` (rad/s; or ``rate_deg_s``),
    e.g. tilting a plate about its hinge. Optional start/stop/ramp as for Translate, or
    ``angle`` (rad) to stop after turning that far."""

    def __init__(self, axis, point, rate: float | None = None, rate_deg_s: float | None = None,
                 start: float = 0.0, stop: float = math.inf, ramp: float = 0.0,
                 angle: float | None = None, every: int = 10):
        axis = _vec(axis, "axis")
        n = float(np.linalg.norm(axis))
        if n == 0:
            raise ValueError("Rotate: axis must be non-zero")
        if (rate is None) == (rate_deg_s is None):
            raise ValueError("Rotate: give exactly one of rate (rad/s) or rate_deg_s")
        w = float(rate if rate is not None else math.radians(rate_deg_s))
        self.omega = axis / n * w
        self.point = _vec(point, "point")
        if angle is not None:
            stop = start + abs(angle / w) + ramp
        self.start, self.stop, self.ramp, self.every = float(start), float(stop), float(ramp), every
        self._anchored = False

    def apply(self, wall, sim) -> None:
        if not self._anchored:
            wall.velocity = np.zeros(3)
            wall.angular_velocity = np.zeros(3)
            wall.move_reference_point(self.point)
            self._anchored = True
        f = trapezoid(self._mid_time(sim), self.start, self.stop, self.ramp)
        wall.velocity = np.zeros(3)
        wall.angular_velocity = f * self.omega


class Servo(Motion):
    """Move a wall along ``direction`` to hold a target normal force (N) or stress (Pa).

    Control law (proportional, with a speed limit): the measured normal load is
    N = −F_wall · d̂ (particles push the wall back against its direction of motion d̂);
    the wall moves along d̂ with v = clip(gain · (N_target − N), −max_speed, max_speed).
    ``gain`` is in m/(s·N); a stable choice is gain ≲ 0.1 / (k Δt_update) with k the
    stiffness of the loaded specimen (N/m) and Δt_update = every · Δt. With ``stress``
    the target force is stress × ``area``. The tracking error N − N_target of every
    update is kept in ``history`` (time s, load N, error N, velocity m/s).
    """

    def __init__(self, direction, force: float | None = None, stress: float | None = None,
                 area: float | None = None, gain: float = 1e-4, max_speed: float = 0.05,
                 every: int = 10):
        d = _vec(direction, "direction")
        if np.linalg.norm(d) == 0:
            raise ValueError("Servo: direction must be non-zero")
        self.direction = d / np.linalg.norm(d)
        if (force is None) == (stress is None):
            raise ValueError("Servo: give exactly one of force (N) or stress (Pa) with area")
        if stress is not None:
            if not (area and area > 0):
                raise ValueError("Servo: a target stress needs the loaded area (m²) > 0")
            force = stress * area
        if not force >= 0:
            raise ValueError(f"Servo: the target force must be ≥ 0 N, got {force}")
        if not (gain > 0 and max_speed > 0):
            raise ValueError(f"Servo: gain and max_speed must be > 0, got {gain}, {max_speed}")
        self.target_force = float(force)
        self.gain = float(gain)
        self.max_speed = float(max_speed)
        self.every = int(every)
        self._hist: list[tuple[float, float, float, float]] = []

    def load(self, wall) -> float:
        return float(-np.dot(wall.force, self.direction))

    def apply(self, wall, sim) -> None:
        n = self.load(wall)
        err = n - self.target_force
        speed = min(max(-self.gain * err, -self.max_speed), self.max_speed)
        wall.velocity = speed * self.direction
        wall.angular_velocity = np.zeros(3)
        self._hist.append((sim.time, n, err, speed))

    @property
    def history(self) -> dict[str, np.ndarray]:
        h = np.asarray(self._hist).reshape(-1, 4)
        return {"time": h[:, 0], "load": h[:, 1], "error": h[:, 2], "velocity": h[:, 3]}

    def tracking_error(self, since: float = 0.0) -> dict[str, float]:
        """Mean and max |N − N_target| (N, and relative) over updates after ``since`` (s)."""
        h = self.history
        sel = h["time"] >= since
        e = np.abs(h["error"][sel])
        if e.size == 0:
            return {"mean_abs_N": math.nan, "max_abs_N": math.nan, "mean_rel": math.nan}
        return {"mean_abs_N": float(e.mean()), "max_abs_N": float(e.max()),
                "mean_rel": float(e.mean() / max(self.target_force, 1e-300))}


class FunctionMotion(Motion):
    """A user function of time: ``fn(t) -> (velocity, angular_velocity)`` (m/s, rad/s),
    with the angular velocity about the wall's current reference point."""

    def __init__(self, fn: Callable[[float], tuple], every: int = 10):
        self.fn = fn
        self.every = int(every)

    def apply(self, wall, sim) -> None:
        v, w = self.fn(self._mid_time(sim))
        wall.velocity = _vec(v, "velocity from the motion function")
        wall.angular_velocity = _vec(w, "angular velocity from the motion function")
