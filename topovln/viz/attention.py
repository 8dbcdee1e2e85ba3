"""Cross-modal attention pictures (the paper's figure 5): the predicted plan on the house plan,
its nodes coloured from blue (start) to red (end), next to a heatmap of the first cross-modal
layer's attention from each plan node (a column, same colour) onto the instruction's words (rows).

Example:
    >>> img = attention_figure(house, plan_xy, words, attention, goal, reference)  # doctest: +SKIP
    >>> cv2.imwrite("attention.png", img)  # doctest: +SKIP
"""

from __future__ import annotations

import textwrap
from collections.abc import Sequence

import cv2
import numpy as np

from topovln.viz.maps import blue_to_red
from topovln.viz.topdown import FONT, TopDownCanvas, draw_house
from topovln.world.house import House

ROW_H = 16  # pixels per word
COL_W = 30  # pixels per plan step
WORD_W = 110  # pixels of the word column
HEADER_H = 34  # pixels above the cells (step labels)
REFERENCE = (130, 130, 130)  # BGR: the ground-truth path
GOAL = (0, 160, 0)


def _colours(n: int) -> np.ndarray:
    return blue_to_red(np.linspace(0.0, 1.0, n) if n > 1 else np.zeros(1))


def attention_heatmap(
    words: Sequence[str], attention: np.ndarray, labels: Sequence[str] | None = None
) -> np.ndarray:
    """BGR heatmap: one row per word, one column per plan step (`attention` [steps, words],
    each column scaled to its own maximum); `labels` (default: step numbers) head the columns
    in the step's blue-to-red colour."""
    att = np.asarray(attention, dtype=np.float64)
    if att.ndim != 2 or att.shape[1] != len(words) or not att.shape[0]:
        raise ValueError(
            f"attention_heatmap: attention {att.shape} must be [steps, {len(words)} words]"
        )
    steps = att.shape[0]
    labels = [str(i) for i in range(steps)] if labels is None else list(labels)
    if len(labels) != steps:
        raise ValueError(f"attention_heatmap: {len(labels)} labels for {steps} steps")
    scaled = att / np.maximum(att.max(axis=1, keepdims=True), 1e-12)
    cells = cv2.applyColorMap((scaled.T * 255).astype(np.uint8), cv2.COLORMAP_INFERNO)
    cells = cv2.resize(cells, (steps * COL_W, len(words) * ROW_H), interpolation=cv2.INTER_NEAREST)
    width = max(WORD_W + cells.shape[1] + 8, 330)
    img = np.full((HEADER_H + cells.shape[0] + 28, width, 3), 255, np.uint8)
    img[HEADER_H : HEADER_H + cells.shape[0], WORD_W : WORD_W + cells.shape[1]] = cells
    for i, word in enumerate(words):
        text = word if len(word) <= 14 else word[:13] + "~"
        (tw, _), _ = cv2.getTextSize(text, FONT, 0.4, 1)
        cv2.putText(
            img,
            text,
            (WORD_W - tw - 6, HEADER_H + i * ROW_H + 12),
            FONT,
            0.4,
            (20, 20, 20),
            1,
            cv2.LINE_AA,
        )
    cv2.putText(img, "plan node ->", (6, HEADER_H - 12), FONT, 0.4, (20, 20, 20), 1, cv2.LINE_AA)
    cv2.putText(
        img,
        "attention to each word, each column scaled to its max",
        (6, HEADER_H + cells.shape[0] + 18),
        FONT,
        0.38,
        (90, 90, 90),
        1,
        cv2.LINE_AA,
    )
    for j, (label, colour) in enumerate(zip(labels, _colours(steps), strict=True)):
        x0 = WORD_W + j * COL_W
        c = tuple(int(v) for v in colour)
        cv2.rectangle(img, (x0 + 2, 4), (x0 + COL_W - 2, HEADER_H - 4), c, -1)
        (tw, th), _ = cv2.getTextSize(label, FONT, 0.38, 1)
        cv2.putText(
            img,
            label,
            (x0 + (COL_W - tw) // 2, (HEADER_H + th) // 2),
            FONT,
            0.38,
            (255, 255, 255),
            1,
            cv2.LINE_AA,
        )
    return img


def draw_plan(
    house: House,
    plan_xy: np.ndarray,
    goal: Sequence[float],
    reference: np.ndarray | None = None,
    labels: Sequence[str] | None = None,
    px_per_m: float = 40.0,
) -> np.ndarray:
    """The house plan with the reference path (grey), the goal (green dot, 3 m circle) and the
    plan's nodes joined in order, coloured blue (start) to red (end) and labelled."""
    canvas = TopDownCanvas.for_house(house, px_per_m)
    img = draw_house(house, canvas=canvas)
    if reference is not None and len(reference) > 1:
        canvas.polyline(img, reference, REFERENCE, 3)
    g = canvas.world_to_px(np.asarray(goal, dtype=np.float64))
    cv2.circle(img, (int(g[0]), int(g[1])), int(3.0 * px_per_m), GOAL, 2, cv2.LINE_AA)
    canvas.point(img, goal, GOAL, 7)
    plan_xy = np.asarray(plan_xy, dtype=np.float64).reshape(-1, 2)
    colours = _colours(len(plan_xy))
    px = canvas.world_to_px(plan_xy)
    for a, b, c in zip(px[:-1], px[1:], colours[1:], strict=True):
        cv2.line(
            img,
            (int(a[0]), int(a[1])),
            (int(b[0]), int(b[1])),
            tuple(int(v) for v in c),
            3,
            cv2.LINE_AA,
        )
    labels = [str(i) for i in range(len(plan_xy))] if labels is None else list(labels)
    for p, c, label in zip(px, colours, labels, strict=True):
        cv2.circle(img, (int(p[0]), int(p[1])), 8, (255, 255, 255), -1, cv2.LINE_AA)
        cv2.circle(img, (int(p[0]), int(p[1])), 7, tuple(int(v) for v in c), -1, cv2.LINE_AA)
        cv2.putText(
            img, label, (int(p[0]) + 8, int(p[1]) - 8), FONT, 0.45, (20, 20, 20), 1, cv2.LINE_AA
        )
    return img


def attention_figure(
    house: House,
    plan_xy: np.ndarray,
    words: Sequence[str],
    attention: np.ndarray,
    goal: Sequence[float],
    reference: np.ndarray | None = None,
    title: str = "",
    px_per_m: float = 40.0,
) -> np.ndarray:
    """Plan picture (left) and attention heatmap (right) under a title and the instruction."""
    labels = [str(i) for i in range(len(plan_xy))]
    left = draw_plan(house, plan_xy, goal, reference, labels, px_per_m)
    right = attention_heatmap(words, attention, labels)
    height = max(left.shape[0], right.shape[0])
    body = np.full((height, left.shape[1] + right.shape[1], 3), 255, np.uint8)
    body[: left.shape[0], : left.shape[1]] = left
    body[: right.shape[0], left.shape[1] :] = right
    lines = ([title] if title else []) + textwrap.wrap(" ".join(words), 150)
    head = np.full((10 + 20 * len(lines), body.shape[1], 3), 255, np.uint8)
    for i, line in enumerate(lines):
        cv2.putText(head, line, (12, 22 + 20 * i), FONT, 0.5, (20, 20, 20), 1, cv2.LINE_AA)
    return np.concatenate([head, body])
