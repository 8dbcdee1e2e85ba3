"""Panorama pictures: RGB and colour-mapped depth strips with a compass of world yaw."""

from __future__ import annotations

import cv2
import numpy as np

from topovln.world.geometry import N_SECTORS


def depth_to_bgr(depth: np.ndarray, max_depth: float | None = None) -> np.ndarray:
    """Depth in metres [H, W(, 1)] as a TURBO colour map (near = blue... far = red)."""
    d = np.asarray(depth, dtype=np.float32).squeeze(-1) if depth.ndim == 3 else depth
    top = max_depth or max(float(np.percentile(d, 99)), 1e-3)
    scaled = np.clip(d / top * 255.0, 0, 255).astype(np.uint8)
    return cv2.applyColorMap(scaled, cv2.COLORMAP_TURBO)


def panorama_strip(
    rgb: np.ndarray,
    depth: np.ndarray | None = None,
    scale: int = 3,
    title: str = "",
    arrow_sector: int | None = None,
) -> np.ndarray:
    """RGB (and depth) panorama enlarged ``scale`` times, with world-yaw ticks every 90 degrees
    (column 0 faces yaw 0; columns run clockwise) and an optional arrow over a sector."""
    bgr = cv2.cvtColor(np.asarray(rgb), cv2.COLOR_RGB2BGR)
    rows = [bgr] + ([depth_to_bgr(depth)] if depth is not None else [])
    body = np.concatenate(
        [cv2.resize(r, None, fx=scale, fy=scale, interpolation=cv2.INTER_NEAREST) for r in rows],
        axis=0,
    )
    w = body.shape[1]
    head = np.full((22, w, 3), 255, np.uint8)
    cv2.putText(head, title, (4, 16), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (20, 20, 20), 1, cv2.LINE_AA)
    foot = np.full((18, w, 3), 255, np.uint8)
    for deg in (0, 90, 180, 270):
        col = int(round(((-deg) % 360) / 360 * w)) % w
        cv2.line(foot, (col, 0), (col, 5), (0, 0, 0), 1)
        cv2.putText(
            foot,
            f"{deg}",
            (min(col + 2, w - 28), 15),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.38,
            (0, 0, 0),
            1,
            cv2.LINE_AA,
        )
    img = np.concatenate([head, body, foot], axis=0)
    if arrow_sector is not None:
        col = int(round(((-arrow_sector * 360 / N_SECTORS) % 360) / 360 * w)) % w
        cv2.arrowedLine(
            img,
            (col, 24 + body.shape[0] // 4),
            (col, 26),
            (0, 0, 255),
            2,
            cv2.LINE_AA,
            tipLength=0.3,
        )
    return img
