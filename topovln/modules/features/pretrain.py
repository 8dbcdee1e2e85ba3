"""Pretrain the node encoder on free labels, then save it frozen: CE(room) + w * BCE(objects).

Example:
    >>> result = pretrain_encoder(FeatureConfig.preset("cpu"), train_views, val_views, seed=0)
    >>> save_encoder("models/features/pretrained-r2r.pt", result)  # doctest: +SKIP
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
import torch
import torch.nn.functional as F

from topovln.io import atomic_path, file_digest
from topovln.modules.features.config import FeatureConfig
from topovln.modules.features.labels import NO_ROOM, OBJECT_NAMES, Views
from topovln.modules.features.network import PanoramaFeatureNet
from topovln.world.house import ROOM_TYPES

FORMAT_VERSION = 1
# The fields that shape the network and its inputs; the rest only steer pretraining.
ARCH_FIELDS = ("feat_dim", "depth_scale", "conv_channels", "conv_kernels", "conv_strides")
# What else shapes the pretrained weights: a file pretrained otherwise is not this recipe's.
PRETRAIN_FIELDS = (
    "epochs",
    "batch_size",
    "lr",
    "weight_decay",
    "extra_views_per_house",
    "dataset_houses",
    "encoder_houses",
    "min_object_fraction",
    "object_loss_weight",
)
EVAL_BATCH = 128


@dataclass
class PretrainResult:
    """A pretrained encoder (in eval mode) and its label metrics per split ("train", "val")."""

    model: PanoramaFeatureNet
    config: FeatureConfig
    metrics: dict[str, float]


def _loss(
    model: PanoramaFeatureNet, views: Views, rows: np.ndarray, config: FeatureConfig
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    _, room_logits, object_logits = model(views.inputs(rows, config.depth_scale))
    room = torch.from_numpy(views.room[rows])
    objects = torch.from_numpy(views.objects[rows]).float()
    has_room = room != NO_ROOM
    room_loss = (
        F.cross_entropy(room_logits[has_room], room[has_room])
        if has_room.any()
        else room_logits.sum() * 0.0
    )
    loss = room_loss + config.object_loss_weight * F.binary_cross_entropy_with_logits(
        object_logits, objects
    )
    return loss, room_logits, object_logits


@torch.no_grad()
def label_metrics(
    model: PanoramaFeatureNet, views: Views, config: FeatureConfig
) -> dict[str, float]:
    """Loss, room accuracy (views inside a room) and micro precision / recall / F1 of the
    visible objects (threshold 0.5), with the model in eval mode."""
    was_training = model.training
    model.eval()
    losses, room_hits, rooms, tp, fp, fn = [], 0, 0, 0, 0, 0
    for start in range(0, len(views), EVAL_BATCH):
        rows = np.arange(start, min(start + EVAL_BATCH, len(views)))
        loss, room_logits, object_logits = _loss(model, views, rows, config)
        losses.append(float(loss) * len(rows))
        room = views.room[rows]
        inside = room != NO_ROOM
        room_hits += int((room_logits.argmax(1).numpy() == room)[inside].sum())
        rooms += int(inside.sum())
        pred, true = object_logits.numpy() > 0, views.objects[rows]
        tp, fp, fn = (
            tp + int((pred & true).sum()),
            fp + int((pred & ~true).sum()),
            fn + int((~pred & true).sum()),
        )
    model.train(was_training)
    precision = tp / max(tp + fp, 1)
    recall = tp / max(tp + fn, 1)
    return {
        "loss": sum(losses) / max(len(views), 1),
        "room_accuracy": room_hits / max(rooms, 1),
        "object_precision": precision,
        "object_recall": recall,
        "object_f1": 2 * precision * recall / max(precision + recall, 1e-12),
    }


def pretrain_encoder(
    config: FeatureConfig,
    train: Views,
    val: Views | None,
    seed: int,
    log: Callable[[dict[str, float], int], None] | None = None,
) -> PretrainResult:
    """Train a PanoramaFeatureNet on labelled views (AdamW, cosine decay); `log(metrics, epoch)`
    receives the train loss and, with `val`, the validation metrics after every epoch."""
    if len(train) < 2:
        raise ValueError(f"pretrain_encoder: {len(train)} training views; need at least 2")
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(seed)
        model = PanoramaFeatureNet(config, len(ROOM_TYPES), len(OBJECT_NAMES))
    rng = np.random.default_rng(seed)
    opt = torch.optim.AdamW(model.parameters(), lr=config.lr, weight_decay=config.weight_decay)
    steps_per_epoch = math.ceil(len(train) / config.batch_size)
    sched = torch.optim.lr_scheduler.LambdaLR(
        opt, lambda s: 0.5 * (1 + math.cos(math.pi * s / (config.epochs * steps_per_epoch)))
    )
    for epoch in range(config.epochs):
        model.train()
        order = rng.permutation(len(train))
        # A final batch of one view would give BatchNorm a single sample: fold it in.
        cuts = list(range(0, len(order), config.batch_size))
        if len(order) - cuts[-1] == 1 and len(cuts) > 1:
            cuts.pop()
        total = 0.0
        for i, start in enumerate(cuts):
            end = cuts[i + 1] if i + 1 < len(cuts) else len(order)
            loss, _, _ = _loss(model, train, order[start:end], config)
            opt.zero_grad()
            loss.backward()
            opt.step()
            sched.step()
            total += float(loss.detach()) * (end - start)
        if log is not None:
            metrics = {"train/loss": total / len(train)}
            if val is not None and len(val):
                metrics |= {f"val/{k}": v for k, v in label_metrics(model, val, config).items()}
            log(metrics, epoch)
    model.eval()
    metrics = {f"train/{k}": v for k, v in label_metrics(model, train, config).items()}
    if val is not None and len(val):
        metrics |= {f"val/{k}": v for k, v in label_metrics(model, val, config).items()}
    return PretrainResult(model, config, metrics)


def save_encoder(
    path: str | os.PathLike[str], result: PretrainResult, trained_on: dict[str, str] | None = None
) -> Path:
    """Write the encoder checkpoint atomically; returns the path. ``trained_on`` names the views'
    source (e.g. the dataset folder and its config digest), checked by
    :func:`check_pretrained_for`."""
    path = Path(path)
    state = {
        "trained_on": dict(trained_on or {}),
        "format": FORMAT_VERSION,
        "arch": {k: getattr(result.config, k) for k in ARCH_FIELDS},
        "room_types": list(ROOM_TYPES),
        "object_names": list(OBJECT_NAMES),
        "state_dict": result.model.state_dict(),
        "metrics": result.metrics,
        "pretrain_config": asdict(result.config),
    }
    with atomic_path(path) as tmp:
        torch.save(state, tmp)
    return path


def load_encoder(
    path: str | os.PathLike[str], config: FeatureConfig
) -> tuple[PanoramaFeatureNet, dict[str, Any]]:
    """The frozen encoder (eval mode, no gradients) stored at `path`, and its checkpoint
    metadata. Its architecture must match `config`'s (fields ARCH_FIELDS)."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(
            f"{path}: no pretrained node encoder; pretrain one with the features_pretrain job "
            "(or let planner_train do it: it pretrains when this file is missing)"
        )
    state = torch.load(path, map_location="cpu", weights_only=True)
    if not isinstance(state, dict) or state.get("format") != FORMAT_VERSION:
        raise ValueError(f"{path}: not a topovln node encoder checkpoint (format {FORMAT_VERSION})")
    arch = {k: tuple(v) if isinstance(v, list) else v for k, v in state["arch"].items()}
    wanted = {k: getattr(config, k) for k in ARCH_FIELDS}
    if arch != wanted:
        diff = {k: (arch.get(k), wanted[k]) for k in ARCH_FIELDS if arch.get(k) != wanted[k]}
        raise ValueError(
            f"{path}: encoder architecture differs from FeatureConfig (stored, configured): {diff}"
        )
    if state["room_types"] != list(ROOM_TYPES) or state["object_names"] != list(OBJECT_NAMES):
        raise ValueError(
            f"{path}: encoder labels differ from this topovln's room types / "
            "object categories; pretrain it again"
        )
    known = {f.name for f in fields(FeatureConfig)}
    net_config = FeatureConfig(**{k: v for k, v in arch.items() if k in known})
    model = PanoramaFeatureNet(net_config, len(ROOM_TYPES), len(OBJECT_NAMES))
    model.load_state_dict(state["state_dict"])
    model.eval().requires_grad_(False)
    meta = {
        "metrics": state["metrics"],
        "digest": file_digest(path),
        "trained_on": state.get("trained_on", {}),
        "pretrain_config": state.get("pretrain_config", {}),
    }
    return model, meta


def check_pretrained_for(
    path: str | os.PathLike[str], config: FeatureConfig, trained_on: dict[str, str]
) -> None:
    """A ``ValueError`` unless the encoder at ``path`` was pretrained on ``trained_on`` with
    ``config``'s pretraining settings: an encoder file left from another dataset, another
    version or other settings is never used silently in place of this recipe's."""
    _, meta = load_encoder(path, config)
    stored = meta["trained_on"]
    again = (
        "; pretrain it again (topovln run recipes/features_pretrain.yaml, or delete the file) "
        "or set features.encoder_path to another file"
    )
    if stored != trained_on:
        raise ValueError(
            f"{path}: pretrained on {stored or 'unrecorded views'}, not {trained_on}{again}"
        )
    # A setting newer than the file was pretrained at its default.
    done = {f.name: f.default for f in fields(FeatureConfig)} | meta["pretrain_config"]
    diff = {
        k: (done.get(k), getattr(config, k))
        for k in PRETRAIN_FIELDS
        if done.get(k) != getattr(config, k)
    }
    if diff:
        raise ValueError(
            f"{path}: pretrained with other settings (stored, configured): {diff}{again}"
        )
