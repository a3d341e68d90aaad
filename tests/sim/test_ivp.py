"""Independent check: the first-principles Newton–Euler model (``conftest.newton_euler_rhs``)
through scipy's RK45 (rtol 1e-9) against the simulator's fixed-step RK4 of its own kernels, over
a manoeuvre that tilts, turns and climbs (so the J_r, drag and Euler-rate terms all act)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from quadavoid import sim

SEGMENT = 0.5  # s, voltages held constant over each segment


def _schedule() -> np.ndarray:
    """20 segments (10 s) of four voltages around hover: roll, pitch, yaw pulses, a climb."""
    quad, motor = sim.QuadParams(), sim.MotorParams()
    v_h = motor.steady_voltage(quad.hover_omega, quad)
    d = 0.05
    pulses = [
        (0, 0, 0, 0), (0, -d, 0, d), (0, d, 0, -d), (0, 0, 0, 0),  # roll out and stop
        (-d, 0, d, 0), (d, 0, -d, 0),  # pitch out and stop
        (d, -d, d, -d), (-d, d, -d, d),  # yaw out and stop
        (2 * d,) * 4, (-2 * d,) * 4,  # climb and stop
    ]  # fmt: skip
    pulses = pulses + [tuple(-p for p in q) for q in pulses]  # and the mirror manoeuvre
    return v_h + np.asarray(pulses)


@pytest.mark.slow  # ~18 s: RK45 at rtol 1e-9 through a Python right-hand side
def test_rk4_matches_the_reference_model_through_solve_ivp(reference_rhs):
    volts = _schedule()
    quad, motor = sim.QuadParams(), sim.MotorParams()
    x_rk4 = sim.hover_state((0.0, 0.0, 50.0))
    x_ivp = x_rk4.copy()
    worst = worst_att = 0.0
    for v in volts:
        r = sim.simulate(x_rk4, mode="voltage", ref=v, duration=SEGMENT,
                         options=sim.SimOptions(log_every=0))  # fmt: skip
        assert r.exit_status() is sim.ExitStatus.TIMEOUT
        x_rk4 = r.final_state
        rhs = lambda t, x, v=v: reference_rhs(x, v, quad=quad, motor=motor)  # noqa: E731
        sol = solve_ivp(rhs, (0.0, SEGMENT), x_ivp, method="RK45", rtol=1e-9, atol=1e-9)
        assert sol.success
        x_ivp = sol.y[:, -1]
        worst = max(worst, float(np.linalg.norm(x_rk4[0:3] - x_ivp[0:3])))
        worst_att = max(worst_att, float(np.max(np.abs(x_rk4[6:9] - x_ivp[6:9]))))
    # It was a manoeuvre: the vehicle tilted, turned and travelled.
    assert np.linalg.norm(x_ivp[0:2]) > 1.0 and abs(x_ivp[8]) > 0.01
    assert worst < 1e-5  # [m]
    assert worst_att < 1e-6  # [rad]
