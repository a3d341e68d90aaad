"""The batched simulator: validated inputs → numba kernels → a log, and why each vehicle stopped.

``simulate`` is the one entry point; a single vehicle is a batch of one (a ``(16,)`` state in,
squeezed arrays out), so there is no scalar copy of the physics to drift from the batched one.
"""

from __future__ import annotations

import enum
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from quadavoid.sim import kernels as K
from quadavoid.sim.params import (
    Gains,
    MotorParams,
    QuadParams,
    SimOptions,
    SimulationError,
    pack_control,
    pack_plant,
    validate_dt,
)
from quadavoid.sim.wind import Wind

NX = K.NX
STATE_NAMES = (
    "x", "y", "z", "vx", "vy", "vz", "roll", "pitch", "yaw", "p", "q", "r",
    "omega1", "omega2", "omega3", "omega4",
)  # fmt: skip
AUX_NAMES = (
    "U1", "U2", "U3", "U4", "V1", "V2", "V3", "V4", "roll_d", "pitch_d", "yaw_d", "z_ref",
    "waypoint",
)  # fmt: skip
MODES = {
    "waypoint": K.MODE_WAYPOINT,
    "heading": K.MODE_HEADING,
    "attitude": K.MODE_ATTITUDE,
    "thrust_torque": K.MODE_THRUST_TORQUE,
    "voltage": K.MODE_VOLTAGE,
}


class Steer(NamedTuple):
    """A heading source's answer with a speed: fly along ``heading`` [rad] at ``speed`` [m/s]
    (held to [0, Gains.cruise_speed]); either may be one per vehicle."""

    heading: float | np.ndarray
    speed: float | np.ndarray


# A heading source is asked once per camera frame: (t, state (16,) or (B, 16)) → the camera
# (optical-axis) heading in the earth frame [rad], one per vehicle, flown at the cruise speed; or
# a Steer (heading and speed); or None to fly to the waypoint.
HeadingSource = Callable[[float, np.ndarray], "float | np.ndarray | Steer | None"]


class ExitStatus(enum.IntEnum):
    """Why a vehicle stopped (RotorPy's ``ExitStatus`` idea)."""

    RUNNING = K.RUNNING  # still flying (only seen mid-run)
    REACHED = K.REACHED  # within Gains.reach_tol of the final waypoint, slower than reach_speed
    TIMEOUT = K.TIMEOUT  # the time limit passed (the normal end of a fixed-duration run)
    CRASHED = K.CRASHED  # hit the ground faster than SimOptions.touch_speed
    DIVERGED = K.DIVERGED  # a state became non-finite or the tilt passed max_tilt_abort


@dataclass(frozen=True)
class SimResult:
    """A run's log and outcome. Batched runs have a batch axis after the time axis.

    ``t`` (N,), ``state`` (N, [B,] 16) and ``aux`` (N, [B,] 13) are logged before each step (every
    ``log_every``-th), plus one final row with each vehicle's last state; rows after a vehicle
    stopped are NaN. ``avoiding`` (N,) marks rows flown under a heading from the heading source.
    """

    t: np.ndarray
    state: np.ndarray
    aux: np.ndarray
    avoiding: np.ndarray
    final_state: np.ndarray  # ([B,] 16)
    status: np.ndarray  # ([B,]) ExitStatus codes (int)
    end_time: np.ndarray  # ([B,]) simulated time at which each vehicle stopped [s]
    steps: int  # steps taken by the longest-running vehicle

    def exit_status(self, i: int = 0) -> ExitStatus:
        return ExitStatus(int(np.ravel(self.status)[i]))


def hover_state(position=(0.0, 0.0, 0.0), yaw: float = 0.0, quad: QuadParams | None = None):
    """A ``(16,)`` state at rest at ``position`` with every rotor at the hover speed √(mg/4b)."""
    quad = quad or QuadParams()
    x = np.zeros(NX)
    x[0:3] = _finite_vector(position, 3, "position")
    x[8] = yaw
    x[12:16] = quad.hover_omega
    return x


def _finite_vector(v, n: int, name: str) -> np.ndarray:
    a = np.asarray(v, dtype=float)
    if a.shape != (n,):
        raise SimulationError(f"{name} must have shape ({n},), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise SimulationError(f"{name} must be finite, got {a}")
    return a


def _batched(a, width: int, name: str, batch: int | None) -> np.ndarray:
    arr = np.asarray(a, dtype=float)
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != width:
        raise SimulationError(f"{name} must have shape ({width},) or (B, {width}), got {arr.shape}")
    if batch is not None and arr.shape[0] not in (1, batch):
        raise SimulationError(
            f"{name} has batch size {arr.shape[0]} but the state has {batch}: shapes must match"
        )
    if not np.all(np.isfinite(arr)):
        raise SimulationError(f"{name} must be finite (NaN or inf found)")
    if batch is not None and arr.shape[0] == 1:
        arr = np.repeat(arr, batch, axis=0)
    return np.array(arr, dtype=np.float64, order="C", copy=True)  # the kernels write in place


def simulate(
    state0,
    *,
    duration: float | None = None,
    waypoints=None,
    mode: str = "waypoint",
    ref=None,
    quad: QuadParams | None = None,
    motor: MotorParams | None = None,
    gains: Gains | None = None,
    options: SimOptions | None = None,
    wind: Wind | None = None,
    heading_source: HeadingSource | None = None,
    parallel: bool = False,
) -> SimResult:
    """Fly a batch of vehicles with fixed-step RK4 until each one stops or ``duration`` passes.

    ``state0``: ``(16,)`` or ``(B, 16)`` (layout in :mod:`quadavoid.sim.kernels`). ``waypoints``:
    ``(W, 3)`` shared by the batch, flown in order in ``"waypoint"``/``"heading"`` mode (defaults
    to hovering at the start of vehicle 0). ``ref``: ``(4,)`` or ``(B, 4)`` for the open modes:
    ``"attitude"`` (φ_d, θ_d, ψ_d, z_d), ``"thrust_torque"`` (U1..U4), ``"voltage"`` (V1..V4).
    In ``"heading"`` mode ``ref`` is (heading, speed, 0, 0); without ``ref`` the vehicle cruises
    along heading 0. ``heading_source``: see :data:`HeadingSource`; asked every
    ``options.decision_period``.
    ``parallel`` spreads vehicles over cores (same per-vehicle code, so the same numbers).
    Every input is checked before anything runs; bad input raises :class:`SimulationError`.
    """
    quad = quad or QuadParams()
    motor = motor or MotorParams()
    gains = gains or Gains()
    options = options or SimOptions()
    wind = wind or Wind()
    for obj, cls in (
        (quad, QuadParams),
        (motor, MotorParams),
        (gains, Gains),
        (options, SimOptions),
        (wind, Wind),
    ):
        if not isinstance(obj, cls):
            raise SimulationError(f"expected {cls.__name__}, got {type(obj).__name__}")
    validate_dt(options.dt, quad, motor)
    single = np.ndim(state0) == 1
    X = _batched(state0, NX, "state0", None)
    batch = X.shape[0]
    if batch == 0:
        raise SimulationError("state0 has an empty batch")
    if mode not in MODES:
        raise SimulationError(f"unknown mode {mode!r}; known: {', '.join(MODES)}")
    if waypoints is None:
        waypoints = X[:1, 0:3]
    WP = np.asarray(waypoints, dtype=float)
    if WP.ndim != 2 or WP.shape[1] != 3 or WP.shape[0] == 0:
        raise SimulationError(f"waypoints must have shape (W, 3), got {WP.shape}")
    if not np.all(np.isfinite(WP)):
        raise SimulationError(f"waypoints must be finite, got {WP.tolist()}")
    WP = np.ascontiguousarray(WP)
    if ref is None:
        if mode in ("attitude", "thrust_torque", "voltage"):
            raise SimulationError(f"mode {mode!r} needs ref")
        ref = np.zeros(4)
        if mode == "heading":
            ref[1] = gains.cruise_speed
    REF = _batched(ref, 4, "ref", batch)
    duration = options.timeout if duration is None else duration
    if not (math.isfinite(duration) and duration > 0):
        raise SimulationError(f"duration must be positive and finite, got {duration}")

    dt = options.dt
    P = pack_plant(quad, motor)
    G = pack_control(gains, options)
    total = round(duration / dt)
    C = np.zeros((batch, K.NC))
    C[:, 4] = X[:, 2]  # the altitude reference starts where the vehicle is
    C[:, 5] = X[:, 8]  # the yaw set-point starts at the current yaw
    C[:, 6:9] = X[:, 6:9]  # the attitude references start at the current attitude
    fleet = K.Fleet(
        x=X,
        ctrl=C,
        waypoint=np.zeros(batch, dtype=np.int64),
        status=np.zeros(batch, dtype=np.int64),
        end_step=np.zeros(batch, dtype=np.int64),
    )
    cmd = K.Commands(waypoints=WP, mode=np.full(batch, MODES[mode], dtype=np.int64), ref=REF)
    wind_field = K.WindField(*wind.arrays(batch))
    le = options.log_every
    driver = K.run_batch_parallel if parallel else K.run_batch
    chunk = total
    if heading_source is not None:
        if mode not in ("waypoint", "heading"):
            raise SimulationError("heading_source needs mode 'waypoint' or 'heading'")
        chunk = max(1, round(options.decision_period / dt))
    ST, END = fleet.status, fleet.end_step

    logs_x, logs_a, logs_avoid = [], [], []
    step0 = 0
    while step0 < total and np.any(ST == K.RUNNING):
        n = min(chunk, total - step0)
        avoiding = False
        if heading_source is not None:
            heading = heading_source(step0 * dt, X[0].copy() if single else X.copy())
            if heading is None:
                cmd.mode[:] = K.MODE_WAYPOINT
            else:
                speed = gains.cruise_speed
                if isinstance(heading, Steer):
                    heading, speed = heading
                h = np.broadcast_to(np.asarray(heading, dtype=float), (batch,))
                v = np.broadcast_to(np.asarray(speed, dtype=float), (batch,))
                if not np.all(np.isfinite(h)):
                    raise SimulationError(f"heading_source returned a non-finite heading {heading}")
                if not np.all(np.isfinite(v) & (v >= 0)):
                    raise SimulationError(
                        f"heading_source returned a speed that is not finite and ≥ 0: {speed}"
                    )
                cmd.mode[:] = K.MODE_HEADING
                REF[:, 0] = h
                REF[:, 1] = v
                avoiding = True
        if le > 0:
            row0 = -(-step0 // le)
            rows = max(0, (step0 + n - 1) // le - row0 + 1)
        else:
            row0, rows = 0, 0
        log = K.Log(
            state=np.full((rows, batch, NX), np.nan),
            aux=np.full((rows, batch, K.NAUX), np.nan),
            every=max(le, 0),
            row0=row0,
        )
        driver(fleet, cmd, wind_field, log, P, G, step0, n, dt)
        LX, LA = log.state, log.aux
        taken = int(END.max()) - step0 if np.any(END > step0) else 0
        if le > 0 and taken < n:
            keep = max(0, (step0 + taken - 1) // le - row0 + 1) if taken > 0 else 0
            LX, LA = LX[:keep], LA[:keep]
        logs_x.append(LX)
        logs_a.append(LA)
        logs_avoid.append(np.full(LX.shape[0], avoiding))
        step0 += n
        if taken < n:
            break
    steps = int(END.max())
    ST[ST == K.RUNNING] = K.TIMEOUT
    end_time = END * dt

    # Log rows were taken before each step; close the log with each vehicle's final state.
    LX = np.concatenate([*logs_x, X[None]], axis=0)
    last_aux = (
        logs_a[-1][-1:] if logs_a and logs_a[-1].shape[0] else np.full((1, batch, K.NAUX), np.nan)
    )
    LA = np.concatenate([*logs_a, last_aux], axis=0)
    avoid = np.concatenate(
        [*logs_avoid, [bool(logs_avoid[-1][-1]) if logs_avoid and logs_avoid[-1].size else False]]
    )
    if le > 0:
        t = np.concatenate([np.arange(LX.shape[0] - 1) * le * dt, [steps * dt]])
    else:
        t = np.array([steps * dt])
    if single:
        LX, LA, final, status, end_time = LX[:, 0], LA[:, 0], X[0], ST[0:1], end_time[0:1]
    else:
        final, status = X, ST
    return SimResult(
        t=t,
        state=LX,
        aux=LA,
        avoiding=avoid,
        final_state=final.copy(),
        status=status.copy(),
        end_time=end_time.copy(),
        steps=steps,
    )
