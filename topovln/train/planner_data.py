"""Episodes as planner samples: one per (episode, map kind) with a node path, batched into the
padded tensordicts the planners read, plus exact geodesic node-to-goal distances for SR / OS / NE.

An episode discarded for a map kind (start or goal > 2 m from every node: its node path is null)
is skipped for that kind only.

Example:
    >>> source = DatasetMaps("data/topovln-cpu", dataset_config, "cache/maps")  # doctest: +SKIP
    >>> data = load_planner_data(source, "train", ("ag",), extractor, "cache/feat", 200)
    >>> for rows, batch in data.batches(16, np.random.default_rng(0)): ...  # doctest: +SKIP
"""

from __future__ import annotations

import os
from collections import Counter
from collections.abc import Collection, Iterable, Iterator, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import torch
from tensordict import TensorDict
from torch.nn.utils.rnn import pad_sequence

from topovln import keys
from topovln.data.episode import Episode
from topovln.data.source import DatasetMaps
from topovln.maps import EDGE_FRAMES, TopoMap
from topovln.modules.features import NodeFeatureExtractor, map_features
from topovln.modules.planner import PLAN_START, PLAN_TARGET
from topovln.world import NavGrid

MAP_KIND_CHOICES = ("ag", "predefined", "both")


def map_kinds(choice: str) -> tuple[str, ...]:
    """The map kinds a config's `map_kind` ("ag", "predefined" or "both") stands for."""
    if choice not in MAP_KIND_CHOICES:
        raise ValueError(f"map_kind={choice!r}: expected one of {MAP_KIND_CHOICES}")
    return ("ag", "predefined") if choice == "both" else (choice,)


@dataclass(frozen=True)
class MapTensors:
    """One map's planner tensors (unbatched) and the map itself."""

    topo: TopoMap
    node_feat: torch.Tensor  # float32 [N, F]
    edge_index: torch.Tensor  # int64 [E, 2]
    edge_cat: torch.Tensor  # int64 [E]

    @classmethod
    def of(cls, topo: TopoMap, node_feat: torch.Tensor) -> MapTensors:
        if node_feat.shape[0] != topo.num_nodes:
            raise ValueError(
                f"MapTensors: {node_feat.shape[0]} feature rows for the "
                f"{topo.num_nodes} nodes of {topo.scene_id}/{topo.kind}"
            )
        return cls(
            topo,
            node_feat.float(),
            torch.as_tensor(topo.edges, dtype=torch.int64),
            torch.as_tensor(topo.edge_cat, dtype=torch.int64),
        )


@dataclass(frozen=True)
class PlannerSample:
    """An episode in one map kind: its node path (start first) and instruction tokens."""

    episode: Episode
    kind: str
    path: tuple[int, ...]
    tokens: tuple[int, ...]

    @property
    def map_key(self) -> tuple[str, str]:
        return (self.episode.scene_id, self.kind)


def episode_samples(
    episodes: Sequence[Episode],
    kinds: Sequence[str],
    max_tokens: int,
    max_path_nodes: int | None = None,
) -> tuple[list[PlannerSample], dict[str, int]]:
    """Samples of the episodes for each kind, and counts of what was skipped or cut.

    Skipped: "discarded_<kind>" (no node path in that map), "too_long_<kind>" (a node path of
    more than `max_path_nodes` nodes, when given). Cut: "truncated_tokens" (instructions longer
    than `max_tokens` tokens keep their first `max_tokens`).
    """
    samples, counts = [], Counter()
    for ep in episodes:
        tokens = tuple(ep.instruction_tokens)
        while tokens and tokens[-1] == 0:
            tokens = tokens[:-1]
        if not tokens:
            raise ValueError(f"episode {ep.episode_id}: instruction has no token")
        if len(tokens) > max_tokens:
            counts["truncated_tokens"] += 1
            tokens = tokens[:max_tokens]
        for kind in kinds:
            path = ep.node_path(kind)
            if path is None:
                counts[f"discarded_{kind}"] += 1
            elif max_path_nodes is not None and len(path) > max_path_nodes:
                counts[f"too_long_{kind}"] += 1
            else:
                samples.append(PlannerSample(ep, kind, tuple(path), tokens))
    return samples, dict(counts)


def batch_starts(n: int, batch_size: int, min_last: int = 2) -> list[int]:
    """Where each batch of `n` samples starts: every `batch_size`, except that a last batch of
    fewer than `min_last` samples joins the one before."""
    cuts = list(range(0, n, batch_size))
    if len(cuts) > 1 and n - cuts[-1] < min_last:
        cuts.pop()
    return cuts


class PlannerData:
    """Samples with their maps: padded batches and node-to-goal geodesics (memoised)."""

    def __init__(
        self,
        samples: Sequence[PlannerSample],
        maps: Mapping[tuple[str, str], MapTensors],
        grids: Mapping[str, NavGrid],
        skipped: Mapping[str, int] | None = None,
        goal_nodes: bool = False,
        next_hops: bool = False,
        edge_frame: str = "world",
    ) -> None:
        if edge_frame not in EDGE_FRAMES:
            raise ValueError(
                f"PlannerData: edge_frame={edge_frame!r}: expected one of {EDGE_FRAMES}"
            )
        self.edge_frame = edge_frame
        self._start_frame_cats: dict[tuple[tuple[str, str], float], torch.Tensor] = {}
        self.samples = list(samples)
        self.maps = dict(maps)
        self.grids = dict(grids)
        self.skipped = dict(skipped or {})
        for s in self.samples:
            if s.map_key not in self.maps:
                raise ValueError(
                    f"PlannerData: episode {s.episode.episode_id} needs map "
                    f"{s.map_key}, which was not given"
                )
            n = self.maps[s.map_key].topo.num_nodes
            if max(s.path) >= n:
                raise ValueError(
                    f"episode {s.episode.episode_id}: node path {list(s.path)} "
                    f"indexes past the {n} nodes of map {s.map_key}"
                )
        self._goal_dist: dict[int, dict[int, float]] = {}
        # bool [N] per sample when asked for: what collate puts under keys.EXPERT_GOAL_NODES
        self.goal_nodes = self.near_goals() if goal_nodes else None
        # int64 [N, N] per map when asked for (TopoMap.next_hops): keys.EXPERT_NEXT_HOP
        self.next_hops = (
            {k: torch.from_numpy(m.topo.next_hops()) for k, m in self.maps.items()}
            if next_hops
            else None
        )

    def __len__(self) -> int:
        return len(self.samples)

    @property
    def feat_dim(self) -> int:
        return next(iter(self.maps.values())).node_feat.shape[1]

    def topo(self, row: int) -> TopoMap:
        return self.maps[self.samples[row].map_key].topo

    def edge_cat(self, row: int) -> torch.Tensor:
        """int64 [E]: sample `row`'s map's edge categories in the data's ``edge_frame`` (with
        "start", relative to the episode's start heading; memoised per map and heading)."""
        sample = self.samples[row]
        m = self.maps[sample.map_key]
        if self.edge_frame == "world":
            return m.edge_cat
        key = (sample.map_key, sample.episode.start_heading)
        if key not in self._start_frame_cats:
            cats = m.topo.edge_categories(sample.episode.start_heading)
            self._start_frame_cats[key] = torch.from_numpy(cats)
        return self._start_frame_cats[key]

    def near_goals(self) -> list[torch.Tensor]:
        """bool [N] per sample: the nodes of its map whose grid distance to the goal
        (NavGrid.near_distances, up to 8 % longer than the geodesic) is below the episode's goal
        radius, and its path's last node (always). One distance field per goal: a path's
        instructions and an episode's map kinds share theirs (six samples a goal in the
        benchmarks), and the field is what loading a large split spends its time on."""
        by_goal: dict[tuple[str, tuple[float, float], float], list[int]] = {}
        for row, sample in enumerate(self.samples):
            ep = sample.episode
            by_goal.setdefault((ep.scene_id, ep.goal_position, ep.goal_radius), []).append(row)
        near: list[torch.Tensor] = [torch.empty(0)] * len(self)
        for (scene, goal, radius), rows in by_goal.items():
            kinds = sorted({self.samples[r].kind for r in rows})
            points = [self.maps[(scene, kind)].topo.positions for kind in kinds]
            dist = self.grids[scene].near_distances(
                np.asarray(goal, dtype=np.float64), np.concatenate(points), radius
            )
            cuts = np.cumsum([len(p) for p in points])[:-1]
            of_kind = dict(zip(kinds, np.split(dist, cuts), strict=True))
            for r in rows:
                mask = torch.from_numpy(of_kind[self.samples[r].kind] < radius)  # its own copy
                mask[self.samples[r].path[-1]] = True
                near[r] = mask
        return near

    def collate(self, rows: Sequence[int]) -> TensorDict:
        """Padded batch: MAP_* keys (MAP_EDGE_CAT in the data's ``edge_frame``), INSTR_* keys,
        PLAN_TARGET (-1 padded), PLAN_START and EPISODE_ID, batch size [len(rows)];
        EXPERT_GOAL_NODES (False padded) and EXPERT_NEXT_HOP (-1 padded) too where the data was
        loaded with ``goal_nodes`` and ``next_hops``."""
        samples = [self.samples[int(r)] for r in rows]
        if not samples:
            raise ValueError("PlannerData.collate: no rows")
        maps = [self.maps[s.map_key] for s in samples]

        def pad(items: list[torch.Tensor], value: float) -> torch.Tensor:
            return pad_sequence(items, batch_first=True, padding_value=value)

        def ones(n: int) -> torch.Tensor:
            return torch.ones(n, dtype=torch.bool)

        tokens = [torch.tensor(s.tokens, dtype=torch.int64) for s in samples]
        paths = [torch.tensor(s.path, dtype=torch.int64) for s in samples]
        extra = {}
        if self.goal_nodes is not None:
            extra[keys.EXPERT_GOAL_NODES] = pad([self.goal_nodes[int(r)] for r in rows], False)
        if self.next_hops is not None:
            n = max(m.topo.num_nodes for m in maps)
            hops = torch.full((len(samples), n, n), -1, dtype=torch.int64)
            for i, s in enumerate(samples):
                table = self.next_hops[s.map_key]
                hops[i, : len(table), : len(table)] = table
            extra[keys.EXPERT_NEXT_HOP] = hops
        return TensorDict(
            {
                keys.MAP_NODE_FEAT: pad([m.node_feat for m in maps], 0.0),
                keys.MAP_NODE_MASK: pad([ones(m.topo.num_nodes) for m in maps], False),
                keys.MAP_EDGE_INDEX: pad([m.edge_index for m in maps], 0),
                keys.MAP_EDGE_CAT: pad([self.edge_cat(int(r)) for r in rows], 0),
                keys.MAP_EDGE_MASK: pad([ones(len(m.edge_cat)) for m in maps], False),
                keys.INSTR_TOKENS: pad(tokens, 0),
                keys.INSTR_MASK: pad([ones(len(t)) for t in tokens], False),
                PLAN_TARGET: pad(paths, -1),
                PLAN_START: torch.stack([p[0] for p in paths]),
                keys.EPISODE_ID: torch.tensor([s.episode.episode_id for s in samples]),
                **extra,
            },
            batch_size=[len(samples)],
        )

    def batches(
        self, batch_size: int, rng: np.random.Generator | None = None, pool: int = 0
    ) -> Iterator[tuple[np.ndarray, TensorDict]]:
        """(rows, batch) pairs over all samples: `batch_rows`, each collated."""
        for rows in self.batch_rows(batch_size, rng, pool):
            yield rows, self.collate(rows)

    def batch_rows(
        self,
        batch_size: int,
        rng: np.random.Generator | None = None,
        pool: int = 0,
        min_last: int = 2,
    ) -> list[np.ndarray]:
        """The rows of each batch over all samples, shuffled by `rng` (in order without). A
        last batch of fewer than `min_last` samples joins the one before (BatchNorm needs two
        graphs; data-parallel training asks two per rank).

        `pool` > 0 buckets by map size: each run of `pool` batches' worth of shuffled samples is
        sorted by node count before it is cut, and the batches are shuffled again, so a batch
        pads its maps to similar sizes while it still mixes houses (see `pad_fraction`)."""
        if batch_size < 1 or pool < 0:
            raise ValueError(f"batch_size={batch_size}, pool={pool}: expected >= 1 and >= 0")
        order = rng.permutation(len(self)) if rng is not None else np.arange(len(self))
        if pool:
            size = np.array([self.maps[s.map_key].topo.num_nodes for s in self.samples])
            run = pool * batch_size
            chunks = [order[i : i + run] for i in range(0, len(order), run)]
            order = np.concatenate([c[np.argsort(size[c], kind="stable")] for c in chunks])
        cuts = batch_starts(len(order), batch_size, min_last)
        spans = [(c, cuts[i + 1] if i + 1 < len(cuts) else len(order)) for i, c in enumerate(cuts)]
        if pool and rng is not None:
            spans = [spans[i] for i in rng.permutation(len(spans))]
        return [order[start:stop] for start, stop in spans]

    def pad_fraction(self, batches: Iterable[np.ndarray], steps: bool = True) -> float:
        """Padded share of the map tokens the planner's attention sees over `batches` (row
        arrays): each of a sample's plan steps (`steps`; else once per sample) carries the
        batch's largest map."""
        real = padded = 0
        for rows in batches:
            nodes = np.array([self.topo(int(r)).num_nodes for r in rows])
            weight = np.array([len(self.samples[int(r)].path) if steps else 1 for r in rows])
            real += int((nodes * weight).sum())
            padded += int(nodes.max() * weight.sum())
        return 1.0 - real / padded if padded else 0.0

    def goal_distance(self, row: int, nodes: Sequence[int]) -> np.ndarray:
        """Geodesic metres (NavGrid.geodesic_distance) from each of `nodes` of sample `row`'s
        map to the episode goal."""
        sample = self.samples[row]
        memo = self._goal_dist.setdefault(row, {})
        topo, grid = self.topo(row), self.grids[sample.episode.scene_id]
        goal = np.asarray(sample.episode.goal_position, dtype=np.float64)
        for n in map(int, nodes):
            if n not in memo:
                memo[n] = grid.geodesic_distance(topo.positions[n], goal)
        return np.array([memo[int(n)] for n in nodes], dtype=np.float64)

    def plan_goal_distances(self, row: int, plan: Sequence[int]) -> np.ndarray:
        """Distances of a plan's nodes to the goal for SR / OS / NE: exact geodesics for the last
        node and for every node near the goal radius; elsewhere the goal's grid distance field
        (at most 8 % longer), which is on the same side of the radius. So the last value and
        every comparison with the episode's goal radius are those of exact geodesics, at a
        fraction of their cost."""
        sample = self.samples[row]
        grid = self.grids[sample.episode.scene_id]
        radius = sample.episode.goal_radius
        out, clear = grid.field_distances(
            self.topo(row).positions[np.asarray(plan, dtype=np.int64)],
            np.asarray(sample.episode.goal_position, dtype=np.float64),
            radius,
        )
        clear[-1] = False
        exact = np.flatnonzero(~clear)
        out[exact] = self.goal_distance(row, [plan[i] for i in exact])
        return out


def dataset_map_features(
    source: DatasetMaps,
    scene: str,
    kind: str,
    extractor: NodeFeatureExtractor,
    cache_dir: str | os.PathLike[str],
) -> torch.Tensor:
    """The node features [N, dim] of the dataset's `kind` map of `scene` (cached; the scene is
    loaded only for extractors that read it)."""
    house = source.house(scene) if extractor.reads_house else None
    return map_features(
        source.maps(scene)[kind], source.map_file(scene, kind), extractor, cache_dir, house
    )


def load_planner_data(
    source: DatasetMaps,
    split: str,
    kinds: Sequence[str],
    extractor: NodeFeatureExtractor,
    cache_dir: str | os.PathLike[str],
    max_tokens: int,
    max_path_nodes: int | None = None,
    scenes: Collection[str] | None = None,
    goal_nodes: bool = False,
    next_hops: bool = False,
    edge_frame: str = "world",
) -> PlannerData:
    """The split's samples for `kinds` (only those in ``scenes`` where given), with cached node
    features from `extractor`; `goal_nodes` adds each sample's nodes near the goal
    (`PlannerData.near_goals`) to its batches, `next_hops` its map's shortest-path next hops
    (`TopoMap.next_hops`); `edge_frame` is the frame of their edge categories (the planner's
    `PlannerConfig.edge_frame`)."""
    missing = sorted(set(kinds) - set(source.kinds))
    if missing:
        raise ValueError(
            f"{source.root}: the dataset has no maps of kinds {missing} (it has "
            f"{list(source.kinds)})"
        )
    episodes = source.episodes(split)
    if scenes is not None:
        episodes = [ep for ep in episodes if ep.scene_id in scenes]
    if not episodes:
        where = "" if scenes is None else f" in scenes {sorted(scenes)}"
        raise ValueError(f"{source.root}: split {split!r} has no episodes{where}")
    samples, skipped = episode_samples(episodes, kinds, max_tokens, max_path_nodes)
    maps, grids = {}, {}
    for scene in sorted({s.episode.scene_id for s in samples}):
        topos = source.maps(scene)
        grids[scene] = source.grid(scene)
        for kind in kinds:
            feat = dataset_map_features(source, scene, kind, extractor, cache_dir)
            maps[(scene, kind)] = MapTensors.of(topos[kind], feat)
    return PlannerData(samples, maps, grids, skipped, goal_nodes, next_hops, edge_frame)
