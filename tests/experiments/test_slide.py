"""Sliding-angle test: the onset criterion on synthetic series, settings validation, and
quick runs (a bonded block slides at atan μ; the angle rises with μ; runs repeat bit for
bit; results and plots are written)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from plugdem.experiments.base import get_experiment
from plugdem.experiments.slide import Slide, find_sliding_onset

MU = "interactions.substrate-steel.static_friction"


# ---------------------------------------------------------------- criterion
def _block(onset_deg, rate=5.0, t_end=8.0, dt=0.002, mu=0.3, blip_at=None):
    """A rigid block on a plate tilted at ``rate`` °/s that starts sliding at
    ``onset_deg``: a = g (sin θ − μ cos θ)-like growth, plus an optional short slip."""
    t = np.arange(0.0, t_end, dt)
    ang = rate * t
    a = np.where(ang > onset_deg, 9.81 * np.radians(ang - onset_deg), 0.0)
    v = np.cumsum(a) * dt
    if blip_at is not None:  # a 20 ms slip at 2 mm/s that stops again
        v[(t > blip_at) & (t < blip_at + 0.02)] = 2e-3
    u = np.cumsum(v) * dt
    return t, ang, u, v


def test_onset_is_dated_back_to_the_velocity_threshold():
    t, ang, u, v = _block(20.0)
    found = find_sliding_onset(t, ang, u, v, displacement_threshold_m=2e-3,
                               velocity_threshold_m_s=1e-3, sustain_s=0.1)
    assert found["status"] == "confirmed"
    # v reaches 1 mm/s 0.048 s (0.24°) after the true onset; u reaches 2 mm much later
    assert found["onset_angle_deg"] == pytest.approx(20.24, abs=0.02)
    assert ang[found["detect_index"]] > found["onset_angle_deg"] + 0.5


def test_a_slip_that_stops_is_ignored():
    t, ang, u, v = _block(20.0, blip_at=2.0)  # blip at 10°
    u = u + 3e-3 * (t > 2.0)  # and enough displacement to pass the u threshold
    found = find_sliding_onset(t, ang, u, v, displacement_threshold_m=2e-3,
                               velocity_threshold_m_s=1e-3, sustain_s=0.1)
    assert found["status"] == "confirmed"
    assert found["onset_angle_deg"] == pytest.approx(20.24, abs=0.02)


def test_pending_and_none():
    t, ang, u, v = _block(20.0, t_end=4.5)
    found = find_sliding_onset(t, ang, u, v, displacement_threshold_m=2e-3,
                               velocity_threshold_m_s=1e-3, sustain_s=5.0)
    assert found["status"] == "pending"
    found = find_sliding_onset(t[:100], ang[:100], u[:100], v[:100],
                               displacement_threshold_m=2e-3, velocity_threshold_m_s=1e-3,
                               sustain_s=0.1)
    assert found["status"] == "none" and math.isnan(found["onset_angle_deg"])


# ---------------------------------------------------------------- settings
def test_registered_and_settings_resolved():
    assert get_experiment("slide") is Slide
    q, s = Slide(quick=True), Slide()
    assert q.particle_scale == 2.0 and s.particle_scale == 1.0
    assert s.tilt_rate_deg_s == 5.0 and s.bed_length_mm == 40.0
    assert "_threads" not in q.settings_record() and q.settings_record()["bonded"] is True


@pytest.mark.parametrize("kw, word", [
    ({"tilt_rate_deg_s": -5}, "tilt_rate_deg_s"),
    ({"max_angle_deg": 95}, "max_angle_deg"),
    ({"velocity_threshold_mm_s": 0}, "velocity_threshold_mm_s"),
    ({"particle_scale": 0.5}, "particle_scale"),
    ({"start_angle_deg": 30, "max_angle_deg": 30}, "start_angle_deg"),
    ({"start_angle_deg": -1}, "start_angle_deg"),
    ({"vtk": True}, "out_dir"),
    ({"threads": 0}, "threads"),
])
def test_bad_settings(kw, word):
    with pytest.raises(ValueError, match=word):
        Slide(quick=True, **kw)


def test_unknown_setting():
    with pytest.raises(TypeError):
        Slide(quick=True, tilt_rate=5)


def test_unknown_parameter_path():
    with pytest.raises(ValueError, match="no table"):
        Slide(quick=True).run({"interactions.substrate-wood.static_friction": 0.3})


# ---------------------------------------------------------------- quick runs
@pytest.fixture(scope="module")
def bonded_03():
    return Slide(quick=True, threads=1).run({MU: 0.3}, seed=0)


def test_bonded_block_slides_at_atan_mu(bonded_03):
    r = bonded_03
    assert r.info["slid"] and r.info["bonds"] > 0
    assert r["sliding_angle_deg"] == pytest.approx(math.degrees(math.atan(0.3)), abs=1.5)
    assert r.responses["sliding_angle_deg"].unit == "deg"
    for k in ("time_s", "angle_deg", "displacement_mm", "velocity_mm_s"):
        assert len(r.curves[k]) == len(r.curves["time_s"]) > 100


def test_same_inputs_same_result(bonded_03):
    again = Slide(quick=True, threads=1).run({MU: 0.3}, seed=0)
    assert again.values() == bonded_03.values()
    for k, arr in bonded_03.curves.items():
        np.testing.assert_array_equal(again.curves[k], arr)


def test_angle_rises_with_friction_and_files_are_written(bonded_03, tmp_path):
    r = Slide(quick=True, threads=1, out_dir=str(tmp_path), plots=True).run({MU: 0.5}, seed=0)
    assert r["sliding_angle_deg"] > bonded_03["sliding_angle_deg"] + 5
    assert r["sliding_angle_deg"] == pytest.approx(math.degrees(math.atan(0.5)), abs=2.0)
    saved = json.loads((tmp_path / "slide.json").read_text())
    assert saved["inputs"]["params"] == {MU: 0.5}
    assert saved["responses"]["sliding_angle_deg"]["value"] == r["sliding_angle_deg"]
    assert (tmp_path / "slide.npz").exists() and (tmp_path / "slide.png").stat().st_size > 1e4


def test_unbonded_bed_runs():
    r = Slide(quick=True, threads=1, bonded=False, max_angle_deg=25).run({MU: 0.3}, seed=0)
    assert r.info["bonds"] == 0
    assert r.info["slid"] and 0 < r["sliding_angle_deg"] < 25


def test_start_angle_changes_the_onset_by_the_hold_only(bonded_03):
    """A fast turn to 10° (30 °/s, the quick tilt rate itself) and 0.1 s held there,
    then the tilt: the onset is the full ramp's within 0.1° (the hold's creep; the
    standard bed's figure is in docs/experiments/slide.md §8c); the curves start at 0°."""
    r = Slide(quick=True, threads=1, start_angle_deg=10.0).run({MU: 0.3}, seed=0)
    assert r.info["status"] == "confirmed"
    assert r.info["start_angle_deg"] == pytest.approx(10.0, abs=0.05)
    assert r["sliding_angle_deg"] == pytest.approx(bonded_03["sliding_angle_deg"], abs=0.1)
    assert r.curves["angle_deg"][0] == 0.0 and r.info["onset_index"] > 0


def test_a_bed_that_slides_before_the_start_angle_gives_nan():
    r = Slide(quick=True, threads=1, start_angle_deg=25.0).run({MU: 0.3}, seed=0)
    assert r.info["status"] == "slid_before_start_angle" and not r.info["slid"]
    assert math.isnan(r["sliding_angle_deg"]) and "lower start_angle_deg" in r.info["warning"]


# ---------------------------------------------------------------- checkpoints and resume
@pytest.fixture(scope="module")
def checkpointed(tmp_path_factory):
    out = tmp_path_factory.mktemp("slide-ckpt")
    r = Slide(quick=True, threads=1, out_dir=str(out), checkpoint_angles_deg=[8.0, 14.0]
              ).run({MU: 0.3}, seed=0)
    return out, r


def test_checkpoints_do_not_change_the_run(bonded_03, checkpointed):
    out, r = checkpointed
    assert r.values() == bonded_03.values()
    for k, arr in bonded_03.curves.items():
        np.testing.assert_array_equal(r.curves[k], arr)
    assert [Path(p).name for p in r.info["checkpoints"]] == [
        "slide-checkpoint-8deg.npz", "slide-checkpoint-14deg.npz"]
    assert (out / "slide-checkpoint-14deg.tilt.npz").is_file()


def test_a_resumed_tilt_is_the_run_bit_for_bit(checkpointed):
    out, r = checkpointed
    res = Slide(quick=True, threads=1).resume(str(out / "slide-checkpoint-14deg.npz"),
                                              {MU: 0.3})
    assert res["sliding_angle_deg"] == r["sliding_angle_deg"]
    for k, arr in r.curves.items():
        np.testing.assert_array_equal(res.curves[k], arr)
    assert res.info["resumed_from"]["angle_deg"] == pytest.approx(14.0, abs=0.1)
    assert res.inputs["resumed_from"].endswith("slide-checkpoint-14deg.npz")


def test_a_resumed_tilt_takes_the_parameters_given(checkpointed):
    """The bed tilted to 8° under μs 0.3, then given μs 0.5: it slides near atan 0.5."""
    out, r = checkpointed
    res = Slide(quick=True, threads=1).resume(str(out / "slide-checkpoint-8deg.npz"),
                                              {MU: 0.5})
    assert res["sliding_angle_deg"] == pytest.approx(math.degrees(math.atan(0.5)), abs=2.0)
    assert res["sliding_angle_deg"] > r["sliding_angle_deg"] + 5


@pytest.mark.parametrize("kw, word", [
    ({"checkpoint_angles_deg": [0.0]}, "checkpoint_angles_deg"),
    ({"checkpoint_angles_deg": [80.0]}, "max_angle_deg=75"),
    ({"checkpoint_angles_deg": ["10"]}, "checkpoint_angles_deg"),
])
def test_bad_checkpoint_angles(kw, word, tmp_path):
    with pytest.raises(ValueError, match=word):
        Slide(quick=True, out_dir=str(tmp_path), **kw)


def test_checkpoints_need_an_out_dir():
    with pytest.raises(ValueError, match="needs out_dir"):
        Slide(quick=True, checkpoint_angles_deg=[10.0])


def test_resume_refuses_other_settings_and_other_files(checkpointed, tmp_path):
    out, _ = checkpointed
    with pytest.raises(ValueError, match=r"these differ: tilt_rate_deg_s \(run 30.0"):
        Slide(quick=True, tilt_rate_deg_s=20.0).resume(str(out / "slide-checkpoint-8deg.npz"))
    with pytest.raises(ValueError, match="not a slide checkpoint"):
        Slide(quick=True).resume(str(tmp_path / "nothing.npz"))
