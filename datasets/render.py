"""Rendering textured worlds with the real camera model: per-face homographies and a z-buffer.

Each planar face is drawn by warping its texture with the homography that the pinhole camera
induces on its plane (``cv2.warpPerspective`` over the face's bounding box only), masked by the
face's polygon after clipping at the near plane, and kept where its depth beats the z-buffer.
Depth on a plane is cheap to get exactly: the inverse depth of a plane seen by a pinhole camera
is an affine function of the pixel, so it costs one multiply-add per pixel.

Lens distortion is applied last: the ideal pinhole image is rendered on a canvas large enough
to cover the distorted field of view, then resampled once through the precomputed map
``ideal_pixel(distorted_pixel)``. The maps depend only on the camera, so a :class:`Renderer` is
built once per camera and reused for every frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from quadavoid import checks
from quadavoid.cache import cached_arrays, code_fingerprint
from quadavoid.calib import Camera
from quadavoid.datasets.world import World
from quadavoid.errors import OptionsError
from quadavoid.frames import invert_pose

NEAR_M = 0.05  # near clipping plane: faces closer than 5 cm to the lens are cut
_BAND_ROWS = 64  # a face's texture is warped in bands of this many canvas rows


@dataclass(frozen=True)
class RenderOptions:
    noise_sigma: float = 1.5  # additive Gaussian pixel noise, grey levels (0 = none)
    blur_sigma: float = 0.0  # Gaussian blur before noise, pixels (0 = none)
    background: int = 0  # grey level where no face is seen
    # Resample the true depth and the obstacle index to the distorted image too (each costs a
    # full-image remap); False leaves Rendering.depth / .obstacle None. The z-buffer that
    # decides what is seen is kept either way (Rendering.depth_at reads it at given pixels).
    depth: bool = True
    obstacle: bool = True

    def __post_init__(self) -> None:
        checks.boolean(self, "depth")
        checks.boolean(self, "obstacle")
        checks.non_negative(self, "noise_sigma")
        checks.non_negative(self, "blur_sigma")
        checks.integer(self, "background", minimum=0)
        if self.background > 255:
            raise OptionsError(
                "background", f"must be a grey level in [0, 255], got {self.background}"
            )


@dataclass(frozen=True)
class Rendering:
    image: np.ndarray  # (H, W) uint8
    # (H, W) float32, metres along the optical axis; inf where nothing is seen (None: not asked)
    depth: np.ndarray | None
    # (H, W) int16, index of the obstacle seen, −1 for walls and background (None: not asked)
    obstacle: np.ndarray | None
    # The z-buffer (inverse depth on the ideal canvas) and the maps from image to canvas pixels,
    # kept when ``depth`` was not resampled, for :meth:`depth_at`.
    inv_depth_canvas: np.ndarray | None = field(default=None, repr=False)
    canvas_maps: tuple[np.ndarray, np.ndarray] | None = field(default=None, repr=False)

    def depth_at(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """The true depth (M,) float32 at the integer pixels (column ``u``, row ``v``) (M,):
        ``depth[v, u]``, resampled at those pixels alone when the full map was not asked for."""
        if self.depth is not None:
            return self.depth[v, u]
        if self.inv_depth_canvas is None:
            raise ValueError("this rendering kept no depth")
        inv = self.inv_depth_canvas
        if self.canvas_maps is None:
            inv = inv[v, u]
        else:
            mx, my = (m[v, u].reshape(-1, 1) for m in self.canvas_maps)
            inv = cv2.remap(inv, mx, my, cv2.INTER_LINEAR, borderValue=0).reshape(-1)
        with np.errstate(divide="ignore"):
            return np.where(inv > 0, 1.0 / inv, np.inf).astype(np.float32)


class Renderer:
    """Renders one world through one camera. Build once; call :meth:`render` per pose."""

    def __init__(self, world: World, camera: Camera | None = None):
        self.world = world
        self.camera = camera or world.camera
        cam = self.camera
        if cam.has_distortion:
            m = _canvas_maps(cam)
            self._offset = m["offset"]  # shift of the canvas origin
            self._canvas = (int(m["canvas"][0]), int(m["canvas"][1]))
            self._map_x, self._map_y = m["map_x"], m["map_y"]
        else:
            self._offset = np.zeros(2)
            self._canvas = (cam.width, cam.height)
            self._map_x = self._map_y = None
        # Pixel noise is drawn as a random window of one fixed field twice the image size: a
        # Gaussian draw per pixel per frame costs more than the rest of the rendering.
        field_rng = np.random.default_rng(0x5EED)
        self._noise = field_rng.standard_normal((2 * cam.height, 2 * cam.width), dtype=np.float32)
        K = cam.K.copy()
        K[0, 2] += self._offset[0]
        K[1, 2] += self._offset[1]
        self._K = K  # the canvas camera: same focal lengths, shifted principal point
        self._K_inv_T = np.linalg.inv(K).T
        # The faces do not move: what each draw needs from a quad is computed once.
        self._faces = [_Face.of(q) for q in world.quads]
        self._noise_scaled: tuple[float, np.ndarray] | None = None

    def render(
        self,
        T_world_from_cam: np.ndarray,
        options: RenderOptions | None = None,
        rng: np.random.Generator | None = None,
    ) -> Rendering:
        """Render the world seen by the camera at pose ``T_world_from_cam`` (4, 4)."""
        options = options or RenderOptions()
        T_cam_from_world = invert_pose(np.asarray(T_world_from_cam, dtype=np.float64))
        R, t = T_cam_from_world[:3, :3], T_cam_from_world[:3, 3]
        centre = np.asarray(T_world_from_cam)[:3, 3]
        W, H = self._canvas
        image = np.full((H, W), options.background, np.uint8)
        inv_depth = np.zeros((H, W), np.float32)  # 0 = infinitely far
        obstacle = np.full((H, W), -1, np.int16) if options.obstacle else None
        K = self._K
        for f in self._faces:
            if f.one_sided and np.dot(f.normal, centre - f.origin) <= 0:
                continue  # back face
            corners_cam = f.corners @ R.T + t  # (4, 3)
            poly = _clip_near(corners_cam, NEAR_M)
            if len(poly) < 3:
                continue
            uv = poly[:, :2] / poly[:, 2:3] * [K[0, 0], K[1, 1]] + K[:2, 2]
            x0, y0 = np.maximum(np.floor(uv.min(axis=0)).astype(int), 0)
            x1, y1 = np.minimum(np.ceil(uv.max(axis=0)).astype(int) + 1, [W, H])
            if x1 <= x0 or y1 <= y0:
                continue
            # Inverse depth on the plane n·X = c (camera frame): 1/z = n·K⁻¹[u v 1]ᵀ / c.
            n = R @ f.normal
            c = float(n @ corners_cam[0])
            if abs(c) < 1e-12:
                continue  # seen edge-on
            bw, bh = x1 - x0, y1 - y0
            # Where the face wins the depth test: inside its polygon and nearer than what is
            # drawn (255 there, 0 elsewhere).
            win = np.zeros((bh, bw), np.uint8)
            pts = np.round((uv - [x0, y0]) * 16).astype(np.int32)  # 4 bits of sub-pixel precision
            cv2.fillConvexPoly(win, pts, 255, lineType=cv2.LINE_8, shift=4)
            g = self._K_inv_T @ n / c  # 1/z = g·[u, v, 1]
            cols = np.arange(x0, x1, dtype=np.float32) * np.float32(g[0])
            rows = np.arange(y0, y1, dtype=np.float32) * np.float32(g[1]) + np.float32(g[2])
            iz = rows[:, None] + cols[None, :]
            region = inv_depth[y0:y1, x0:x1]
            cv2.bitwise_and(win, cv2.compare(iz, region, cv2.CMP_GT), dst=win)
            # Texture pixel (a, b) -> world origin + (a+½)/w·u + (b+½)/h·v -> canvas pixel,
            # warped band by band over the box of the pixels the face wins in the band only
            # (a face seen at a slant fills a fraction of its box; an occluded one, none).
            KA = K @ np.column_stack([R @ f.u_px, R @ f.v_px, R @ f.first_px + t])
            for b0 in range(0, bh, _BAND_ROWS):
                band = win[b0 : b0 + _BAND_ROWS]
                bx, by, ww, wh = cv2.boundingRect(band)
                if ww == 0:
                    continue
                ox, oy = x0 + bx, y0 + b0 + by
                shift = np.array([[1.0, 0, -ox], [0, 1.0, -oy], [0, 0, 1.0]])
                tex = cv2.warpPerspective(
                    f.texture,
                    shift @ KA,
                    (ww, wh),
                    flags=cv2.INTER_LINEAR,
                    borderMode=cv2.BORDER_REPLICATE,
                )
                cv2.copyTo(tex, band[by : by + wh, bx : bx + ww], image[oy : oy + wh, ox : ox + ww])
            cv2.copyTo(iz, win, region)
            if obstacle is not None:
                np.copyto(obstacle[y0:y1, x0:x1], np.int16(f.obstacle), where=win > 0)

        depth = None
        canvas_inv_depth = None if options.depth else inv_depth
        if self._map_x is not None:
            image = cv2.remap(
                image, self._map_x, self._map_y, cv2.INTER_LINEAR, borderValue=options.background
            )
            # Inverse depth is affine in the ideal pixel within a face, so bilinear resampling
            # keeps it exact inside faces; only pixels on a silhouette mix two faces.
            if options.depth:
                inv_depth = cv2.remap(
                    inv_depth, self._map_x, self._map_y, cv2.INTER_LINEAR, borderValue=0
                )
            if obstacle is not None:
                obstacle = cv2.remap(
                    obstacle, self._map_x, self._map_y, cv2.INTER_NEAREST, borderValue=-1
                )
        if options.depth:
            with np.errstate(divide="ignore"):
                depth = np.where(inv_depth > 0, 1.0 / inv_depth, np.inf).astype(np.float32)
        if options.blur_sigma > 0:
            image = cv2.GaussianBlur(image, (0, 0), options.blur_sigma)
        if options.noise_sigma > 0:
            rng = np.random.default_rng(0) if rng is None else rng
            h, w = image.shape
            dy, dx = rng.integers(0, h), rng.integers(0, w)
            noise = self._noise_field(options.noise_sigma)[dy : dy + h, dx : dx + w]
            image = cv2.add(image, noise, dtype=cv2.CV_8U)  # rounds and saturates to [0, 255]
        maps = None if self._map_x is None else (self._map_x, self._map_y)
        return Rendering(image, depth, obstacle, canvas_inv_depth, maps)

    def _noise_field(self, sigma: float) -> np.ndarray:
        """The fixed noise field scaled to ``sigma`` (kept for the last sigma asked)."""
        if self._noise_scaled is None or self._noise_scaled[0] != sigma:
            self._noise_scaled = (sigma, self._noise * np.float32(sigma))
        return self._noise_scaled[1]


def _canvas_maps(cam: Camera) -> dict[str, np.ndarray]:
    """The ideal canvas of a distorted camera: ``map_x``, ``map_y`` (H, W) float32, where every
    distorted pixel's ray lands on the canvas; ``offset`` (2,), the canvas origin's shift;
    ``canvas`` (2,), its (width, height). Kept in the on-disk cache (a quarter of a second to
    compute for 640×480), keyed on the camera and this code."""

    def compute() -> dict[str, np.ndarray]:
        # Where every distorted pixel's ray lands on the ideal image plane of the same K.
        v, u = np.mgrid[0 : cam.height, 0 : cam.width].astype(np.float64)
        ideal = cam.undistort_pixels(np.column_stack([u.ravel(), v.ravel()]))
        lo = np.floor(ideal.min(axis=0)) - 1
        hi = np.ceil(ideal.max(axis=0)) + 1
        maps = (ideal - lo).astype(np.float32)
        return {
            "map_x": maps[:, 0].reshape(cam.height, cam.width),
            "map_y": maps[:, 1].reshape(cam.height, cam.width),
            "offset": -lo,
            "canvas": np.array([int(hi[0] - lo[0]) + 1, int(hi[1] - lo[1]) + 1]),
        }

    key = {
        "K": cam.K.tolist(),
        "dist": np.asarray(cam.dist, dtype=np.float64).tolist(),
        "size": [cam.width, cam.height],
        "code": _MAPS_CODE,
    }
    m = cached_arrays("canvas-maps", key, compute)
    shape = (cam.height, cam.width)
    if any(m.get(k) is None or m[k].shape != shape for k in ("map_x", "map_y")) or any(
        m.get(k) is None or m[k].shape != (2,) for k in ("offset", "canvas")
    ):
        m = compute()  # a foreign file under the key
    return m


@dataclass(frozen=True, eq=False)
class _Face:
    """What drawing one quad needs, in world coordinates, computed once per renderer."""

    texture: np.ndarray  # (th, tw) uint8
    corners: np.ndarray  # (4, 3)
    normal: np.ndarray  # (3,)
    origin: np.ndarray  # (3,)
    u_px: np.ndarray  # (3,) one texture pixel along u
    v_px: np.ndarray  # (3,) one texture pixel along v
    first_px: np.ndarray  # (3,) the centre of texture pixel (0, 0)
    one_sided: bool
    obstacle: int

    @classmethod
    def of(cls, quad) -> _Face:
        th, tw = quad.texture.shape
        return cls(
            quad.texture,
            np.asarray(quad.corners, dtype=np.float64),
            np.asarray(quad.normal, dtype=np.float64),
            np.asarray(quad.origin, dtype=np.float64),
            quad.u / tw,
            quad.v / th,
            quad.origin + 0.5 * quad.u / tw + 0.5 * quad.v / th,
            bool(quad.one_sided),
            int(quad.obstacle),
        )


def _clip_near(poly: np.ndarray, near: float) -> np.ndarray:
    """Sutherland–Hodgman clip of a convex polygon (K, 3) to the half-space z ≥ near."""
    out = []
    k = len(poly)
    for i in range(k):
        p, q = poly[i], poly[(i + 1) % k]
        p_in, q_in = p[2] >= near, q[2] >= near
        if p_in:
            out.append(p)
        if p_in != q_in:
            s = (near - p[2]) / (q[2] - p[2])
            out.append(p + s * (q - p))
    return np.array(out).reshape(-1, 3)


def points_from_depth(
    depth: np.ndarray, camera: Camera, T_world_from_cam: np.ndarray, mask: np.ndarray | None = None
) -> np.ndarray:
    """World points (M, 3) of the pixels with finite depth (and ``mask`` true, if given).

    The exact inverse of the renderer: each distorted pixel's ray, scaled to its depth along z.
    """
    valid = np.isfinite(depth)
    if mask is not None:
        valid &= mask
    v, u = np.nonzero(valid)
    rays = camera.normalized_from_pixels(np.column_stack([u, v]).astype(np.float64))
    z = depth[v, u].astype(np.float64)[:, None]
    pts_cam = np.column_stack([rays, np.ones(len(rays))]) * z
    T = np.asarray(T_world_from_cam, dtype=np.float64)
    return pts_cam @ T[:3, :3].T + T[:3, 3]


_MAPS_CODE = code_fingerprint(_canvas_maps, Camera.undistort_pixels, Camera.normalized_from_pixels)
