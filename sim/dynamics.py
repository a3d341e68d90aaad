"""Batched entry points to the plant kernels: Eq. 7–9 right-hand side, one RK4 step, the splitter.

These call exactly the numba functions the closed-loop run uses, so what the tests check here
(against a first-principles Newton–Euler model, RotorPy's rigid body and the splitter's inverse)
is what the simulator flies. Shapes: a leading batch axis is optional everywhere — ``(16,)`` in
gives ``(16,)`` out, ``(B, 16)`` gives ``(B, 16)``.
"""

from __future__ import annotations

import numpy as np

from quadavoid.sim import kernels as K
from quadavoid.sim.params import MotorParams, QuadParams, SimulationError, pack_plant


def _rows(a, width: int, name: str, batch: int | None = None) -> np.ndarray:
    arr = np.asarray(a, dtype=float)
    if arr.ndim == 1:
        arr = arr[None]
    if arr.ndim != 2 or arr.shape[1] != width:
        raise SimulationError(f"{name} must have shape ({width},) or (B, {width}), got {arr.shape}")
    if batch is not None and arr.shape[0] != batch:
        if arr.shape[0] != 1:
            raise SimulationError(f"{name} has batch {arr.shape[0]}, expected {batch} or 1")
        arr = np.repeat(arr, batch, axis=0)
    return np.ascontiguousarray(arr)


def _plant(quad: QuadParams | None, motor: MotorParams | None) -> np.ndarray:
    return pack_plant(quad or QuadParams(), motor or MotorParams())


def derivative(state, voltage, quad=None, motor=None, wind_force=None) -> np.ndarray:
    """ẋ = f(x, V) (Eq. 9 + Eq. 7 + motors). ``state`` ([B,] 16), ``voltage`` ([B,] 4) [V]
    (used as given, no limiter), ``wind_force`` ([B,] 3) [N] in the earth frame."""
    single = np.ndim(state) == 1
    x = _rows(state, K.NX, "state")
    v = _rows(voltage, 4, "voltage", x.shape[0])
    fw = _rows(np.zeros(3) if wind_force is None else wind_force, 3, "wind_force", x.shape[0])
    out = np.empty_like(x)
    K.deriv_batch(x, v, fw, _plant(quad, motor), out)
    return out[0] if single else out


def rk4_step(state, voltage, dt: float, quad=None, motor=None, wind_force=None) -> np.ndarray:
    """One RK4 step of :func:`derivative` with the inputs held over ``dt`` [s]."""
    single = np.ndim(state) == 1
    x = _rows(state, K.NX, "state")
    v = _rows(voltage, 4, "voltage", x.shape[0])
    fw = _rows(np.zeros(3) if wind_force is None else wind_force, 3, "wind_force", x.shape[0])
    if not (np.isfinite(dt) and dt > 0):
        raise SimulationError(f"dt must be positive and finite, got {dt}")
    out = np.empty_like(x)
    K.rk4_batch(x, v, fw, float(dt), _plant(quad, motor), out)
    return out[0] if single else out


def split_commands(u, quad=None, motor=None) -> tuple[np.ndarray, np.ndarray]:
    """Fig. 9 block 5: (U1..U4) ([B,] 4) → (rotor-speed commands ω [rad/s], achieved U).

    Exact inverse of the thrust/torque map while no rotor saturates; see ``kernels.split``.
    """
    single = np.ndim(u) == 1
    uu = _rows(u, 4, "u")
    w2 = np.empty_like(uu)
    ach = np.empty_like(uu)
    K.split_batch(uu, _plant(quad, motor), w2, ach)
    w = np.sqrt(w2)
    return (w[0], ach[0]) if single else (w, ach)
