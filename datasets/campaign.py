"""Random campaign scenes drawn from a documented distribution file.

A distribution (TOML, ``datasets/distributions/default.toml`` documents every field) names a
base scene and ranges for the obstacles, wind and sensor noise. :func:`draw_scenes` returns,
for a seed, the same list of :class:`CampaignScene` every time, whatever order or process the
scenes are later flown in: scene ``i`` depends only on (seed, i).
"""

from __future__ import annotations

import copy
import functools
import os
import tomllib
from collections.abc import Callable
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from quadavoid.datasets.scene import DatasetError
from quadavoid.datasets.world import SyntheticWorld, load_world, scene_file, world_from_spec

_KEYS = {
    "": {
        "base",
        "obstacles",
        "pole_fraction",
        "clear_ends_m",
        "blocking",
        "others",
        "box",
        "pole",
        "wind",
        "vision",
        "gap_fraction",
        "gaps",
        "walls",
    },
    "blocking": {"along", "offset"},
    "others": {"along", "offset"},
    "box": {"width", "height", "yaw_deg"},
    "pole": {"radius", "height"},
    "wind": {"gust_sigma"},
    "vision": {"pixel_sigma", "dropout"},
    "gaps": {"width"},
    "walls": {"offset", "thickness", "height"},
}


@dataclass(frozen=True)
class CampaignScene:
    """One random scene: its world description and the per-scene nuisances."""

    index: int
    seed: int
    spec: dict[str, Any]  # a scene description world_from_spec reads
    gust_sigma: float  # m/s
    pixel_sigma: float  # px
    dropout: float  # fraction

    def world(self, textures: bool = False) -> SyntheticWorld:
        """The scene's world; ``textures`` only for rendered vision (flat grey faces otherwise)."""
        return world_from_spec(self.spec, source=f"campaign scene {self.index}", textures=textures)


def distribution_file(name_or_path: str | os.PathLike[str]) -> Path:
    p = Path(name_or_path)
    if p.suffix == ".toml":
        if not p.is_file():
            raise DatasetError(f"distribution file not found: {p}")
        return p
    candidate = Path(str(resources.files("quadavoid.datasets") / "distributions" / f"{p}.toml"))
    if not candidate.is_file():
        shipped = sorted(
            f.name[: -len(".toml")]
            for f in (resources.files("quadavoid.datasets") / "distributions").iterdir()
            if f.name.endswith(".toml")
        )
        raise DatasetError(
            f"unknown distribution {str(p)!r}; give a .toml file or one of {', '.join(shipped)}"
        )
    return candidate


def load_distribution(name_or_path: str | os.PathLike[str] = "default") -> dict[str, Any]:
    """Read and check a distribution file: unknown keys and malformed ranges are errors."""
    path = distribution_file(name_or_path)
    try:
        dist = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise DatasetError(f"cannot read distribution {path}: {exc}") from exc
    for table, allowed in _KEYS.items():
        section = dist if table == "" else dist.get(table, {})
        unknown = set(section) - allowed
        if unknown:
            where = f"[{table}]" if table else "top level"
            raise DatasetError(
                f"{path} {where}: unknown key(s) {', '.join(sorted(unknown))}; "
                f"allowed: {', '.join(sorted(allowed))}"
            )
        if table:
            for key, value in section.items():
                lo, hi = _range(f"{path} [{table}] {key}", value)
                low_bound, high_bound = _BOUNDS.get((table, key), (-np.inf, np.inf))
                if (
                    lo < low_bound
                    or hi > high_bound
                    or (low_bound == 0 and key in _SIZES and lo <= 0)
                ):
                    raise DatasetError(
                        f"{path} [{table}] {key}: {value!r} leaves [{low_bound}, {high_bound}]"
                        + (" (sizes must be > 0)" if key in _SIZES else "")
                    )
    for key, (low_bound, high_bound) in _SCALARS.items():
        if key in dist:
            v = dist[key]
            ok = isinstance(v, int | float) and not isinstance(v, bool) and np.isfinite(v)
            if not ok or not low_bound <= v <= high_bound:
                raise DatasetError(
                    f"{path} {key}: must be a number in [{low_bound}, {high_bound}], got {v!r}"
                )
    if not isinstance(dist.get("base", "empty"), str):
        raise DatasetError(f"{path} base: must name a scene, got {dist['base']!r}")
    lo, hi = _range(f"{path} obstacles", dist.get("obstacles", [1, 3]))
    if lo < 1 or lo != int(lo) or hi != int(hi):
        raise DatasetError(f"{path} obstacles: need whole numbers ≥ 1, got {dist.get('obstacles')}")
    dist["_path"] = str(path)
    return dist


# What each [low, high] range may span, and the top-level numbers: a probability stays in
# [0, 1], a fraction of the way A → D too, a noise level or a size is not negative.
_BOUNDS = {
    ("blocking", "along"): (0.0, 1.0),
    ("others", "along"): (0.0, 1.0),
    ("box", "width"): (0.0, np.inf),
    ("box", "height"): (0.0, np.inf),
    ("pole", "radius"): (0.0, np.inf),
    ("pole", "height"): (0.0, np.inf),
    ("wind", "gust_sigma"): (0.0, np.inf),
    ("vision", "pixel_sigma"): (0.0, np.inf),
    ("vision", "dropout"): (0.0, 1.0),
    ("gaps", "width"): (0.0, np.inf),
    ("walls", "offset"): (0.0, np.inf),
    ("walls", "thickness"): (0.0, np.inf),
    ("walls", "height"): (0.0, np.inf),
}
_SIZES = {"width", "height", "radius", "thickness", "offset"}
_SCALARS = {"pole_fraction": (0.0, 1.0), "clear_ends_m": (0.0, np.inf), "gap_fraction": (0.0, 1.0)}


def _range(where: str, value: Any) -> tuple[float, float]:
    if (
        not isinstance(value, list)
        or len(value) != 2
        or not all(isinstance(v, int | float) and np.isfinite(v) for v in value)
        or value[0] > value[1]
    ):
        raise DatasetError(f"{where}: expected [low, high] with low ≤ high, got {value!r}")
    return float(value[0]), float(value[1])


def _u(rng: np.random.Generator, dist: dict[str, Any], table: str, key: str) -> float:
    lo, hi = dist[table][key]
    return float(rng.uniform(lo, hi))


def draw_scenes(
    count: int, seed: int = 0, distribution: str | os.PathLike[str] = "default"
) -> list[CampaignScene]:
    """``count`` random scenes; scene ``i`` depends only on ``seed`` and ``i``."""
    if count < 1:
        raise DatasetError(f"need at least one scene, got {count}")
    draw = scene_drawer(seed, distribution)
    return [draw(i) for i in range(count)]


def scene_drawer(
    seed: int = 0, distribution: str | os.PathLike[str] = "default"
) -> Callable[[int], CampaignScene]:
    """``draw(i)``: scene ``i`` of the campaign ``seed``, drawn on demand (the same scene
    :func:`draw_scenes` returns at index ``i``). The distribution is read and checked here,
    once."""
    dist = load_distribution(distribution)
    base = load_world(scene_file(dist.get("base", "empty")), textures=False)
    return functools.partial(_draw, dist, base, seed)


def _draw(dist: dict[str, Any], base: SyntheticWorld, seed: int, index: int) -> CampaignScene:
    rng = np.random.default_rng([seed, index])
    a, d = base.path.start, base.path.goal
    along_dir = (d - a)[:2] / np.linalg.norm((d - a)[:2])
    left = np.array([-along_dir[1], along_dir[0]])
    line = a + np.linspace(0.0, 1.0, 400)[:, None] * (d - a)
    lo, hi = (int(v) for v in dist.get("obstacles", [1, 3]))
    line_yaw = float(np.arctan2(along_dir[1], along_dir[0]))
    for _attempt in range(100):
        spec = copy.deepcopy(base.spec)
        spec["seed"] = int(rng.integers(1 << 31))
        spec["name"] = f"campaign-{seed}-{index}"
        spec["box"], spec["pole"] = [], []
        placed: list[tuple[float, float, float]] = []  # (fraction along, offset, half-width across)
        n = int(rng.integers(lo, hi + 1))
        for k in range(n):
            table = "blocking" if k == 0 else "others"
            s = _u(rng, dist, table, "along")
            offset = _u(rng, dist, table, "offset")
            pole = rng.random() < float(dist.get("pole_fraction", 0.3))
            if pole:
                r = _u(rng, dist, "pole", "radius")
                half = r
            else:
                w = _u(rng, dist, "box", "width")
                h = _u(rng, dist, "box", "height")
                yaw_deg = _u(rng, dist, "box", "yaw_deg")
                rel = np.deg2rad(yaw_deg) - line_yaw  # the square's turn against the line
                half = w / 2 * (abs(np.cos(rel)) + abs(np.sin(rel)))  # its half-extent across
            if k == 0:  # must block the line
                lim = 0.8 * r if pole else 0.4 * w
                offset = float(np.clip(offset, -lim, lim))
            elif "gaps" in dist and rng.random() < float(dist.get("gap_fraction", 0.0)):
                # Beside an earlier obstacle's station, with a gap across the line to the
                # outermost obstacle there on a random side.
                s = placed[int(rng.integers(len(placed)))][0]
                gap = _u(rng, dist, "gaps", "width")
                row = [(o, h) for t, o, h in placed if t == s]
                if rng.random() < 0.5:
                    offset = max(o + h for o, h in row) + gap + half
                else:
                    offset = min(o - h for o, h in row) - gap - half
            placed.append((s, offset, half))
            xy = a[:2] + s * (d - a)[:2] + offset * left
            if pole:
                spec["pole"].append(
                    {
                        "name": f"pole{k}",
                        "center": xy.tolist(),
                        "radius": r,
                        "height": _u(rng, dist, "pole", "height"),
                    }
                )
            else:
                spec["box"].append(
                    {
                        "name": f"box{k}",
                        "center": [*xy.tolist(), h / 2],
                        "size": [w, w, h],
                        "yaw_deg": yaw_deg,
                    }
                )
        world = world_from_spec(spec, textures=False)
        ends = world.clearance(np.array([a, d]))
        if "walls" in dist:
            spec["box"] += _walls(rng, dist, a, d, left, line_yaw)
        if world.clearance(line).min() < 0.3 and ends.min() > float(dist.get("clear_ends_m", 2.0)):
            break
    else:  # pragma: no cover - the shipped ranges always succeed within a few draws
        raise DatasetError(f"could not draw campaign scene {index} from {dist['_path']}")
    return CampaignScene(
        index=index,
        seed=int(rng.integers(1 << 31)),
        spec=spec,
        gust_sigma=_u(rng, dist, "wind", "gust_sigma"),
        pixel_sigma=_u(rng, dist, "vision", "pixel_sigma"),
        dropout=_u(rng, dist, "vision", "dropout"),
    )


def _walls(
    rng: np.random.Generator,
    dist: dict[str, Any],
    a: np.ndarray,
    d: np.ndarray,
    left: np.ndarray,
    line_yaw: float,
) -> list[dict[str, Any]]:
    """Two side walls parallel to A → D, their inner faces ``offset`` from the line, running
    4 m past both ends (the corridor of Fig. 10). Not counted by ``clear_ends_m``: they run
    beside A and D, not across them."""
    length = float(np.linalg.norm((d - a)[:2])) + 8.0
    mid = (a[:2] + d[:2]) / 2
    out = []
    for side, sign in (("left", 1.0), ("right", -1.0)):
        offset = _u(rng, dist, "walls", "offset")
        thick = _u(rng, dist, "walls", "thickness")
        h = _u(rng, dist, "walls", "height")
        xy = mid + sign * (offset + thick / 2) * left
        out.append(
            {
                "name": f"wall-{side}",
                "center": [*xy.tolist(), h / 2],
                "size": [length, thick, h],
                "yaw_deg": float(np.degrees(line_yaw)),
            }
        )
    return out
