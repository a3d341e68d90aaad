"""The project's one door to data: scenes, dataset readers, synthetic worlds, the registry.

``load_scene(path)`` reads KITTI odometry, Middlebury multi-view, Oxford VGG, EuRoC MAV, a
plain image folder with a camera, or the project's own normalized layout, and returns a
:class:`Scene` in the project's conventions (``T_world_from_cam`` poses, seconds, metres).
``load_world(name)`` builds a synthetic world from a scene file in ``datasets/scenes/`` and
``synthesize`` renders it into a normalized scene with exact ground truth; ``real_world(path,
(i, j))`` builds a world to fly through from the cloud reconstructed from a real pair. Both are a
:class:`World` (the protocol flights, vision and plots use); ``draw_scenes``
(:mod:`quadavoid.datasets.campaign`) draws the random worlds of a campaign.
"""

from quadavoid.datasets.layout import import_scene, verify_scene
from quadavoid.datasets.readers import READERS, decompose_projection, detect_format, load_scene
from quadavoid.datasets.real_world import CloudWorld, real_world
from quadavoid.datasets.registry import (
    REGISTRY,
    Archive,
    DatasetEntry,
    fetch,
    get_entry,
    with_mirror,
)
from quadavoid.datasets.render import Renderer, Rendering, RenderOptions, points_from_depth
from quadavoid.datasets.scene import DatasetError, Frame, ImuSamples, Scene
from quadavoid.datasets.synth import path_poses, synthesize
from quadavoid.datasets.video import VideoFrames, read_video
from quadavoid.datasets.world import (
    CameraPath,
    Obstacle,
    Quad,
    SurfacePoints,
    SyntheticWorld,
    World,
    builtin_scenes,
    load_world,
    world_from_spec,
)

__all__ = [
    "READERS",
    "REGISTRY",
    "Archive",
    "CameraPath",
    "CloudWorld",
    "DatasetEntry",
    "DatasetError",
    "Frame",
    "ImuSamples",
    "Obstacle",
    "Quad",
    "RenderOptions",
    "Renderer",
    "Rendering",
    "Scene",
    "SurfacePoints",
    "SyntheticWorld",
    "VideoFrames",
    "World",
    "builtin_scenes",
    "decompose_projection",
    "detect_format",
    "fetch",
    "get_entry",
    "import_scene",
    "load_scene",
    "load_world",
    "path_poses",
    "points_from_depth",
    "read_video",
    "real_world",
    "synthesize",
    "verify_scene",
    "with_mirror",
    "world_from_spec",
]
