"""The fuzzy controller's definition as data: universes, triangular sets and the rule tables.

Everything both engines need is in :data:`MEMBERSHIP_TABLE` and :data:`TABLE_2_RIGHT` below; the
left-turn system is *derived* from them by :func:`mirrored` (section 4: "When quadcopter turn left
the rules will be the analogous way"), never written out a second time. The paper's Fig. 5–8 are
missing from its text (DESIGN.md erratum 7), so the breakpoints are ours; the reasoning sits next
to every number.

Units: the fuzzy universes are in metres and *degrees*, because that is how the paper's figures
and a Fuzzy Logic Toolbox user read them. :mod:`quadavoid.avoidance.controller` converts at its
boundary; everything else in the library is in radians.

Sign conventions (earth frame of DESIGN.md: z up, heading ψ counter-clockwise from +x):

* heading change > 0 turns **left** (counter-clockwise seen from above), < 0 turns **right**;
* θ > 0 when the nearest keypoint B lies **left** of the line R→T (the path R→B→T bends right).
  This is the paper's slope rule ("if slope of BT larger than slope of RB, then θ > 0") read in
  the corridor frame x along R→T, y to the right of it. The figure that would fix the frame is
  missing; this is the reading under which Table 2 is physically sensible: for a right turn, RBA
  (B far to the left, already clear of the way we turn) gives "zero", and LBA (B far to the right,
  across the way we turn) gives "GR".
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from quadavoid.avoidance.errors import AvoidanceError

TURNS = ("right", "left")

# ---------------------------------------------------------------------------------------------
# The one table (our Fig. 5–8). (a, b, c) are the feet and the peak of each triangle.
# ---------------------------------------------------------------------------------------------
MEMBERSHIP_TABLE: dict[str, dict] = {
    # Fig. 5: d = |RB|, horizontal distance to the nearest keypoint B.
    "distance": {
        "unit": "m",
        # 0 … 15 m: a forward monocular camera gives usable SIFT depth out to ~10–15 m, and the
        # zone ignores points beyond the same 15 m look-ahead. 5 cm sampling is far finer than the
        # reconstruction's depth error, so sampling adds nothing to the controller's error.
        "range": (0.0, 15.0, 0.05),
        "sets": {
            # Contact to 5 m: at the 1–2 m/s cruise speed that is 2.5–5 s, the time a heading
            # loop needs to swing the vehicle ~45°; inside it the turn must happen now.
            "near": (0.0, 0.0, 5.0),
            # The paper's middle set is called "zero"; it peaks at the 5 m decision distance.
            "zero": (0.0, 5.0, 15.0),
            # Peaks at the camera range: an obstacle just seen needs only a gentle correction.
            "far": (5.0, 15.0, 15.0),
        },
    },
    # Fig. 6: θ for a right turn, the signed supplement of ∠RBT (see the module docstring).
    "theta_right": {
        "unit": "deg",
        # θ is an angle, so ±180° covers every geometry. 0.1° sampling keeps the interpolated
        # (reference) memberships exact at every breakpoint.
        "range": (-180.0, 180.0, 0.1),
        "sets": {
            # |θ| ≥ 90° means B lies outside the Thales circle on RT (abeam of, or beside, the
            # vehicle); the big-angle sets reach full membership only at ±180° so that, with the
            # 45° sets, the six sets form a partition of unity: some rule fires for every θ.
            "LBA": (-180.0, -180.0, -45.0),
            # 45°: B as far to the side as it is ahead, the typical view of an obstacle edge
            # 2–3 m off the line at 2–3 m range.
            "LA": (-180.0, -45.0, 0.0),
            # Zero−/Zero+: B within ~45° of the line R→T, i.e. in the way. Two half-triangles
            # meeting at 0 so that the table's two "zero" rows keep their own names.
            "Zero-": (-45.0, 0.0, 0.0),
            "Zero+": (0.0, 0.0, 45.0),
            "RA": (0.0, 45.0, 180.0),
            "RBA": (45.0, 180.0, 180.0),
        },
    },
    # Fig. 8: heading change, degrees to turn (right < 0, left > 0).
    "heading": {
        "unit": "deg",
        # ±90°: more than a quarter turn away from the target bearing would fly away from it.
        "range": (-90.0, 90.0, 0.1),
        "sets": {
            # Peaks 90 / 45 / 25 / 10 / 0: a nudge of ~10° clears a point 1 m off the line at
            # 6 m; 25° and 45° clear a 2–3 m wide box at 5 m; 90° sidesteps at contact range.
            # The sets form a chain (each overlaps only its neighbours), which the compiled
            # engine's exact centroid relies on.
            "GR": (-90.0, -90.0, -45.0),
            "BR": (-90.0, -45.0, -25.0),
            "R": (-45.0, -25.0, -10.0),
            "LR": (-25.0, -10.0, 0.0),
            "zero": (-10.0, 0.0, 10.0),
            "LL": (0.0, 10.0, 25.0),
            "L": (10.0, 25.0, 45.0),
            "BL": (25.0, 45.0, 90.0),
            "GL": (45.0, 90.0, 90.0),
        },
    },
}

# Table 2, exactly as printed: rows are θ (right turn), columns the distance sets.
TABLE_2_COLUMNS = ("near", "zero", "far")
TABLE_2_RIGHT: dict[str, tuple[str, str, str]] = {
    "LBA": ("GR", "GR", "GR"),
    "LA": ("BR", "R", "LR"),
    "Zero-": ("GR", "BR", "R"),
    "Zero+": ("GR", "BR", "R"),
    "RA": ("BR", "R", "LR"),
    "RBA": ("zero", "zero", "zero"),
}

# Right-turn output set → its left-turn counterpart (Fig. 8 is symmetric about 0).
MIRROR_OUTPUT = {"GR": "GL", "BR": "BL", "R": "L", "LR": "LL", "zero": "zero"}
MIRROR_OUTPUT.update({v: k for k, v in list(MIRROR_OUTPUT.items())})


# ---------------------------------------------------------------------------------------------
# Parsed, validated form
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Variable:
    """One fuzzy variable: a uniformly sampled universe and its triangular sets.

    ``sets`` maps a name to ``(a, b, c)``, the left foot, peak and right foot (a ≤ b ≤ c).
    """

    name: str
    unit: str
    lo: float
    hi: float
    step: float
    sets: tuple[tuple[str, tuple[float, float, float]], ...]

    def __post_init__(self) -> None:
        if not (math.isfinite(self.lo) and math.isfinite(self.hi) and self.hi > self.lo):
            raise AvoidanceError(f"{self.name}: universe needs lo < hi, got {self.lo}, {self.hi}")
        if not (self.step > 0 and math.isfinite(self.step)):
            raise AvoidanceError(f"{self.name}: sampling step must be > 0, got {self.step}")
        n = (self.hi - self.lo) / self.step
        if abs(n - round(n)) > 1e-9:
            raise AvoidanceError(f"{self.name}: step {self.step} does not divide the universe")
        if not self.sets:
            raise AvoidanceError(f"{self.name}: no sets")
        for set_name, (a, b, c) in self.sets:
            if not a <= b <= c:
                raise AvoidanceError(f"{self.name}.{set_name}: need a ≤ b ≤ c, got {a, b, c}")
            if not self.lo <= b <= self.hi:
                raise AvoidanceError(f"{self.name}.{set_name}: peak {b} outside the universe")
            for x in (a, b, c):
                # Breakpoints on the sampling grid make the sampled (reference) triangles exact.
                k = (x - self.lo) / self.step
                if self.lo <= x <= self.hi and abs(k - round(k)) > 1e-9:
                    raise AvoidanceError(
                        f"{self.name}.{set_name}: breakpoint {x} is not on the {self.step} grid"
                    )

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(name for name, _ in self.sets)

    @property
    def n_samples(self) -> int:
        return round((self.hi - self.lo) / self.step) + 1

    def universe(self) -> np.ndarray:
        """The sample points, shape (M,): ``lo + step·k`` (the array both engines use)."""
        return self.lo + self.step * np.arange(self.n_samples, dtype=np.float64)

    def breakpoints(self, name: str) -> tuple[float, float, float]:
        for set_name, abc in self.sets:
            if set_name == name:
                return abc
        raise AvoidanceError(f"unknown set {name!r} of {self.name}; valid: {', '.join(self.names)}")

    def membership(self, name: str, x: np.ndarray | float) -> np.ndarray:
        """Exact triangular membership of ``x`` in set ``name`` (any shape)."""
        a, b, c = self.breakpoints(name)
        x = np.asarray(x, dtype=np.float64)
        rise = (x - a) / (b - a) if b > a else np.ones_like(x)
        fall = (c - x) / (c - b) if c > b else np.ones_like(x)
        mu = np.where(x <= b, rise, fall)
        return np.where((x < a) | (x > c), 0.0, np.clip(mu, 0.0, 1.0))

    def sampled(self) -> np.ndarray:
        """Membership samples on :meth:`universe`, shape (M, n_sets), column order = ``names``."""
        u = self.universe()
        return np.stack([self.membership(n, u) for n in self.names], axis=1)


@dataclass(frozen=True)
class RuleTable:
    """A Table-2-shaped rule table: ``cells[i][j]`` is the output for angle row i and distance
    column j."""

    rows: tuple[str, ...]  # angle set names
    columns: tuple[str, ...]  # distance set names
    cells: tuple[tuple[str, ...], ...]

    def rules(self) -> list[tuple[str, str, str]]:
        """All rules as ``(distance_set, angle_set, output_set)``, row-major as in Table 2."""
        return [
            (col, row, self.cells[i][j])
            for i, row in enumerate(self.rows)
            for j, col in enumerate(self.columns)
        ]


@dataclass(frozen=True)
class FuzzySystem:
    """One Mamdani system (min AND, max aggregation, centroid): d × θ → heading change."""

    turn: str
    distance: Variable
    angle: Variable
    heading: Variable
    table: RuleTable

    def __post_init__(self) -> None:
        if self.turn not in TURNS:
            raise AvoidanceError(f"turn must be one of {TURNS}, got {self.turn!r}")
        for names, var, what in (
            (self.table.columns, self.distance, "distance"),
            (self.table.rows, self.angle, "angle"),
            ({c for row in self.table.cells for c in row}, self.heading, "heading"),
        ):
            unknown = sorted(set(names) - set(var.names))
            if unknown:
                raise AvoidanceError(
                    f"rule table ({self.turn} turn) names unknown {what} set(s) "
                    f"{', '.join(map(repr, unknown))}; valid {what} sets: {', '.join(var.names)}"
                )
        if len(self.table.cells) != len(self.table.rows) or any(
            len(r) != len(self.table.columns) for r in self.table.cells
        ):
            raise AvoidanceError(f"rule table ({self.turn} turn) is not rows × columns")

    def rules_text(self) -> list[str]:
        """The rules as MATLAB/scikit-fuzzy users read them: "IF d is near AND θ is LA THEN …"."""
        return [
            f"IF distance IS {d} AND {self.angle.name} IS {a} THEN heading IS {out}"
            for d, a, out in self.table.rules()
        ]


@dataclass(frozen=True)
class ControllerDefinition:
    """The right-turn system (Table 2) and its mirror image for the left turn."""

    right: FuzzySystem
    left: FuzzySystem

    def system(self, turn: str) -> FuzzySystem:
        if turn == "right":
            return self.right
        if turn == "left":
            return self.left
        raise AvoidanceError(f"turn must be 'right' or 'left', got {turn!r}")


def variable_from_table(name: str, entry: Mapping) -> Variable:
    """Parse one entry of a MEMBERSHIP_TABLE-shaped mapping (unknown keys are an error)."""
    extra = set(entry) - {"unit", "range", "sets"}
    if extra:
        raise AvoidanceError(f"{name}: unknown key(s) {sorted(extra)}; valid: unit, range, sets")
    missing = {"unit", "range", "sets"} - set(entry)
    if missing:
        raise AvoidanceError(f"{name}: missing key(s) {sorted(missing)}")
    lo, hi, step = (float(v) for v in entry["range"])
    sets = tuple((str(k), tuple(float(x) for x in v)) for k, v in entry["sets"].items())
    return Variable(name, str(entry["unit"]), lo, hi, step, sets)  # type: ignore[arg-type]


def rule_table(
    rows: Mapping[str, Sequence[str]], columns: Sequence[str] = TABLE_2_COLUMNS
) -> RuleTable:
    """Build a :class:`RuleTable` from ``{angle_set: (output per distance column)}``."""
    return RuleTable(tuple(rows), tuple(columns), tuple(tuple(v) for v in rows.values()))


def mirrored(system: FuzzySystem, name: str = "theta_left") -> FuzzySystem:
    """The left↔right mirror image of ``system``: angle sets reflected about θ = 0 (keeping
    their names, so "LBA" is always the big angle on the side the vehicle turns towards) and
    every output set replaced by its counterpart (GR ↔ GL, …)."""
    a = system.angle
    sets = tuple((n, (-c, -b, -a_)) for n, (a_, b, c) in a.sets)
    angle = Variable(name, a.unit, -a.hi, -a.lo, a.step, sets)
    try:
        cells = tuple(tuple(MIRROR_OUTPUT[c] for c in row) for row in system.table.cells)
    except KeyError as exc:
        raise AvoidanceError(
            f"no mirror image for output set {exc.args[0]!r}; known: {', '.join(MIRROR_OUTPUT)}"
        ) from None
    table = RuleTable(system.table.rows, system.table.columns, cells)
    turn = "left" if system.turn == "right" else "right"
    return FuzzySystem(turn, system.distance, angle, system.heading, table)


def build_definition(
    table: Mapping[str, Mapping] = MEMBERSHIP_TABLE,
    rules_right: Mapping[str, Sequence[str]] = TABLE_2_RIGHT,
    columns: Sequence[str] = TABLE_2_COLUMNS,
) -> ControllerDefinition:
    """Parse and validate the table and Table 2; derive the left-turn system by mirroring."""
    missing = {"distance", "theta_right", "heading"} - set(table)
    if missing:
        raise AvoidanceError(f"membership table lacks {sorted(missing)}")
    right = FuzzySystem(
        "right",
        variable_from_table("distance", table["distance"]),
        variable_from_table("theta_right", table["theta_right"]),
        variable_from_table("heading", table["heading"]),
        rule_table(rules_right, columns),
    )
    return ControllerDefinition(right=right, left=mirrored(right))


def default_definition() -> ControllerDefinition:
    """The definition of this module's tables (built fresh: no module-level cache)."""
    return build_definition()
