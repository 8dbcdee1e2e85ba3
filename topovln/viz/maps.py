"""Topological maps and exploration trajectories drawn over the house plan (the paper's
figures 9-11)."""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

from topovln.maps.topomap import TopoMap
from topovln.viz.topdown import TopDownCanvas, draw_house
from topovln.world.house import House

NODE = (40, 40, 200)  # BGR
EDGE = (160, 80, 20)


def blue_to_red(t: np.ndarray) -> np.ndarray:
    """BGR colours from blue (t = 0) to red (t = 1), [..., 3] uint8."""
    t = np.clip(np.asarray(t, dtype=np.float64), 0.0, 1.0)[..., None]
    return (np.array([255.0, 0.0, 0.0]) * (1 - t) + np.array([0.0, 0.0, 255.0]) * t).astype(
        np.uint8
    )


def draw_trajectories(
    img: np.ndarray, canvas: TopDownCanvas, trajectories: Sequence[np.ndarray], thickness: int = 2
) -> None:
    """Each trajectory coloured along its length from blue (start) to red (end)."""
    for traj in trajectories:
        if len(traj) < 2:
            continue
        px = canvas.world_to_px(traj)
        colours = blue_to_red(np.linspace(0, 1, len(px) - 1))
        for a, b, c in zip(px[:-1], px[1:], colours, strict=True):
            cv2.line(
                img,
                tuple(int(v) for v in a),
                tuple(int(v) for v in b),
                tuple(int(v) for v in c),
                thickness,
                cv2.LINE_AA,
            )


def draw_graph(
    img: np.ndarray,
    canvas: TopDownCanvas,
    topo: TopoMap,
    labels: bool = False,
    node_colour=NODE,
    edge_colour=EDGE,
) -> None:
    """Edges as lines and nodes as dots (optionally numbered) in place."""
    px = canvas.world_to_px(topo.positions)
    for a, b in topo.edges:
        if a < b:
            cv2.line(
                img,
                tuple(int(v) for v in px[a]),
                tuple(int(v) for v in px[b]),
                edge_colour,
                2,
                cv2.LINE_AA,
            )
    for i, p in enumerate(px):
        cv2.circle(img, (int(p[0]), int(p[1])), 6, (255, 255, 255), -1, cv2.LINE_AA)
        cv2.circle(img, (int(p[0]), int(p[1])), 5, node_colour, -1, cv2.LINE_AA)
        if labels:
            cv2.putText(
                img,
                str(i),
                (int(p[0]) + 6, int(p[1]) - 6),
                cv2.FONT_HERSHEY_SIMPLEX,
                0.4,
                (20, 20, 20),
                1,
                cv2.LINE_AA,
            )


def draw_map(
    house: House,
    topo: TopoMap,
    px_per_m: float = 40.0,
    title: str | None = None,
    show_trajectories: bool = False,
) -> np.ndarray:
    """The plan with the map's graph (and, for AG maps, optionally the exploration runs)."""
    canvas = TopDownCanvas.for_house(house, px_per_m)
    img = draw_house(house, canvas=canvas)
    if show_trajectories:
        draw_trajectories(img, canvas, topo.trajectories, thickness=1)
    draw_graph(img, canvas, topo, labels=topo.num_nodes <= 80)
    caption = (
        title
        or f"{topo.kind} map of {topo.scene_id}: {topo.num_nodes} nodes, "
        f"{len(topo.edges) // 2} edges"
    )
    cv2.rectangle(img, (0, 0), (img.shape[1], 26), (255, 255, 255), -1)
    cv2.putText(
        img, caption, (24, 19), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (20, 20, 20), 1, cv2.LINE_AA
    )
    return img


def draw_exploration(
    house: House,
    trajectories: Sequence[np.ndarray],
    px_per_m: float = 40.0,
    title: str = "exploration trajectories (blue = start, red = end)",
) -> np.ndarray:
    """Exploration trajectories over the plan, as in the paper's figure 9."""
    canvas = TopDownCanvas.for_house(house, px_per_m)
    img = draw_house(house, canvas=canvas)
    draw_trajectories(img, canvas, trajectories)
    cv2.rectangle(img, (0, 0), (img.shape[1], 26), (255, 255, 255), -1)
    cv2.putText(img, title, (24, 19), cv2.FONT_HERSHEY_SIMPLEX, 0.55, (20, 20, 20), 1, cv2.LINE_AA)
    return img
