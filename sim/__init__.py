"""quadavoid.sim — the quadcopter simulator of the paper's section 3 (Fig. 9 blocks 1–8).

Table 3 airframe (:class:`QuadParams`), DC motors behind a voltage limiter (:class:`MotorParams`),
Eq. 7–9 dynamics integrated by fixed-step RK4, Eq. 10 PID with Table 1 gains (:class:`Gains`),
an outer loop that flies along the camera's optical axis, wind, and the O → A → D scenario of
Fig. 10. One batched implementation (numba kernels over a leading batch axis) serves a single
vehicle and thousands. The closed loop with vision and avoidance: :mod:`quadavoid.sim.loop`
(controllers in :mod:`quadavoid.sim.controllers`); the ``fly`` and ``campaign`` commands:
:mod:`quadavoid.sim.actions`.

    >>> from quadavoid import sim
    >>> flight = sim.fly_scenario("empty")
    >>> flight.status, round(flight.final_error_m, 2)  # doctest: +SKIP
    (<ExitStatus.REACHED: 1>, 0.04)
"""

from quadavoid.sim.dynamics import derivative, rk4_step, split_commands
from quadavoid.sim.params import (
    AxisGains,
    Gains,
    MotorParams,
    QuadParams,
    SimOptions,
    SimulationError,
    validate_dt,
)
from quadavoid.sim.scenario import (
    STAGES,
    FlightResult,
    Scenario,
    fly_scenario,
    get_scene,
    mission_scenario,
    scene_names,
    step_metrics,
)
from quadavoid.sim.simulate import (
    AUX_NAMES,
    MODES,
    STATE_NAMES,
    ExitStatus,
    HeadingSource,
    SimResult,
    Steer,
    hover_state,
    simulate,
)
from quadavoid.sim.vision import VISION_MODES
from quadavoid.sim.wind import WIND_KINDS, Wind

__all__ = [
    "AUX_NAMES",
    "MODES",
    "STAGES",
    "STATE_NAMES",
    "VISION_MODES",
    "WIND_KINDS",
    "AxisGains",
    "ExitStatus",
    "FlightResult",
    "Gains",
    "HeadingSource",
    "MotorParams",
    "QuadParams",
    "Scenario",
    "SimOptions",
    "SimResult",
    "SimulationError",
    "Steer",
    "Wind",
    "derivative",
    "fly_scenario",
    "get_scene",
    "hover_state",
    "mission_scenario",
    "rk4_step",
    "scene_names",
    "simulate",
    "split_commands",
    "step_metrics",
    "validate_dt",
]
