"""Fuzzy obstacle avoidance (the paper's section 4).

* :mod:`~quadavoid.avoidance.zone`: keypoints in the base frame → obstacles (outlier removal,
  DBSCAN, vertical regions) → the zone in the corridor R→T → Fig. 4's A, B, C, d, θ, α1, α2;
* :mod:`~quadavoid.avoidance.membership`: the membership table (our Fig. 5–8) and Table 2, as
  data; the left-turn system is their mirror image;
* :mod:`~quadavoid.avoidance.engines`: scikit-fuzzy's ControlSystem (reference) and our compiled
  evaluator, both built from that one definition;
* :mod:`~quadavoid.avoidance.controller`: the heading command (Δψ > 0 turns left, < 0 right).

Heavy imports (numba, scikit-fuzzy, open3d) happen only when an engine or backend is built.
"""

from quadavoid.avoidance.controller import (
    AvoidanceCommand,
    Manoeuvre,
    avoidance_command,
    command_from_zone,
)
from quadavoid.avoidance.engines import CompiledEngine, Evaluation, SkfuzzyEngine, check_inputs
from quadavoid.avoidance.errors import AvoidanceError
from quadavoid.avoidance.membership import (
    MEMBERSHIP_TABLE,
    TABLE_2_COLUMNS,
    TABLE_2_RIGHT,
    ControllerDefinition,
    FuzzySystem,
    RuleTable,
    Variable,
    build_definition,
    default_definition,
    mirrored,
)
from quadavoid.avoidance.zone import (
    PointCluster,
    Zone,
    ZoneGeometry,
    ZoneOptions,
    cluster_points,
    obstacle_zone,
    remove_outliers,
    signed_theta,
    zone_geometry,
)

__all__ = [
    "MEMBERSHIP_TABLE",
    "TABLE_2_COLUMNS",
    "TABLE_2_RIGHT",
    "AvoidanceCommand",
    "AvoidanceError",
    "CompiledEngine",
    "ControllerDefinition",
    "Evaluation",
    "FuzzySystem",
    "Manoeuvre",
    "PointCluster",
    "RuleTable",
    "SkfuzzyEngine",
    "Variable",
    "Zone",
    "ZoneGeometry",
    "ZoneOptions",
    "avoidance_command",
    "build_definition",
    "check_inputs",
    "cluster_points",
    "command_from_zone",
    "default_definition",
    "mirrored",
    "obstacle_zone",
    "remove_outliers",
    "signed_theta",
    "zone_geometry",
]
