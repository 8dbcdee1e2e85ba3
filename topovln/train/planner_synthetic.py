"""Synthetic planner data without rendering: maps of random navigable nodes in generated houses
(random small panoramas) and episodes along random node paths with random-word instructions.

For smoke tests and benchmarks of the planner pipeline (training, resume, evaluation) where the
real dataset build (SAPIEN maps, the instruction generator) would cost minutes. A written
folder has the dataset layout and card of `topovln.data`, and its maps sit in the map store
under the key the store expects, so DatasetMaps reads it like a real build.

Example:
    >>> write_synthetic_dataset("/tmp/syn", "/tmp/syn-maps", synthetic_config(), seed=0)
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict, replace
from pathlib import Path

import networkx as nx
import numpy as np

from topovln.data.config import DatasetConfig
from topovln.data.episode import Episode, GroundTruth
from topovln.data.files import SPLITS, card_file, save_scene, write_split
from topovln.data.nodepaths import NodePathMatcher
from topovln.io import atomic_write_text
from topovln.language.vocab import Vocab
from topovln.maps import MapStore, TopoMap
from topovln.maps.build import maps_key
from topovln.modules.planner import PlannerConfig
from topovln.world import House, NavGrid, generate_house, scene_id

SPACING = {"ag": 1.6, "predefined": 1.2}  # metres between the lattice nodes of each kind
WORDS = (
    "walk",
    "past",
    "the",
    "sofa",
    "turn",
    "left",
    "right",
    "into",
    "kitchen",
    "bedroom",
    "stop",
    "near",
    "door",
    "hallway",
    "table",
    "go",
    "through",
    "and",
    "wait",
    ".",
)


# A planner for smoke tests on the synthetic data: the cpu preset narrowed to width 32 with one
# layer per stack (recipes take it as their `planner:` section).
TINY_PLANNER: dict[str, int] = dict(
    d_model=32,
    gnn_out_dim=32,
    gnn_node_dim=32,
    gnn_hidden=32,
    gnn_edge_in_dim=8,
    gnn_edge_dim=16,
    gnn_global_dim=16,
    d_ff=64,
    n_heads=2,
    lang_layers=1,
    map_layers=1,
    cross_layers=1,
    max_steps=8,
    n_traj_positions=32,
)


def tiny_planner(**overrides: object) -> PlannerConfig:
    """The cpu PlannerConfig with TINY_PLANNER's sizes (and `overrides`)."""
    return PlannerConfig.preset("cpu", **{**TINY_PLANNER, **overrides})


def synthetic_config(**overrides: object) -> DatasetConfig:
    """A tiny DatasetConfig: one train house (also val_seen), one val_unseen house, no test."""
    base = dict(
        train_houses=1,
        val_unseen_houses=1,
        test_houses=0,
        train_paths=24,
        val_seen_paths=8,
        val_unseen_paths=8,
        test_paths=0,
        instructions_per_path=1,
    )
    return replace(DatasetConfig(), **{**base, **overrides})


def synthetic_map(
    house: House,
    grid: NavGrid,
    kind: str,
    sid: str,
    rng: np.random.Generator,
    spacing: float = 1.6,
    pano: tuple[int, int] = (8, 24),
) -> TopoMap:
    """Nodes at the doors and on a jittered lattice of navigable points `spacing` metres apart,
    joined to the nodes within 1.5 spacings that a free segment reaches; the largest connected
    part is kept.
    Panoramas are random [pano[0], pano[1]] images."""
    x0, y0, x1, y1 = house.bounds
    xs, ys = np.meshgrid(
        np.arange(x0 + spacing / 2, x1, spacing), np.arange(y0 + spacing / 2, y1, spacing)
    )
    pts = np.stack([xs.ravel(), ys.ravel()], 1) + rng.uniform(-0.2, 0.2, (xs.size, 2)) * spacing
    doors = np.array([(d.x, d.y) for d in house.doors]).reshape(-1, 2)
    pts = np.concatenate([doors, pts])
    pts = pts[grid.is_navigable(pts)]
    g = nx.Graph()
    for i, p in enumerate(pts):
        g.add_node(i, pos=tuple(p))
    for i in range(len(pts)):
        for j in range(i + 1, len(pts)):
            if np.linalg.norm(pts[i] - pts[j]) < 1.5 * spacing and grid.segment_free(
                pts[i], pts[j]
            ):
                g.add_edge(i, j)
    g = nx.convert_node_labels_to_integers(g.subgraph(max(nx.connected_components(g), key=len)))
    n = g.number_of_nodes()
    rooms = np.array([getattr(house.room_at(*g.nodes[i]["pos"]), "id", -1) for i in range(n)])
    rgb = rng.integers(0, 256, (n, *pano, 3), dtype=np.uint8)
    depth = rng.uniform(0.5, 10.0, (n, *pano, 1)).astype(np.float32)
    return TopoMap.from_graph(kind, sid, g, rooms, rgb, depth, meta={"synthetic": True})


def synthetic_text(rng: np.random.Generator, words: tuple[int, int]) -> str:
    """Random words of WORDS, between words[0] and words[1] of them."""
    return " ".join(rng.choice(WORDS, size=int(rng.integers(words[0], words[1] + 1))))


def synthetic_episodes(
    maps: dict[str, TopoMap],
    grid: NavGrid,
    sid: str,
    n: int,
    rng: np.random.Generator,
    vocab: Vocab,
    first_id: int,
    config: DatasetConfig,
    words: tuple[int, int] = (6, 16),
) -> list[Episode]:
    """`n` episodes along shortest node paths between random node pairs of the first map; the
    other maps' node paths are matched like a real build's (None when too far)."""
    base = next(iter(maps.values()))
    graph = base.graph()
    matchers = {k: NodePathMatcher(m.positions, m.graph(), grid) for k, m in maps.items()}
    out = []
    while len(out) < n:
        a, b = (int(v) for v in rng.choice(base.num_nodes, 2, replace=False))
        nodes = nx.shortest_path(graph, a, b)
        reference = base.positions[nodes]
        geodesic = grid.geodesic_distance(reference[0], reference[-1])
        if not 0 < geodesic < np.inf:
            continue
        text = synthetic_text(rng, words)
        node_paths = {
            k: m.match(reference, config.node_max_snap, config.node_step)[0]
            for k, m in matchers.items()
        }
        out.append(
            Episode(
                episode_id=first_id + len(out),
                trajectory_id=first_id + len(out),
                scene_id=sid,
                start_position=tuple(reference[0].tolist()),
                start_heading=0.0,
                goal_position=tuple(reference[-1].tolist()),
                goal_radius=config.goal_radius,
                instruction_text=text,
                instruction_tokens=tuple(vocab.encode(text, config.max_tokens)),
                reference_path=tuple(tuple(p) for p in reference.tolist()),
                geodesic_distance=geodesic,
                node_paths=node_paths,
            )
        )
    return out


def write_synthetic_dataset(
    root: str | os.PathLike[str],
    maps_cache: str | os.PathLike[str],
    config: DatasetConfig,
    seed: int,
) -> Path:
    """Write a synthetic dataset folder at `root` (maps into the store at `maps_cache`)."""
    root = Path(root)
    rng = np.random.default_rng(seed)
    vocab = Vocab.build(WORDS)
    store = MapStore(
        maps_cache,
        config.maps,
        config.sim,
        grid_cell=config.house.nav_cell,
        agent_radius=config.house.agent_radius,
    )
    episodes: dict[str, list[Episode]] = {s: [] for s in SPLITS}
    next_id = 1
    for split in SPLITS:
        src = "train" if split == "val_seen" else split
        for house_seed, n in zip(
            config.house_seeds(src), config.paths_per_house(split), strict=True
        ):
            house, sid = generate_house(house_seed, config.house), scene_id(house_seed)
            grid = NavGrid.from_house(house, config.house.nav_cell, config.house.agent_radius)
            folder = store.root / sid
            if not (folder / "inputs.json").is_file():
                maps = {
                    k: synthetic_map(house, grid, k, sid, rng, SPACING[k])
                    for k in config.maps.kinds
                }
                for kind, topo in maps.items():
                    topo.save(store.paths(sid)[kind])
                # The store's own key, so MapStore.get loads these maps instead of building.
                key = maps_key(house, store.config, store._signature(), config.maps_seed)
                atomic_write_text(folder / "inputs.json", json.dumps({"key": key}))
            save_scene(root, sid, house)
            maps = store.get(house, sid, config.maps_seed)
            new = synthetic_episodes(maps, grid, sid, n, rng, vocab, next_id, config)
            episodes[split] += new
            next_id += len(new)
    for split in SPLITS:
        truth = {e.episode_id: GroundTruth((e.start_position,), (0,)) for e in episodes[split]}
        write_split(root, split, episodes[split], truth, vocab)
    plain = asdict(config)
    plain.pop("maps_cache")
    card = {
        "config": plain,
        "synthetic": True,
        "episodes": {s: len(e) for s, e in episodes.items()},
    }
    atomic_write_text(card_file(root), json.dumps(card, indent=1) + "\n")
    return root
