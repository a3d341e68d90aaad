"""From keypoints to a heading command: the zone (Fig. 4) and the fuzzy controller (Table 2).

Sign convention of the command (DESIGN.md frames: z up, ψ counter-clockwise from +x):

* ``heading_change`` Δψ (rad) **> 0 turns left** (counter-clockwise seen from above),
  **< 0 turns right** (clockwise). A right turn of Table 2 is therefore negative.
* ``heading_cmd`` = bearing of R→T + Δψ, wrapped to [−π, π) (:func:`quadavoid.frames.wrap_angle`):
  the absolute heading of the direction of travel (the camera's optical axis) for ``sim``'s
  heading loop. Referencing the target bearing (not the current heading) keeps the command from
  integrating: once the obstacle is passed, Δψ → 0 and the vehicle points back at the target.

:func:`avoidance_command` is one step from points; a closed loop that adds state of its own (the
side it committed to) computes the zone once with :func:`~quadavoid.avoidance.zone.obstacle_zone`
and forms the command from that zone with :func:`command_from_zone`.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from quadavoid.avoidance.errors import AvoidanceError
from quadavoid.avoidance.zone import Zone, ZoneOptions, obstacle_zone
from quadavoid.frames import wrap_angle


class Manoeuvre(enum.Enum):
    """What section 4 decides from a zone."""

    FLY_TO_TARGET = "fly_to_target"  # nothing in the corridor within the look-ahead range
    TURN_RIGHT = "turn_right"
    TURN_LEFT = "turn_left"


class HeadingController(Protocol):
    """Anything with the engines' scalar entry point (deg in, deg out)."""

    def heading_change(self, d: float, theta: float, turn: str = "right") -> float: ...


@dataclass(frozen=True)
class AvoidanceCommand:
    manoeuvre: Manoeuvre
    heading_change: float  # Δψ, rad, > 0 left (counter-clockwise), < 0 right
    heading_cmd: float  # rad, absolute heading of travel for the heading loop, in [−π, π)
    zone: Zone


def avoidance_command(
    points_in_base: np.ndarray,
    position: np.ndarray,
    heading: float,
    target: np.ndarray,
    controller: HeadingController | None = None,
    options: ZoneOptions | None = None,
    turn: str | None = None,
) -> AvoidanceCommand:
    """One step of section 4: zone → (d, θ, turn) → fuzzy heading change → heading command.

    ``heading`` is the direction of travel (the optical axis, rad counter-clockwise from +x),
    as :func:`~quadavoid.avoidance.zone.obstacle_zone` takes it. ``controller`` defaults to a
    fresh :class:`~quadavoid.avoidance.engines.CompiledEngine`; pass one in to reuse it across
    steps (building one costs ~1 ms). ``turn`` ("left" or "right") overrides the α1 > α2 rule
    (see :func:`command_from_zone`).
    """
    _check_turn(turn)
    zone = obstacle_zone(points_in_base, position, heading, target, options)
    return command_from_zone(zone, position, target, controller, turn)


def _check_turn(turn: str | None) -> None:
    if turn not in (None, "left", "right"):
        raise AvoidanceError(f"turn must be 'left', 'right' or None, got {turn!r}")


def command_from_zone(
    zone: Zone,
    position: np.ndarray,
    target: np.ndarray,
    controller: HeadingController | None = None,
    turn: str | None = None,
) -> AvoidanceCommand:
    """The heading command for an obstacle zone already found (section 4, rules 1–2 and Table 2).

    ``turn`` ("left" or "right") overrides the α1 > α2 rule: a closed loop that has started
    round an obstacle on one side keeps to it, where noisy points near a tie would flip the side
    frame by frame. Without a zone geometry the command flies to the target.
    """
    _check_turn(turn)
    p = np.asarray(position, dtype=np.float64)
    t = np.asarray(target, dtype=np.float64)
    bearing = math.atan2(t[1] - p[1], t[0] - p[0])
    g = zone.geometry
    if g is None:
        return AvoidanceCommand(Manoeuvre.FLY_TO_TARGET, 0.0, wrap_angle(bearing), zone)
    if controller is None:
        from quadavoid.avoidance.engines import CompiledEngine

        controller = CompiledEngine()
    side = turn or g.turn
    change_deg = controller.heading_change(g.d, math.degrees(g.theta), side)
    if not math.isfinite(change_deg):
        raise AvoidanceError(f"controller returned {change_deg} for d={g.d}, θ={g.theta}")
    change = math.radians(change_deg)
    manoeuvre = Manoeuvre.TURN_RIGHT if side == "right" else Manoeuvre.TURN_LEFT
    return AvoidanceCommand(manoeuvre, change, wrap_angle(bearing + change), zone)
