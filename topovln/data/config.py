"""What a dataset build makes: splits, houses, episode sampling, instructions, maps.

House seeds are disjoint across splits by construction: house ``i`` of split ``s`` has seed
``house_seed + SPLIT_SEED_OFFSET[s] + i``, and every split holds fewer than ``SPLIT_SEED_STRIDE``
houses. ``val_seen`` reuses the train houses (new episodes in seen houses, as in R2R).

Example:
    >>> cfg = DatasetConfig.preset("cpu")
    >>> cfg.house_seeds("val_unseen")
    (10000, 10001)
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import asdict, dataclass, field, fields

from topovln.data.files import SPLITS
from topovln.expert import ExpertConfig
from topovln.language.config import InstructionConfig
from topovln.maps import MapsConfig, MapStore
from topovln.sim import PanoramaConfig, SimConfig
from topovln.world import HouseConfig, MeshSceneConfig

SPLIT_SEED_STRIDE = 10_000
# val_seen shares the train houses, so it has no offset of its own.
SPLIT_SEED_OFFSET = {"train": 0, "val_unseen": SPLIT_SEED_STRIDE, "test": 2 * SPLIT_SEED_STRIDE}
PRESETS = ("cpu", "paper")
# Mesh scene settings at these values leave a config's digest as it was before they existed.
_MESH_DEFAULTS = {"scenes_dir": "", "mesh": MeshSceneConfig()}


@dataclass(frozen=True)
class DatasetConfig:
    """A dataset build (the recipe's ``dataset`` section; see ``DatasetConfig.preset``).

    Fields:
        train_houses: houses of the train split (val_seen uses the same ones), 1..9999.
        val_unseen_houses: houses of val_unseen, 0..9999 (0 leaves the split empty).
        test_houses: houses of test, 0..9999 (0 leaves the split empty).
        train_paths: reference paths of the train split, spread evenly over its houses; each
            path gives ``instructions_per_path`` episodes.
        val_seen_paths: paths of val_seen (in the train houses).
        val_unseen_paths: paths of val_unseen.
        test_paths: paths of test.
        instructions_per_path: instructions per path, each its own episode sharing the path's
            ``trajectory_id`` (R2R: 3).
        house_seed: base of the house seeds (see the module docstring); episodes and
            instructions are drawn from the build seed, so one set of houses (and its cached
            maps) serves every build seed.
        house: the house generator's settings.
        min_geodesic: shortest geodesic start-goal distance of an episode, metres (R2R-like: 5).
        max_geodesic: longest geodesic start-goal distance, metres (20).
        reference_step: largest spacing of the stored reference path's points, metres; the
            expert's polyline is resampled to equal steps of at most this (VLN-CE: ~0.5-1 m).
        goal_radius: radius of the episode goal (VLN-CE: 3.0 m, the success distance).
        max_tokens: instruction token ids are padded with 0 or truncated to this length
            (VLN-CE: 200).
        max_expert_steps: an expert that has not stopped within this many actions fails its
            path, which is then redrawn.
        sample_tries: start points tried per path before the build gives up on a house.
        node_max_snap: an episode's node path in a map is discarded when its start or goal is
            farther than this from the closest node, metres (paper: 2).
        node_step: spacing, metres, of the reference path points matched to their closest node.
        instructions: the instruction generator's settings.
        expert: the expert that drives the ground-truth actions of ``{split}_gt.json.gz``.
        maps: how the topological maps are built (part of the map cache key).
        sim: the renderer of the map node panoramas (part of the map cache key); its forward
            step, turn angle and sliding also drive the ground-truth expert.
        maps_cache: folder of the map store (``topovln.maps.MapStore``), shared with other jobs.
        maps_seed: exploration seed of the maps; node paths index the maps built with it.
        scenes_dir: where episodes' mesh scene ids (``mp3d/<scan>/<scan>.glb``, any id with a
            mesh suffix) are found; empty: the dataset folder's ``scenes/``. Generated houses
            are always ``scenes/<scene_id>.json`` in the dataset folder.
        mesh: how mesh scenes are loaded (up axis, scale, floor, step and agent heights).
    """

    train_houses: int = 6
    val_unseen_houses: int = 2
    test_houses: int = 2
    train_paths: int = 84
    val_seen_paths: int = 24
    val_unseen_paths: int = 28
    test_paths: int = 28
    instructions_per_path: int = 3
    house_seed: int = 0
    house: HouseConfig = field(default_factory=HouseConfig)
    min_geodesic: float = 5.0
    max_geodesic: float = 20.0
    reference_step: float = 0.5
    goal_radius: float = 3.0
    max_tokens: int = 200
    max_expert_steps: int = 800
    sample_tries: int = 500
    node_max_snap: float = 2.0
    node_step: float = 0.1
    instructions: InstructionConfig = field(default_factory=InstructionConfig)
    expert: ExpertConfig = field(default_factory=ExpertConfig)
    maps: MapsConfig = field(default_factory=MapsConfig)
    sim: SimConfig = field(default_factory=SimConfig)
    maps_cache: str = "cache/maps"
    maps_seed: int = 0
    scenes_dir: str = ""
    mesh: MeshSceneConfig = field(default_factory=MeshSceneConfig)

    def __post_init__(self) -> None:
        def bad(name: str, allowed: str) -> ValueError:
            return ValueError(f"DatasetConfig.{name}={getattr(self, name)!r}: expected {allowed}")

        for f in fields(self):
            v = getattr(self, f.name)
            if f.type in ("int", "float") and (
                isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v)
            ):
                raise bad(f.name, f"a finite {f.type}")
        if not 1 <= self.train_houses < SPLIT_SEED_STRIDE:
            raise bad("train_houses", f"1..{SPLIT_SEED_STRIDE - 1}")
        for split in ("val_unseen", "test"):
            if not 0 <= getattr(self, f"{split}_houses") < SPLIT_SEED_STRIDE:
                raise bad(f"{split}_houses", f"0..{SPLIT_SEED_STRIDE - 1}")
        for split in SPLITS:
            name = f"{split}_paths"
            if getattr(self, name) < 0:
                raise bad(name, "an int >= 0")
            if getattr(self, name) > 0 and not self.houses(split):
                raise bad(name, f"0, since the split has no houses ({split}_houses=0)")
        if self.train_paths < 1:
            raise bad("train_paths", "an int >= 1 (the vocabulary is built from train)")
        for name in ("instructions_per_path", "max_tokens", "max_expert_steps", "sample_tries"):
            if getattr(self, name) < 1:
                raise bad(name, "an int >= 1")
        for name in ("house_seed", "maps_seed"):
            if getattr(self, name) < 0:
                raise bad(name, "an int >= 0")
        if not 0 < self.min_geodesic < self.max_geodesic:
            raise bad("min_geodesic", f"metres in (0, max_geodesic={self.max_geodesic!r})")
        for name in ("reference_step", "goal_radius", "node_max_snap", "node_step"):
            if not getattr(self, name) > 0:
                raise bad(name, "metres > 0")
        if not self.maps_cache:
            raise bad("maps_cache", "a folder path")

    @classmethod
    def preset(cls, name: str) -> DatasetConfig:
        """ "cpu": 6 train houses (252 train episodes, 72 val_seen), 2 val_unseen and 2 test
        houses (84 episodes each): minutes to build on two cores. "paper": R2R / VLN-CE scale,
        61 train houses (10.8k train episodes, 0.8k val_seen), 11 val_unseen houses (1.8k) and
        18 test houses (3.4k), with the paper's panoramas for the maps."""
        if name == "cpu":
            return cls()
        if name == "paper":
            return cls(
                train_houses=61,
                val_unseen_houses=11,
                test_houses=18,
                train_paths=3606,
                val_seen_paths=260,
                val_unseen_paths=613,
                test_paths=1136,
                sim=SimConfig(pano=PanoramaConfig.preset("paper")),
            )
        raise ValueError(f"DatasetConfig preset {name!r}: expected one of {list(PRESETS)}")

    def map_store(self) -> MapStore:
        """The map store holding the maps that this dataset's node paths index."""
        return MapStore(
            self.maps_cache,
            self.maps,
            self.sim,
            grid_cell=self.house.nav_cell,
            agent_radius=self.house.agent_radius,
        )

    def digest(self) -> str:
        """A short digest of the whole config (houses, maps, renderer, episode counts); the
        mesh scene settings count only where they differ from the defaults, so configs from
        before mesh scenes keep their digests."""
        plain = asdict(self)
        for name in ("scenes_dir", "mesh"):
            if getattr(self, name) == _MESH_DEFAULTS[name]:
                plain.pop(name)
        blob = json.dumps(plain, sort_keys=True, default=str)
        return hashlib.sha256(blob.encode()).hexdigest()[:16]

    def houses(self, split: str) -> int:
        """Number of houses of ``split``."""
        if split == "val_seen":
            return self.train_houses
        return getattr(self, f"{_check(split)}_houses")

    def paths(self, split: str) -> int:
        """Number of reference paths of ``split``."""
        return getattr(self, f"{_check(split)}_paths")

    def house_seeds(self, split: str) -> tuple[int, ...]:
        """Seeds of the houses of ``split`` (val_seen: the train houses)."""
        offset = SPLIT_SEED_OFFSET["train" if split == "val_seen" else _check(split)]
        return tuple(self.house_seed + offset + i for i in range(self.houses(split)))

    def paths_per_house(self, split: str) -> tuple[int, ...]:
        """Paths drawn in each house of ``split``: an even share, the first houses one more."""
        n, k = self.paths(split), self.houses(split)
        return tuple(n // k + (i < n % k) for i in range(k)) if k else ()


def _check(split: str) -> str:
    if split not in SPLITS:
        raise ValueError(f"unknown split {split!r}: expected one of {list(SPLITS)}")
    return split
