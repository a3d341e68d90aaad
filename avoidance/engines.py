"""Two engines, one definition: scikit-fuzzy's ControlSystem (the reference) and our compiled one.

Both read a :class:`~quadavoid.avoidance.membership.ControllerDefinition` and nothing else, and
both answer ``evaluate(d_m, theta_deg, turn) -> heading change in degrees`` (> 0 left, < 0 right).

Shared semantics (scikit-fuzzy 0.5.0's defaults, which a Fuzzy Logic Toolbox user expects too):

* a distance beyond its universe is clipped to it (``clip_to_bounds=True``: farther than
  "far" is far); θ outside [−180°, 180°] is an error, since clipping an angle would answer for
  the wrong side;
* input memberships are the linear interpolation of the sampled triangles;
* AND = min, rule aggregation = max, implication = min (clipping), centroid defuzzification;
* **no rule fires → heading change 0 (no turn)**, reported with ``fired=False``. scikit-fuzzy
  0.5.0 leaves the output out of ``sim.output`` in that case, so reading it raises KeyError; the
  reference wrapper turns that into the same defined answer. With the shipped table the sets of
  each input cover their whole universe, so this only happens for user-defined tables with gaps.

Bad inputs (NaN, ±inf, negative distance) raise :class:`AvoidanceError` in both engines.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from quadavoid.avoidance.errors import AvoidanceError
from quadavoid.avoidance.membership import ControllerDefinition, FuzzySystem, default_definition


@dataclass(frozen=True)
class Evaluation:
    """One controller output: heading change (deg, > 0 left) and whether any rule fired."""

    heading_change_deg: float
    fired: bool


def check_inputs(d: Any, theta: Any) -> tuple[np.ndarray, np.ndarray]:
    """Validate and broadcast ``d`` (m) and ``theta`` (deg) to float64 1-D arrays of one shape."""
    d_arr = np.atleast_1d(np.asarray(d, dtype=np.float64))
    th_arr = np.atleast_1d(np.asarray(theta, dtype=np.float64))
    try:
        d_arr, th_arr = np.broadcast_arrays(d_arr, th_arr)
    except ValueError:
        raise AvoidanceError(
            f"d and theta have incompatible shapes {d_arr.shape} and {th_arr.shape}"
        ) from None
    if d_arr.ndim != 1:
        raise AvoidanceError(f"d and theta must be scalars or 1-D, got shape {d_arr.shape}")
    for name, arr in (("distance d", d_arr), ("angle theta", th_arr)):
        bad = ~np.isfinite(arr)
        if bad.any():
            raise AvoidanceError(
                f"{name} must be finite; got {arr[bad][0]} at index {int(np.argmax(bad))}"
            )
    if (d_arr < 0).any():
        i = int(np.argmax(d_arr < 0))
        raise AvoidanceError(f"distance d must be ≥ 0 m; got {d_arr[i]} at index {i}")
    outside = np.abs(th_arr) > 180.0
    if outside.any():
        # Clipping 270° to 180° would silently answer for the wrong side; wrap upstream.
        i = int(np.argmax(outside))
        raise AvoidanceError(
            f"angle theta must lie in [-180, 180] degrees; got {th_arr[i]} at index {i}"
        )
    return np.ascontiguousarray(d_arr), np.ascontiguousarray(th_arr)


def _check_scalar(d: float, theta: float) -> None:
    # The fast path's validation: math on Python floats costs ~100 ns, numpy would cost µs.
    if not math.isfinite(d):
        raise AvoidanceError(f"distance d must be finite; got {d}")
    if not math.isfinite(theta):
        raise AvoidanceError(f"angle theta must be finite; got {theta}")
    if d < 0:
        raise AvoidanceError(f"distance d must be ≥ 0 m; got {d}")
    if not -180.0 <= theta <= 180.0:
        raise AvoidanceError(f"angle theta must lie in [-180, 180] degrees; got {theta}")


# ---------------------------------------------------------------------------------------------
# Our compiled engine
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class _Compiled:
    """The arrays one system compiles to (the kernel's arguments, in order)."""

    dlo: float
    dstep: float
    dsamp: np.ndarray  # (Md, n_distance_sets) membership samples
    alo: float
    astep: float
    asamp: np.ndarray  # (Ma, n_angle_sets)
    rule_out: np.ndarray  # (n_angle_sets, n_distance_sets) int64: output set index (by peak)
    oa: np.ndarray  # (K,) output sets sorted by peak: left feet
    ob: np.ndarray  # peaks
    oc: np.ndarray  # right feet
    ulo: float
    uhi: float
    out_names: tuple[str, ...] = field(default=())

    def args(self) -> tuple:
        return (
            self.dlo,
            self.dstep,
            self.dsamp,
            self.alo,
            self.astep,
            self.asamp,
            self.rule_out,
            self.oa,
            self.ob,
            self.oc,
            self.ulo,
            self.uhi,
        )


def _compile(system: FuzzySystem) -> _Compiled:
    heading = system.heading
    order = sorted(heading.sets, key=lambda item: item[1][1])
    names = tuple(n for n, _ in order)
    oa, ob, oc = (np.array([abc[i] for _, abc in order], dtype=np.float64) for i in range(3))
    # The exact centroid needs a chain: between two consecutive peaks only those two sets live,
    # and a vertical side is allowed only at the universe's edge (inside it the sampled
    # reference would see a one-sample ramp, not a jump).
    for k in range(len(names) - 1):
        if oc[k] > ob[k + 1] or oa[k + 1] < ob[k]:
            raise AvoidanceError(
                f"output sets {names[k]!r} and {names[k + 1]!r} overlap beyond each other's peak;"
                " the compiled engine needs each set to overlap only its neighbours"
            )
    for k, n in enumerate(names):
        if oa[k] < heading.lo or oc[k] > heading.hi:
            raise AvoidanceError(
                f"output set {n!r} reaches beyond the heading universe; the compiled engine "
                "integrates whole triangles"
            )
        if (oa[k] == ob[k] and ob[k] > heading.lo) or (oc[k] == ob[k] and ob[k] < heading.hi):
            raise AvoidanceError(
                f"output set {n!r} has a vertical side inside the universe; use a ramp of at "
                f"least one sample ({heading.step} {heading.unit})"
            )
    index = {n: k for k, n in enumerate(names)}
    dist_col = {n: j for j, n in enumerate(system.distance.names)}
    angle_row = {n: i for i, n in enumerate(system.angle.names)}
    # -1: a set the table does not use; the kernel skips it (it fires no rule).
    rule_out = np.full((len(angle_row), len(dist_col)), -1, dtype=np.int64)
    for d_name, a_name, out in system.table.rules():
        rule_out[angle_row[a_name], dist_col[d_name]] = index[out]
    return _Compiled(
        system.distance.lo,
        system.distance.step,
        np.ascontiguousarray(system.distance.sampled()),
        system.angle.lo,
        system.angle.step,
        np.ascontiguousarray(system.angle.sampled()),
        rule_out,
        oa,
        ob,
        oc,
        heading.lo,
        heading.hi,
        names,
    )


class CompiledEngine:
    """Our evaluator: precomputed membership samples and rule tables, numba-compiled.

    ``evaluate`` is the single-call path (a few µs); ``evaluate_batch`` runs the same kernel
    over arrays. Both are the same compiled code, so they cannot drift apart.
    """

    def __init__(self, definition: ControllerDefinition | None = None) -> None:
        self.definition = definition or default_definition()
        self._systems = {t: _compile(self.definition.system(t)) for t in ("right", "left")}
        self._args = {t: c.args() for t, c in self._systems.items()}
        from quadavoid.avoidance import _kernel

        self._scalar = _kernel.evaluate_scalar
        self._batch = _kernel.evaluate_batch
        self._batch_parallel = _kernel.evaluate_batch_parallel
        # Load the scalar kernel from numba's cache now (seconds, once per process), not at
        # the first turn of a flight, where it would stall the loop.
        self._scalar(0.0, 0.0, *self._args["right"])

    def evaluate(self, d: float, theta: float, turn: str = "right") -> Evaluation:
        """Heading change (deg) for distance ``d`` (m) and angle ``theta`` (deg)."""
        d, theta = float(d), float(theta)
        _check_scalar(d, theta)
        args = self._args.get(turn)
        if args is None:
            raise AvoidanceError(f"turn must be 'right' or 'left', got {turn!r}")
        value, area = self._scalar(d, theta, *args)
        return Evaluation(value, area > 0.0)

    def heading_change(self, d: float, theta: float, turn: str = "right") -> float:
        """:meth:`evaluate` without the wrapper object (the sim's hot path)."""
        d, theta = float(d), float(theta)
        _check_scalar(d, theta)
        args = self._args.get(turn)
        if args is None:
            raise AvoidanceError(f"turn must be 'right' or 'left', got {turn!r}")
        return self._scalar(d, theta, *args)[0]

    def evaluate_batch(
        self, d: Any, theta: Any, turn: str = "right", *, parallel: bool = True
    ) -> tuple[np.ndarray, np.ndarray]:
        """Vectorized: ``(heading_change_deg (N,), fired (N,) bool)`` for arrays of d, θ.

        ``parallel`` spreads batches of ≥ 20 000 over numba's threads (same kernel per element).
        """
        d_arr, th_arr = check_inputs(d, theta)
        args = self._args.get(turn)
        if args is None:
            raise AvoidanceError(f"turn must be 'right' or 'left', got {turn!r}")
        out = np.empty_like(d_arr)
        area = np.empty_like(d_arr)
        # Threads pay off only on large batches (start-up is ~10 µs); results are identical.
        kernel = self._batch_parallel if parallel and d_arr.shape[0] >= 20_000 else self._batch
        kernel(d_arr, th_arr, *args, out, area)
        return out, area > 0.0

    def surface(
        self, turn: str = "right", n_d: int = 151, n_theta: int = 361
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The control surface on a grid over both universes: ``(d (n_d,), θ (n_θ,),
        heading change (n_θ, n_d))`` in m, deg, deg — what ``gensurf`` gives in MATLAB."""
        system = self.definition.system(turn)
        d = np.linspace(system.distance.lo, system.distance.hi, n_d)
        th = np.linspace(system.angle.lo, system.angle.hi, n_theta)
        dd, tt = np.meshgrid(d, th)
        out, _ = self.evaluate_batch(dd.ravel(), tt.ravel(), turn)
        return d, th, out.reshape(dd.shape)


# ---------------------------------------------------------------------------------------------
# The reference: scikit-fuzzy
# ---------------------------------------------------------------------------------------------


class SkfuzzyEngine:
    """scikit-fuzzy's ``ControlSystem`` built from the same definition (the reference).

    ``cache=False`` on the simulations: scikit-fuzzy's default caches results keyed on the repr
    of the inputs, a hidden global cache STYLE.md asks us not to lean on; it is also the honest
    per-call cost for never-repeating inputs. ``cache=True`` is available for the benchmark.

    Each turn's consequent carries only the output sets its rules use (GR…zero for the right
    turn): unused sets contribute nothing to a Mamdani aggregate, and scikit-fuzzy 0.5.0's array
    path crashes on a term no rule mentions (it subscripts the term's ``None`` membership).
    """

    def __init__(self, definition: ControllerDefinition | None = None, *, cache: bool = False):
        from skfuzzy import control as ctrl

        self.definition = definition or default_definition()
        self._sims: dict[str, Any] = {}
        self._array_sims: dict[str, Any] = {}
        self.systems: dict[str, Any] = {}
        for turn in ("right", "left"):
            system = self.definition.system(turn)
            used = {out for _, _, out in system.table.rules()}
            dist = ctrl.Antecedent(system.distance.universe(), "distance")
            angle = ctrl.Antecedent(system.angle.universe(), "theta")
            heading = ctrl.Consequent(
                system.heading.universe(), "heading", defuzzify_method="centroid"
            )
            for var, fv, keep in (
                (system.distance, dist, None),
                (system.angle, angle, None),
                (system.heading, heading, used),
            ):
                samples = var.sampled()  # the very samples our engine interpolates
                for j, name in enumerate(var.names):
                    if keep is None or name in keep:
                        fv[name] = samples[:, j]
            rules = [
                ctrl.Rule(dist[d_name] & angle[a_name], heading[out], label=f"{d_name}|{a_name}")
                for d_name, a_name, out in system.table.rules()
            ]
            cs = ctrl.ControlSystem(rules)
            self.systems[turn] = cs
            self._sims[turn] = ctrl.ControlSystemSimulation(cs, cache=cache)
            self._array_sims[turn] = ctrl.ControlSystemSimulation(cs, cache=False)

    def _sim(self, sims: dict[str, Any], turn: str) -> Any:
        sim = sims.get(turn)
        if sim is None:
            raise AvoidanceError(f"turn must be 'right' or 'left', got {turn!r}")
        return sim

    def evaluate(self, d: float, theta: float, turn: str = "right") -> Evaluation:
        d, theta = float(d), float(theta)
        _check_scalar(d, theta)
        sim = self._sim(self._sims, turn)
        with warnings.catch_warnings():
            # scikit-fuzzy 0.5.0 calls np.maximum with a positional `out` (NumPy deprecation).
            warnings.simplefilter("ignore", DeprecationWarning)
            sim.input["distance"] = d
            sim.input["theta"] = theta
            sim.compute()
        try:
            return Evaluation(float(sim.output["heading"]), True)
        except KeyError:
            # scikit-fuzzy 0.5.0: no rule fired, the consequent was skipped → no turn.
            return Evaluation(0.0, False)

    def heading_change(self, d: float, theta: float, turn: str = "right") -> float:
        return self.evaluate(d, theta, turn).heading_change_deg

    def evaluate_batch(
        self, d: Any, theta: Any, turn: str = "right"
    ) -> tuple[np.ndarray, np.ndarray]:
        """scikit-fuzzy's array path (fuzzification and rules vectorized, defuzzification still
        one Python call per element: ~1 ms each). If any element fires no rule, the array path
        raises, so the batch falls back to one ``compute()`` per element."""
        from skfuzzy.defuzzify import EmptyMembershipError

        d_arr, th_arr = check_inputs(d, theta)
        sim = self._sim(self._array_sims, turn)
        try:
            with warnings.catch_warnings():
                # The NumPy deprecation above, and a UserWarning when the batch size changes
                # ("may cause problems, unless you are replacing all inputs": we replace all).
                warnings.simplefilter("ignore", DeprecationWarning)
                warnings.simplefilter("ignore", UserWarning)
                sim.input["distance"] = d_arr
                sim.input["theta"] = th_arr
                sim.compute()
            out = np.asarray(sim.output["heading"], dtype=np.float64).reshape(d_arr.shape)
            return out, np.ones(d_arr.shape, dtype=bool)
        except (EmptyMembershipError, KeyError):
            out = np.empty_like(d_arr)
            fired = np.empty(d_arr.shape, dtype=bool)
            for n in range(d_arr.shape[0]):
                ev = self.evaluate(d_arr[n], th_arr[n], turn)
                out[n], fired[n] = ev.heading_change_deg, ev.fired
            return out, fired


def compare_engines(
    d: float, theta: float, turn: str = "right", definition: ControllerDefinition | None = None
) -> dict[str, Any]:
    """One evaluation from each engine, as a JSON-ready dict (what ``quadavoid fuzzy --eval``
    prints). Degrees, heading change > 0 left."""
    definition = definition or default_definition()
    ours = CompiledEngine(definition).evaluate(d, theta, turn)
    ref = SkfuzzyEngine(definition).evaluate(d, theta, turn)
    return {
        "d_m": float(d),
        "theta_deg": float(theta),
        "turn": turn,
        "compiled": {"heading_change_deg": ours.heading_change_deg, "fired": ours.fired},
        "skfuzzy": {"heading_change_deg": ref.heading_change_deg, "fired": ref.fired},
        "abs_diff_deg": abs(ours.heading_change_deg - ref.heading_change_deg),
        "convention": "heading change > 0 turns left (counter-clockwise), < 0 right",
    }
