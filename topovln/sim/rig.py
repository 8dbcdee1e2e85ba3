"""A 360 degree RGB-D(-semantic) panorama from a ring of perspective cameras.

``n_cameras`` cameras share one mount entity that is moved to the agent's position and never
rotated, so the panorama has a fixed global orientation (the agent's heading plays no part).
Camera ``k`` looks at world yaw ``k * 360 / n_cameras`` degrees. Their images are stitched into
an equirectangular panorama with maps computed once and applied with ``cv2.remap`` (linear for
RGB, nearest for depth and segmentation, which must not blend across object edges).

Panorama conventions (see :mod:`topovln.world.geometry`): column ``c`` of a ``W``-wide panorama
looks at world yaw ``-c * 2 pi / W`` (column 0 faces +x, columns run clockwise); row 0 is the top,
rows span elevations ``+vfov/2`` (top edge) to ``-vfov/2`` (bottom edge), row centres at
``vfov/2 - (r + 0.5) * vfov / H``. Depth is the Euclidean range in metres from the camera centre
to the surface along each panorama ray (what a 360 degree depth sensor measures, not the
perspective z-depth); pixels where nothing lies within ``far`` read ``far``.

Rendering uses SAPIEN's "minimal" camera shader, about three times faster than the default one on
a CPU (lavapipe): 8-bit colour and one integer target holding camera-space position in
millimetres and the entity's ``per_scene_id``. We read that target as int32 (int16 would overflow
for points beyond 32.7 m, which a wide camera's corner rays reach within a 12 m far plane; the
wider format costs no measurable time). The shader and picture formats are process-wide SAPIEN
settings, set here before any camera exists.

Each camera is given a 1 x 1 texture as its ``BRDFLUT``: the minimal shader declares that sampler
but never reads it, and without one SAPIEN's renderer computes its default BRDF lookup table
with a compute shader at a process's first picture, which on lavapipe costs about 20 CPU seconds
(measured: a one-box scene's first picture 15 s wall, 0.04 s with the texture; same pixels).
Every env worker, collector worker and CLI process paid it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
import sapien

from topovln.sim.scene import HouseScene
from topovln.world.geometry import N_SECTORS, column_yaw, row_elevation

_MM = 1e-3
_MAX_FAR = 100.0
_SEAM_MARGIN_PX = 1.0  # spare camera pixels beyond the seams so bilinear taps stay in one image


@dataclass(frozen=True)
class PanoramaConfig:
    """Panorama size and camera rig.

    height: panorama rows (>= 2).
    width: panorama columns, divisible by 24 so each 15 degree sector has whole columns.
    n_cameras: perspective cameras around the ring (3..12); each covers 360 / n_cameras degrees.
    camera_height: camera centre above the floor, metres.
    vertical_fov_deg: elevation span of the rows, degrees in (0, 150]; 90 spans -45..+45.
    semantic: also return the per-pixel semantic id channel.
    near: near clip plane, metres (> 0).
    far: far clip and the depth of pixels where nothing was hit, metres (near < far <= 100).
    """

    height: int = 64
    width: int = 192
    n_cameras: int = 4
    camera_height: float = 1.25
    vertical_fov_deg: float = 90.0
    semantic: bool = False
    near: float = 0.05
    far: float = 15.0

    def __post_init__(self) -> None:
        def bad(name: str, allowed: str) -> ValueError:
            return ValueError(f"PanoramaConfig.{name}={getattr(self, name)!r}: expected {allowed}")

        if not (isinstance(self.height, int) and self.height >= 2):
            raise bad("height", "an int >= 2")
        if not (isinstance(self.width, int) and self.width > 0 and self.width % N_SECTORS == 0):
            raise bad("width", f"a positive int divisible by {N_SECTORS}")
        if not (isinstance(self.n_cameras, int) and 3 <= self.n_cameras <= 12):
            raise bad("n_cameras", "an int in 3..12")
        if not self.camera_height > 0:
            raise bad("camera_height", "> 0 metres")
        if not 0 < self.vertical_fov_deg <= 150:
            raise bad("vertical_fov_deg", "degrees in (0, 150]")
        if not self.near > 0:
            raise bad("near", "> 0 metres")
        if not self.near < self.far <= _MAX_FAR:
            raise bad("far", f"metres in (near={self.near}, {_MAX_FAR}]")

    @classmethod
    def preset(cls, name: str, **overrides: object) -> PanoramaConfig:
        """Named sizes: "cpu" (64 x 192, fast on a CPU renderer) or "paper" (144 x 576, square
        pixels, 24 columns per sector); ``overrides`` replace any field."""
        presets = {"cpu": {}, "paper": {"height": 144, "width": 576}}
        if name not in presets:
            raise ValueError(f"PanoramaConfig preset {name!r} is not one of {sorted(presets)}")
        return cls(**{**presets[name], **overrides})


@dataclass(frozen=True)
class Panorama:
    """One observation: ``rgb`` uint8 [H, W, 3], ``depth`` float32 metres [H, W, 1] (Euclidean
    range), ``semantic`` int16 [H, W] (see :mod:`topovln.world.house` ids) or None."""

    rgb: np.ndarray
    depth: np.ndarray
    semantic: np.ndarray | None = None


@dataclass(frozen=True)
class CameraLayout:
    """Per-camera intrinsics and the equirectangular resampling map.

    Camera images sit side by side in a mosaic of ``n_cameras * width`` columns; ``map_x`` and
    ``map_y`` (float32 [H, W]) give, for every panorama pixel, the mosaic coordinate (pixel
    centres at integers) its ray hits.
    """

    width: int
    height: int
    fx: float
    fy: float
    yaws: tuple[float, ...]
    map_x: np.ndarray
    map_y: np.ndarray


def camera_layout(config: PanoramaConfig) -> CameraLayout:
    """Camera sizes and the panorama-to-mosaic map for ``config``.

    Each camera samples the panorama's angular resolution at its image centre (``fx`` pixels per
    radian horizontally, ``fy`` vertically), is wide enough to reach its seams and tall enough to
    cover the top and bottom rows at the seams, where a perspective camera sees the least
    elevation (tan(vfov/2) / cos(180 deg / n_cameras)).
    """
    n, big_h, big_w = config.n_cameras, config.height, config.width
    vfov = math.radians(config.vertical_fov_deg)
    half_sector = math.pi / n
    fx = big_w / (2 * math.pi)
    fy = big_h / vfov
    w = 2 * math.ceil(fx * math.tan(half_sector) + _SEAM_MARGIN_PX)
    h = 2 * math.ceil(fy * math.tan(vfov / 2) / math.cos(half_sector) + _SEAM_MARGIN_PX)

    yaw, elev = column_yaw(big_w), row_elevation(big_h, vfov)
    k = np.floor(yaw / (2 * half_sector) + 0.5).astype(np.int64)  # nearest camera
    delta = yaw - k * 2 * half_sector  # in [-half_sector, half_sector)
    cam = k % n
    # Camera frame: x forward, y left, z up; image u grows to the right, v downwards, and pixel
    # (i, j) covers [j, j + 1) x [i, i + 1) with the principal point at the image centre.
    u = w / 2 - fx * np.tan(delta)
    v = h / 2 - fy * np.tan(elev)[:, None] / np.cos(delta)[None, :]
    map_x = np.broadcast_to(cam * w + u - 0.5, (big_h, big_w)).astype(np.float32)
    map_y = (v - 0.5).astype(np.float32)
    return CameraLayout(w, h, fx, fy, tuple(2 * half_sector * i for i in range(n)), map_x, map_y)


def _unused_brdf_lut() -> sapien.render.RenderTexture:
    return sapien.render.RenderTexture(np.zeros((1, 1, 4), np.uint8), 2, "R8G8B8A8Unorm")


def _configure_renderer() -> None:
    sapien.render.set_camera_shader_dir("minimal")
    sapien.render.set_picture_format("Color", "r8g8b8a8unorm")
    sapien.render.set_picture_format("PositionSegmentation", "r32g32b32a32sint")


class PanoramaRig:
    """Cameras on one mount in a built scene; ``render(xy)`` gives the :class:`Panorama` there.

    Example:
        >>> rig = PanoramaRig(build_scene(house), PanoramaConfig.preset("cpu"))
        >>> pano = rig.render((1.0, 2.0))
        >>> pano.rgb.shape, pano.depth.shape
        ((64, 192, 3), (64, 192, 1))
    """

    def __init__(self, built: HouseScene, config: PanoramaConfig) -> None:
        _configure_renderer()
        self.config = config
        self.layout = lay = camera_layout(config)
        self._scene = built.scene
        self._lut = built.semantic_lut
        self._mount = sapien.Entity()
        self._mount.name = "panorama_mount"
        self._cameras = []
        for yaw in lay.yaws:
            cam = sapien.render.RenderCameraComponent(lay.width, lay.height)
            cam.set_perspective_parameters(
                config.near, config.far, lay.fx, lay.fy, lay.width / 2, lay.height / 2, 0.0
            )
            cam.set_local_pose(
                sapien.Pose([0.0, 0.0, 0.0], [math.cos(yaw / 2), 0, 0, math.sin(yaw / 2)])
            )
            self._mount.add_component(cam)
            self._cameras.append(cam)
        self._scene.add_entity(self._mount)
        lut = _unused_brdf_lut()
        for cam in self._cameras:  # cameras take textures once in a scene; see the docstring
            cam.set_texture("BRDFLUT", lut)
        mosaic = (lay.height, lay.width * config.n_cameras)
        self._rgb = np.zeros((*mosaic, 3), np.uint8)
        self._pos = np.zeros((*mosaic, 4), np.int32)
        # Fixed-point maps apply about 30% faster than float maps (measured, cpu preset).
        self._linear = cv2.convertMaps(lay.map_x, lay.map_y, cv2.CV_16SC2)
        self._nearest = cv2.convertMaps(lay.map_x, lay.map_y, cv2.CV_16SC2, nninterpolation=True)

    def render(self, xy: tuple[float, float] | np.ndarray) -> Panorama:
        """Render the panorama with the cameras at world ``(x, y)``, ``camera_height`` up."""
        cfg, w = self.config, self.layout.width
        self._mount.set_pose(sapien.Pose([float(xy[0]), float(xy[1]), cfg.camera_height]))
        self._scene.update_render()
        for cam in self._cameras:
            cam.take_picture()
        for k, cam in enumerate(self._cameras):
            self._rgb[:, k * w : (k + 1) * w] = cam.get_picture("Color")[..., :3]
            self._pos[:, k * w : (k + 1) * w] = cam.get_picture("PositionSegmentation")
        rgb = cv2.remap(self._rgb, *self._linear, cv2.INTER_LINEAR)
        pos = cv2.remap(self._pos, *self._nearest, cv2.INTER_NEAREST)
        xyz = pos[..., :3].astype(np.float32) * _MM
        rng = np.sqrt(np.einsum("hwc,hwc->hw", xyz, xyz))
        hit = rng > 0  # the renderer clears unhit pixels to position 0
        depth = np.where(hit, np.minimum(rng, cfg.far), cfg.far).astype(np.float32)[..., None]
        semantic = None
        if cfg.semantic:
            ids = pos[..., 3].astype(np.int64)
            known = hit & (ids < len(self._lut))
            semantic = np.where(known, self._lut[np.where(known, ids, 0)], 0).astype(np.int16)
        return Panorama(rgb, depth, semantic)
