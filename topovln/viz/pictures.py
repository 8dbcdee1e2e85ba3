"""``topovln render``: the house plan and RGB-D panoramas at a few navigable points."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from topovln.io import atomic_path
from topovln.sim import SimConfig, Simulator
from topovln.viz.panorama import panorama_strip
from topovln.viz.topdown import TopDownCanvas, draw_house
from topovln.world import House, NavGrid


def write_png(path: Path, img: np.ndarray) -> Path:
    with atomic_path(path) as tmp:
        if not cv2.imwrite(str(tmp), img):
            raise OSError(f"{path}: could not write the image")
    return path


def render_pictures(
    house: House,
    out: str | Path,
    points: int = 3,
    seed: int = 0,
    sim_config: SimConfig | None = None,
    simulator: Simulator | None = None,
) -> list[Path]:
    """Write ``plan.png`` (with the panorama points marked) and ``pano_<i>.png`` strips."""
    out = Path(out)
    grid = NavGrid.from_scene(house)
    sim = simulator or Simulator(house, sim_config or SimConfig(), grid)
    rng = np.random.default_rng([seed, house.seed])
    xy = grid.sample_navigable(rng, points)
    canvas = TopDownCanvas.for_house(house)
    plan = draw_house(house, canvas=canvas)
    written = []
    for i, p in enumerate(xy):
        canvas.point(plan, p, (0, 0, 255), radius=7)
        c, r = canvas.world_to_px(p)
        cv2.putText(
            plan,
            str(i),
            (int(c) + 8, int(r) - 8),
            cv2.FONT_HERSHEY_SIMPLEX,
            0.6,
            (0, 0, 255),
            2,
            cv2.LINE_AA,
        )
        pano = sim.render(p)
        room = house.room_at(*p)
        title = (
            f"point {i} at ({p[0]:.1f}, {p[1]:.1f}) in the {room.type if room else '?'}: "
            "RGB and depth (blue near, red far); ticks = world yaw"
        )
        written.append(
            write_png(out / f"pano_{i}.png", panorama_strip(pano.rgb, pano.depth, title=title))
        )
    written.insert(0, write_png(out / "plan.png", plan))
    return written
