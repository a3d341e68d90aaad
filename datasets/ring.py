"""An object on a floor seen from a ring of cameras: hard two-view cases with exact ground truth.

The setting of a turntable sequence (Middlebury's templeRing): a small object, a camera circling
it at a fixed distance and height, every view looking at the object's centre. The surface can
be ``textured`` (the project's procedural texture), ``weak`` (the same at 30 % of the
contrast and blurred: few, poorly localised keypoints), ``flat`` (one grey level per face:
nothing but corners and silhouettes, on a weakly textured floor) or ``repetitive`` (one small
motif tiled over every face: descriptors that match the wrong copy). Angles between views
make the baselines wide: ``ring_poses(24)`` puts consecutive views 15° apart, so
(i, i + 2..4) are 30–60° apart.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from quadavoid.calib import Camera
from quadavoid.datasets.render import Renderer, RenderOptions
from quadavoid.datasets.world import Quad, procedural_texture
from quadavoid.frames import look_at

TEXTURES = ("textured", "weak", "flat", "repetitive")
RING_CAMERA = Camera(
    np.array([[700.0, 0.0, 319.5], [0.0, 700.0, 239.5], [0.0, 0.0, 1.0]]), np.zeros(0), 640, 480
)
PX_PER_M = 500  # texture resolution: ≥ 1 texel per pixel at the ring's 1.6 m
WEAK_CONTRAST = 0.3  # "weak": the procedural texture's contrast scaled by this
WEAK_BLUR_PX = 1.2  # and blurred by this σ, texels


@dataclass(frozen=True)
class RingWorld:
    """What :class:`quadavoid.datasets.render.Renderer` needs: a camera and textured quads."""

    camera: Camera
    quads: tuple[Quad, ...]
    texture: str


def _motif_tile(rng: np.random.Generator) -> np.ndarray:
    """A 24 px tile with a few sharp shapes: tiled, every copy has the same descriptor."""
    tile = np.full((24, 24), 110, np.uint8)
    cv2.circle(tile, (7, 8), 4, 230, -1, cv2.LINE_AA)
    cv2.rectangle(tile, (13, 13), (20, 19), 20, -1)
    cv2.line(tile, (2, 20), (10, 15), int(rng.integers(180, 256)), 2, cv2.LINE_AA)
    return tile


def _texture(kind: str, w: int, h: int, rng: np.random.Generator, shade: int) -> np.ndarray:
    if kind == "flat":
        return np.full((8, 8), shade, np.uint8)
    if kind == "repetitive":
        tile = _motif_tile(np.random.default_rng(7))  # the same motif on every face
        reps = (h // tile.shape[0] + 1, w // tile.shape[1] + 1)
        return np.tile(tile, reps)[:h, :w].copy()
    tex = procedural_texture(w, h, rng)
    if kind == "weak":
        low = (tex.astype(np.float32) - 128.0) * WEAK_CONTRAST + shade
        tex = cv2.GaussianBlur(np.clip(low, 0, 255).astype(np.uint8), (0, 0), WEAK_BLUR_PX)
    return tex


def _box_quads(
    centre: tuple[float, float, float],
    size: tuple[float, float, float],
    kind: str,
    rng: np.random.Generator,
    index: int,
) -> list[Quad]:
    """The five visible faces (four sides and the top) of an axis-aligned box, outward."""
    c = np.asarray(centre, dtype=np.float64)
    sx, sy, sz = size
    lo = c - [sx / 2, sy / 2, 0.0]
    ex, ey, ez = np.array([sx, 0, 0.0]), np.array([0, sy, 0.0]), np.array([0, 0, sz])
    faces = [
        (lo, ex, ez),  # y = lo: normal −y (u × v = ex × ez = −y)
        (lo + ex, ey, ez),  # x = hi: +x
        (lo + ex + ey, -ex, ez),  # y = hi: +y
        (lo + ey, -ey, ez),  # x = lo: −x
        (lo + ez, ex, ey),  # top: +z
    ]
    quads = []
    for k, (o, u, v) in enumerate(faces):
        w = max(8, round(np.linalg.norm(u) * PX_PER_M))
        h = max(8, round(np.linalg.norm(v) * PX_PER_M))
        shade = 60 + 35 * ((k + 2 * index) % 5)  # flat faces differ from their neighbours
        quads.append(Quad(o, u, v, _texture(kind, w, h, rng, shade), index, True))
    return quads


def ring_world(texture: str = "textured", seed: int = 0) -> RingWorld:
    """A 0.5 × 0.4 × 0.45 m box with a smaller one on top, on a 3 × 3 m floor of the same kind
    (weakly textured under a ``flat`` object: an untextured object on a table)."""
    if texture not in TEXTURES:
        raise ValueError(f"texture must be one of {', '.join(TEXTURES)}, got {texture!r}")
    rng = np.random.default_rng(seed)
    quads = _box_quads((0.0, 0.0, 0.0), (0.5, 0.4, 0.45), texture, rng, 0)
    quads += _box_quads((0.08, -0.05, 0.45), (0.22, 0.18, 0.25), texture, rng, 1)
    floor_px = 1200
    floor = Quad(
        np.array([-1.5, -1.5, 0.0]),
        np.array([3.0, 0.0, 0.0]),
        np.array([0.0, 3.0, 0.0]),
        _texture("weak" if texture == "flat" else texture, floor_px, floor_px, rng, 150),
        -1,
        False,
    )
    return RingWorld(RING_CAMERA, (*quads, floor), texture)


def ring_poses(
    views: int, radius_m: float = 1.6, height_m: float = 1.0, start_deg: float = 0.0
) -> np.ndarray:
    """(views, 4, 4) ``T_world_from_cam`` evenly around the object, all aimed at its centre."""
    target = np.array([0.0, 0.0, 0.35])
    out = []
    for a in np.radians(start_deg + 360.0 * np.arange(views) / views):
        centre = np.array([radius_m * np.cos(a), radius_m * np.sin(a), height_m])
        out.append(look_at(centre, target))
    return np.array(out)


def render_views(
    world: RingWorld, poses: np.ndarray, noise_sigma: float = 1.5, seed: int = 0
) -> list[np.ndarray]:
    """The world seen from each pose: (H, W) uint8 images with ``noise_sigma`` grey-level noise."""
    renderer = Renderer(world, world.camera)  # type: ignore[arg-type]
    rng = np.random.default_rng(seed)
    opts = RenderOptions(noise_sigma=noise_sigma)
    return [renderer.render(T, opts, rng).image for T in poses]
