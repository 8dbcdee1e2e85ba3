"""Pictures of the controller's evaluation and training: plan-following episodes over the house
plan, and the DAgger success curve.

Example:
    >>> img = episode_picture(house, result, success_radius=1.0)   # BGR uint8
    >>> chart = success_chart(history)                              # RGB uint8
"""

from __future__ import annotations

from typing import Any

import cv2
import numpy as np

from topovln.viz.panorama import panorama_strip
from topovln.viz.topdown import TopDownCanvas, draw_house
from topovln.world.house import House


def episode_picture(house: House, result: Any, task: str, success_radius: float) -> np.ndarray:
    """BGR picture of one plan-following episode (a ``topovln.train.EpisodeResult`` of task kind
    ``task``): the plan (numbered nodes) and the trajectory over the house
    plan, then the observation panoramas at the start, the middle and the end with the sector
    the controller chose (red arrow)."""
    trace = result.trace
    canvas = TopDownCanvas.for_house(house, px_per_m=30.0)
    top = draw_house(house, canvas=canvas)
    plan = result.plan_positions
    canvas.polyline(top, plan, (200, 120, 0), 2)
    canvas.polyline(top, np.asarray(trace.positions), (0, 0, 220), 2)
    for i, p in enumerate(plan):
        canvas.point(top, p, (200, 120, 0), 5)
        c, r = canvas.world_to_px(p)
        cv2.putText(
            top,
            str(i),
            (int(c) + 5, int(r) - 5),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.45,
            (120, 60, 0),
            1,
            cv2.LINE_AA,
        )
    goal_px = canvas.world_to_px(plan[-1])
    cv2.circle(
        top,
        (int(goal_px[0]), int(goal_px[1])),
        int(success_radius * canvas.px_per_m),
        (0, 160, 0),
        1,
        cv2.LINE_AA,
    )
    canvas.point(top, trace.positions[-1], (0, 0, 120), 6)
    m = result.metrics
    title = (
        f"{task} plan of {result.plan_length} nodes, house {result.scene}, task "
        f"{result.task_id}: {'SUCCESS' if m['success'] else 'failure'} after {int(m['steps'])} "
        f"steps, {int(m['collisions'])} collisions, final distance {m['distance_to_goal']:.2f} m"
    )
    header = np.full((28, top.shape[1], 3), 255, np.uint8)
    cv2.putText(header, title, (8, 19), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    n = len(trace.rgb)
    scale = max(1, 480 // trace.rgb[0].shape[1])
    strips = []
    for t in sorted({0, n // 2, n - 1}):
        sector = trace.sectors[t]
        label = f"step {t}: subgoal {trace.subgoals[t]}, sector {sector if sector >= 0 else '-'}"
        strips.append(
            panorama_strip(
                trace.rgb[t],
                trace.depth[t],
                scale=scale,
                title=label,
                arrow_sector=None if sector < 0 else sector,
            )
        )
    width = max(top.shape[1], *(s.shape[1] for s in strips))
    rows = [
        np.pad(a, ((0, 0), (0, width - a.shape[1]), (0, 0)), constant_values=255)
        for a in (header, top, *strips)
    ]
    return np.concatenate(rows, axis=0)


def success_chart(
    history: list[dict[str, float]], tasks: tuple[str, ...], size: tuple[int, int] = (560, 360)
) -> np.ndarray:
    """RGB line chart of evaluation success per DAgger iteration, over all tasks and for each of
    ``tasks`` (keys ``eval_success`` and ``eval_success_<task>`` of each record)."""
    w, h = size
    left, right, top, bottom = 50, 130, 30, 40
    img = np.full((h, w, 3), 255, np.uint8)
    its = [int(r["iteration"]) for r in history]
    x_max = max(max(its), 1)

    def px(it: float, value: float) -> tuple[int, int]:
        x = left + (w - left - right) * it / x_max
        return int(round(x)), int(round(h - bottom - (h - top - bottom) * value))

    font = cv2.FONT_HERSHEY_SIMPLEX
    for v in np.linspace(0, 1, 5):
        cv2.line(img, px(0, v), px(x_max, v), (225, 225, 225), 1)
        cv2.putText(img, f"{v:.2f}", (6, px(0, v)[1] + 4), font, 0.4, (0, 0, 0), 1, cv2.LINE_AA)
    for it in range(x_max + 1):
        cv2.putText(
            img, str(it), (px(it, 0)[0] - 4, h - bottom + 16), font, 0.4, (0, 0, 0), 1, cv2.LINE_AA
        )
    cv2.putText(
        img, "DAgger iteration (0 = offline)", (left, h - 8), font, 0.45, (0, 0, 0), 1, cv2.LINE_AA
    )
    cv2.putText(img, "evaluation success", (left, 20), font, 0.5, (0, 0, 0), 1, cv2.LINE_AA)
    palette = ((31, 119, 180), (255, 127, 14), (44, 160, 44))
    if len(tasks) > len(palette):
        raise ValueError(f"success_chart: at most {len(palette)} tasks, got {list(tasks)}")
    series = [("all", "eval_success", (0, 0, 0))] + [
        (task, f"eval_success_{task}", colour)
        for task, colour in zip(tasks, palette[: len(tasks)], strict=True)
    ]
    for i, (label, key, colour) in enumerate(series):
        pts = [px(r["iteration"], r[key]) for r in history if key in r]
        for a, b in zip(pts[:-1], pts[1:], strict=True):
            cv2.line(img, a, b, colour, 2, cv2.LINE_AA)
        for p in pts:
            cv2.circle(img, p, 3, colour, -1, cv2.LINE_AA)
        y = top + 18 * i + 10
        cv2.line(img, (w - right + 10, y), (w - right + 30, y), colour, 2)
        cv2.putText(img, label, (w - right + 35, y + 4), font, 0.45, (0, 0, 0), 1, cv2.LINE_AA)
    return img
