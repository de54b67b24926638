"""Swing-leg settings (:class:`SwingConfig`): the swing trajectory's shape and eq. 16's gains.

Read by :mod:`afmpc.swing` (trajectories, eq. 15-16), :mod:`afmpc.clearance` and the controller;
each field's docstring gives what it does and what was measured when it was chosen.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from afmpc.errors import ConfigError


@dataclass(frozen=True)
class SwingConfig:
    """Swing-leg settings.

    Measured on the true maps of seeds 100-115 and 200-215 (6 stones, optimized mode): the old swing
    (cubic, one apex at s = 0.5, 0.10 m above the higher endpoint, kd 20) succeeded on 21/32 with
    17 touchdowns off a stone top and feet landing +2.7 cm ahead of the target (median |error|
    36 mm); these defaults succeed on 27/32 with 13 off-top touchdowns, bias -0.2 cm, median 7 mm.

    Attributes:
        apex_m: swing height above the highest of lift-off point, touchdown point and clear_z_m [m];
            0.06 above clear_z_m = 0.05 gives at least 0.11 m (the old rule, 0.10 above the higher
            endpoint with the old shape, gave 21/32; 0.06 above 0.05 with that shape 18/32).
        vertical_fraction: share of the swing at each end with vertical motion only.
        kp: Cartesian stiffness of eq. 16 (x, y, z) [N/m]. At 2.0 m/s a 0.10 s swing off the
            first stone lags its rise by 9 cm (the foot 2 cm up where its path is 11 cm up) and its
            heel scrapes that stone's front edge (2 of the 4 touchdowns off a top on seeds
            9600-9659). Stiffer gains for shorter swings (kp (0.15 s / T)^2, kd 0.15 s / T, for
            T < 0.15 s): 51 -> 48 of those 60 courses, 5 touchdowns off a top instead of 4: not kept.
        kd: Cartesian damping of eq. 16 (x, y, z) [N s/m]. x (along the course) 35: with 20 the
            fast forward swing (0.4 m in 70-120 ms) lagged and then overshot its target, landing
            +2.7 cm ahead on average; 35 takes the bias to -0.3 cm (median |error| 36 -> 12 mm,
            21 -> 24/32 with the old shape, 27/32 with this one). Not used with damping_ratio.
        damping_ratio: eq. 16's damping per axis from the leg's posture instead of ``kd`` (None:
            ``kd``): K_D,i = 2 zeta sqrt(K_P,i m_i), with m_i = 1 / (J M^-1 J^T)_ii the mass a force
            at the sole along axis i meets (:func:`afmpc.model.apparent_mass`), so each axis is
            damped at this ratio of critical whatever the posture. The sole's vertical mass runs
            0.24-0.77 kg through a swing (0.12-0.35 along x), so ``kd`` z 20 is damped at 0.3-0.5
            of critical: a 1.5 m/s swing of seed 11025 lagged its rise, overshot its 0.11 m apex by
            4.6 cm, met its stone at 3.4 m/s pitched 0.3 rad toe down and slid off the stone's
            front corner; with 1: no overshoot, 1.4 m/s, 0.15 rad. Optimized mode, platforms
            0.6-1.6 m, at 0.5/1.0/1.5/2.0 m/s, ``kd`` -> 1: decision seeds 11000-11059
            57/60/57/49 -> 57/60/59/55 of 60, 11100-11159 60/60/59/52 -> 59/59/58/56, but the
            reporting courses 7000-7099 95/99/97/93 -> 90/98/98/90 of 100 (the trunk's pitch at
            2.0 m/s, RMS, 0.106 -> 0.066 rad): 838 -> 839 of 880 in all, not a gain; off by
            default. ``kd`` z 35 alone: 57/57/60/52 and 59/58/58/52 on the decision seeds.
        kp_foot: stiffness keeping the foot (roll, pitch, yaw) level and heading along the course
            [N m/rad]; roll is not controllable with 5 joints and is left free. Yaw is stiffer: the
            Cartesian force of eq. 16 also turns the hip-yaw joint, and a leg that yaws during its
            swing throws the trunk's yaw. The PD of eq. 16 acts at the sole point, 4 cm below the
            ankle axis, so its horizontal force also turns the ankle and the foot lands pitched
            (median 0.12 rad at 1.5 m/s). Applying it at the ankle axis instead (the sole's target
            carried up by the level foot, Jacobian v_sole + omega x r) kept the foot level (median
            touchdown pitch 0.078/0.121/0.128 -> 0.032/0.042/0.080 rad at 1.0/1.5/2.0 m/s) but crossed
            43 instead of 50 of 60 courses and the trunk pitched more (RMS 0.093 -> 0.122 rad at
            1.5 m/s; seeds 9300-9319): not kept. Nor a stiffer pitch (30 N m/rad, kd 1), through
            the foot's Jacobian or on the ankle joint alone: with the step QP on, seeds 9400-9414,
            the landings' median pitch fell from 0.06/0.09/0.17/0.31 rad to 0.01-0.03 at
            0.5/1.0/1.5/2.0 m/s, but 1+14+13+14 crossings of 60 became 2+9+9+4 (Jacobian) and
            2+9+8+3 (ankle alone), nearly all the new failures a calf on a stone: a level foot
            landing near a stone's rear edge slid back off it (seed 9402 at 1.0 m/s). Stiff (30,
            kd 1) only while the foot rises (phase < rise_end), to lift a toe-down foot's toe off
            its stone at 2.0 m/s: seeds 9440-9454, 1.5 m/s 15/15 as before, 2.0 m/s 12 -> 13 of
            15, within the spread: not kept. Stiff (30, kd 1) again with the touchdown band
            (2026-12-22, seeds 9570-9599): 2.0 m/s 27 -> 16 of 30, again calves on stones.
            Stiff (30, kd 1) only in the rise once more on the mesh stones, against the heel
            that drags over the stone it leaves when a soft foot turns toe-up within 20-40 ms
            of lift-off (seed 11009 at 1.5 m/s; 2026-12-24, seeds 11000-11199, 0.5 / 1.0 / 1.5 /
            2.0 m/s): 196 / 198 / 200 / 174 -> 193 / 199 / 198 / 164 (2.0 m/s won 10, lost 20).
        kd_foot: damping of the foot orientation (roll, pitch, yaw) [N m s/rad]. At 2.0 m/s the
            soft pitch (0.3) lets the swing foot swing to 1.0-1.5 rad toe-up mid-swing and land
            0.28 rad toe-down (median). Pitch damping 1.0 (``--set swing.kd_foot=0,1,1``; decision
            seeds 9900-9959, start platforms 0.6-1.6 m) lands it level (median 0.28 -> 0.04 rad,
            the issue's 0.1 met) but crossed 52 -> 23 of 60 at 2.0 m/s (21 calf contacts) and 55
            -> 53 at 0.5 m/s; with the ankle over the stone's centre as well
            (``plan.stone_foot_offset_m=0``) 22 and 53: not kept. Why (seed 9907 at 2.0 m/s): a
            level foot that lands 0.11 rad toe-up with its ankle 4 mm ahead of a short stone's
            rear edge touches that edge only; the stance leg's backward push at the ankle, above
            the edge, turns it further toe-up (0.40 rad) and it slides 5 cm back off the stone,
            and the next swing clips the stone's top. A toe-down landing first touches near the
            stone's front edge, where the same push turns the foot flat onto the stone. The
            landing-pitch target and crossing pull apart until the stance foot's rotation is
            controlled where it touches (its contact point, not the nominal sole). All of the above
            ran on box-geom stones, through which MuJoCo let a foot landing at 2.5 m/s or more sink
            (``afmpc.scene``): on the mesh stones since 7b7267b, kd_foot 1.0 crossed 155 instead of
            174 of 200 at 2.0 m/s (seeds 11000-11199; 65 on the boxes), landing at 0.044 rad.
            Pitch damping 0.6 (2026-12-24, 2.0 m/s, landing at 0.09 rad): 360 -> 343 of 400
            (seeds 11000-11399); with ``landing_gate`` on, 374 -> 354 (won 12, lost 32; tilts
            4 -> 14).
        feedback_gain_s: velocity feedback of the foothold policy [s] (robot.md: 0.03), used by the
            fixed/manual modes' velocity reference (it was not passed before, so 0.03 applied). With
            the feet now landing on their targets instead of ~3 cm ahead (which braked the robot),
            flat walking at 1.5 m/s ran 1.592 m/s with 0.03 (+6 %), 1.564 with 0.06, 1.541 with 0.1.
        descend_mps: speed at which a late foot keeps descending to find its stone [m/s]. A swing
            ends at rest at the nominal top, and a true top up to 5 cm lower was found 50-80 ms
            late with 0.5 m/s; the other foot, held down meanwhile, then lifted off at an advanced
            swing phase and was pulled forward low over its stone's edge. With 1.0 the optimized
            mode crossed 48/50 courses (seeds 1000-1049), 98/100 (2000-2099) and 95/100
            (3000-3099); with 0.5 44/50 and 94/100 on the first two, with 1.5 48/50, 97/100,
            95/100.
        rise_end, descend_start: phases at which the foot reaches and leaves the apex height (see
            ``swing_trajectory``): 0.4 and 0.6 put the foot at > 80 % of its rise by s = 0.3, so the
            toe clears the rear edge of a higher stone in between (kd 35: 24/32 with 0.5/0.5 and the
            old apex rule, 27/32 with these).
        quintic: smootherstep segments (continuous acceleration) instead of smoothstep ones. Feeding
            these accelerations to the WBC (ControllerConfig.swing_feedforward) still fails: 0/32.
        clear_z_m: the apex is at least apex_m above this height [m] (the nominal top plus the
            unknown stone-height error), so the foot clears a stone in between whose true top is
            higher than both endpoints.
        hip_yaw_torque_max_nm: bound on the swing leg's hip-yaw torque [N m] (None: the motor's).
            The trunk takes that torque back in yaw, and a line foot on a 4-10 cm stone resists
            only a few N m before it spins: a swing foot scuffing a stone made its hip yaw push up to
            20 N m and the robot turned by 1-3 rad on 5 of 100 courses (seeds 2000-2099); with 3 N m
            none turned by more than 1 rad and 91/100 succeeded (90 without, 88 with 6 N m).
        liftoff_back_m: the foot moves this far back while it rises from its stone [m] (see
            ``swing_trajectory``'s back_m). A foot that stood near its stone's front edge, toe
            down, caught the rear edge of a higher stone ahead with its toe as it rose (most of the
            remaining off-top touchdowns). 0.02: 99, 95 and 97 successes on the 100 courses of
            seeds 2000-2099, 3000-3099 and 4000-4099 (0: 98, 95, 95; 0.04: 95, 96 on the first
            two) -- a small gain, within the spread of these runs, for a rule that costs nothing.
        accel_max_mps2: peak horizontal acceleration a swing may ask of its foot [m/s^2] (None: no
            bound): a swing's vertical-only share shrinks below ``vertical_fraction`` when its
            horizontal segment, D over (1 - 2 f) T, would peak higher (``vertical_fraction_for``).
            The thigh's 50 N m give the foot 719 m/s^2 at the standing posture (trunk held, no
            gravity: min over the leg's joints of tau_max / |M_leg J^+ e_x|, foot kept level);
            500 keeps 30 % of it for the PD's feedback,
            gravity and Coriolis, as cop_margin does for the foot. The default swing asks 480 at
            1.5 m/s with 0.15 s steps (unchanged), 1200 at 2.5 m/s with 0.1 s steps: there the
            thigh saturated (4 % of the time), the trunk pitched 25 deg forward and the robot ran
            4.6 % slow; bounded, -0.2 %. Optimized mode, seeds 2000-2009: 9/10 -> 10/10;
            3000-3009: 10/10 -> 10/10.
        shape_period_s: a swing longer than this keeps the absolute durations its vertical-only,
            rising and descending parts have in a swing of this period [s] (``swing_shape``); the
            shares above were measured on the 0.1-0.2 s steps of 1.5 m/s, so shorter swings are
            unchanged. With the shares alone a 0.35 s step of 0.5 m/s moved the foot 0.4 m in
            0.17 s (80 m/s^2), the swing hip's yaw torque sat at its cap and the trunk yawed
            +-0.2 rad over the stones of seed 6000; with 0.2, +-0.1 rad. None: the shares always.
        clearance: on a course whose stones the reference knows (the optimized mode's nominal
            map), each swing's rise_end, descend_start and apex come from the stones between its
            lift-off and touchdown points (``clearance_shape``): the gentlest vertical motion whose
            sole clears every stone edge by clear_margin_m, no higher than the apex rule above;
            the rule itself where no such motion exists. Off by default: it measured worse.
            The rule already keeps the toe and heel (widened by clear_x_m) 3.0 cm above a +5 cm
            stone on the 0.22-0.4 s swings of 0.5-1.0 m/s (analytic layouts: stones 0.15-0.3 m
            apart, 0.3-0.6 m steps), 1.4-3.0 cm at 0.15 s, and -4.4 to +0.3 cm at 0.1 s (2 m/s,
            over the landing stone as the horizontal motion ends); the calf/thigh contacts at
            0.5 m/s are falls, not edges caught (the trunk 6-26 cm low, 12 of 15 after the CoM
            turned back; seeds 9100-9139). Seeds 9100-9119, base -> on: 0.5 m/s 2 -> 1 of 20,
            1.0 m/s 19 -> 16 of 20 (2 touchdowns missing a stone top); check seeds 9140-9149:
            1.5 m/s 9 -> 8 of 10, 2.0 m/s 7 -> 6 of 10 (forward pitch falls: the foot held high
            over the landing stone comes down late). With the touchdown band (e607b87, seeds
            9500-9529, off -> on): 0.5 m/s 26 -> 26, 1.0 m/s 30 -> 29, 2.0 m/s 25 -> 17 of 30
            (touchdowns off a stone top 9 of the 13 failures).
        clearance_keeps_rule: with clearance, keep the rule's swing where it clears (by
            clear_margin_m), so only the fast swings change. With clear_margin_m 0.025 (0.03 is
            the rule's own clearance at 0.5-1.0 m/s) it changed nothing at those speeds on the
            analytic layouts; check seeds 9140-9149: 1.5 m/s 9 -> 7 of 10 (touchdowns missing a
            stone top), 2.0 m/s 7 -> 6 of 10.
        clear_margin_m: height the sole keeps above the highest top a stone it passes over may
            have (nominal + clear_z_m) [m]; it covers the swing foot's tracking lag in z.
        clear_x_m: the sole's toe and heel points are widened by this along x [m]: 0.015 for a
            true stone up to 0.10 m long where the nominal map has 0.07, 0.01 for the foot
            capsule's radius beyond its end points.
        lift_min_m: the apex is at least this above the higher end point [m] (over no stone).
        touchdown_band_m: the heights a landing stone's top may have above the nominal one [m]
            (the generator's +-0.05 m, ``CourseParams.height_perturbation_m``): the descent
            crosses the band [nominal, nominal + touchdown_band_m] at a constant speed, so a foot
            meets a stone anywhere in it at that speed; below the nominal top a late foot searches
            on at ``descend_mps``. The descent is a cubic, not a smootherstep, so with ``quintic``
            its acceleration still jumps where it starts and where the band begins (no
            feedforward uses it: ``ControllerConfig.swing_feedforward`` is off). 0: the
            smootherstep down to the nominal top,
            at rest there, which met a top 4-5 cm higher at its fastest: 2-3 m/s with the PD's
            lag at 0.5 m/s, the line foot then bounced 1 cm into the rear corner of a 4 cm stone
            and slid back off it (seed 9514). Decision seeds, optimized mode, start platforms
            0.6-1.6 m, off -> on (0.05): 9500-9529 0.5 m/s 26 -> 26, 1.0 m/s 29 -> 30, 2.0 m/s
            25 -> 25; 9540-9569 0.5 m/s 24 -> 30, 1.0 m/s 29 -> 30, 2.0 m/s 22 -> 26 of 30 (157
            -> 167 of 180), trunk pitch at 2.0 m/s 0.111 -> 0.100 rad (median RMS). It applies
            on platforms too, whose tops are known: a swing there lands at the band's speed.
            On the 400 reporting runs of BENCHMARKS.md (measured after the decision) it is a wash:
            0.5/1.0/1.5/2.0 m/s 83/94/95/85 -> 82/99/96/80 of 100, the loss at 2.0 m/s. A
            platform's top is not perturbed; no band and no late-foot search below a platform's top
            (seeds 9570-9599): 0.5 m/s 23 -> 22, 2.0 m/s 27 -> 24 of 30; the same and a search
            that stops 5 cm below a stone's nominal top: 22 and 23: not kept.
        from_liftoff: time a swing from the foot's measured lift-off to its step's end when the
            foot lifts after its step-timed reference has left the vertical-only part (it would
            pull the foot forward at once: on seed 10236 at 0.5 m/s a foot kept down 44 ms into a
            0.14 s step rose 5 cm while it moved 5 cm, and its toe struck the next stone's face)
            and that shorter swing fits the leg's acceleration (:func:`swing_fits`). Decision
            seeds, optimized, platforms 0.6-1.6 m, off -> on: 10500-10559 at 0.5 / 1.0 / 1.5 /
            2.0 m/s 55 / 60 / 60 / 52 -> 58 / 60 / 60 / 52, 10400-10459 60 / 60 / 59 / 51 (no run
            changed outcome), 10200-10259 at 0.5 m/s 54 -> 56. Without the vertical-only test:
            10500 60/60/58/50, 10400 59/59/58/54, 10200 54; unbounded as well: 10400 59/60/59/46.
        liftoff_extends: with ``from_liftoff``, a swing that fits its whole step but whose late
            lift-off left too little of it to fit the leg's acceleration lengthens its step to
            the shortest swing that fits (within the step's longest, n DT_MAX_S; the step QP then
            keeps it, ``StepProblem`` t_min_s), instead of falling back to the step-timed
            reference, which at that phase is already at its apex and far along. Seed 11428 at
            0.5 m/s: a foot held down until the other foot, late on a stone 5 cm below its
            nominal top, landed at phase 0.39 of a 0.14 s step had 87 ms left for 0.22 m (it
            needs 0.10 s); its target was at once at the apex, 19 cm above it, moving forward at
            5 m/s, and its toe struck the next (8.6 cm higher) stone's rear face 20 ms later.
            Swings that do not fit even their whole step (the 0.1 s steps of 1.5-2.0 m/s) keep
            their step's clock: lengthening those late ones to fit (by 60-70 %) crossed 151 and
            63 instead of 200 and 174 of 200 at 1.5 and 2.0 m/s. Decision seeds (optimized,
            platforms 0.6-1.6 m; off -> on): 11000-11199 at 0.5 / 1.0 / 1.5 / 2.0 m/s 196 / 198
            / 200 / 174 -> 198 / 198 / 198 / 173 (won 2, 0, 0, 0; lost 0, 0, 2, 1); 11200-11399
            at 0.5 m/s 192 -> 198 (won 6, lost 0; McNemar p = 0.03), at 2.0 m/s 186 -> 186
            (unchanged). The seeds 11400-11599 at 0.5 m/s showed the mechanism (7 of their 9
            failures were such toe strikes) and decided nothing.
        landing_gate: on a course whose stones the reference knows, a swing's (or a late foot's)
            reference is no lower than the highest top its landing stone may have (nominal +
            ``touchdown_band_m``, + 1 cm) while its toe (the foot's centre + toe_m) is not yet
            ``clear_x_m`` past that stone's nominal rear edge (:func:`afmpc.swing.landing_gate`,
            once per swing, and :func:`afmpc.swing.gate_landing`, each tick): the toe clears the
            stone's rear face plus its height uncertainty. A rule on the measured toe, standing in
            for a swing path planned around the stones with the foot's tracking lag: the planned
            path (``clearance``) cannot see the 3-7 cm lag of a 0.1 s swing and crossed fewer. From
            the lift-off on, so a swing leaving a stone lower than that lifts at once (its first
            target up to 11 cm above the foot); in its descent, a foot lagging its reference in x
            comes down onto the stone, not onto its rear face (at 2.0 m/s a 0.1 s swing lags 3-7 cm
            at touchdown; seeds 11070, 11099, 11116, 11144 had calves on stones 2-5 cm above the
            nominal top, and all four crossed with the gate). Decision seeds (optimized, platforms
            0.6-1.6 m, ``liftoff_extends`` on; off -> on): 11000-11199 at 2.0 m/s 173 -> 185 of 200
            (won 22, lost 10; tilts 10 -> 3), at 0.5 / 1.0 / 1.5 m/s 198 / 198 / 198 -> 198 / 199 /
            198; 11200-11399 at 2.0 m/s 186 -> 189 (won 10, lost 7). The trunk's RMS pitch at 2.0
            m/s 0.116 / 0.104 -> 0.097 / 0.091 rad. The gate in the descent only (not while the foot
            rises) did nothing: 175 and 184 of those 200 at 2.0 m/s, so what helps is the early
            lift.
        touchdown_band_share: largest share of the descent (from ``descend_start``) spent in the
            band; the band's speed is the larger of ``descend_mps`` and touchdown_band_m over that
            time. A swing's descent lasts at most 0.08 s (``shape_period_s`` 0.2 s, 0.4 of it
            descending), so with a half share the band takes 0.04 s or less: 1.25 m/s or more.
            0.8 (1.0 m/s in the band for those swings, a steeper cubic above it): 163 instead of
            167 of the 180 decision runs above (0.5 m/s 24 + 29, 1.0 m/s 30 + 29, 2.0 m/s 27 +
            24): not kept. Nor ending each swing at its measured touchdown in the descent (the
            step shortened to the touchdown, ``LocomotionController`` then at the next step):
            seeds 9500-9529, 0.5/1.0/2.0 m/s, 22/28/24 of 30 against 26/29/25 without the band.
    """

    apex_m: float = 0.06
    vertical_fraction: float = 0.25
    kp: tuple[float, float, float] = (700.0, 700.0, 700.0)
    kd: tuple[float, float, float] = (35.0, 20.0, 20.0)
    damping_ratio: float | None = None
    kp_foot: tuple[float, float, float] = (0.0, 8.0, 30.0)
    kd_foot: tuple[float, float, float] = (0.0, 0.3, 1.0)
    feedback_gain_s: float = 0.1
    descend_mps: float = 1.0
    rise_end: float = 0.4
    descend_start: float = 0.6
    quintic: bool = True
    clear_z_m: float = 0.05
    hip_yaw_torque_max_nm: float | None = 3.0
    liftoff_back_m: float = 0.02
    accel_max_mps2: float | None = 500.0
    shape_period_s: float | None = 0.2
    clearance: bool = False
    clearance_keeps_rule: bool = False
    clear_margin_m: float = 0.03
    clear_x_m: float = 0.025
    lift_min_m: float = 0.04
    touchdown_band_m: float = 0.05
    touchdown_band_share: float = 0.5
    from_liftoff: bool = True
    liftoff_extends: bool = True
    landing_gate: bool = True

    @cached_property
    def gains(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(kp, kd, kp_foot, kd_foot) as read-only arrays, made once (a frozen config keeps them):
        eq. 16 and the foot's orientation PD read them every tick for each swinging foot."""
        out = tuple(np.array(g, float) for g in (self.kp, self.kd, self.kp_foot, self.kd_foot))
        for a in out:
            a.flags.writeable = False
        return out

    def __post_init__(self) -> None:
        if not 0.0 <= self.touchdown_band_m <= 0.3:
            raise ConfigError(f"swing touchdown_band_m must be in [0, 0.3] m, got {self.touchdown_band_m}")
        if not 0.0 < self.touchdown_band_share < 1.0:
            raise ConfigError(
                f"swing touchdown_band_share must be in (0, 1), got {self.touchdown_band_share}"
            )
        if not 0.0 < self.apex_m <= 0.3:
            raise ConfigError(f"swing apex_m must be in (0, 0.3] m, got {self.apex_m}")
        if not 0.0 <= self.vertical_fraction < 0.5:
            raise ConfigError(f"swing vertical_fraction must be in [0, 0.5), got {self.vertical_fraction}")
        if not 0.0 < self.rise_end <= self.descend_start < 1.0:
            raise ConfigError("swing phases need 0 < rise_end <= descend_start < 1")
        if min(self.kp) < 0.0 or min(self.kd) < 0.0:
            raise ConfigError("swing gains must be non-negative")
        if self.damping_ratio is not None and not 0.0 < self.damping_ratio <= 10.0:
            raise ConfigError(f"swing damping_ratio must be in (0, 10] or None, got {self.damping_ratio}")
        if not 0.0 <= self.liftoff_back_m <= 0.1:
            raise ConfigError(f"swing liftoff_back_m must be in [0, 0.1] m, got {self.liftoff_back_m}")
        if self.liftoff_back_m > 0.0 and self.vertical_fraction <= 0.0:
            raise ConfigError("swing liftoff_back_m > 0 needs a vertical_fraction > 0 to move back in")
        if min(self.clear_margin_m, self.clear_x_m, self.lift_min_m) < 0.0:
            raise ConfigError("swing clear_margin_m, clear_x_m and lift_min_m must be >= 0")
        if self.shape_period_s is not None and not self.shape_period_s > 0.0:
            raise ConfigError(f"swing shape_period_s must be > 0 or None, got {self.shape_period_s}")
        lim = self.hip_yaw_torque_max_nm
        if lim is not None and not lim > 0.0:
            raise ConfigError(f"swing hip_yaw_torque_max_nm must be > 0 or None, got {lim}")
