"""A dataset folder on disk: reading and writing its gzipped VLN-CE files.

Layout::

    DIR/card.json                          statistics of the build (topovln.data.card)
    DIR/scenes/<scene_id>.json             the houses (topovln.world.save_house); episodes
                                           may name mesh files instead (load_scene)
    DIR/<split>/<split>.json.gz            {"episodes": [...], "instruction_vocab": {...}}
    DIR/<split>/<split>_gt.json.gz         {"<episode_id>": {"locations", "forward_steps",
                                             "actions"}}

Files are written atomically and byte-for-byte reproducibly (gzip without a timestamp, JSON in
a fixed key order). Every reader validates strictly: a truncated gzip, bad JSON, a missing field
or a wrong type raises ``ValueError`` naming the file, the episode and the field.

Example:
    >>> episodes = load_split("data/topovln-cpu", "val_unseen")   # doctest: +SKIP
    >>> house = load_scene("data/topovln-cpu", episodes[0].scene_id)   # doctest: +SKIP
"""

from __future__ import annotations

import gzip
import json
import os
import zlib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from topovln.data.episode import (
    Episode,
    GroundTruth,
    episode_from_vlnce,
    episode_to_vlnce,
    ground_truth_from_vlnce,
    ground_truth_to_vlnce,
)
from topovln.io import atomic_write_bytes, atomic_write_text
from topovln.language.vocab import Vocab
from topovln.world import (
    House,
    MeshScene,
    MeshSceneConfig,
    is_mesh_scene,
    load_house,
    load_mesh_scene,
)

SPLITS = ("train", "val_seen", "val_unseen", "test")
PathLike = str | os.PathLike[str]


def episodes_file(root: PathLike, split: str) -> Path:
    return Path(root) / split / f"{split}.json.gz"


def ground_truth_file(root: PathLike, split: str) -> Path:
    return Path(root) / split / f"{split}_gt.json.gz"


def scene_file(root: PathLike, scene_id: str) -> Path:
    return Path(root) / "scenes" / f"{scene_id}.json"


def card_file(root: PathLike) -> Path:
    return Path(root) / "card.json"


def write_gzip_json(path: PathLike, obj: Any) -> None:
    """Write ``obj`` as gzipped JSON, atomically; the same ``obj`` always gives the same bytes."""
    text = json.dumps(obj, separators=(",", ":"), ensure_ascii=False)
    atomic_write_bytes(path, gzip.compress(text.encode("utf-8"), compresslevel=6, mtime=0))


def read_gzip_json(path: PathLike) -> Any:
    """The JSON document of a gzipped file; a truncated or corrupt gzip or bad JSON raises
    ``ValueError`` naming the file."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file")
    try:
        raw = gzip.decompress(path.read_bytes())
    except (EOFError, gzip.BadGzipFile, zlib.error) as e:
        raise ValueError(f"{path}: truncated or corrupt gzip file ({e})") from None
    try:
        return json.loads(raw.decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as e:
        raise ValueError(f"{path}: not valid JSON ({e})") from None


def _check_split(split: str) -> None:
    if split not in SPLITS:
        raise ValueError(f"unknown split {split!r}: expected one of {list(SPLITS)}")


def write_split(
    root: PathLike,
    split: str,
    episodes: Sequence[Episode],
    ground_truth: dict[int, GroundTruth],
    vocab: Vocab,
) -> None:
    """Write ``DIR/<split>/<split>.json.gz`` and ``DIR/<split>/<split>_gt.json.gz``."""
    _check_split(split)
    missing = [ep.episode_id for ep in episodes if ep.episode_id not in ground_truth]
    if missing:
        raise ValueError(f"split {split}: no ground truth for episodes {missing[:5]}")
    write_gzip_json(
        episodes_file(root, split),
        {
            "episodes": [episode_to_vlnce(ep) for ep in episodes],
            "instruction_vocab": vocab.to_vlnce_dict(),
        },
    )
    write_gzip_json(
        ground_truth_file(root, split),
        {str(ep.episode_id): ground_truth_to_vlnce(ground_truth[ep.episode_id]) for ep in episodes},
    )


def _episodes_document(root: PathLike, split: str) -> tuple[Path, dict[str, Any]]:
    _check_split(split)
    path = episodes_file(root, split)
    doc = read_gzip_json(path)
    if not isinstance(doc, dict):
        raise ValueError(f"{path}: expected an object with 'episodes', got {type(doc).__name__}")
    for key, kind in (("episodes", list), ("instruction_vocab", dict)):
        if key not in doc:
            raise ValueError(f"{path}: missing field {key!r}")
        if not isinstance(doc[key], kind):
            raise ValueError(
                f"{path}: field {key!r} is {type(doc[key]).__name__}, expected {kind.__name__}"
            )
    return path, doc


def load_split(root: PathLike, split: str) -> list[Episode]:
    """The episodes of ``split`` in dataset folder ``root``, validated (episode ids unique)."""
    path, doc = _episodes_document(root, split)
    episodes = [episode_from_vlnce(d, str(path), i) for i, d in enumerate(doc["episodes"])]
    seen: dict[int, int] = {}
    for i, ep in enumerate(episodes):
        if ep.episode_id in seen:
            raise ValueError(
                f"{path}: episode {ep.episode_id} (index {i}): field 'episode_id' "
                f"repeats the id of index {seen[ep.episode_id]}"
            )
        seen[ep.episode_id] = i
    return episodes


def load_vocab(root: PathLike, split: str = "train") -> Vocab:
    """The ``instruction_vocab`` block of ``split``'s episode file; when the folder has no such
    file (an imported split alone), the first split's that it has, as VLN-CE files carry the
    same vocabulary in every split."""
    if not episodes_file(root, split).is_file():
        split = next((s for s in SPLITS if episodes_file(root, s).is_file()), split)
    path, doc = _episodes_document(root, split)
    return Vocab.from_vlnce_dict(doc["instruction_vocab"], str(path))


def load_ground_truth(root: PathLike, split: str) -> dict[int, GroundTruth]:
    """The expert runs of ``split``, keyed by episode id."""
    _check_split(split)
    path = ground_truth_file(root, split)
    doc = read_gzip_json(path)
    if not isinstance(doc, dict):
        raise ValueError(
            f"{path}: expected an object of episode id -> ground truth, got {type(doc).__name__}"
        )
    out = {}
    for key, entry in doc.items():
        if not key.isdigit():
            raise ValueError(f"{path}: key {key!r} is not an episode id (a non-negative integer)")
        out[int(key)] = ground_truth_from_vlnce(entry, str(path), key)
    return out


def save_scene(root: PathLike, scene_id: str, house: House) -> Path:
    """Write the house file of ``scene_id`` (the JSON of ``save_house``, readable by all)."""
    path = scene_file(root, scene_id)
    atomic_write_text(path, house.to_json())
    return path


def load_scene(
    root: PathLike,
    scene_id: str,
    scenes_dir: PathLike | None = None,
    mesh: MeshSceneConfig | None = None,
) -> House | MeshScene:
    """The scene of ``scene_id`` in the dataset folder ``root``: a mesh file when the id has a
    mesh suffix (``mp3d/<scan>/<scan>.glb``, under ``scenes_dir``, default ``root/scenes``,
    loaded with ``mesh``), else the house file ``root/scenes/<scene_id>.json``."""
    if is_mesh_scene(scene_id):
        base = Path(scenes_dir) if scenes_dir else Path(root) / "scenes"
        return load_mesh_scene(base / scene_id, mesh, scene_id)
    path = scene_file(root, scene_id)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no house file for scene {scene_id!r}")
    return load_house(path)


def find_episode(root: PathLike, episode_id: int) -> tuple[str, Episode]:
    """(split, episode) of the episode with id ``episode_id`` (ids are unique in a dataset)."""
    for split in SPLITS:
        if not episodes_file(root, split).is_file():
            continue
        for ep in load_split(root, split):
            if ep.episode_id == episode_id:
                return split, ep
    raise ValueError(f"{root}: no episode with id {episode_id} in any split")


def load_card(root: PathLike) -> dict[str, Any]:
    path = card_file(root)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no dataset card (is {root} a dataset folder?)")
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except json.JSONDecodeError as e:
        raise ValueError(f"{path}: not valid JSON ({e})") from None
