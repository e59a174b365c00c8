"""Produced restitution of the Hertz + Tsuji (EDEM) normal law, with and without the clamp.

Without clamping the dashpot F_nd = c_n u_n (c_n ∝ δ^{1/4}) reproduces the input
restitution exactly and independently of the impact speed (``spec/CONTACT_MODELS.md``
§1.3): the sweep checks e_out = e_in within 1e-3 over four decades of speed, for
sphere–plane and sphere–sphere impacts, with one time step for all speeds (t_H/500 at
the fastest impact, so finer for the slower, longer ones).

With ``ContactOptions(clamp_normal_force=True)`` the net normal force cannot become
attractive at the end of the contact, so less momentum is taken back and e_out is larger;
the expected values are the spec's table (§1.3), checked within 0.005.
"""

from __future__ import annotations

import pytest

from plugdem import ContactOptions, Material
from plugdem.engine.integrate import hertz_time

GLASS = Material(name="glass", density=2500, youngs_modulus=5e9, poisson=0.25)
RADIUS = 1e-3
SPEEDS = [0.01, 0.1, 1.0, 10.0]
E_INPUTS = [0.1, 0.25, 0.5, 0.75, 0.95]
#: e_in → e_out with the clamp F_n ← max(F_n, 0) (spec §1.3, reference implementation)
CLAMPED = {0.1: 0.253, 0.2: 0.325, 0.3: 0.397, 0.4: 0.472, 0.5: 0.550, 0.6: 0.632,
           0.7: 0.718, 0.8: 0.808, 0.9: 0.902, 0.95: 0.9505}


def _dt(impacts, pair: str) -> float:
    """t_H/500 at the fastest speed: Δt ≤ t_H/500 for every speed of the sweep."""
    m = impacts.mass(GLASS, RADIUS)
    if pair == "plane":
        e_star = impacts.e_star(GLASS, impacts.rigid_twin(GLASS))
        return hertz_time(m, RADIUS, e_star, max(SPEEDS)) / 500
    return hertz_time(m / 2, RADIUS / 2, impacts.e_star(GLASS, GLASS), max(SPEEDS)) / 500


def _restitution(impacts, pair, e_in, speed, options=None, dt=None):
    if pair == "plane":
        res = impacts.sphere_plane(GLASS, RADIUS, (0, 0, -speed), restitution=e_in,
                                   friction=0.3, options=options, dt=dt)
        return res.v[0, 2] / speed, res
    res = impacts.sphere_sphere(GLASS, RADIUS, GLASS, RADIUS, (speed, 0, 0),
                                restitution=e_in, friction=0.3, options=options, dt=dt)
    return (res.v[1, 0] - res.v[0, 0]) / speed, res


@pytest.mark.parametrize("speed", SPEEDS)
@pytest.mark.parametrize("e_in", E_INPUTS)
@pytest.mark.parametrize("pair", ["plane", "sphere"])
def test_unclamped_restitution_equals_input(impacts, pair, e_in, speed):
    dt = _dt(impacts, pair)
    e_out, res = _restitution(impacts, pair, e_in, speed, dt=dt)
    assert res.dt <= res.t_h / 500
    assert e_out == pytest.approx(e_in, abs=1e-3)


@pytest.mark.parametrize("e_in", list(CLAMPED))
@pytest.mark.parametrize("pair", ["plane", "sphere"])
def test_clamped_normal_force_raises_restitution(impacts, pair, e_in):
    clamp = ContactOptions(clamp_normal_force=True)
    e_out, _ = _restitution(impacts, pair, e_in, 1.0, options=clamp)
    assert e_out == pytest.approx(CLAMPED[e_in], abs=0.005)
    assert e_out > e_in


@pytest.mark.parametrize("speed", [0.01, 10.0])
def test_clamped_restitution_is_speed_independent(impacts, speed):
    """The clamp changes e but keeps it independent of speed (the law is scale-free)."""
    clamp = ContactOptions(clamp_normal_force=True)
    e_out, _ = _restitution(impacts, "plane", 0.5, speed, options=clamp,
                            dt=_dt(impacts, "plane"))
    assert e_out == pytest.approx(CLAMPED[0.5], abs=0.005)
