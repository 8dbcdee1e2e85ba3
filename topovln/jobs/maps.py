"""``job: maps``: build (or load from the cache) the AG and designer maps of a set of houses,
with their statistics and pictures."""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np

from topovln.expert import ExpertFollower, ExpertPlanner
from topovln.io import atomic_write_text
from topovln.maps import MapsConfig, MapStore
from topovln.maps.stats import map_stats
from topovln.recipes import Recipe, register_job
from topovln.sim import PanoramaConfig, SimConfig
from topovln.tracking import Run, progress
from topovln.viz.maps import draw_exploration, draw_map
from topovln.world import House, MeshScene, NavGrid, generate_house, scene_id


@dataclass(frozen=True)
class MapsJobConfig:
    """Which houses get maps, how maps are built, where they are cached."""

    scene_seeds: tuple[int, ...] = (0, 1, 2)
    """House seeds."""
    maps: MapsConfig = field(default_factory=MapsConfig)
    sim: SimConfig = field(default_factory=SimConfig)
    """Renderer of the node panoramas (part of the cache key)."""
    cache_dir: str = "cache/maps"
    """Map store; a house's maps are rebuilt only when their inputs change."""
    pictures: bool = True
    """Draw every map over the house plan (and the exploration trajectories) into the run."""

    def __post_init__(self) -> None:
        if not self.scene_seeds or any(s < 0 for s in self.scene_seeds):
            raise ValueError(f"scene_seeds={list(self.scene_seeds)}: give seeds >= 0")

    @classmethod
    def preset(cls, name: str) -> MapsJobConfig:
        if name not in ("cpu", "paper"):
            raise ValueError(f"MapsJobConfig preset {name!r}: expected 'cpu' or 'paper'")
        return cls(sim=SimConfig(pano=PanoramaConfig.preset(name)))


def scene_map_stats(scene: House | MeshScene, maps: dict) -> dict:
    """Statistics of each map of ``scene`` (see :func:`topovln.maps.stats.map_stats`)."""
    grid = NavGrid.from_scene(scene)
    follower = ExpertFollower(ExpertPlanner(grid))
    return {kind: map_stats(topo, grid, follower) for kind, topo in maps.items()}


TABLE_KEYS = ("nodes", "edges", "mean_degree", "coverage", "edge_traversal", "components")


def stats_table(rows: list[dict], kinds: tuple[str, ...]) -> str:
    """Markdown table, one line per map kind: mean [min, max] of each statistic over houses."""
    lines = [
        "| map | houses | " + " | ".join(TABLE_KEYS) + " |",
        "|---|---|" + "---|" * len(TABLE_KEYS),
    ]
    for kind in kinds:
        sel = [r for r in rows if r["map"] == kind]
        cells = []
        for key in TABLE_KEYS:
            v = np.array([r[key] for r in sel], dtype=float)
            cells.append(f"{v.mean():.3g} [{v.min():.3g}, {v.max():.3g}]")
        lines.append(f"| {kind} | {len(sel)} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


@register_job("maps", config=MapsJobConfig)
def run_maps(recipe: Recipe[MapsJobConfig], run: Run) -> dict:
    cfg = recipe.config
    store = MapStore(cfg.cache_dir, cfg.maps, cfg.sim)
    rows = []
    for step, seed in enumerate(progress(cfg.scene_seeds, desc="maps")):
        house = generate_house(seed)
        maps = store.get(house, scene_id(seed), recipe.seed)
        stats = scene_map_stats(house, maps)
        for kind, s in stats.items():
            run.log_scalars({f"maps/{kind}/{k}": float(v) for k, v in s.items()}, step=step)
            rows.append({"scene_seed": seed, "map": kind, **s})
        if cfg.pictures:
            for kind, topo in maps.items():  # drawings are BGR, the run takes RGB
                run.log_image(
                    f"maps/{scene_id(seed)}_{kind}", draw_map(house, topo)[..., ::-1], step=step
                )
            if "ag" in maps:
                run.log_image(
                    f"maps/{scene_id(seed)}_exploration",
                    draw_exploration(house, maps["ag"].trajectories)[..., ::-1],
                    step=step,
                )
    atomic_write_text(run.dir / "stats.json", json.dumps(rows, indent=1))
    atomic_write_text(run.dir / "stats.md", stats_table(rows, cfg.maps.kinds))
    summary = {"houses": len(cfg.scene_seeds), "built": store.built}
    for kind in cfg.maps.kinds:
        sel = [r for r in rows if r["map"] == kind]
        for key in ("nodes", "edges", "mean_degree", "coverage", "edge_traversal", "components"):
            summary[f"{kind}_{key}_mean"] = float(np.mean([r[key] for r in sel]))
        summary[f"{kind}_coverage_min"] = float(min(r["coverage"] for r in sel))
    return summary
