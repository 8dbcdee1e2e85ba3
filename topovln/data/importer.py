"""Bring your own episodes: a VLN-CE episode file (R2R-CE style, its ``scene_id`` naming mesh
files such as ``mp3d/<scan>/<scan>.glb``) as a topovln dataset folder.

The folder is what every job reads (``card.json`` with the config, ``<split>/<split>.json.gz``
with the file's episodes and vocabulary, ``<split>/<split>_gt.json.gz``): for each scene, the
mesh is loaded (``config.mesh``, found under ``config.scenes_dir``), its maps are built in the
map store, and each episode gets its node paths and the expert's ground-truth run on the mesh's
navigation grid. Start headings that are not multiples of 15 degrees are rounded (and recorded,
see :class:`topovln.data.episode.Episode`); a start farther than ``START_SNAP`` from the
navigable floor is an error naming the episode, closer ones are moved onto it.

Example:
    >>> card = import_vlnce("R2R_VLNCE/val_unseen.json.gz", "val_unseen", "data/r2r-mesh",
    ...                     replace(DatasetConfig(), scenes_dir="scene_datasets"))  # doctest: +SKIP
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, replace
from pathlib import Path
from typing import Any

import numpy as np

from topovln.data.card import EpisodeRecord, PathRecord, dataset_card
from topovln.data.config import DatasetConfig
from topovln.data.episode import Episode, GroundTruth, episode_from_vlnce
from topovln.data.files import (
    SPLITS,
    card_file,
    load_scene,
    read_gzip_json,
    write_split,
)
from topovln.data.nodepaths import NodePathMatcher
from topovln.data.sampling import PathSampler
from topovln.expert import ExpertPlanner, path_length
from topovln.io import atomic_write_text
from topovln.language.vocab import Vocab, tokenize
from topovln.world import NavGrid
from topovln.world.geometry import TURN_RAD

START_SNAP = 0.3  # metres a start or goal may lie off the navigable floor (moved onto it)


def _read_episodes(path: Path) -> tuple[list[Episode], Vocab]:
    """The episodes and vocabulary of a VLN-CE file (.json.gz or .json)."""
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such episode file")
    if path.suffix == ".gz":
        doc = read_gzip_json(path)
    else:
        try:
            doc = json.loads(path.read_text(encoding="utf-8"))
        except (UnicodeDecodeError, json.JSONDecodeError) as e:
            raise ValueError(f"{path}: not valid JSON ({e})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("episodes"), list):
        raise ValueError(f"{path}: expected an object with an 'episodes' list (VLN-CE format)")
    if "instruction_vocab" not in doc:
        raise ValueError(f"{path}: no 'instruction_vocab' (VLN-CE episode files carry one)")
    episodes = [episode_from_vlnce(d, str(path), i) for i, d in enumerate(doc["episodes"])]
    if not episodes:
        raise ValueError(f"{path}: the file holds no episodes")
    return episodes, Vocab.from_vlnce_dict(doc["instruction_vocab"], str(path))


def _on_floor(source: str, ep: Episode, what: str, xy: tuple, grid: NavGrid) -> tuple:
    """``xy`` itself when navigable, else its nearest navigable point if within
    ``START_SNAP``; raises ``ValueError`` naming the episode otherwise."""
    p = np.asarray(xy, dtype=np.float64)
    if grid.is_navigable(p):
        return tuple(xy)
    snapped = grid.snap(p)
    off = float(np.hypot(*(snapped - p)))
    if off > START_SNAP:
        raise ValueError(
            f"{source}: episode {ep.episode_id}: {what} position ({p[0]:.2f}, {p[1]:.2f}) is "
            f"off the navigable floor of {ep.scene_id} ({off:.2f} m from it, at most "
            f"{START_SNAP} m allowed)"
        )
    return tuple(round(float(v), 4) for v in snapped)


def import_vlnce(
    episodes_path: str | Path, split: str, out: str | Path, config: DatasetConfig
) -> dict[str, Any]:
    """Write the dataset folder ``out`` holding split ``split`` of the VLN-CE file
    ``episodes_path``; returns its card. ``config`` gives the scenes' folder and loading, the
    maps (a scene without room labels gets only the ``ag`` kind), renderer and expert."""
    if split not in SPLITS:
        raise ValueError(f"unknown split {split!r}: expected one of {list(SPLITS)}")
    path, out = Path(episodes_path), Path(out)
    if out.exists() and any(out.iterdir()) and not card_file(out).is_file():
        raise ValueError(f"{out}: folder is not empty and holds no card.json; give a new folder")
    episodes, vocab = _read_episodes(path)
    scenes = sorted({ep.scene_id for ep in episodes})
    loaded = {sid: load_scene(out, sid, config.scenes_dir, config.mesh) for sid in scenes}
    if any(not s.rooms for s in loaded.values()) and "predefined" in config.maps.kinds:
        config = replace(config, maps=replace(config.maps, kinds=("ag",)))
    store = config.map_store()
    kept: list[Episode] = []
    truth: dict[int, GroundTruth] = {}
    records: list[PathRecord] = []
    failures = 0
    for sid in scenes:
        scene = loaded[sid]
        grid = NavGrid.from_scene(scene, config.house.nav_cell, config.house.agent_radius)
        on_floor = [  # checked before the maps are built: a bad file fails fast
            (
                ep,
                _on_floor(str(path), ep, "start", ep.start_position, grid),
                _on_floor(str(path), ep, "goal", ep.goal_position, grid),
            )
            for ep in episodes
            if ep.scene_id == sid
        ]
        maps = store.get(scene, sid, config.maps_seed)
        matchers = {k: NodePathMatcher(m.positions, m.graph(), grid) for k, m in maps.items()}
        sampler = PathSampler(scene, grid, ExpertPlanner(grid, config.expert), config)
        for ep, start, goal in on_floor:
            steps = round(ep.start_heading / TURN_RAD)
            gt = sampler.expert_run(np.asarray(start), steps, np.asarray(goal))
            if gt is None:  # the expert cannot reach the goal on this grid: no ground truth
                failures += 1
                continue
            node_paths, reasons = {}, {}
            for kind, matcher in matchers.items():
                node_paths[kind], reason = matcher.match(
                    ep.reference_xy, config.node_max_snap, config.node_step
                )
                if reason is not None:
                    reasons[kind] = reason
            ep = replace(ep, start_position=start, goal_position=goal, node_paths=node_paths)
            kept.append(ep)
            truth[ep.episode_id] = gt
            record = PathRecord(
                sid,
                round(path_length(ep.reference_xy), 4),
                ep.geodesic_distance,
                0,
                len(gt.actions),
                node_paths,
                reasons,
            )
            words = len(ep.instruction_text.split())
            record.episodes.append(
                EpisodeRecord(ep.episode_id, words, len(tokenize(ep.instruction_text)), [])
            )
            records.append(record)
    if not kept:
        raise ValueError(f"{path}: the expert reached no episode's goal; nothing to evaluate")
    write_split(out, split, kept, truth, vocab)
    rounding = [  # degrees between the file's heading and the rounded one
        abs(math.remainder(ep.heading_rounded_from - math.degrees(ep.start_heading), 360))
        for ep in kept
        if ep.heading_rounded_from is not None
    ]
    plain = json.loads(json.dumps(asdict(config)))
    plain.pop("maps_cache")
    extra = {
        "format": "VLN-CE episodes (y-up positions, xyzw quaternions); node paths in "
        "info.node_paths; imported by topovln data import",
        "imported_from": str(path),
        "config": plain,
        "import": {
            "split": split,
            "episodes_in_file": len(episodes),
            "episodes_kept": len(kept),
            "expert_failures": failures,
            "rounded_headings": len(rounding),
            "mean_rounding_deg": round(float(np.mean(rounding)), 3) if rounding else 0.0,
        },
    }
    card = dataset_card({split: records}, config.maps.kinds, config.max_tokens, len(vocab), extra)
    # The file's instructions are its own: the grounding checker needs room labels and the
    # generator's claims, so nothing was checked.
    card["grounding"] = {"checked": 0, "note": "imported instructions are not checked"}
    card["splits"][split].pop("grounding", None)
    atomic_write_text(card_file(out), json.dumps(card, indent=1) + "\n")
    return card
