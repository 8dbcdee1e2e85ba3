"""Planner checkpoints (written by ``planner_train``) and plan prediction, beside the model so
evaluation and agents load planners without importing the training code.

Example:
    >>> model, pcfg, fcfg, meta = load_planner(path, vocab=vocab)  # doctest: +SKIP
    >>> plans = predict_plans(model, data, batch_size=32)  # doctest: +SKIP
"""

from __future__ import annotations

import os
from collections.abc import Iterator, Mapping
from dataclasses import asdict, fields, replace
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import torch
from tensordict import TensorDictBase

from topovln.io import atomic_path
from topovln.language.vocab import Vocab
from topovln.modules.features import FeatureConfig
from topovln.modules.planner.baseline_gnn import GNNPlanner
from topovln.modules.planner.batch import PlannerInputs
from topovln.modules.planner.cmtp import CMTP
from topovln.modules.planner.config import PlannerConfig
from topovln.modules.planner.factory import build_planner

CHECKPOINT_FORMAT = 1


class Batches(Protocol):
    """Anything that yields (rows, padded planner batch) pairs, like ``PlannerData``."""

    def __len__(self) -> int: ...

    def batches(self, batch_size: int) -> Iterator[tuple[np.ndarray, TensorDictBase]]: ...


def stop_aware(variant: str) -> bool:
    """Whether the variant decides when to stop (cmtp_ns runs max_steps and has no SR / NE)."""
    return variant != "cmtp_ns"


@torch.no_grad()
def predict_plans(
    model: CMTP | GNNPlanner, data: Batches, batch_size: int, max_steps: int | None = None
) -> list[np.ndarray]:
    """The model's plan (node ids, start first) for every sample, in sample order (batches
    move to the model's device)."""
    was_training = model.training
    model.eval()
    device = next(model.parameters()).device
    plans: list[np.ndarray] = [np.zeros(0, np.int64)] * len(data)
    for rows, batch in data.batches(batch_size):
        inputs = PlannerInputs.from_tensordict(batch.to(device))
        nodes, length = (t.cpu() for t in model.plan(inputs, max_steps))
        for r, p, n in zip(rows, nodes.numpy(), length.numpy(), strict=True):
            plans[int(r)] = p[:n].copy()
    model.train(was_training)
    return plans


def planner_state(
    model: CMTP | GNNPlanner,
    features: FeatureConfig,
    feature_digest: str,
    map_kind: str,
    vocab: Vocab,
    **extra: Any,
) -> dict[str, Any]:
    """What a planner checkpoint holds for :func:`load_planner` (``extra`` adds training state:
    epoch, history, optimiser, ...; ``epoch`` and ``history`` default to 0 and []). The
    vocabulary's words travel with the weights, so that the model reads any dataset's tokens
    (``load_planner(path, vocab=...)``)."""
    return {
        "format": CHECKPOINT_FORMAT,
        "planner_config": asdict(model.config),
        "features": asdict(features),
        "feature_digest": feature_digest,
        "map_kind": map_kind,
        "vocab_digest": vocab.digest,
        "vocab_words": list(vocab.words),
        "model": {k: v.cpu() for k, v in model.state_dict().items()},
        "epoch": 0,
        "history": [],
        **extra,
    }


def save_planner_checkpoint(path: str | os.PathLike[str], state: dict[str, Any]) -> Path:
    path = Path(path)
    with atomic_path(path) as tmp:
        torch.save(state, tmp)
    return path


def read_planner_checkpoint(path: str | os.PathLike[str]) -> dict[str, Any]:
    """A planner checkpoint's contents; a missing or foreign file raises naming it."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such planner checkpoint")
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # truncated or foreign file
        raise ValueError(f"{path}: not a topovln planner checkpoint ({e})") from None
    if not isinstance(state, dict) or state.get("format") != CHECKPOINT_FORMAT:
        what = " (it is a controller file)" if isinstance(state, dict) and "config" in state else ""
        raise ValueError(
            f"{path}: not a topovln planner checkpoint (format {CHECKPOINT_FORMAT}){what}"
        )
    return state


def _tuples(cls: type, data: dict[str, Any]) -> Any:
    """A frozen config dataclass from its asdict() form (lists back to tuples)."""
    names = {f.name for f in fields(cls)}
    return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in data.items() if k in names})


def checkpoint_planner_config(state: Mapping[str, Any]) -> PlannerConfig:
    """The planner config a checkpoint's contents record (fields added since it was written take
    their defaults, which is what it was trained with)."""
    return _tuples(PlannerConfig, state["planner_config"])


# The state-dict key of both planners' word embedding (LanguageEncoder.word), rows by token id.
WORD_EMBEDDING = "language.word.weight"

DECODING_FIELDS = (
    "neighbours_only",
    "beam_width",
    "max_steps",
    "connect_hops",
    "goal_decoding",
    "goal_candidates",
    "goal_replan",
)


def load_planner(
    path: str | os.PathLike[str],
    decoding: Mapping[str, Any] | None = None,
    vocab: Vocab | None = None,
) -> tuple[CMTP | GNNPlanner, PlannerConfig, FeatureConfig, dict[str, Any]]:
    """(model in eval mode, its planner config, its feature config, checkpoint metadata:
    "feature_digest", "map_kind", "epoch", "history", "vocab_digest", "vocab_words", "dataset"
    (the last three None in older files), "tokens_translated").

    `decoding` overrides how plans are decoded without touching the weights: any of
    DECODING_FIELDS (e.g. {"neighbours_only": True} for a model trained without the mask).
    `vocab`, a dataset's vocabulary, makes the model read that dataset's token ids: where the
    checkpoint was trained with another vocabulary its word embedding rows are reordered to the
    dataset's ids by word (:func:`_token_translation`; "tokens_translated" True, and the config's
    vocab_size the dataset's)."""
    state = read_planner_checkpoint(path)
    pcfg = checkpoint_planner_config(state)
    unknown = sorted(set(decoding or {}) - set(DECODING_FIELDS))
    if unknown:
        raise ValueError(
            f"load_planner({path}): {unknown} are no decoding fields {DECODING_FIELDS}"
        )
    pcfg = replace(pcfg, **(decoding or {}))
    fcfg = _tuples(FeatureConfig, state["features"])
    meta = {k: state[k] for k in ("feature_digest", "map_kind", "epoch", "history")}
    # absent in older checkpoints: vocab_digest before Dec 2026, vocab_words before 2026-12-23
    for key in ("vocab_digest", "vocab_words", "dataset"):
        meta[key] = state.get(key)
    weights = dict(state["model"])
    table = None if vocab is None else _token_translation(meta, vocab, str(path))
    if table is not None:
        weights[WORD_EMBEDDING] = weights[WORD_EMBEDDING][torch.as_tensor(table)]
        pcfg = replace(pcfg, vocab_size=len(table))
    meta["tokens_translated"] = table is not None
    model = build_planner(pcfg)
    model.load_state_dict(weights)
    return model.eval(), pcfg, fcfg, meta


def _token_translation(meta: Mapping[str, Any], vocab: Vocab, where: str) -> tuple[int, ...] | None:
    """For every id of `vocab`, a dataset's vocabulary, the id of the same word in the
    vocabulary of the planner checkpoint whose metadata is `meta` (:func:`load_planner`'s);
    None where that is `vocab` itself. Two datasets' vocabularies differ as soon as their train
    instructions differ (ids go by first occurrence), even with the same words, so reading one's
    ids with the other's would silently garble the instructions; a checkpoint that records only
    its vocabulary's digest and differs raises, naming `where`."""
    digest, words = meta.get("vocab_digest"), meta.get("vocab_words")
    if digest == vocab.digest:
        return None
    if words is not None:
        return vocab.translation(Vocab(tuple(words)))
    trained_on = f", dataset {meta['dataset']}" if meta.get("dataset") else ""
    raise ValueError(
        f"{where}: was trained with another vocabulary (digest {digest}{trained_on}) than the "
        f"dataset's (digest {vocab.digest}), and its checkpoint predates recorded vocabulary "
        "words: evaluate it on the dataset it was trained on"
    )
