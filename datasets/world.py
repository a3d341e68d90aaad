"""Declarative synthetic worlds: a corridor, boxes and poles, with seeded procedural textures.

A scene file (TOML, in ``datasets/scenes/``) declares the camera, the path the camera flies
and the geometry; :func:`load_world` turns it into a :class:`SyntheticWorld`: textured quads
(one per planar face) plus the true obstacle geometry that the collision checks and the ground
truth use. :class:`World` is the protocol that flights, vision and plots use of any world, this
one or a real scene's reconstructed cloud (:mod:`quadavoid.datasets.real_world`).

Frames: earth x, y horizontal, z up (DESIGN.md). A corridor is given by its 2-D centre line on
the floor, its width and height; a box by centre, size (along its own x, y, z) and yaw; a pole by
centre, radius and height (a prism of ``sides`` faces).
"""

from __future__ import annotations

import json
import os
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Protocol

import cv2
import numpy as np

from quadavoid.cache import cached_arrays, code_fingerprint
from quadavoid.calib import Camera
from quadavoid.datasets.scene import DatasetError

SCENES_PACKAGE = "quadavoid.datasets"
TEXTURE_PX_PER_M = 64.0  # ≥ 1 texel per pixel for faces farther than f/64 ≈ 6 m at f = 400 px
MAX_TEXTURE_PX = 2048


@dataclass(frozen=True)
class Quad:
    """A planar textured rectangle: ``origin + a·u + b·v`` for a, b in [0, 1]."""

    origin: np.ndarray  # (3,) world, metres
    u: np.ndarray  # (3,) first edge, metres
    v: np.ndarray  # (3,) second edge, metres
    texture: np.ndarray  # (H, W) uint8, spanning the whole quad
    obstacle: int  # index into SyntheticWorld.obstacles, or -1 for walls/floor/ceiling
    one_sided: bool  # cull when seen from behind (box faces); walls are seen from inside

    @property
    def normal(self) -> np.ndarray:
        n = np.cross(self.u, self.v)
        return n / np.linalg.norm(n)

    @property
    def corners(self) -> np.ndarray:
        o, u, v = self.origin, self.u, self.v
        return np.array([o, o + u, o + u + v, o + v])  # (4, 3)


@dataclass(frozen=True)
class Obstacle:
    """True geometry of one obstacle: a vertical prism over a convex footprint."""

    name: str
    kind: str  # "box" or "pole"
    footprint: np.ndarray  # (K, 2) convex polygon in the horizontal plane, counter-clockwise
    z_min: float
    z_max: float

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Euclidean distance (N,) from points (N, 3) to the solid prism (0 inside)."""
        return np.maximum(self.signed_distance(points), 0.0)

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """Distance (N,) from points (N, 3) to the prism's surface: positive outside, negative
        inside (minus the depth below the nearest face)."""
        from quadavoid.datasets._prism import prism_signed_distance

        pts = np.ascontiguousarray(np.atleast_2d(np.asarray(points, dtype=np.float64)))
        foot = np.ascontiguousarray(self.footprint, dtype=np.float64)
        return prism_signed_distance(pts, foot, float(self.z_min), float(self.z_max))

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "kind": self.kind,
            "footprint": self.footprint.tolist(),
            "z_min": self.z_min,
            "z_max": self.z_max,
        }


@dataclass(frozen=True)
class CameraPath:
    """The straight, level path a synthetic sequence is taken along (also the flight's A → D)."""

    start: np.ndarray  # (3,) A
    goal: np.ndarray  # (3,) D
    frames: int
    yaw: float  # body yaw, rad; the optical axis is 45° to its left (Eq. 6's mount)


@dataclass(frozen=True)
class SurfacePoints:
    """Points on a world's visible surfaces: what a camera could detect features on."""

    points: np.ndarray  # (M, 3) earth frame, metres
    normals: np.ndarray | None  # (M, 3) outward unit normals; None when unknown (a cloud)


class World(Protocol):
    """What the closed loop, vision and the plots know of a world, synthetic or real.

    Two implementations: :class:`SyntheticWorld` (prisms from a scene file, exact faces) and
    :class:`quadavoid.datasets.real_world.CloudWorld` (the points reconstructed from a real
    scene, the only geometry known there).
    """

    @property
    def name(self) -> str: ...

    @property
    def description(self) -> str: ...

    @property
    def path(self) -> CameraPath:
        """The mission: start A, goal D and the body yaw at A."""
        ...

    @property
    def camera(self) -> Camera: ...

    @property
    def obstacles(self) -> tuple[Obstacle, ...]:
        """True solid prisms (they also occlude); empty for a cloud world."""
        ...

    @property
    def quads(self) -> tuple[Quad, ...]:
        """Textured faces a renderer can draw; empty when the world cannot be rendered."""
        ...

    @property
    def cloud(self) -> np.ndarray:
        """(N, 3) the geometry as points where there are no faces (a real scene's
        reconstruction); (0, 3) for a world of prisms."""
        ...

    @property
    def has_geometry(self) -> bool:
        """Whether there is anything to hit."""
        ...

    @property
    def collision_model(self) -> str:
        """What :meth:`clearance` measures against, in words (for reports)."""
        ...

    def clearance(self, points: np.ndarray) -> np.ndarray:
        """Distance (N,) from points (N, 3) to the nearest geometry (inf when there is none)."""
        ...

    def surface_points(self, density: float, rng: np.random.Generator) -> SurfacePoints:
        """Feature points vision can see, ``density`` per m² of face where there are faces."""
        ...


@dataclass(frozen=True)
class SyntheticWorld:
    """A world built from a scene file: textured quads and the obstacles' exact prisms."""

    name: str
    description: str
    camera: Camera
    path: CameraPath
    quads: tuple[Quad, ...]
    obstacles: tuple[Obstacle, ...]
    source: str
    spec: dict[str, Any] = field(default_factory=dict)

    collision_model = "the obstacles' true faces"

    @property
    def cloud(self) -> np.ndarray:
        return np.zeros((0, 3))

    @property
    def has_geometry(self) -> bool:
        return bool(self.obstacles)

    def clearance(self, points: np.ndarray) -> np.ndarray:
        """Distance (N,) from points to the nearest obstacle (inf when there is none)."""
        pts = np.atleast_2d(points)
        if not self.obstacles:
            return np.full(len(pts), np.inf)
        return np.min([o.distance(pts) for o in self.obstacles], axis=0)

    def surface_points(self, density: float, rng: np.random.Generator) -> SurfacePoints:
        points, normals = surface_keypoints(self.obstacles, density, rng)
        return SurfacePoints(points, normals)


def surface_keypoints(
    obstacles: tuple[Obstacle, ...], density: float, rng: np.random.Generator
) -> tuple[np.ndarray, np.ndarray]:
    """Random feature points on the obstacles' side faces, ``density`` per m² (Poisson).

    Returns (points (M, 3), outward unit normals (M, 3)).
    """
    pts, normals = [], []
    for ob in obstacles:
        foot = ob.footprint
        h = ob.z_max - ob.z_min
        for k in range(len(foot)):
            a, b = foot[k], foot[(k + 1) % len(foot)]
            edge = b - a
            n = int(rng.poisson(density * np.linalg.norm(edge) * h))
            s, z = rng.random(n), ob.z_min + h * rng.random(n)
            xy = a + s[:, None] * edge
            pts.append(np.column_stack([xy, z]))
            normal = np.array([edge[1], -edge[0], 0.0]) / np.linalg.norm(edge)  # CCW: outward
            normals.append(np.broadcast_to(normal, (n, 3)))
    if not pts:
        return np.zeros((0, 3)), np.zeros((0, 3))
    return np.concatenate(pts), np.concatenate(normals)


# ------------------------------------------------------------------------------------------
# Textures
# ------------------------------------------------------------------------------------------


def procedural_texture(width: int, height: int, rng: np.random.Generator) -> np.ndarray:
    """A seeded texture that SIFT can grip at many scales: fractal noise plus random shapes.

    Octaves of value noise (random grids upsampled bicubically, amplitude halving per octave)
    give blob-like structure at every scale; filled circles, rectangles and lines at random
    positions and grey levels add the sharp, non-repeating corners that make keypoints distinct.
    """
    img = np.zeros((height, width), np.float32)
    amp, cell, total = 1.0, max(width, height) / 4.0, 0.0
    while cell >= 2.0:
        gw, gh = max(2, int(np.ceil(width / cell)) + 1), max(2, int(np.ceil(height / cell)) + 1)
        grid = rng.random((gh, gw), dtype=np.float32)
        # Along a side shorter than half a cell, the two samples span a whole cell and are
        # cropped to the face: a narrow face (a pole's facet, 10 px by 271) is a strip of the
        # same noise as a wide one, not two samples squeezed across it (which drew streaks
        # along its length, with no corner to track). Longer sides are as before (a squeeze
        # of less than 2x is within the octaves' own spread; wall and box textures unchanged).
        lattice = (
            width if width >= cell / 2 else round(cell),
            height if height >= cell / 2 else round(cell),
        )
        noise = cv2.resize(grid, lattice, interpolation=cv2.INTER_CUBIC)
        img += amp * noise[:height, :width]
        total += amp
        amp *= 0.6
        cell /= 2.0
    img = (img / total - 0.5) * 1.6 + 0.5
    canvas = np.clip(img * 255.0, 0, 255).astype(np.uint8)
    n_shapes = int(width * height / 900)
    for _ in range(n_shapes):
        kind = rng.integers(3)
        colour = int(rng.integers(0, 256))
        x, y = int(rng.integers(width)), int(rng.integers(height))
        size = int(rng.integers(3, 24))
        if kind == 0:
            cv2.circle(canvas, (x, y), size, colour, -1, cv2.LINE_AA)
        elif kind == 1:
            cv2.rectangle(canvas, (x, y), (x + size, y + int(rng.integers(3, 24))), colour, -1)
        else:
            x2, y2 = x + int(rng.integers(-30, 30)), y + int(rng.integers(-30, 30))
            cv2.line(canvas, (x, y), (x2, y2), colour, int(rng.integers(1, 4)), cv2.LINE_AA)
    return canvas


_TEXTURE_CODE = code_fingerprint(procedural_texture)


def _texture_for(u: np.ndarray, v: np.ndarray, rng: np.random.Generator | None) -> np.ndarray:
    if rng is None:  # a world that is never rendered (points/oracle vision): flat grey
        return np.full((8, 8), 128, np.uint8)
    lu, lv = float(np.linalg.norm(u)), float(np.linalg.norm(v))
    ppm = min(TEXTURE_PX_PER_M, MAX_TEXTURE_PX / max(lu, lv))
    return cached_texture(max(8, round(lu * ppm)), max(8, round(lv * ppm)), rng)


def cached_texture(width: int, height: int, rng: np.random.Generator) -> np.ndarray:
    """:func:`procedural_texture` through the on-disk cache (:mod:`quadavoid.cache`): the same
    texture, and ``rng`` left in the same state, as computing it (a texture is a pure function
    of its size and the generator's state)."""
    before = rng.bit_generator.state

    def compute() -> dict[str, np.ndarray]:
        texture = procedural_texture(width, height, rng)
        return {"texture": texture, "rng_after": np.array(json.dumps(rng.bit_generator.state))}

    key = {"width": width, "height": height, "rng": before, "code": _TEXTURE_CODE}
    arrays = cached_arrays("texture", key, compute)
    texture = arrays.get("texture")
    try:
        after = json.loads(str(arrays["rng_after"]))
        ok = texture is not None and texture.shape == (height, width) and texture.dtype == np.uint8
    except (KeyError, ValueError):
        ok = False
    if not ok:  # a foreign file under the key: compute from the state we were given
        rng.bit_generator.state = before
        return procedural_texture(width, height, rng)
    rng.bit_generator.state = after
    return texture


# ------------------------------------------------------------------------------------------
# Scene files
# ------------------------------------------------------------------------------------------

_TOP_KEYS = {"name", "description", "seed", "camera", "path", "corridor", "box", "pole"}
_KEYS = {
    "camera": {"width", "height", "fx", "fy", "cx", "cy", "dist"},
    "path": {"start", "goal", "frames", "yaw_deg"},
    "corridor": {"start", "end", "width", "height", "floor", "ceiling"},
    "box": {"name", "center", "size", "yaw_deg"},
    "pole": {"name", "center", "radius", "height", "sides"},
}


def builtin_scenes() -> list[str]:
    """Names of the scene files shipped in ``datasets/scenes/``."""
    folder = resources.files(SCENES_PACKAGE) / "scenes"
    return sorted(
        p.name.removesuffix(".toml") for p in folder.iterdir() if p.name.endswith(".toml")
    )


def scene_file(name_or_path: str | os.PathLike[str]) -> Path:
    """The path of a built-in scene by name, or the given path to a scene file."""
    p = Path(name_or_path)
    if p.suffix == ".toml":
        if not p.is_file():
            raise DatasetError(f"scene file not found: {p}")
        return p
    folder = resources.files(SCENES_PACKAGE) / "scenes"
    candidate = Path(str(folder / f"{name_or_path}.toml"))
    if not candidate.is_file():
        raise DatasetError(
            f"unknown scene {str(name_or_path)!r}; built-in scenes: {', '.join(builtin_scenes())} "
            "(or give a path to a .toml scene file)"
        )
    return candidate


def _check_keys(where: str, table: dict[str, Any], allowed: set[str]) -> None:
    unknown = set(table) - allowed
    if unknown:
        raise DatasetError(
            f"{where}: unknown key(s) {', '.join(sorted(unknown))}; "
            f"allowed: {', '.join(sorted(allowed))}"
        )


def _vec(where: str, value: Any, n: int) -> np.ndarray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise DatasetError(f"{where}: expected {n} finite numbers, got {value!r}")
    return arr


def _positive(where: str, value: Any) -> float:
    if not isinstance(value, int | float) or not np.isfinite(value) or value <= 0:
        raise DatasetError(f"{where}: expected a positive number, got {value!r}")
    return float(value)


def load_world(name_or_path: str | os.PathLike[str], textures: bool = True) -> SyntheticWorld:
    """Read a scene file (by built-in name or path) and build its (textured) world."""
    path = scene_file(name_or_path)
    try:
        spec = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise DatasetError(f"cannot read scene file {path}: {exc}") from exc
    return world_from_spec(spec, source=str(path), textures=textures)


def world_from_spec(
    spec: dict[str, Any], source: str = "<spec>", textures: bool = True
) -> SyntheticWorld:
    """Build a world from a parsed scene description (the TOML's tables).

    ``textures=False`` skips the procedural textures (flat grey faces): the geometry is the same,
    for worlds that are flown with points or oracle vision and never rendered.
    """
    _check_keys(source, spec, _TOP_KEYS)
    for key in ("camera", "path"):
        if key not in spec:
            raise DatasetError(f"{source}: missing [{key}] table")
        _check_keys(f"{source} [{key}]", spec[key], _KEYS[key])
    rng = np.random.default_rng(int(spec.get("seed", 0))) if textures else None

    c = spec["camera"]
    try:
        camera = Camera(
            np.array([[c["fx"], 0.0, c["cx"]], [0.0, c["fy"], c["cy"]], [0.0, 0.0, 1.0]]),
            np.asarray(c.get("dist", []), dtype=np.float64),
            int(c["width"]),
            int(c["height"]),
            name=str(spec.get("name", "synthetic")),
        )
    except KeyError as exc:
        raise DatasetError(f"{source} [camera]: missing {exc}") from exc
    p = spec["path"]
    try:
        path = CameraPath(
            _vec(f"{source} [path] start", p["start"], 3),
            _vec(f"{source} [path] goal", p["goal"], 3),
            int(p.get("frames", 30)),
            float(np.deg2rad(p.get("yaw_deg", 0.0))),
        )
    except KeyError as exc:
        raise DatasetError(f"{source} [path]: missing {exc}") from exc
    if path.frames < 2:
        raise DatasetError(f"{source} [path]: frames must be at least 2")

    quads: list[Quad] = []
    obstacles: list[Obstacle] = []
    for i, corridor in enumerate(spec.get("corridor", [])):
        where = f"{source} [[corridor]] {i}"
        _check_keys(where, corridor, _KEYS["corridor"])
        quads += _corridor_quads(where, corridor, rng)
    for kind in ("box", "pole"):
        for i, item in enumerate(spec.get(kind, [])):
            where = f"{source} [[{kind}]] {i}"
            _check_keys(where, item, _KEYS[kind])
            obstacle = _box(where, item) if kind == "box" else _pole(where, item)
            quads += _prism_quads(obstacle, len(obstacles), rng)
            obstacles.append(obstacle)
    _check_path(source, path, obstacles)
    return SyntheticWorld(
        name=str(spec.get("name", Path(source).stem)),
        description=str(spec.get("description", "")),
        camera=camera,
        path=path,
        quads=tuple(quads),
        obstacles=tuple(obstacles),
        source=source,
        spec=spec,
    )


def _check_path(source: str, path: CameraPath, obstacles: list[Obstacle]) -> None:
    """The path must lead somewhere, and neither end may lie inside an obstacle."""
    start, goal = np.asarray(path.start, float), np.asarray(path.goal, float)
    if np.linalg.norm(goal - start) < 1e-6:
        raise DatasetError(f"{source} [path]: start and goal coincide at {start.tolist()}")
    for end, point in (("start", start), ("goal", goal)):
        for ob in obstacles:
            if ob.signed_distance(point[None])[0] <= 0.0:
                raise DatasetError(
                    f"{source} [path] {end} {point.tolist()} lies inside an obstacle ({ob.name!r})"
                )


def _corridor_quads(where: str, c: dict[str, Any], rng: np.random.Generator | None) -> list[Quad]:
    a, b = _vec(f"{where} start", c["start"], 2), _vec(f"{where} end", c["end"], 2)
    width, height = (
        _positive(f"{where} width", c["width"]),
        _positive(f"{where} height", c["height"]),
    )
    along = np.append(b - a, 0.0)
    length = float(np.linalg.norm(along))
    if length == 0:
        raise DatasetError(f"{where}: start and end coincide")
    left = np.array([-along[1], along[0], 0.0]) / length * (width / 2)  # (3,) to the left
    up = np.array([0.0, 0.0, height])
    base = np.append(a, 0.0)
    quads = []
    if c.get("floor", True):
        quads.append(Quad(base - left, along, 2 * left, np.empty(0), -1, False))
    if c.get("ceiling", True):
        quads.append(Quad(base - left + up, 2 * left, along, np.empty(0), -1, False))
    quads.append(Quad(base + left, along, up, np.empty(0), -1, False))  # left wall
    quads.append(Quad(base - left, up, along, np.empty(0), -1, False))  # right wall
    quads.append(Quad(base - left + along, 2 * left, up, np.empty(0), -1, False))  # far end
    quads.append(Quad(base + left, -2 * left, up, np.empty(0), -1, False))  # near end
    return [Quad(q.origin, q.u, q.v, _texture_for(q.u, q.v, rng), -1, False) for q in quads]


def _box(where: str, item: dict[str, Any]) -> Obstacle:
    centre = _vec(f"{where} center", item["center"], 3)
    size = _vec(f"{where} size", item["size"], 3)
    if np.any(size <= 0):
        raise DatasetError(f"{where} size: must be positive")
    yaw = np.deg2rad(float(item.get("yaw_deg", 0.0)))
    c, s = np.cos(yaw), np.sin(yaw)
    half = size[:2] / 2
    local = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * half  # counter-clockwise
    foot = local @ np.array([[c, s], [-s, c]]) + centre[:2]
    return Obstacle(
        str(item.get("name", "box")), "box", foot, centre[2] - size[2] / 2, centre[2] + size[2] / 2
    )


def _pole(where: str, item: dict[str, Any]) -> Obstacle:
    centre = _vec(f"{where} center", item["center"], 2)
    r = _positive(f"{where} radius", item["radius"])
    h = _positive(f"{where} height", item["height"])
    sides = int(item.get("sides", 8))
    if sides < 3:
        raise DatasetError(f"{where} sides: need at least 3")
    ang = np.arange(sides) * 2 * np.pi / sides
    # The prism circumscribes the circle, so the true pole lies inside its faces.
    rc = r / np.cos(np.pi / sides)
    foot = centre + rc * np.column_stack([np.cos(ang), np.sin(ang)])
    return Obstacle(str(item.get("name", "pole")), "pole", foot, 0.0, h)


def _prism_quads(ob: Obstacle, index: int, rng: np.random.Generator | None) -> list[Quad]:
    quads = []
    h = np.array([0.0, 0.0, ob.z_max - ob.z_min])
    foot = ob.footprint
    for k in range(len(foot)):
        a, b = np.append(foot[k], ob.z_min), np.append(foot[(k + 1) % len(foot)], ob.z_min)
        u, v = b - a, h  # counter-clockwise footprint: u × v points outwards
        quads.append(Quad(a, u, v, _texture_for(u, v, rng), index, True))
    # Top face (bottom faces rest on the floor and are never seen).
    centre = foot.mean(axis=0)
    top = ob.z_max
    if len(foot) == 4:
        o = np.append(foot[0], top)
        u, v = np.append(foot[1], top) - o, np.append(foot[3], top) - o
        quads.append(Quad(o, u, v, _texture_for(u, v, rng), index, True))
    else:
        # A pole's top as a fan would need triangles; its square bound is close enough to look at
        # and is never used for collision (Obstacle.distance uses the true footprint).
        r = np.max(np.linalg.norm(foot - centre, axis=1))
        o = np.append(centre - r / np.sqrt(2), top)
        side = 2 * r / np.sqrt(2)
        u, v = np.array([side, 0, 0]), np.array([0, side, 0])
        quads.append(Quad(o, u, v, _texture_for(u, v, rng), index, True))
    return quads
