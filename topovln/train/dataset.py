"""Opening a built dataset folder for training and evaluation: its houses and maps, with the
build config its card records."""

from __future__ import annotations

from pathlib import Path

from topovln.data.config import DatasetConfig
from topovln.data.files import card_file, load_card
from topovln.data.source import DatasetMaps
from topovln.recipes import build


def open_dataset(root: str | Path, maps_cache: str | Path) -> DatasetMaps:
    """A dataset folder with its houses and maps, from the build config in its card."""
    card = load_card(root)
    if "config" not in card:
        raise ValueError(f"{card_file(root)}: no 'config' block; rebuild the dataset")
    return DatasetMaps(
        root, build(DatasetConfig, card["config"], f"{card_file(root)}: config"), maps_cache
    )
