"""Episode datasets in the VLN-CE schema: build, read, describe.

    build_dataset(DatasetConfig.preset("cpu"), "data/topovln-cpu", seed=0)   # -> card
    load_split("data/topovln-cpu", "train")        # -> list[Episode] (world frame)
    load_ground_truth("data/topovln-cpu", "train") # -> {episode_id: GroundTruth}
    load_vocab("data/topovln-cpu")                 # -> Vocab (built from train)
    load_scene("data/topovln-cpu", ep.scene_id)    # -> House

Modules: config (DatasetConfig), vlnce (frame conversion), episode (records and their VLN-CE
dictionaries), files (the folder layout, strict readers), sampling (R2R-style paths, expert
ground truth), nodepaths (paths in topological maps), card (statistics), build. The commands
(`topovln data ...`) and the episode drawing are in topovln.commands.data.
Names are imported on first use, so reading episodes does not load the map builder.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "DatasetConfig": "topovln.data.config",
    "SPLITS": "topovln.data.files",
    "Episode": "topovln.data.episode",
    "GroundTruth": "topovln.data.episode",
    "build_dataset": "topovln.data.build",
    "find_episode": "topovln.data.files",
    "load_card": "topovln.data.files",
    "load_ground_truth": "topovln.data.files",
    "load_scene": "topovln.data.files",
    "load_split": "topovln.data.files",
    "load_vocab": "topovln.data.files",
}

__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module 'topovln.data' has no attribute {name!r}")
    return getattr(importlib.import_module(_EXPORTS[name]), name)
