"""The policy modes' speed command (afmpc.reference.SpeedProfile): a float for a float, an array for
an array, the same numbers either way, and a distance that integrates the speed."""

from __future__ import annotations

import numpy as np
import pytest

from afmpc.reference import SpeedProfile


@pytest.mark.parametrize("ramp_s", [0.0, 0.8])
def test_speed_and_distance_per_time_and_per_array(ramp_s: float) -> None:
    profile = SpeedProfile(1.5, start_s=0.3, ramp_s=ramp_s)
    t = np.linspace(0.0, 2.0, 41).reshape(1, 41)
    speed, distance = profile.speed(t), profile.distance(t)
    assert speed.shape == t.shape and distance.shape == t.shape
    for i, ti in enumerate(t.ravel().tolist()):
        assert isinstance(profile.speed(ti), float)
        assert profile.speed(ti) == speed[0, i] and profile.distance(ti) == distance[0, i]
    assert profile.speed(0.29) == 0.0 and profile.distance(0.3) == 0.0
    assert profile.speed(1.2) == 1.5  # past the ramp
    # after the ramp: half the ramp at the mean speed, the rest at full speed
    assert profile.distance(2.0) == pytest.approx(1.5 * (0.5 * ramp_s + (2.0 - 0.3 - ramp_s)), abs=1e-12)


def test_distance_integrates_the_speed() -> None:
    profile = SpeedProfile(2.0, start_s=0.1, ramp_s=1.0)
    t = np.linspace(0.0, 2.5, 2501)
    v = profile.speed(t)
    trapezoid = np.concatenate([[0.0], np.cumsum(0.5 * (v[1:] + v[:-1]) * np.diff(t))])
    np.testing.assert_allclose(profile.distance(t), trapezoid, atol=1e-6)
