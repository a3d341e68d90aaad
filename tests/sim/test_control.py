"""Closed loop: Eq. 10 step responses, yaw wrapping, anti-windup, the O → A → D flight, headings."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quadavoid import frames, sim

STEP_CASES = {
    # axis: (state index, ref, rise bound s, settling bound s, overshoot bound %)
    "roll": (6, (math.radians(10), 0.0, 0.0, 5.0), 0.3, 0.5, 5.0),
    "pitch": (7, (0.0, math.radians(10), 0.0, 5.0), 0.3, 0.5, 5.0),
    "yaw": (8, (0.0, 0.0, math.radians(30), 5.0), 1.2, 3.0, 10.0),
}


@pytest.mark.parametrize("axis", list(STEP_CASES))
def test_attitude_step_metrics(axis):
    """Measured (dt = 1 ms, Table 1 gains, slew 1 rad/s roll/pitch, 0.5 rad/s yaw):
    roll 10°: rise 0.135 s, settling (2 %) 0.216 s, overshoot 2.7 %;
    pitch 10°: rise 0.136 s, settling 0.208 s, overshoot 2.1 %;
    yaw 30°: rise 0.775 s, settling 2.19 s, overshoot 7.0 %."""
    j, ref, rise_max, settle_max, over_max = STEP_CASES[axis]
    r = sim.simulate(sim.hover_state((0, 0, 5.0)), mode="attitude", ref=ref, duration=4.0)
    m = sim.step_metrics(r.t, r.state[:, j], 0.0, ref[j - 6])
    expected = {"roll": (0.135, 0.216, 2.69), "pitch": (0.136, 0.208, 2.09),
                "yaw": (0.775, 2.19, 7.01)}[axis]  # fmt: skip
    assert m["rise_s"] == pytest.approx(expected[0], abs=0.005)
    assert m["settling_s"] == pytest.approx(expected[1], abs=0.01)
    assert m["overshoot_pct"] == pytest.approx(expected[2], abs=0.1)
    assert m["rise_s"] < rise_max and m["settling_s"] < settle_max
    assert m["overshoot_pct"] < over_max
    assert np.max(np.abs(r.state[:, 2] - 5.0)) < 0.005  # altitude held during the step


def test_step_metrics_on_a_known_response():
    t = np.linspace(0, 10, 100001)
    y = 1 - np.exp(-t)  # first order, τ = 1 s
    m = sim.step_metrics(t, y, 0.0, 1.0)
    assert m["rise_s"] == pytest.approx(math.log(9), abs=1e-3)  # 2.197 s
    assert m["settling_s"] == pytest.approx(math.log(50), abs=1e-3)  # 3.912 s
    assert m["overshoot_pct"] == 0.0


def test_yaw_error_takes_the_short_way_round():
    x0 = sim.hover_state((0, 0, 5.0), yaw=math.radians(-170))
    r = sim.simulate(x0, mode="attitude", ref=(0, 0, math.radians(170), 5.0), duration=4.0)
    psi = r.state[:, 8]
    assert np.all(np.diff(psi[:500]) <= 1e-12)  # turns negative, through ±180°, not via 0
    assert psi.min() < -math.pi
    err = (psi[-1] - math.radians(170) + math.pi) % (2 * math.pi) - math.pi
    assert abs(err) < math.radians(0.5)


def test_anti_windup_limits_the_overshoot_after_saturation():
    # A 30 m altitude step (reference rate 50 m/s): the PID asks for far more than the rotors'
    # 3.8 g, the voltage limiter holds 14.8 V, and the error integrates for seconds.
    def climb(i_limit):
        g = sim.Gains(z=sim.AxisGains(25.0, 10.0, 30.0, i_limit), climb_rate=50.0)
        r = sim.simulate(np.zeros(16), mode="attitude", ref=(0, 0, 0, 30.0), duration=20.0, gains=g)
        assert np.nanmax(r.aux[:, 4:8]) == pytest.approx(14.8)  # saturated
        return r.state[:, 2]

    z = climb(sim.Gains().z.i_limit)
    z_wound = climb(1e9)  # clamp off (conditional integration still on)
    assert z.max() - 30.0 == pytest.approx(0.0315, abs=0.003)  # measured 3.1 cm
    assert z_wound.max() - 30.0 > 1.8 * (z.max() - 30.0)  # 6.4 cm without the clamp
    assert abs(z[-1] - 30.0) < 0.002
    # The normal take-off (1 m/s reference) overshoots A by 3 cm and settles.
    r = sim.simulate(np.zeros(16), mode="attitude", ref=(0, 0, 0, 3.0), duration=8.0)
    assert r.state[:, 2].max() - 3.0 < 0.035
    assert abs(r.state[-1, 2] - 3.0) < 0.005


def test_fly_O_A_D_arrives_within_20cm():
    f = sim.fly_scenario("empty")
    s = f.summary()
    assert f.status is sim.ExitStatus.REACHED and s["success"]
    assert s["final_error_m"] < 0.2
    assert s["final_error_m"] == pytest.approx(0.039, abs=0.01)
    assert s["time_s"] == pytest.approx(23.44, abs=0.5)
    # Stages: OA take-off, then AB straight to D.
    assert list(s["stages"]) == ["OA", "AB"]
    assert s["stages"]["OA"][1] == pytest.approx(2.70, abs=0.1)
    straight = 2.7 + math.dist((0, 0, 2.7), (20, 20, 3))
    assert straight < s["path_length_m"] < straight + 0.3
    assert s["max_tilt_deg"] < 25.0
    # The camera looks along the flight: the optical-axis heading is the bearing of D from A.
    bearing = math.atan2(20.0 - 0.0, 20.0 - 0.0)
    ab = (f.stage == "AB") & (np.linalg.norm(f.sim.state[:, 3:5], axis=1) > 0.5)
    heading = frames.heading_from_yaw(f.sim.state[ab, 8])
    # (1.7° at most, a transient of the roll/pitch coupling while accelerating out of A).
    assert np.max(np.abs(heading - bearing)) < math.radians(3)
    track = np.arctan2(f.sim.state[ab, 4], f.sim.state[ab, 3])
    assert np.max(np.abs(track - bearing)) < math.radians(1)


def test_heading_source_steers_and_stages_are_logged():
    calls = []

    def heading_source(t, state):
        calls.append(t)
        assert state.shape == (16,)
        return math.radians(90.0) if 8.0 <= t < 12.0 else None  # camera heading north

    f = sim.fly_scenario("empty", heading_source=heading_source)
    assert f.status is sim.ExitStatus.REACHED and f.final_error_m < 0.2
    assert list(f.stage_times()) == ["OA", "AB", "BC", "CD"]
    bc = f.stage_times()["BC"]
    assert bc[0] == pytest.approx(8.0, abs=0.04) and bc[1] == pytest.approx(12.0, abs=0.04)
    # Once per camera frame (30 Hz) until arrival.
    frame = round(sim.SimOptions().decision_period / f.dt) * f.dt  # 33 ms
    assert len(calls) == pytest.approx(f.time_s / frame, abs=1)
    # Late in BC the camera heads north and the vehicle flies where the camera looks.
    late = (f.t > 10.5) & (f.t < 12.0)
    optical = frames.heading_from_yaw(f.sim.state[late, 8])
    assert np.max(np.abs(optical - math.pi / 2)) < math.radians(2)
    track = np.arctan2(f.sim.state[late, 4], f.sim.state[late, 3])
    assert np.max(np.abs(track - math.pi / 2)) < math.radians(5)


@pytest.mark.parametrize("speed", [0.375, 0.75, 1.5, 3.0])
def test_a_steer_flies_its_speed_along_its_heading(speed):
    # From 6 s on the source says fly north at `speed` (held to the 1.5 m/s cruise); late in
    # that, the horizontal speed and the track are the commanded ones.
    def steer(t, state):
        return sim.Steer(math.radians(90.0), speed) if t >= 6.0 else None

    r = sim.simulate(
        sim.hover_state((0.0, 0.0, 2.0)), duration=14.0, waypoints=[[50.0, 0.0, 2.0]],
        heading_source=steer,
    )  # fmt: skip
    late = r.t > 12.0
    v = np.hypot(r.state[late, 3], r.state[late, 4])
    assert v == pytest.approx(min(speed, sim.Gains().cruise_speed), abs=0.02)
    track = np.arctan2(r.state[late, 4], r.state[late, 3])
    assert np.max(np.abs(track - math.pi / 2)) < math.radians(2)


def test_heading_mode_cruises_without_a_speed_and_flies_ref_1_with_one():
    hover, far = sim.hover_state((0.0, 0.0, 2.0)), [[100.0, 0.0, 2.0]]  # not reached in 8 s
    cruise = sim.simulate(hover, mode="heading", waypoints=far, duration=8.0)
    slow = sim.simulate(hover, mode="heading", waypoints=far, ref=(0, 0.5, 0, 0), duration=8.0)
    for r, v in ((cruise, sim.Gains().cruise_speed), (slow, 0.5)):
        assert r.state[-1, 3] == pytest.approx(v, abs=0.02)  # along heading 0: +x


@pytest.mark.parametrize("speed", [-0.1, math.nan, math.inf])
def test_a_bad_speed_from_the_source_is_an_error(speed):
    with pytest.raises(sim.SimulationError, match="speed"):
        sim.fly_scenario("empty", heading_source=lambda t, s: sim.Steer(0.0, speed))


def test_constant_wind_and_gusts_still_arrive():
    for wind in (sim.Wind.constant((3.0, 0.0, 0.0)), sim.Wind.gusts(sigma=2.0, seed=1)):
        f = sim.fly_scenario("empty", wind=wind)
        assert f.status is sim.ExitStatus.REACHED and f.final_error_m < 0.2


def test_gusts_are_seeded_and_have_the_asked_sigma():
    t = np.arange(0.0, 2000.0, 0.05)
    v = sim.Wind.gusts(sigma=1.5, seed=7).velocity(t)
    assert np.std(v, axis=0) == pytest.approx([1.5] * 3, rel=0.1)
    np.testing.assert_array_equal(v, sim.Wind.gusts(sigma=1.5, seed=7).velocity(t))
    assert not np.allclose(v, sim.Wind.gusts(sigma=1.5, seed=8).velocity(t))


def test_crash_and_divergence_statuses():
    x0 = np.zeros(16)
    x0[2] = 2.0
    r = sim.simulate(x0, mode="voltage", ref=(0, 0, 0, 0), duration=5.0)  # motors off at 2 m
    assert r.exit_status() is sim.ExitStatus.CRASHED
    assert r.end_time[0] == pytest.approx(math.sqrt(2 * 2.0 / 9.81), abs=0.01)
    # Full voltage on one side flips the vehicle: the run stops as DIVERGED, state still finite.
    x1 = sim.hover_state((0, 0, 50.0))
    r = sim.simulate(x1, mode="voltage", ref=(0, 0, 0, 14.8), duration=5.0)
    assert r.exit_status() is sim.ExitStatus.DIVERGED
    assert np.all(np.isfinite(r.final_state))
    assert r.end_time[0] < 1.0


def test_non_finite_state_stops_with_diverged():
    x0 = sim.hover_state((0, 0, 10.0))
    x0[9] = 1e200  # a roll rate whose square overflows in the gyroscopic terms
    r = sim.simulate(x0, mode="attitude", ref=(0, 0, 0, 10.0), duration=1.0)
    assert r.exit_status() is sim.ExitStatus.DIVERGED
    assert r.steps == 1 and r.end_time[0] == pytest.approx(1e-3)
    np.testing.assert_array_equal(r.final_state, x0)  # the last finite state is kept
