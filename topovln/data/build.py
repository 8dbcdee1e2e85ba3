"""Build a dataset folder: houses, episodes in the VLN-CE schema, expert ground truth, node paths
in the maps, and the card.

For every house (split by split; val_seen draws in the train houses right after train does):
generate and save the house, get its maps from the map store (built with SAPIEN the first time,
then cached), draw reference paths, generate ``instructions_per_path`` instructions for each
and check their grounding, drive the expert, and match the path to nodes of each map. Then the
vocabulary is built from the train instructions only, episode ids are given in split order
(unique in the dataset; the instructions of one path share its ``trajectory_id``) and every file
is written. Random streams are seeded by (build seed, split, house seed), so a house's episodes
do not depend on the other houses, and the same seed gives the same bytes.

Example:
    >>> card = build_dataset(DatasetConfig.preset("cpu"), "data/cpu", seed=0)  # doctest: +SKIP
    >>> card["episodes"]  # doctest: +SKIP
    {'train': 252, 'val_seen': 72, 'val_unseen': 84, 'test': 84}
"""

from __future__ import annotations

import contextlib
import json
import multiprocessing
import time
from collections.abc import Callable, Iterable
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from topovln.data.card import EpisodeRecord, PathRecord, dataset_card
from topovln.data.config import DatasetConfig
from topovln.data.episode import Episode, GroundTruth, heading_from_steps
from topovln.data.files import SPLITS, card_file, save_scene, write_split
from topovln.data.nodepaths import NodePathMatcher
from topovln.data.sampling import PathSampler, SampledPath, resample_path
from topovln.expert import ExpertPlanner, path_length
from topovln.io import atomic_write_text
from topovln.language.claims import Instruction
from topovln.language.generator import generate_instructions
from topovln.language.grounding import check_instruction
from topovln.language.vocab import Vocab, tokenize
from topovln.world import House, NavGrid, generate_house, scene_id

T = TypeVar("T")
Progress = Callable[[Iterable[T], str, int], Iterable[T]]
SPLIT_INDEX = {s: i for i, s in enumerate(SPLITS)}
ROOM_STEP = 0.1  # metres between the path points whose rooms are counted


@dataclass
class _Path:
    """A sampled path with its instructions and node paths, before ids are given."""

    sampled: SampledPath
    instructions: list[Instruction]
    failures: list[list[str]]
    record: PathRecord


def _houses(config: DatasetConfig) -> list[tuple[int, tuple[str, ...]]]:
    """(house seed, the splits drawn in it) in build order."""
    train = [(s, ("train", "val_seen")) for s in config.house_seeds("train")]
    return train + [
        (s, (split,)) for split in ("val_unseen", "test") for s in config.house_seeds(split)
    ]


def _rooms_visited(house: House, path: np.ndarray) -> int:
    ids = {
        getattr(house.room_at(float(x), float(y)), "id", None)
        for x, y in resample_path(path, ROOM_STEP)
    }
    return len(ids - {None})


def _prepare(out: Path) -> None:
    """Refuse a non-empty folder that is not a dataset; in an earlier build's folder, remove its
    house files, which the new build may not reuse."""
    if out.exists() and not out.is_dir():
        raise ValueError(f"{out}: exists and is not a folder")
    if out.exists() and any(out.iterdir()) and not card_file(out).is_file():
        raise ValueError(
            f"{out}: folder is not empty and holds no card.json; refusing to build "
            "a dataset into it (give a new or empty folder)"
        )
    for old in (out / "scenes").glob("*.json"):
        old.unlink()


class _HouseBuilder:
    """Draws the paths of one house, with instructions, grounding checks and node paths."""

    def __init__(self, config: DatasetConfig, house: House, sid: str, maps: dict):
        self.config, self.house, self.scene_id = config, house, sid
        grid = NavGrid.from_house(house, config.house.nav_cell, config.house.agent_radius)
        self.sampler = PathSampler(house, grid, ExpertPlanner(grid, config.expert), config)
        self.matchers = {k: NodePathMatcher(m.positions, m.graph(), grid) for k, m in maps.items()}

    def paths(self, split: str, n: int, seed: int) -> list[_Path]:
        cfg = self.config
        key = [seed, SPLIT_INDEX[split], self.house.seed]
        path_rng, text_rng = np.random.default_rng(key + [0]), np.random.default_rng(key + [1])
        out = []
        for _ in range(n):
            p = self.sampler.sample(path_rng)
            instructions = generate_instructions(
                self.house,
                p.reference,
                text_rng,
                cfg.instructions_per_path,
                cfg.instructions,
                start_heading=heading_from_steps(p.heading_steps),
            )
            failures = [check_instruction(self.house, p.reference, ins) for ins in instructions]
            node_paths, reasons = {}, {}
            for kind, matcher in self.matchers.items():
                node_paths[kind], reason = matcher.match(
                    p.reference, cfg.node_max_snap, cfg.node_step
                )
                if reason is not None:
                    reasons[kind] = reason
            record = PathRecord(
                scene_id=self.scene_id,
                length=round(path_length(p.reference), 4),
                geodesic=p.geodesic,
                rooms=_rooms_visited(self.house, p.reference),
                actions=len(p.ground_truth.actions),
                node_paths=node_paths,
                discard_reasons=reasons,
            )
            out.append(_Path(p, instructions, failures, record))
        return out


def _draw_house(
    config: DatasetConfig,
    house_seed: int,
    counts: tuple[tuple[str, int], ...],
    seed: int,
    out: Path,
) -> tuple[dict[str, list[_Path]], float, int]:
    """One house: saved, its maps built (or read from the store) and ``counts`` paths drawn per
    split; with the seconds spent on maps and the number of maps built. Each house draws from
    its own seeds, so houses can be built in any order, in any process."""
    house = generate_house(house_seed, config.house)
    sid = scene_id(house_seed)
    save_scene(out, sid, house)
    store = config.map_store()
    t = time.perf_counter()
    maps = store.get(house, sid, config.maps_seed)
    maps_s = time.perf_counter() - t
    builder = _HouseBuilder(config, house, sid, maps)
    return {split: builder.paths(split, n, seed) for split, n in counts}, maps_s, store.built


def build_dataset(
    config: DatasetConfig,
    out: str | Path,
    seed: int = 0,
    progress: Progress | None = None,
    workers: int = 1,
) -> dict[str, Any]:
    """Build the dataset described by ``config`` into folder ``out``; returns the card.

    ``progress(iterable, desc, total)`` may wrap the loop over houses (a progress bar).
    ``workers`` > 1 builds houses in that many spawned processes (the same dataset).
    """
    start = time.perf_counter()
    if seed < 0:
        raise ValueError(f"seed={seed}: expected an int >= 0")
    if workers < 1:
        raise ValueError(f"workers={workers}: expected an int >= 1")
    out = Path(out)
    _prepare(out)
    index = {s: {h: i for i, h in enumerate(config.house_seeds(s))} for s in SPLITS}
    jobs = [
        (house_seed, tuple((s, config.paths_per_house(s)[index[s][house_seed]]) for s in splits))
        for house_seed, splits in _houses(config)
    ]
    with contextlib.ExitStack() as stack:
        if workers > 1:
            pool = stack.enter_context(
                ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"))
            )
            futures = [pool.submit(_draw_house, config, h, c, seed, out) for h, c in jobs]
            results: Iterable = (f.result() for f in futures)  # in house order
        else:
            results = (_draw_house(config, h, c, seed, out) for h, c in jobs)
        loop = progress(results, "dataset houses", len(jobs)) if progress else results
        drawn: dict[str, list[_Path]] = {s: [] for s in SPLITS}
        maps_time, maps_built = 0.0, 0
        for paths, maps_s, built in loop:
            for split, items in paths.items():
                drawn[split] += items
            maps_time, maps_built = maps_time + maps_s, maps_built + built

    vocab = Vocab.build(ins.text for p in drawn["train"] for ins in p.instructions)
    episode_id = trajectory_id = 0
    records: dict[str, list[PathRecord]] = {}
    for split in SPLITS:
        episodes: list[Episode] = []
        truth: dict[int, GroundTruth] = {}
        for p in drawn[split]:
            trajectory_id += 1
            s = p.sampled
            for ins, failures in zip(p.instructions, p.failures, strict=True):
                episode_id += 1
                episodes.append(
                    Episode(
                        episode_id=episode_id,
                        trajectory_id=trajectory_id,
                        scene_id=p.record.scene_id,
                        start_position=tuple(s.start.tolist()),
                        start_heading=heading_from_steps(s.heading_steps),
                        goal_position=tuple(s.goal.tolist()),
                        goal_radius=config.goal_radius,
                        instruction_text=ins.text,
                        instruction_tokens=tuple(vocab.encode(ins.text, config.max_tokens)),
                        reference_path=tuple(tuple(q) for q in s.reference.tolist()),
                        geodesic_distance=s.geodesic,
                        node_paths=dict(p.record.node_paths),
                    )
                )
                truth[episode_id] = s.ground_truth
                p.record.episodes.append(
                    EpisodeRecord(
                        episode_id, len(ins.text.split()), len(tokenize(ins.text)), failures
                    )
                )
        write_split(out, split, episodes, truth, vocab)
        records[split] = [p.record for p in drawn[split]]

    plain = json.loads(json.dumps(asdict(config)))  # tuples as lists, as the file holds them
    plain.pop("maps_cache")  # where maps are cached does not change the dataset
    extra = {
        "format": "VLN-CE episodes (y-up positions, xyzw quaternions); node paths in "
        "info.node_paths; see topovln.data",
        "seed": seed,
        "config": plain,
    }
    card = dataset_card(records, config.maps.kinds, config.max_tokens, len(vocab), extra)
    card["timing"] = {
        "build_s": round(time.perf_counter() - start, 1),
        "maps_s": round(maps_time, 1),
        "maps_built": maps_built,
        "workers": workers,
    }
    atomic_write_text(card_file(out), json.dumps(card, indent=1) + "\n")
    return card
