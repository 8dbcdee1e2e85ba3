"""Drawing: top-down house plans (and, on top of them, trajectories, maps and paths)."""

from topovln.viz.topdown import TopDownCanvas, draw_house

__all__ = ["TopDownCanvas", "draw_house"]
