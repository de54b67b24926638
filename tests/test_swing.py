"""afmpc.swing: the swing trajectory (endpoints, apex, derivatives) and the foothold policy (eq. 6g)."""

from __future__ import annotations

import numpy as np
import pytest

from afmpc.errors import ConfigError
from afmpc.swing import SwingConfig, foothold, swing_force, swing_trajectory

P0 = np.array([0.10, 0.08, 0.02])
P1 = np.array([0.38, 0.11, -0.03])
T = 0.15
APEX = 0.10
CASES = [
    (P0, P1, T),  # down a stone
    (P1, P0, 0.25),  # up a stone, slow step
    (np.array([0.0, -0.09, 0.0]), np.array([0.0, -0.09, 0.0]), 0.10),  # stepping in place
]


def _central_differences(traj, s: float, duration: float, h: float = 1e-6):
    """(v, a) of ``traj(s)`` and their central differences in time over +-h [s]."""
    _, v, a = traj(s)
    p_plus, v_plus, _ = traj(s + h / duration)
    p_minus, v_minus, _ = traj(s - h / duration)
    return v, a, (p_plus - p_minus) / (2 * h), (v_plus - v_minus) / (2 * h)


@pytest.mark.parametrize("p0, p1, duration", CASES)
def test_endpoints_and_zero_end_velocities(p0, p1, duration) -> None:
    for s, p_end in ((0.0, p0), (1.0, p1)):
        p, v, _ = swing_trajectory(p0, p1, duration, s, APEX)
        np.testing.assert_allclose(p, p_end, atol=1e-15)
        np.testing.assert_allclose(v, 0.0, atol=1e-15)
    # The phase is clipped: before lift-off and after touchdown the foot rests at the ends.
    np.testing.assert_allclose(swing_trajectory(p0, p1, duration, -0.3, APEX)[0], p0)
    np.testing.assert_allclose(swing_trajectory(p0, p1, duration, 1.4, APEX)[0], p1)


@pytest.mark.parametrize("p0, p1, duration", CASES)
def test_apex_height_at_mid_swing(p0, p1, duration) -> None:
    top = max(p0[2], p1[2]) + APEX
    p_mid, v_mid, _ = swing_trajectory(p0, p1, duration, 0.5, APEX)
    assert p_mid[2] == pytest.approx(top, abs=1e-15)
    assert v_mid[2] == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(p_mid[:2], 0.5 * (p0[:2] + p1[:2]), atol=1e-15)  # symmetric cubic
    z = np.array([swing_trajectory(p0, p1, duration, s, APEX)[0][2] for s in np.linspace(0, 1, 2001)])
    assert z.max() == pytest.approx(top, abs=1e-15)
    assert np.argmax(z) == 1000  # the maximum is at s = 0.5
    assert z.min() >= min(p0[2], p1[2]) - 1e-15  # never below the lower end


@pytest.mark.parametrize("p0, p1, duration", CASES)
def test_derivatives_are_those_of_the_position(p0, p1, duration) -> None:
    """Central differences in time, h = 1 us. The height is two cubics joined at the apex, so z's
    acceleration jumps there unless both ends are level (-24 (top - z0)/T^2 before, 24 (z1 - top)/T^2
    after); the sample phases avoid s = 0.5 (the apex itself is checked in the test above)."""
    phases = np.linspace(0.01, 0.99, 40)
    assert np.abs(phases - 0.5).min() > 0.01
    for s in phases:
        v, a, v_fd, a_fd = _central_differences(
            lambda s: swing_trajectory(p0, p1, duration, s, APEX), s, duration
        )
        np.testing.assert_allclose(v, v_fd, rtol=0, atol=1e-6)
        np.testing.assert_allclose(a, a_fd, rtol=0, atol=1e-4)


def test_horizontal_motion_is_the_smoothstep() -> None:
    """x(s) = x0 + (x1 - x0)(3 s^2 - 2 s^3), peak speed 1.5 (x1 - x0) / T at s = 0.5."""
    for s in (0.1, 0.25, 0.5, 0.8):
        p, v, a = swing_trajectory(P0, P1, T, s, APEX)
        b = 3 * s**2 - 2 * s**3
        np.testing.assert_allclose(p[:2], P0[:2] + (P1[:2] - P0[:2]) * b, atol=1e-15)
        np.testing.assert_allclose(v[:2], (P1[:2] - P0[:2]) * (6 * s - 6 * s**2) / T, atol=1e-13)
        np.testing.assert_allclose(a[:2], (P1[:2] - P0[:2]) * (6 - 12 * s) / T**2, atol=1e-11)
    v_mid = swing_trajectory(P0, P1, T, 0.5, APEX)[1]
    assert v_mid[0] == pytest.approx(1.5 * 0.28 / T)


def test_foothold_eq6g_with_equal_periods() -> None:
    """T_prev = T_now and no feedback: p = p_hip + T/2 v (eq. 6g); only x, y are returned."""
    p_hip = np.array([0.10, 0.05, 0.50])
    v = np.array([1.2, -0.1, 0.3])
    p = foothold(p_hip, v, v_des=v, t_stance_s=0.15, feedback_gain_s=0.0)
    np.testing.assert_allclose(p, [0.10 + 0.075 * 1.2, 0.05 - 0.075 * 0.1], atol=1e-15)
    assert p.shape == (2,)
    p_explicit = foothold(p_hip, v, v_des=v, t_stance_s=0.15, t_stance_prev_s=0.15, feedback_gain_s=0.0)
    np.testing.assert_allclose(p_explicit, p, atol=0)


def test_foothold_with_feedback_and_changing_periods() -> None:
    """robot.md: p = p_hip + (T_now + T_prev)/2 * v / 2 + 0.03 (v - v_des), worked by hand."""
    p_hip = np.array([0.10, 0.05, 0.50])
    v = np.array([1.2, -0.1, 0.0])
    v_des = np.array([1.5, 0.0, 0.0])
    # Equal periods 0.15 s: 0.10 + 0.075*1.2 + 0.03*(-0.3) = 0.181; 0.05 - 0.0075 - 0.003 = 0.0395.
    np.testing.assert_allclose(foothold(p_hip, v, v_des, 0.15), [0.181, 0.0395], atol=1e-15)
    # T_now 0.15, T_prev 0.25: (0.4/2)/2 = 0.1 s of velocity -> 0.10 + 0.12 - 0.009, 0.05 - 0.01 - 0.003.
    np.testing.assert_allclose(foothold(p_hip, v, v_des, 0.15, 0.25), [0.211, 0.037], atol=1e-15)
    # A slower robot than commanded steps shorter (feedback): 0.05 s gain, v = 1.0 vs 1.5.
    short = foothold(p_hip, np.array([1.0, 0.0]), v_des, 0.2, feedback_gain_s=0.05)
    np.testing.assert_allclose(short, [0.10 + 0.1 - 0.025, 0.05], atol=1e-15)


def test_swing_force_is_the_pd_law_of_eq16() -> None:
    cfg = SwingConfig(kp=(700.0, 600.0, 500.0), kd=(20.0, 10.0, 5.0), damping_ratio=None)
    F = swing_force(
        cfg,
        np.array([0.3, 0.1, 0.2]),
        np.array([1.0, 0.0, -0.5]),
        np.array([0.29, 0.1, 0.22]),
        np.array([0.8, 0.1, -0.5]),
    )
    np.testing.assert_allclose(F, [700 * 0.01 + 20 * 0.2, 10 * -0.1, 500 * -0.02], atol=1e-12)


def test_swing_force_damps_each_axis_at_the_ratio_of_its_apparent_mass() -> None:
    """K_D,i = 2 zeta sqrt(K_P,i m_i): a mass m_i under F_i = K_P e - K_D e' is damped at zeta (the
    closed loop's characteristic roots are those of m s^2 + K_D s + K_P)."""
    m = np.array([0.2, 0.15, 0.5])
    p_des, v_des, p, v = np.zeros(3), np.zeros(3), np.zeros(3), np.array([1.0, -2.0, 0.5])
    for zeta in (0.5, 1.0, 2.0):
        cfg = SwingConfig(kp=(700.0, 600.0, 500.0), kd=(35.0, 20.0, 20.0), damping_ratio=zeta)
        F = swing_force(cfg, p_des, v_des, p, v, m)
        kd = -F / v
        np.testing.assert_allclose(kd, 2.0 * zeta * np.sqrt(np.array(cfg.kp) * m), rtol=1e-12)
        if zeta < 1.0:  # the loop's roots decay at zeta times its natural frequency
            for i in range(3):
                roots = np.roots([m[i], kd[i], cfg.kp[i]])
                assert abs(-roots.real.max() / np.sqrt(cfg.kp[i] / m[i]) - zeta) < 1e-9
    with pytest.raises(ConfigError, match="apparent mass"):
        swing_force(SwingConfig(damping_ratio=1.0), p_des, v_des, p, v)
    with pytest.raises(ConfigError, match="damping_ratio"):
        SwingConfig(damping_ratio=0.0)


@pytest.mark.parametrize(
    "kwargs",
    [
        dict(apex_m=0.0),
        dict(apex_m=0.35),
        dict(kp=(1.0, -1.0, 1.0)),
        dict(kd=(-1.0, 0.0, 0.0)),
        dict(hip_yaw_torque_max_nm=0.0),
        dict(liftoff_back_m=0.2),
        dict(liftoff_back_m=0.02, vertical_fraction=0.0),
    ],
)
def test_bad_swing_config_raises(kwargs) -> None:
    with pytest.raises(ConfigError):
        SwingConfig(**kwargs)


def test_early_rise_plateau_and_clearance_height() -> None:
    """rise_end / descend_start: the foot reaches the apex at rise_end, holds it until descend_start;
    clear_z raises the apex base above both endpoints; quintic segments have zero end accelerations."""
    kw = dict(rise_end=0.4, descend_start=0.6, quintic=True, clear_z=0.05)
    top = max(P0[2], P1[2], 0.05) + APEX
    for s in (0.4, 0.5, 0.6):
        p, v, a = swing_trajectory(P0, P1, T, s, APEX, 0.25, **kw)
        assert p[2] == pytest.approx(top, abs=1e-15)
        assert v[2] == pytest.approx(0.0, abs=1e-12) and a[2] == pytest.approx(0.0, abs=1e-9)
    z03 = swing_trajectory(P0, P1, T, 0.3, APEX, 0.25, **kw)[0][2]
    assert z03 - P0[2] > 0.8 * (top - P0[2])  # 80 % of the rise by s = 0.3
    for s, p_end in ((0.0, P0), (1.0, P1)):
        p, v, a = swing_trajectory(P0, P1, T, s, APEX, 0.25, **kw)
        np.testing.assert_allclose(p, p_end, atol=1e-15)
        np.testing.assert_allclose(v, 0.0, atol=1e-15)
        np.testing.assert_allclose(a, 0.0, atol=1e-9)
    # Continuous acceleration everywhere (finite differences, h = 1 us), including the segment ends.
    h = 1e-6
    for s in np.linspace(0.0, 1.0, 41):
        _, v, a = swing_trajectory(P0, P1, T, s, APEX, 0.25, **kw)
        ds = h / T
        _, v_plus, a_plus = swing_trajectory(P0, P1, T, s + ds, APEX, 0.25, **kw)
        _, v_minus, a_minus = swing_trajectory(P0, P1, T, s - ds, APEX, 0.25, **kw)
        if 0.0 < s < 1.0:
            np.testing.assert_allclose(a, (v_plus - v_minus) / (2 * h), rtol=0, atol=5e-2)
        np.testing.assert_allclose(a_plus, a_minus, rtol=0, atol=1e-1)


def test_a_swinging_hip_yaws_within_its_bound() -> None:
    """In a walk, a swing leg's hip-yaw torque never passes SwingConfig.hip_yaw_torque_max_nm,
    and the bound is what holds it (without it the swing hips push harder)."""
    from dataclasses import replace

    from afmpc.controller import ControllerConfig
    from afmpc.episode import WalkOptions, run_walk

    def peak(limit: float | None) -> float:
        ctl = ControllerConfig()
        ctl = replace(ctl, swing=replace(ctl.swing, hip_yaw_torque_max_nm=limit))
        _, ep = run_walk(None, WalkOptions(mode="fixed", speed_mps=1.5, duration_s=1.2, controller=ctl))
        tau, stance = ep.log["tau"], ep.log["stance"].astype(bool)
        return max(float(np.abs(tau[~stance[:, f], 5 * f]).max()) for f in range(2))

    assert peak(None) > 1.0  # 2.2 N m in this walk, so a 1 N m bound binds
    assert peak(1.0) <= 1.0 + 1e-9


def test_the_foot_moves_back_while_it_rises_then_swings_from_there() -> None:
    """back_m: during the vertical part the foot moves back_m against the direction of travel
    (the toe leaves the edge of the stone ahead), ends as before, and the derivatives still are
    those of the position (central differences, h = 1 us)."""
    back, vf = 0.02, 0.25
    kw = dict(rise_end=0.4, descend_start=0.6, quintic=True, back_m=back)
    d = (P1[:2] - P0[:2]) / np.linalg.norm(P1[:2] - P0[:2])
    p, v, _ = swing_trajectory(P0, P1, T, vf, APEX, vf, **kw)
    np.testing.assert_allclose(p[:2], P0[:2] - back * d, atol=1e-15)
    np.testing.assert_allclose(v[:2], 0.0, atol=1e-12)
    for s, p_end in ((0.0, P0), (1.0, P1)):
        p, v, _ = swing_trajectory(P0, P1, T, s, APEX, vf, **kw)
        np.testing.assert_allclose(p, p_end, atol=1e-15)
        np.testing.assert_allclose(v, 0.0, atol=1e-15)
    plain = swing_trajectory(P0, P1, T, 0.1, APEX, vf, **{**kw, "back_m": 0.0})[0]
    moved = swing_trajectory(P0, P1, T, 0.1, APEX, vf, **kw)[0]
    assert moved[2] == pytest.approx(plain[2])  # the same rise
    assert np.dot(moved[:2] - P0[:2], d) < -0.001  # already going back
    for s in np.linspace(0.01, 0.99, 40):
        v, a, v_fd, a_fd = _central_differences(
            lambda s: swing_trajectory(P0, P1, T, s, APEX, vf, **kw), s, T
        )
        np.testing.assert_allclose(v, v_fd, rtol=0, atol=1e-5)
        np.testing.assert_allclose(a, a_fd, rtol=0, atol=5e-2)
    with pytest.raises(ConfigError):
        swing_trajectory(P0, P1, T, 0.1, APEX, 0.0, back_m=back)
    with pytest.raises(ConfigError):
        SwingConfig(liftoff_back_m=-0.01)


def test_segment_profiles_are_scipys_bernstein_polynomials() -> None:
    """The smoothstep and smootherstep segments are the Bernstein polynomials with zero end
    derivatives (scipy's BPoly.from_derivatives, an independent construction), to round-off. They
    stay closed-form in the 1 kHz loop: one BPoly evaluation with its two derivatives costs ~100 us
    against ~3 us here (measured on this machine)."""
    from scipy.interpolate import BPoly

    from afmpc.swing import smootherstep as _quintic
    from afmpc.swing import smoothstep as _cubic

    s = np.linspace(0.0, 1.0, 41)
    for profile, order in ((_cubic, 1), (_quintic, 2)):
        ends = [[0.0] + [0.0] * order, [1.0] + [0.0] * order]
        ref = BPoly.from_derivatives([0.0, 1.0], ends)
        got = np.array([profile(x) for x in s])
        for k in range(3):
            np.testing.assert_allclose(got[:, k], ref(s, k), atol=1e-12)


def test_a_long_swing_keeps_the_durations_of_its_ends_and_moves_gently():
    """swing_shape: up to shape_period_s the config's shares; a longer swing rises, lifts straight
    up and descends in the same time [s] as one of that period, and its horizontal acceleration
    (finite differences of the trajectory) peaks lower than with the shares stretched."""
    from afmpc.swing import SwingConfig, swing_shape, swing_trajectory

    cfg = SwingConfig(liftoff_back_m=0.0)
    assert swing_shape(cfg, 0.3, 0.15) == (cfg.vertical_fraction, cfg.rise_end, cfg.descend_start)
    T0, T = cfg.shape_period_s, 0.4
    vf, rise, descend = swing_shape(cfg, 0.4, T)
    assert vf * T == pytest.approx(cfg.vertical_fraction * T0)
    assert rise * T == pytest.approx(cfg.rise_end * T0)
    assert (1.0 - descend) * T == pytest.approx((1.0 - cfg.descend_start) * T0)
    p0, p1 = np.zeros(3), np.array([0.4, 0.0, 0.0])

    def peak_acc(f, r, d):
        s = np.linspace(0.0, 1.0, 4001)
        x = np.array([swing_trajectory(p0, p1, T, si, cfg.apex_m, f, r, d, True)[0][0] for si in s])
        return np.max(np.abs(np.gradient(np.gradient(x, s * T), s * T)))

    gentle = peak_acc(vf, rise, descend)
    stretched = peak_acc(cfg.vertical_fraction, cfg.rise_end, cfg.descend_start)
    # the horizontal segment lasts (1 - 2 vf) T, not T / 2: its peak scales with the square
    ratio = ((1 - 2 * cfg.vertical_fraction) / (1 - 2 * vf)) ** 2
    assert gentle / stretched == pytest.approx(ratio, rel=0.02)
    assert gentle < 0.6 * stretched


@pytest.mark.parametrize("duration", [0.12, 0.2, 0.3])
def test_the_touchdown_band_is_crossed_at_constant_speed_and_the_descent_is_smooth(duration) -> None:
    """SwingConfig.touchdown_band_m: the descent's last band_s crosses [z1, z1 + band] at
    band / band_s; before it a cubic from rest at the apex joins that speed (position and
    velocity continuous, checked by central differences, h = 1 us); the horizontal motion and the
    rise are those of the unbanded swing."""
    from afmpc.swing import touchdown_band_s

    cfg = SwingConfig()
    rise_end, descend_start = 0.4, 0.6
    band_s = touchdown_band_s(cfg, duration, descend_start)
    assert band_s == pytest.approx(min(cfg.touchdown_band_m / cfg.descend_mps,
                                       cfg.touchdown_band_share * (1 - descend_start) * duration))
    args = (APEX, 0.25, rise_end, descend_start, True, -np.inf, 0.0)

    def traj(s, band=cfg.touchdown_band_m):
        return swing_trajectory(P0, P1, duration, s, *args, band, band_s)

    speed = cfg.touchdown_band_m / band_s
    s_band = 1.0 - band_s / duration  # where the foot enters the band
    for s in np.linspace(s_band + 1e-6, 1.0, 7):
        p, v, a = traj(s)
        assert v[2] == pytest.approx(-speed, abs=1e-12) and a[2] == pytest.approx(0.0, abs=1e-12)
        assert p[2] == pytest.approx(P1[2] + speed * (1.0 - s) * duration, abs=1e-12)
    assert traj(s_band)[0][2] == pytest.approx(P1[2] + cfg.touchdown_band_m, abs=1e-12)
    h = 1e-6
    for s in np.linspace(descend_start + 0.01, 0.99, 40):
        v, a, v_fd, a_fd = _central_differences(traj, s, duration, h)
        np.testing.assert_allclose(v, v_fd, rtol=0, atol=1e-6)
        if abs(s - s_band) > 2 * h / duration:  # the acceleration jumps where the band starts
            np.testing.assert_allclose(a, a_fd, rtol=0, atol=1e-3)
    for s in np.linspace(0.0, 1.0, 21):  # x, y and the rise are the unbanded swing's
        banded, plain = traj(s), traj(s, band=0.0)
        np.testing.assert_allclose(banded[0][:2], plain[0][:2], atol=1e-15)
        if s <= descend_start:
            np.testing.assert_allclose(banded[0], plain[0], atol=1e-15)
    # the descent never rises above the apex nor dips below the band's top before the band
    z = [traj(s)[0][2] for s in np.linspace(descend_start, s_band, 200)]
    top = max(P0[2], P1[2]) + APEX
    assert max(z) <= top + 1e-12 and min(z) >= P1[2] + cfg.touchdown_band_m - 1e-12


@pytest.mark.parametrize("kwargs", [{"touchdown_band_m": -0.01}, {"touchdown_band_share": 0.0},
                                    {"touchdown_band_share": 1.0}])
def test_bad_touchdown_band_raises(kwargs) -> None:
    with pytest.raises(ConfigError, match="touchdown_band"):
        SwingConfig(**kwargs)


def test_foothold_rounds_as_the_array_expression() -> None:
    """foothold works on Python floats: the same bits as the array expression it stands for."""
    rng = np.random.default_rng(3)
    for _ in range(500):
        p, v, vd = rng.normal(size=3), rng.normal(size=2), rng.normal(size=2)
        t, tp, k = rng.uniform(0.1, 0.5, 3)
        expected = p[:2] + 0.5 * (t + tp) * v / 2.0 + k * (v - vd)
        assert foothold(p, v, vd, t, tp, k).tobytes() == expected.tobytes()


def test_swing_gains_are_the_config_tuples() -> None:
    cfg = SwingConfig(kp=(1.0, 2.0, 3.0), kd_foot=(0.5, 0.25, 0.125))
    kp, kd, kp_foot, kd_foot = cfg.gains
    assert kp.tolist() == [1.0, 2.0, 3.0] and kd.tolist() == list(cfg.kd)
    assert kp_foot.tolist() == list(cfg.kp_foot) and kd_foot.tolist() == [0.5, 0.25, 0.125]
    assert cfg.gains is cfg.gains and not kp.flags.writeable  # made once, shared read-only


def test_a_swing_is_timed_from_its_liftoff_where_it_fits_the_leg():
    """``from_liftoff``: a foot lifting 44 ms into a 0.14 s step swings 0.19 m in the 96 ms left
    (its horizontal third peaks at 5.77 D / (0.5 T)^2 = 476 m/s^2, within 500); 0.6 m in that
    time would ask 1500, so that swing follows its step; off, every swing does."""
    from afmpc.swing import liftoff_duration, swing_fits, swing_shape

    on = SwingConfig(from_liftoff=True)
    t0 = 3.078  # the step's start; it ends at t0 + 0.14
    assert liftoff_duration(on, 0.19, t0, t0 + 0.044, t0 + 0.14) == pytest.approx(0.096)
    assert swing_fits(on, 0.19, 0.096) and not swing_fits(on, 0.6, 0.096)
    assert liftoff_duration(on, 0.6, t0, t0 + 0.044, t0 + 0.14) is None
    assert liftoff_duration(on, 0.19, t0, t0 + 0.15, t0 + 0.14) is None  # no time left
    assert liftoff_duration(SwingConfig(from_liftoff=False), 0.19, t0, t0 + 0.044, t0 + 0.14) is None
    # a lift-off while the step-timed reference only rises (its first quarter): the step's clock
    assert swing_shape(on, 0.19, 0.14)[0] == pytest.approx(0.25)
    assert liftoff_duration(on, 0.19, t0, t0 + 0.034, t0 + 0.14) is None
    assert liftoff_duration(on, 0.19, t0, t0 + 0.036, t0 + 0.14) == pytest.approx(0.104)
    # the bound is the one swing_shape keeps: where it fits, the vertical-only share is whole
    assert swing_shape(on, 0.19, 0.096)[0] == pytest.approx(on.vertical_fraction)
    assert swing_shape(on, 0.6, 0.096)[0] < on.vertical_fraction
    assert swing_fits(SwingConfig(accel_max_mps2=None), 5.0, 0.01)


def test_a_late_swing_too_short_for_the_leg_gets_the_shortest_duration_that_fits():
    """``liftoff_extends``: a swing of D fits where 0.5 (1 - h / T) >= 0.25 (its vertical-only
    quarter kept; T <= ``shape_period_s``), h = sqrt(c D / a_max), that is from T = 2 h on. 0.3 m
    fits a 0.14 s step (from 0.118 s) but not the 96 ms a lift-off 44 ms into it leaves: it gets
    0.118 s, within the step's longest (5 x 0.05 s leaves it 0.206 s). 0.6 m (from 0.166 s) does
    not fit even the whole step: it keeps the step's clock, as the 0.1 s steps of 2 m/s do."""
    from afmpc.swing import PEAK_ACCELERATION, liftoff_duration, shortest_fitting_s, swing_fits

    ext = SwingConfig(liftoff_extends=True)
    t0, a_max = 3.078, ext.accel_max_mps2
    t_fit = 2.0 * np.sqrt(PEAK_ACCELERATION[True] * 0.3 / a_max)
    assert 0.096 < t_fit < 0.14
    got = liftoff_duration(ext, 0.3, t0, t0 + 0.044, t0 + 0.14, longest_s=0.206)
    assert got == pytest.approx(t_fit, abs=1e-4) and got >= t_fit  # the bisection ends where it fits
    assert swing_fits(ext, 0.3, got) and not swing_fits(ext, 0.3, got - 2e-4)
    assert liftoff_duration(ext, 0.3, t0, t0 + 0.044, t0 + 0.14, longest_s=0.11) is None  # none fits
    assert liftoff_duration(ext, 0.3, t0, t0 + 0.044, t0 + 0.14) is None  # no longest given
    off = SwingConfig(liftoff_extends=False)
    assert liftoff_duration(off, 0.3, t0, t0 + 0.044, t0 + 0.14, longest_s=0.206) is None
    assert liftoff_duration(ext, 0.6, t0, t0 + 0.044, t0 + 0.14, longest_s=0.206) is None
    # where the rest of the step fits, it is the swing's duration, as without the option
    assert liftoff_duration(ext, 0.19, t0, t0 + 0.044, t0 + 0.14, longest_s=0.206) == pytest.approx(0.096)
    # a lift-off after the step's scheduled end still gets a whole swing
    t_019 = 2.0 * np.sqrt(PEAK_ACCELERATION[True] * 0.19 / a_max)
    late = liftoff_duration(ext, 0.19, t0, t0 + 0.15, t0 + 0.14, longest_s=0.1)
    assert late == pytest.approx(t_019, abs=1e-4)
    assert shortest_fitting_s(ext, 0.19, 0.0, 0.05) is None


@pytest.mark.parametrize("quintic", [True, False], ids=["smootherstep", "smoothstep"])
def test_a_whole_swings_velocity_and_acceleration_are_those_of_its_position(quintic) -> None:
    """Central differences in time (h = 1 us) over the whole swing of the controller's shape:
    the vertical-only ends with the lift-off step back, the rise, the plateau at the apex, the
    descent and the touchdown band. The acceleration is what a feedforward reads, so it must be
    the position's also where the foot rests between segments (the plateau before the descent,
    the ends of a smoothstep). Points within 3 h of a segment's end, where an acceleration may
    jump, are skipped."""
    from afmpc.swing import touchdown_band_s

    cfg = SwingConfig()
    T, vf, rise_end, descend_start = 0.3, 0.2, 0.35, 0.65
    band_s = touchdown_band_s(cfg, T, descend_start)
    ends = [vf, 1 - vf, rise_end, 0.5 * (rise_end + descend_start), descend_start, 1 - band_s / T]

    def traj(s):
        return swing_trajectory(P0, P1, T, s, APEX, vf, rise_end, descend_start, quintic, -np.inf,
                                cfg.liftoff_back_m, cfg.touchdown_band_m, band_s)

    h = 1e-6
    checked = 0
    for s in np.linspace(0.005, 0.995, 199):
        if min(abs(s - e) for e in ends) < 3 * h / T:
            continue
        v, a, v_fd, a_fd = _central_differences(traj, s, T, h)
        np.testing.assert_allclose(v, v_fd, rtol=0, atol=1e-6, err_msg=f"s={s}")
        np.testing.assert_allclose(a, a_fd, rtol=0, atol=1e-3, err_msg=f"s={s}")
        checked += 1
    assert checked > 190
    # on the plateau the foot rests at the apex
    p, v, a = traj(0.5 * (0.5 * (rise_end + descend_start) + descend_start))
    assert p[2] == pytest.approx(max(P0[2], P1[2]) + APEX) and v[2] == 0.0 and a[2] == 0.0


def test_a_gated_landing_waits_above_the_highest_top_until_the_toe_is_over_the_stone():
    """``landing_gate``: the reference is held at nominal top + touchdown band + 1 cm (a stepping
    stone's top may be that high) while the toe is not ``clear_x_m`` past the nominal rear edge;
    on a platform (known top) at top + 1 cm; past the edge, or above that height, it is unchanged."""
    from afmpc.swing import LANDING_GATE_MARGIN_M, gate_landing, landing_gate
    from afmpc.terrain import generate_course

    nominal = generate_course(3, 4).nominal()
    cfg, toe = SwingConfig(), 0.06
    stone = nominal.stones[2]
    p1 = np.array([stone.x, stone.y, stone.top])
    ref = (
        np.array([stone.x - 0.05, stone.y, stone.top + 0.01]),
        np.array([2.0, 0.0, -1.5]),
        np.array([0.0, 0.0, -50.0]),
    )
    edge = stone.x_min + cfg.clear_x_m - toe  # the foot centre where the toe clears the rear edge
    gate = landing_gate(p1, nominal, cfg)  # once per swing
    p, v, a = gate_landing(ref, gate, edge - 0.01 + toe)
    floor = stone.top + cfg.touchdown_band_m + LANDING_GATE_MARGIN_M
    assert p[2] == pytest.approx(floor) and v[2] == 0.0 and a[2] == 0.0
    np.testing.assert_array_equal(p[:2], ref[0][:2])
    np.testing.assert_array_equal(v[:2], ref[1][:2])
    assert ref[0][2] == pytest.approx(stone.top + 0.01)  # the reference itself is not changed
    for foot_x, r in ((edge + 1e-6, ref), (edge - 0.01, (ref[0] + [0, 0, 0.1], ref[1], ref[2]))):
        out = gate_landing(r, gate, foot_x + toe)
        # past the edge, or above the floor: unchanged
        assert all(o is q for o, q in zip(out, r, strict=True))
    goal = nominal.goal
    on_goal = np.array([goal.x, 0.0, goal.top])
    low = (np.array([goal.x_min - 0.2, 0.0, goal.top - 0.02]), np.zeros(3), np.zeros(3))
    p, _, _ = gate_landing(low, landing_gate(on_goal, nominal, cfg), goal.x_min - 0.2 + toe)
    assert p[2] == pytest.approx(goal.top + LANDING_GATE_MARGIN_M)
    over_gap = landing_gate(np.array([stone.x_max + 0.05, 0.0, 0.0]), nominal, cfg)
    assert over_gap is None and gate_landing(ref, over_gap, stone.x - 1.0) is ref  # nothing to wait for
