"""``job: dataset``: build a VLN-CE episode dataset (see topovln.data) and log its card.

The card's headline numbers go to the run's metrics (episodes per split, instruction length,
vocabulary size, discard rates, grounding pass rate, build time); ``card.json`` is copied into
the run, and one episode per split is drawn on its house plan.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from topovln.commands.data import draw_episode
from topovln.data.build import build_dataset
from topovln.data.config import DatasetConfig
from topovln.data.files import SPLITS, card_file, load_ground_truth, load_scene, load_split
from topovln.io import atomic_write_text
from topovln.recipes import Recipe, register_job
from topovln.tracking import Run, progress


@dataclass(frozen=True)
class DatasetJobConfig:
    """A dataset build run by a recipe.

    Fields:
        out: dataset folder (new, empty, or an earlier build's, which is replaced).
        dataset: what is built (DatasetConfig; its preset is the recipe's ``preset``).
        workers: processes building houses in parallel (the dataset does not depend on it).
    """

    out: str = "data/topovln-cpu"
    dataset: DatasetConfig = field(default_factory=DatasetConfig)
    workers: int = 1

    def __post_init__(self) -> None:
        if not self.out:
            raise ValueError("out: expected a folder path, got ''")
        if self.workers < 1:
            raise ValueError(f"workers={self.workers}: expected an int >= 1")

    @classmethod
    def preset(cls, name: str) -> DatasetJobConfig:
        return cls(out=f"data/topovln-{name}", dataset=DatasetConfig.preset(name))


def card_metrics(card: dict) -> dict[str, float]:
    """The card's headline numbers, flat (``data/...`` names)."""
    out = {f"data/episodes/{s}": n for s, n in card["episodes"].items()}
    out["data/vocab_size"] = card["vocab_size"]
    out["data/instruction_words_mean"] = card["instruction_words"].get("mean", 0.0)
    out["data/grounding_pass_rate"] = card["grounding"]["pass_rate"] or 0.0
    for kind, rates in card["discard_rates"].items():
        for split, rate in rates.items():
            if rate is not None:
                out[f"data/discard_rate/{kind}/{split}"] = rate
    out["data/build_s"] = card["timing"]["build_s"]
    return out


@register_job("dataset", config=DatasetJobConfig)
def run_dataset(recipe: Recipe[DatasetJobConfig], run: Run) -> dict:
    cfg = recipe.config
    card = build_dataset(cfg.dataset, cfg.out, recipe.seed, progress, cfg.workers)
    metrics = card_metrics(card)
    run.log_scalars(metrics, step=0)
    atomic_write_text(run.dir / "card.json", card_file(cfg.out).read_text(encoding="utf-8"))
    for step, split in enumerate(SPLITS):
        episodes = load_split(cfg.out, split)
        if not episodes:
            continue
        ep = episodes[0]
        truth = load_ground_truth(cfg.out, split)[ep.episode_id]
        img = draw_episode(load_scene(cfg.out, ep.scene_id), ep, truth, split)
        run.log_image(f"data/episode_{split}", img[..., ::-1], step=step)  # BGR -> RGB
    return {**metrics, "out": cfg.out}
