"""Pictures and videos of VLN episodes: the house plan with the map, the plan's nodes, the
reference path, the executed trajectory and the goal's success circle, under the instruction.

Example:
    >>> img = episode_picture(house, topo, episode_view)          # BGR uint8
    >>> frames = episode_video(house, topo, episode_view, rgb)    # RGB uint8 [T, H, W, 3]
"""

from __future__ import annotations

import textwrap
from dataclasses import dataclass

import cv2
import numpy as np

from topovln.maps.topomap import TopoMap
from topovln.viz.maps import draw_graph
from topovln.viz.panorama import panorama_strip
from topovln.viz.topdown import TopDownCanvas, draw_house
from topovln.world.house import House

PLAN = (200, 110, 0)  # BGR
TRAJECTORY = (0, 0, 220)
REFERENCE = (0, 170, 0)
FAINT_NODE, FAINT_EDGE = (190, 190, 190), (215, 215, 215)
FONT = cv2.FONT_HERSHEY_SIMPLEX


@dataclass(frozen=True)
class EpisodeView:
    """What an episode picture shows (world x, y in metres)."""

    title: str
    instruction: str
    plan_nodes: list[int]
    trajectory: np.ndarray  # [T, 2]
    reference: np.ndarray  # [M, 2]
    goal: tuple[float, float]
    goal_radius: float


def _base(house: House, topo: TopoMap, view: EpisodeView) -> tuple[np.ndarray, TopDownCanvas]:
    """The house with the map (grey), reference path, goal circle and numbered plan."""
    canvas = TopDownCanvas.for_house(house, px_per_m=30.0)
    img = draw_house(house, canvas=canvas)
    draw_graph(img, canvas, topo, node_colour=FAINT_NODE, edge_colour=FAINT_EDGE)
    canvas.polyline(img, view.reference, REFERENCE, 2)
    gx, gy = canvas.world_to_px(np.asarray(view.goal))
    radius = int(view.goal_radius * canvas.px_per_m)
    cv2.circle(img, (int(gx), int(gy)), radius, REFERENCE, 1, cv2.LINE_AA)
    plan = topo.positions[view.plan_nodes]
    canvas.polyline(img, plan, PLAN, 2)
    for i, p in enumerate(plan):
        canvas.point(img, p, PLAN, 5)
        c, r = canvas.world_to_px(p)
        cv2.putText(img, str(i), (int(c) + 5, int(r) - 5), FONT, 0.45, PLAN, 1, cv2.LINE_AA)
    return img, canvas


def _with_trajectory(base: np.ndarray, canvas: TopDownCanvas, traj: np.ndarray) -> np.ndarray:
    img = base.copy()
    if len(traj) > 1:
        canvas.polyline(img, traj, TRAJECTORY, 2)
    canvas.point(img, traj[-1], (0, 0, 120), 6)
    return img


def _text_block(lines: list[str], width: int, scale: float = 0.45) -> np.ndarray:
    block = np.full((8 + 18 * len(lines), width, 3), 255, np.uint8)
    for i, line in enumerate(lines):
        cv2.putText(block, line, (8, 18 + 18 * i), FONT, scale, (0, 0, 0), 1, cv2.LINE_AA)
    return block


def _stack(rows: list[np.ndarray]) -> np.ndarray:
    width = max(r.shape[1] for r in rows)
    padded = [
        np.pad(r, ((0, 0), (0, width - r.shape[1]), (0, 0)), constant_values=255) for r in rows
    ]
    return np.concatenate(padded, axis=0)


def episode_picture(house: House, topo: TopoMap, view: EpisodeView) -> np.ndarray:
    """BGR picture: title, the wrapped instruction, then the top-down plan (map nodes grey, plan
    blue and numbered, reference path green, trajectory red, goal circle green)."""
    base, canvas = _base(house, topo, view)
    top = _with_trajectory(base, canvas, view.trajectory)
    chars = max(40, top.shape[1] // 8)
    lines = [view.title, *textwrap.wrap(view.instruction, chars)]
    legend = "plan: blue   trajectory: red   reference path and goal radius: green"
    return _stack([_text_block(lines, top.shape[1]), top, _text_block([legend], top.shape[1])])


def episode_video(
    house: House, topo: TopoMap, view: EpisodeView, rgb: list[np.ndarray], scale: int = 4
) -> np.ndarray:
    """RGB frames [T, H, W, 3]: per step, the observation panorama over the top-down plan with
    the trajectory so far (``rgb[t]`` is the panorama at ``view.trajectory[t]``)."""
    base, canvas = _base(house, topo, view)
    frames = []
    for t, pano in enumerate(rgb):
        strip = panorama_strip(pano, scale=scale, title=f"step {t}")
        top = _with_trajectory(base, canvas, view.trajectory[: t + 1])
        frames.append(cv2.cvtColor(_stack([strip, top]), cv2.COLOR_BGR2RGB))
    h = max(f.shape[0] for f in frames)
    w = max(f.shape[1] for f in frames)
    # Even sizes: mp4 encoders need them.
    h, w = h + h % 2, w + w % 2
    return np.stack(
        [
            np.pad(f, ((0, h - f.shape[0]), (0, w - f.shape[1]), (0, 0)), constant_values=255)
            for f in frames
        ]
    )
