"""Wind, the external perturbation of Fig. 9: none, constant, or seeded gusts.

A wind model is a velocity field ``v_w(t)`` in the earth frame (what RotorPy's ``wind.update``
returns). The body feels it through Eq. 9's own translational drag, on the air-relative
velocity: ``−f_d ⊙ (v − v_w) = −f_d ⊙ v + f_d ⊙ v_w``, so the wind enters the dynamics as the force
``f_d ⊙ v_w``. Gusts are a sum of sinusoids whose amplitudes follow the Dryden longitudinal
spectrum ``Φ(Ω) ∝ 1 / (1 + (L Ω)²)`` (MIL-F-8785C, low-altitude form) with seeded random phases,
so a run repeats exactly for a given seed. The wind is evaluated once per step (zero-order
hold): at dt = 1 ms and gust frequencies ≤ 2 Hz the hold error is below 1e-2 of the amplitude.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from quadavoid.errors import OptionsError
from quadavoid.sim.params import SimulationError

WIND_KINDS = ("none", "constant", "gusts")


@dataclass(frozen=True)
class Wind:
    """A wind model; build it with :meth:`none`, :meth:`constant` or :meth:`gusts`."""

    kind: str = "none"
    mean: tuple[float, float, float] = (0.0, 0.0, 0.0)  # mean wind velocity in E [m/s]
    sigma: float = 0.0  # gust standard deviation per axis [m/s]
    length_scale: float = 10.0  # Dryden turbulence scale L, over airspeed → time scale [m]
    n_components: int = 12  # sinusoids per axis
    f_min: float = 0.02  # lowest gust frequency [Hz]
    f_max: float = 2.0  # highest gust frequency [Hz]
    seed: int = 0  # phases (and vehicle-to-vehicle variation) come from this seed

    def __post_init__(self) -> None:
        if self.kind not in WIND_KINDS:
            raise SimulationError(
                f"unknown wind kind {self.kind!r}; known: {', '.join(WIND_KINDS)}"
            )
        if np.shape(self.mean) != (3,) or not np.all(np.isfinite(self.mean)):
            raise SimulationError(f"wind mean must be 3 finite numbers, got {self.mean}")
        for name in ("sigma", "length_scale", "f_min", "f_max"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0):
                raise SimulationError(f"wind {name} must be finite and >= 0, got {v}")
        if self.kind == "gusts" and not (0 < self.f_min < self.f_max and self.n_components >= 1):
            raise SimulationError("gusts need 0 < f_min < f_max and n_components >= 1")

    @classmethod
    def none(cls) -> Wind:
        return cls()

    @classmethod
    def constant(cls, velocity: tuple[float, float, float]) -> Wind:
        return cls(kind="constant", mean=tuple(float(v) for v in velocity))  # type: ignore[arg-type]

    @classmethod
    def gusts(
        cls, mean: tuple[float, float, float] = (0.0, 0.0, 0.0), sigma: float = 1.0, seed: int = 0
    ) -> Wind:
        return cls(kind="gusts", mean=tuple(float(v) for v in mean), sigma=sigma, seed=seed)  # type: ignore[arg-type]

    @classmethod
    def from_kind(cls, kind: str, speed_m_s: float, seed: int = 0) -> Wind:
        """A wind of one of :data:`WIND_KINDS` set by one speed: ``"none"``; ``"constant"`` at
        ``speed_m_s`` along +x (negative: along −x); ``"gusts"`` with σ = ``speed_m_s`` (>= 0) per
        axis and phases from ``seed``. Errors are :class:`~quadavoid.errors.OptionsError` naming
        ``kind`` or ``speed_m_s``.
        """
        if kind not in WIND_KINDS:
            raise OptionsError("kind", f"must be one of {', '.join(WIND_KINDS)}, got {kind!r}")
        if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
            raise OptionsError("seed", f"must be an integer >= 0, got {seed!r}")
        speed = float(speed_m_s)
        if not math.isfinite(speed):
            raise OptionsError("speed_m_s", f"must be finite, got {speed_m_s!r}")
        if kind == "constant":
            return cls.constant((speed, 0.0, 0.0))
        if kind == "gusts":
            if speed < 0.0:
                raise OptionsError("speed_m_s", f"is the gust σ and must be >= 0, got {speed}")
            return cls.gusts(sigma=speed, seed=seed)
        return cls.none()

    def arrays(self, batch: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(mean (B,3), amp (B,3,K), freq (B,3,K), phase (B,3,K))`` for the kernels.

        Vehicle ``i`` of a batch draws its phases from ``(seed, i)``, so vehicle 0 of any batch
        sees the same gusts as a single run with the same seed.
        """
        mean = np.tile(np.asarray(self.mean, dtype=float), (batch, 1))
        if self.kind != "gusts" or self.sigma == 0.0:
            empty = np.zeros((batch, 3, 0))
            return mean, empty, empty.copy(), empty.copy()
        k = self.n_components
        freq = np.geomspace(self.f_min, self.f_max, k)  # Hz, log-spaced to cover the decades
        # Dryden-shaped power per band, normalised so each axis has standard deviation sigma.
        speed = max(float(np.linalg.norm(self.mean)), 1.0)
        omega = 2.0 * np.pi * freq * self.length_scale / speed
        edges = np.concatenate(([freq[0]], np.sqrt(freq[:-1] * freq[1:]), [freq[-1]]))
        power = np.diff(edges) / (1.0 + omega**2)
        amp = np.sqrt(2.0 * power / power.sum()) * self.sigma  # Σ a²/2 = σ²
        amps = np.broadcast_to(amp, (batch, 3, k)).copy()
        freqs = np.broadcast_to(freq, (batch, 3, k)).copy()
        phases = np.empty((batch, 3, k))
        for i in range(batch):
            phases[i] = np.random.default_rng([self.seed, i]).uniform(0.0, 2.0 * np.pi, (3, k))
        return mean, amps, freqs, phases

    def velocity(self, t: np.ndarray | float) -> np.ndarray:
        """Wind velocity of vehicle 0 at times ``t`` (shape ``t.shape + (3,)``), for plots/tests."""
        mean, amp, freq, phase = self.arrays(1)
        t = np.asarray(t, dtype=float)[..., None, None]
        return mean[0] + np.sum(amp[0] * np.sin(2 * np.pi * freq[0] * t + phase[0]), axis=-1)
