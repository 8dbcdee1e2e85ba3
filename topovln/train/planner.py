"""Planner training (CleanRL-style explicit loop): teacher-forced batches of episodes, AdamW with
linear warm-up and decay, per-epoch validation, atomic checkpoints each epoch, exact resume.

Every epoch: shuffled batches of `batch_size` samples (padded maps, tokens, ground-truth node
paths); one optimiser step each. Under `torchrun --nproc_per_node N` (see topovln.distributed)
every rank draws the same global batches and trains on every N-th sample of each
(DistributedDataParallel, BatchNorm statistics synchronised over the ranks), with the losses
divided by the global batch's counts (`Means`), so the steps are those of one process with the
same `batch_size`; rank 0 validates, broadcasts the metrics and writes the checkpoints.

Then validation on `val_split`: teacher-forced loss and accuracy, and the plans' SR / OS / NE
(greedy decoding, plan executed by teleporting to its nodes; success = geodesic distance from
the last node to the goal < the episode's radius).
`out_dir/checkpoints/last.pt` is rewritten atomically after every epoch (and every
`checkpoint_every` steps inside one) and `best.pt` whenever the validation SR (OS for cmtp_ns,
which never stops) improves; `resume` continues from such a file with the model, optimiser,
scheduler, epoch (and step in it) and both RNG states restored, so a resumed run ends with the
same weights as an uninterrupted one.

Example:
    >>> cfg = PlannerTrainConfig.preset("cpu")
    >>> source = DatasetMaps("data/topovln-cpu", dataset_config, cfg.maps_cache)  # doctest: +SKIP
    >>> summary = train_planner(cfg, source, "runs/planner", seed=0, log=print)  # doctest: +SKIP
"""

from __future__ import annotations

import os
import shutil
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from topovln import distributed
from topovln.data.config import SPLIT_SEED_OFFSET, SPLIT_SEED_STRIDE
from topovln.data.files import load_vocab
from topovln.data.source import DatasetMaps
from topovln.devices import check_device, make_deterministic, resolve_device, weights_digest
from topovln.io import atomic_path
from topovln.language.vocab import Vocab
from topovln.modules.features import (
    FeatureConfig,
    NodeFeatureExtractor,
    Views,
    build_extractor,
    check_pretrained_for,
    house_views,
    pretrain_encoder,
    save_encoder,
)
from topovln.modules.planner import (
    CMTP,
    GNNPlanner,
    PlannerConfig,
    build_planner,
    param_groups,
)
from topovln.modules.planner.checkpoint import (
    checkpoint_planner_config,
    planner_state,
    predict_plans,
    read_planner_checkpoint,
    save_planner_checkpoint,
    stop_aware,
)
from topovln.modules.planner.loss import Means
from topovln.train.dataset import open_dataset
from topovln.train.planner_data import (
    MAP_KIND_CHOICES,
    PlannerData,
    batch_starts,
    load_planner_data,
    map_kinds,
)
from topovln.world import House, generate_house, scene_id

SELECT_CHOICES = ("last", "best")


@dataclass(frozen=True)
class PlannerTrainConfig:
    """Planner training; `PlannerTrainConfig.preset("cpu" | "paper")`.

    `planner.node_feat_dim` and `planner.vocab_size` are set at training time from the feature
    extractor and the dataset's vocabulary (the values given here are replaced).
    """

    # Dataset folder (topovln data build --out DIR).
    dataset: str = "data/topovln-cpu"
    # Map store the dataset's maps are read from (built there when missing).
    maps_cache: str = "cache/maps"
    # Map kind trained on: "ag", "predefined" or "both" (a sample per episode and kind).
    map_kind: str = "ag"
    # The planner (variant: cmtp, cmtp_bce, cmtp_r, cmtp_ns, gnn).
    planner: PlannerConfig = field(default_factory=lambda: PlannerConfig.preset("paper"))
    # Node features; the "pretrained" encoder is pretrained first when its file is missing.
    features: FeatureConfig = field(default_factory=lambda: FeatureConfig.preset("paper"))
    # Dataset folder whose train houses the pretrained encoder is (or is first) pretrained on,
    # where not `dataset`: say data/topovln-r2r's encoder for a planner trained on the 183-house
    # benchmark, so that only the planner's training houses change. None: `dataset`.
    encoder_dataset: str | None = None
    # Train on the episodes of the first this many train houses only (in scene-id order), and
    # validate on val_seen's episodes in them; 0: every train house. For data-scaling runs.
    train_houses: int = 0
    # Passes over the training samples.
    epochs: int = 30
    # Samples per optimiser step (paper: 16).
    batch_size: int = 16
    # CMTP: plan steps trained per path and batch, drawn at random (0: every step, exact
    # teacher forcing). Each step re-runs the whole map and cross-modal stack, so k steps of a
    # path of T cost about k / T of all of them.
    prefixes_per_path: int = 0
    # With prefixes_per_path: every path's first plan step is among those trained, the others
    # drawn at random (False: all drawn). The first step, taken from the start node alone, is
    # where step-decoded plans most often part from the goal head's (README, "More training
    # houses"); with it always trained, the loss weighs it above the later steps. Measured
    # there: no gain beyond the noise, from the start or as a fine-tune.
    prefix_first: bool = False
    # Bucket batches by map size: sort each run of this many batches' worth of shuffled samples
    # by node count before cutting it (0: no bucketing). Less padding, houses still mixed.
    bucket_pool: int = 0
    # Peak AdamW learning rate (paper: 2e-5).
    lr: float = 2e-5
    # Share of all steps spent warming the learning rate up linearly from 0; it then decays
    # linearly to 0 (BERT / LXMERT's "warmup linear").
    warmup_fraction: float = 0.1
    # AdamW weight decay on all weights but biases and normalisation weights (paper: 0.01).
    weight_decay: float = 0.01
    # Gradient norm clip (0 disables).
    grad_clip: float = 1.0
    # Split validated on after every epoch.
    val_split: str = "val_seen"
    # Which checkpoint `export` copies: "last" (the final epoch) or "best" (best validation SR;
    # OS for cmtp_ns).
    select: str = "last"
    # Where the selected checkpoint is also copied (what evaluation recipes point at); None: none.
    export: str | None = None
    # Checkpoint file (a run's checkpoints/last.pt) to resume from; None starts afresh.
    resume: str | None = None
    # Also rewrite checkpoints/last.pt every this many optimiser steps inside an epoch (0: only
    # after each epoch), so that a long epoch (the paper preset's, a large benchmark's) resumes
    # at its last such step instead of its start, with the same weights at the end.
    checkpoint_every: int = 0
    # Planner checkpoint (a run's checkpoints/*.pt or an exported model) whose weights start
    # this training: a fine-tune, say on one map kind, with a fresh optimiser, schedule and
    # epochs. Its planner config and node features must be this recipe's. None: random weights.
    init: str | None = None
    # GNN baseline checkpoint (variant gnn, trained on the same node features and vocabulary)
    # whose language encoder, instruction projection, start marker and GNN start this CMTP's
    # (not in the paper, where every planner trains from scratch): CMTP reads the map through
    # an encoder already trained to find an instruction's goal. Needs planner.instruction_global
    # and planner.start_marker, and the baseline's GNN and language sizes; with planner.goal_prior
    # the baseline's goal head fills the prior. None: random weights.
    init_encoders: str | None = None
    # With init_encoders: keep those parts (and a goal prior) as loaded (no gradients, BatchNorm
    # statistics unchanged), training only the map encoder, cross-modal layers and heads.
    freeze_encoders: bool = False
    # torch intra-op threads (0 keeps torch's default).
    threads: int = 0
    # Where the model trains: "auto" (CUDA when available), "cpu", "cuda", "cuda:1", ...
    # (checkpoints are saved for the CPU).
    device: str = "auto"

    def __post_init__(self) -> None:
        def bad(name: str, allowed: str) -> ValueError:
            return ValueError(
                f"PlannerTrainConfig.{name}={getattr(self, name)!r}: expected {allowed}"
            )

        if self.map_kind not in MAP_KIND_CHOICES:
            raise bad("map_kind", f"one of {MAP_KIND_CHOICES}")
        if self.select not in SELECT_CHOICES:
            raise bad("select", f"one of {SELECT_CHOICES}")
        for name in ("epochs", "batch_size"):
            if not isinstance(getattr(self, name), int) or getattr(self, name) < 1:
                raise bad(name, "an integer >= 1")
        for name in ("prefixes_per_path", "bucket_pool", "train_houses", "checkpoint_every"):
            if not isinstance(getattr(self, name), int) or getattr(self, name) < 0:
                raise bad(name, "an integer >= 0")
        check_device(self)
        if self.batch_size < 2:
            raise bad("batch_size", ">= 2 (the GNN's BatchNorm needs two graphs per batch)")
        if not self.lr > 0:
            raise bad("lr", "a number > 0")
        if not 0 <= self.warmup_fraction < 1:
            raise bad("warmup_fraction", "a fraction in [0, 1)")
        if self.weight_decay < 0 or self.grad_clip < 0:
            raise ValueError(
                f"PlannerTrainConfig: weight_decay={self.weight_decay!r} and "
                f"grad_clip={self.grad_clip!r} must be >= 0"
            )
        if self.val_split not in ("train", "val_seen", "val_unseen", "test"):
            raise bad("val_split", "a split: train, val_seen, val_unseen or test")
        if not isinstance(self.threads, int) or self.threads < 0:
            raise bad("threads", "an integer >= 0")
        if self.prefix_first and not self.prefixes_per_path:
            raise ValueError(
                "PlannerTrainConfig.prefix_first=True: expected prefixes_per_path >= 1 (with 0 "
                "every plan step is trained already)"
            )
        if self.init_encoders is not None and (
            self.planner.variant == "gnn" or self.init is not None
        ):
            raise ValueError(
                f"PlannerTrainConfig.init_encoders={self.init_encoders!r}: starts a cmtp "
                f"variant's encoders from a GNN baseline (here variant={self.planner.variant!r}, "
                f"init={self.init!r}; init loads every weight already)"
            )
        if self.freeze_encoders and self.init_encoders is None:
            raise ValueError(
                "PlannerTrainConfig.freeze_encoders=True: freezes the encoders that "
                "init_encoders loads; give init_encoders"
            )
        if self.init is not None and self.resume is not None:
            raise ValueError(
                f"PlannerTrainConfig: init={self.init!r} and resume={self.resume!r}: a resumed "
                "run already has its weights; give one of them"
            )

    @classmethod
    def preset(cls, name: str) -> PlannerTrainConfig:
        """ "paper": appendix B.1 (lr 2e-5, batch 16, 1024-d features, every plan step of every
        path). "cpu": the cpu planner and features on the R2R-scale benchmark
        (data/topovln-r2r, 10.8k train episodes x 2 map kinds), 3 epochs at a higher learning
        rate (5e-4: a small model trained from scratch in 4k steps); 3 random plan steps per
        path and bucketed batches (about 4x the episodes/s of exact teacher forcing,
        `topovln bench planner`)."""
        if name == "paper":
            return cls()
        if name == "cpu":
            return cls(
                dataset="data/topovln-r2r",
                planner=PlannerConfig.preset("cpu"),
                features=FeatureConfig.preset("cpu"),
                epochs=3,
                lr=5e-4,
                prefixes_per_path=3,
                bucket_pool=4,
                threads=2,
            )
        raise ValueError(f"PlannerTrainConfig preset {name!r}: expected 'cpu' or 'paper'")


# --- node features ---------------------------------------------------------------------------


Log = Callable[[Mapping[str, float], int], None]  # (metrics, step), e.g. Run.log_scalars


def first_train_houses(source: DatasetMaps, n: int) -> set[str] | None:
    """Scene ids of the first ``n`` train houses (scene-id order); None for 0 (every one)."""
    if not n:
        return None
    scenes = sorted({ep.scene_id for ep in source.episodes("train")})
    if n > len(scenes):
        raise ValueError(
            f"PlannerTrainConfig.train_houses={n}: {source.root} has {len(scenes)} train houses"
        )
    return set(scenes[:n])


def encoder_house_seeds(source: DatasetMaps, n: int) -> tuple[int, ...]:
    """Seeds of the node encoder's own ``n`` houses: after every split's, so none is the
    dataset's."""
    first = source.config.house_seed + len(SPLIT_SEED_OFFSET) * SPLIT_SEED_STRIDE
    return tuple(first + i for i in range(n))


def pretrain_node_encoder(
    source: DatasetMaps, config: FeatureConfig, seed: int, log: Log | None = None
) -> dict[str, float]:
    """Pretrain the node encoder on the dataset's train houses (map nodes + random views; unless
    ``config.dataset_houses`` is off) and ``config.encoder_houses`` houses of its own (random
    views), and save it to `config.encoder_path`; val_unseen houses' map nodes are the held-out
    views."""
    pano = source.config.sim.pano
    rng = np.random.default_rng(seed)
    train_seeds = source.config.house_seeds("train") if config.dataset_houses else ()
    val_seeds = source.config.house_seeds("val_unseen")

    def labelled(house: House, nodes: np.ndarray, extra: int) -> Views:
        return house_views(house, nodes, pano, config.min_object_fraction, extra, rng)

    def views(seeds: tuple[int, ...], extra: int) -> list[Views]:
        """The dataset houses' map nodes and `extra` random points each."""
        parts = []
        for s in seeds:
            sid = scene_id(s)
            nodes = np.concatenate([m.positions for m in source.maps(sid).values()])
            parts.append(labelled(source.house(sid), nodes, extra))
        return parts

    def own_views(seeds: tuple[int, ...]) -> list[Views]:
        """Random points of the encoder's own houses (they have no maps)."""
        none, extra = np.zeros((0, 2)), config.extra_views_per_house
        return [labelled(generate_house(s, source.config.house), none, extra) for s in seeds]

    make_deterministic(torch.device("cpu"))  # the encoder pretrains on the CPU
    start = time.perf_counter()
    parts = views(train_seeds, config.extra_views_per_house) + own_views(
        encoder_house_seeds(source, config.encoder_houses)
    )
    if not parts:
        raise ValueError(
            f"{source.root}: no train houses to pretrain the node encoder on (and "
            "FeatureConfig.encoder_houses=0)"
        )
    train = Views.concat(parts)
    held_out = views(val_seeds, 0)
    val = Views.concat(held_out) if held_out else None
    render_s = time.perf_counter() - start
    result = pretrain_encoder(config, train, val, seed, log)
    save_encoder(config.encoder_path, result, pretrained_on(source))
    return {
        **result.metrics,
        "train_views": len(train),
        "val_views": len(val) if val else 0,
        "render_s": render_s,
        "pretrain_s": time.perf_counter() - start - render_s,
    }


def pretrained_on(source: DatasetMaps) -> dict[str, str]:
    """What an encoder pretrained on `source`'s train houses records: the folder and the digest
    of the dataset's config (its houses, maps and renderer)."""
    return {"dataset": str(source.root), "dataset_config": source.config.digest()}


def node_extractor(
    config: FeatureConfig, source: DatasetMaps, seed: int, log: Log | None = None
) -> tuple[NodeFeatureExtractor, dict[str, float] | None]:
    """The configured extractor, and the pretraining metrics when the pretrained encoder's file
    was missing and it was pretrained first (logged with the prefix "features/"). An existing
    encoder file must have been pretrained on `source` with `config`'s settings."""
    metrics = None
    if config.backbone == "pretrained" and Path(config.encoder_path).is_file():
        check_pretrained_for(config.encoder_path, config, pretrained_on(source))
    elif config.backbone == "pretrained":
        prefixed = (
            None
            if log is None
            else (lambda values, step: log({f"features/{k}": v for k, v in values.items()}, step))
        )
        metrics = pretrain_node_encoder(source, config, seed, prefixed)
    return build_extractor(config), metrics


# --- steps -----------------------------------------------------------------------------------


def warmup_linear(warmup: int, total: int) -> Callable[[int], float]:
    """LR factor: 0 -> 1 over `warmup` steps, then 1 -> 0 at step `total`."""

    def factor(step: int) -> float:
        if step < warmup:
            return (step + 1) / warmup
        return max(0.0, (total - step) / max(total - warmup, 1))

    return factor


def plan_outcomes(data: PlannerData, plans: list[np.ndarray]) -> dict[str, np.ndarray]:
    """Per sample: "ne" (geodesic metres, last node to goal), "sr" and "os" (0/1, within the
    episode's goal radius at the last / at any plan node)."""
    ne, sr, os_ = [], [], []
    for row, plan in enumerate(plans):
        dist = data.plan_goal_distances(row, plan)
        radius = data.samples[row].episode.goal_radius
        ne.append(dist[-1])
        sr.append(float(dist[-1] < radius))
        os_.append(float((dist < radius).any()))
    return {"ne": np.array(ne), "sr": np.array(sr), "os": np.array(os_)}


@torch.no_grad()
def validate(model: CMTP | GNNPlanner, data: PlannerData, batch_size: int) -> dict[str, float]:
    """Teacher-forced loss / accuracy (sample-weighted batch means) and plan SR / OS / NE, with
    SR / OS per map kind (``sr_ag``, ``os_predefined``, ...) where there are two."""
    was_training = model.training
    model.eval()
    device = next(model.parameters()).device
    loss = acc = 0.0
    for rows, batch in data.batches(batch_size):
        out = model.forward_teacher_forced(batch.to(device))
        loss += float(out.loss) * len(rows)
        acc += float(out.accuracy) * len(rows)
    model.train(was_training)
    outcome = plan_outcomes(data, predict_plans(model, data, batch_size))
    # Selection pools the kinds; their SRs can move apart between epochs (README, Table 1).
    kinds = np.array([s.kind for s in data.samples])
    per_kind: dict[str, float] = {}
    if len(set(kinds)) > 1:
        per_kind = {
            f"{name}_{kind}": float(outcome[name][kinds == kind].mean())
            for kind in dict.fromkeys(kinds)
            for name in ("sr", "os")
        }
    return {
        "loss": loss / len(data),
        "accuracy": acc / len(data),
        **{k: float(v.mean()) for k, v in outcome.items()},
        **per_kind,
    }


class TeacherForced(nn.Module):
    """The planner's teacher-forced pass as `forward`, the call DistributedDataParallel wraps
    (it synchronises gradients only for passes through its own forward)."""

    def __init__(self, model: CMTP | GNNPlanner) -> None:
        super().__init__()
        self.model = model

    def forward(
        self,
        batch: Any,
        prefixes: int,
        draw: torch.Tensor | None,
        deviate: torch.Tensor | None = None,
    ) -> Any:
        return self.model.forward_teacher_forced(batch, prefixes, draw, deviate)


def global_means(loss: Means, accuracy: Means) -> tuple[torch.Tensor, float, float]:
    """(loss to back-propagate, loss and accuracy of the global batch) from this rank's share.

    Each rank divides its totals by the counts summed over the ranks and scales by the number
    of ranks, as DistributedDataParallel averages gradients: the average is the gradient of the
    global batch's loss. One process gets its own loss back."""
    j = len(loss.weights)
    counts = distributed.all_sum(torch.cat([loss.counts, accuracy.counts]))
    mine = loss.value(counts[:j])
    values = distributed.all_sum(torch.stack([mine.detach(), accuracy.value(counts[j:])]))
    return mine * distributed.world_size(), float(values[0]), float(values[1])


# --- the loop --------------------------------------------------------------------------------


def trained_on(path: str, feature_digest: str, vocab: Vocab) -> dict[str, Any]:
    """The planner checkpoint at `path`, which must have been trained on node features of
    `feature_digest` and tokens of `vocab`."""
    state = read_planner_checkpoint(path)
    if state["feature_digest"] != feature_digest:
        raise ValueError(f"{path}: checkpoint was trained on other node features than this recipe")
    digest = state.get("vocab_digest")
    if digest is not None and digest != vocab.digest:
        raise ValueError(
            f"{path}: checkpoint was trained with another vocabulary (digest {digest}) than this "
            f"dataset's (digest {vocab.digest}): its word embeddings would read other words"
        )
    return state


def matching_checkpoint(
    path: str, pcfg: PlannerConfig, feature_digest: str, vocab: Vocab
) -> dict[str, Any]:
    """The planner checkpoint at `path`, trained with `pcfg` on node features of
    `feature_digest` and tokens of `vocab` (what resume and init load)."""
    state = trained_on(path, feature_digest, vocab)
    if checkpoint_planner_config(state) != pcfg:
        raise ValueError(
            f"{path}: checkpoint was trained with another planner config than this recipe"
        )
    return state


def baseline_checkpoint(
    path: str, feature_digest: str, vocab: Vocab, edge_frame: str
) -> dict[str, Any]:
    """The GNN baseline checkpoint at `path` (what init_encoders loads), trained on node features
    of `feature_digest`, tokens of `vocab` and edge categories in `edge_frame`."""
    state = trained_on(path, feature_digest, vocab)
    baseline = checkpoint_planner_config(state)
    if baseline.variant != "gnn":
        raise ValueError(
            f"{path}: init_encoders needs a GNN baseline checkpoint, got {baseline.variant!r}"
        )
    if baseline.edge_frame != edge_frame:
        raise ValueError(
            f"{path}: its GNN read edges in the {baseline.edge_frame!r} frame, this planner in "
            f"the {edge_frame!r} frame (planner.edge_frame)"
        )
    return state


def train_planner(
    config: PlannerTrainConfig,
    source: DatasetMaps,
    out_dir: str | os.PathLike[str],
    seed: int,
    log: Log | None = None,
) -> dict[str, Any]:
    """Train the configured planner on `source` (the dataset folder config.dataset), writing
    checkpoints under `out_dir/checkpoints`; `log(metrics, step)` receives per-step and
    per-epoch metrics. Returns the summary (final and best validation metrics, timings, data
    counts, and the encoder pretraining metrics when it ran)."""
    if config.threads:
        torch.set_num_threads(config.threads)
    world, rank = distributed.world_size(), distributed.rank()
    if config.batch_size < 2 * world:
        raise ValueError(
            f"PlannerTrainConfig.batch_size={config.batch_size}: {world} ranks need >= 2 samples "
            f"each per batch (batch_size >= {2 * world})"
        )
    log = log or (lambda values, step: None)
    with distributed.main_first():  # rank 0 pretrains and caches features, the others read
        encoder_source = (
            source
            if config.encoder_dataset is None or Path(config.encoder_dataset) == Path(source.root)
            else open_dataset(config.encoder_dataset, config.maps_cache)
        )
        extractor, pretrained = node_extractor(config.features, encoder_source, seed, log)
        vocab = load_vocab(config.dataset)
        pcfg = replace(config.planner, node_feat_dim=extractor.dim, vocab_size=len(vocab.words))
        kinds = map_kinds(config.map_kind)
        load = time.perf_counter()
        cache, tokens, nodes = config.features.cache_dir, pcfg.max_instr_len, pcfg.n_traj_positions
        houses = first_train_houses(source, config.train_houses)
        recovery = bool(pcfg.recovery_loss_weight)  # its targets: near nodes and next hops
        near = pcfg.goal_target == "radius"  # the losses read the nodes near each goal
        train = load_planner_data(
            source,
            "train",
            kinds,
            extractor,
            cache,
            tokens,
            nodes,
            houses,
            goal_nodes=near or recovery,
            next_hops=recovery,
            edge_frame=pcfg.edge_frame,
        )
        val_houses = houses if config.val_split in ("train", "val_seen") else None
        val = load_planner_data(
            source,
            config.val_split,
            kinds,
            extractor,
            cache,
            tokens,
            nodes,
            val_houses,
            near,
            edge_frame=pcfg.edge_frame,
        )
        load_s = time.perf_counter() - load

    device = resolve_device(config.device)
    make_deterministic(device)
    model = distributed.sync_batchnorm(build_planner(pcfg, seed).to(device), device)
    if config.init is not None:
        model.load_state_dict(
            matching_checkpoint(config.init, pcfg, extractor.digest, vocab)["model"]
        )
    if config.init_encoders is not None and config.resume is None:  # resume has them
        model.load_encoders(
            baseline_checkpoint(config.init_encoders, extractor.digest, vocab, pcfg.edge_frame)[
                "model"
            ],
            config.init_encoders,
        )
    if config.freeze_encoders:
        model.freeze_encoders()
    opt = torch.optim.AdamW(param_groups(model, config.weight_decay), lr=config.lr)
    min_last = 2 * world  # a smaller last batch joins the one before: two samples per rank
    steps_per_epoch = len(batch_starts(len(train), config.batch_size, min_last))
    total = config.epochs * steps_per_epoch
    sched = torch.optim.lr_scheduler.LambdaLR(
        opt, warmup_linear(max(1, round(config.warmup_fraction * total)), total)
    )
    rng = np.random.default_rng(seed)  # the same on every rank: the same global batches
    if rank:
        torch.manual_seed(distributed.rank_seed(seed))  # dropout differs between ranks
    history: list[dict[str, float]] = []
    first_epoch = 0
    in_epoch: dict[str, Any] | None = None  # where a checkpoint written inside an epoch stopped
    if config.resume is not None:
        state = matching_checkpoint(config.resume, pcfg, extractor.digest, vocab)
        model.load_state_dict(state["model"])
        opt.load_state_dict(state["optimizer"])  # follows the parameters' device
        sched.load_state_dict(state["scheduler"])
        rng.bit_generator.state = state["numpy_rng"]
        torch_rng = distributed.own(state.get("torch_rng_ranks"), state["torch_rng"])
        if torch_rng is not None:  # None: a rank the checkpoint did not run, starting afresh
            torch.set_rng_state(torch_rng)
        history = list(state["history"])
        if "in_epoch" in state:  # with the RNG state it stopped at
            in_epoch = {**state["in_epoch"], "numpy_rng": state["numpy_rng"]}
        first_epoch = state["epoch"] + (in_epoch is None)  # an unfinished epoch goes on
        if first_epoch >= config.epochs:
            raise ValueError(
                f"{config.resume}: the checkpoint already finished epoch {state['epoch']} of "
                f"epochs={config.epochs}; raise epochs to train on"
            )

    key = "sr" if stop_aware(pcfg.variant) else "os"
    ckpt_dir = Path(out_dir) / "checkpoints"
    previous_best = None if config.resume is None else Path(config.resume).with_name("best.pt")
    if previous_best is not None and previous_best.is_file() and distributed.is_main():
        with atomic_path(ckpt_dir / "best.pt") as tmp:  # the best epoch may predate the resume
            shutil.copyfile(previous_best, tmp)
    step = first_epoch * steps_per_epoch + (in_epoch["step"] if in_epoch else 0)
    train_time = 0.0
    net = distributed.data_parallel(TeacherForced(model), device)
    prefixes = config.prefixes_per_path

    def training_state(epoch: int, **extra: Any) -> dict[str, Any]:
        """What last.pt holds to resume from here (every rank's torch RNG with several)."""
        state = planner_state(
            model,
            config.features,
            extractor.digest,
            config.map_kind,
            vocab,
            dataset=str(config.dataset),
            epoch=epoch,
            optimizer=opt.state_dict(),
            scheduler=sched.state_dict(),
            numpy_rng=rng.bit_generator.state,
            torch_rng=torch.get_rng_state(),
            history=history,
            **extra,
        )
        torch_rngs = distributed.gather(torch.get_rng_state())
        if world > 1:
            state["torch_rng_ranks"] = torch_rngs
        return state

    for epoch in range(first_epoch, config.epochs):
        net.train()
        t0 = time.perf_counter()
        if in_epoch is not None:  # the epoch's batches are drawn again from its starting state
            rng.bit_generator.state = in_epoch["epoch_rng"]
        epoch_rng = rng.bit_generator.state
        batches = train.batch_rows(config.batch_size, rng, config.bucket_pool, min_last)
        done, loss_sum, acc_sum, steps_trained, recovered, t_before = 0, 0.0, 0.0, 0, 0, 0.0
        if in_epoch is not None:  # then the RNG goes on from where the checkpoint stopped
            if in_epoch["batches"] != len(batches):
                raise ValueError(
                    f"{config.resume}: stopped at step {in_epoch['step']} of an epoch of "
                    f"{in_epoch['batches']} batches, where this run's epoch has {len(batches)}: "
                    "expected the checkpoint's train data and batch_size"
                )
            rng.bit_generator.state = in_epoch["numpy_rng"]
            done, loss_sum, acc_sum = in_epoch["step"], in_epoch["loss_sum"], in_epoch["acc_sum"]
            steps_trained, recovered = in_epoch["steps_trained"], in_epoch["recovered"]
            t_before, in_epoch = in_epoch["seconds"], None
        for rows in batches[done:]:
            mine = distributed.shard(len(rows))
            longest = max(len(train.samples[r].path) for r in rows)
            draw = deviate = None
            if prefixes:  # the plan steps trained, drawn for the global batch
                step_keys = rng.random((len(rows), longest))
                if config.prefix_first:  # the lowest key: each path's first step is trained
                    step_keys[:, 0] = -1.0
                draw = torch.from_numpy(step_keys[mine])
            if recovery and pcfg.recovery_actions == "sampled":  # its own actions, likewise
                deviate = torch.from_numpy(rng.random((len(rows), longest))[mine])
            out = net(train.collate(rows[mine]).to(device), prefixes, draw, deviate)
            if recovery:
                steps_trained += int(out.step_mask.sum())
                recovered += out.recovery_steps
            rank_loss, loss, acc = global_means(out.loss_terms, out.accuracy_terms)
            opt.zero_grad()
            rank_loss.backward()
            if config.grad_clip:
                torch.nn.utils.clip_grad_norm_(model.parameters(), config.grad_clip)
            opt.step()
            sched.step()
            step += 1
            loss_sum += loss * len(rows)
            acc_sum += acc * len(rows)
            done += 1
            log(
                {"train/loss": loss, "train/accuracy": acc, "train/lr": sched.get_last_lr()[0]},
                step,
            )
            every = config.checkpoint_every
            if every and done % every == 0 and done < len(batches):  # the epoch's end saves
                progress = {
                    "step": done,
                    "batches": len(batches),
                    "epoch_rng": epoch_rng,
                    "loss_sum": loss_sum,
                    "acc_sum": acc_sum,
                    "steps_trained": steps_trained,
                    "recovered": recovered,
                    "seconds": t_before + time.perf_counter() - t0,
                }
                state = training_state(epoch, in_epoch=progress)
                if distributed.is_main():
                    save_planner_checkpoint(ckpt_dir / "last.pt", state)
        epoch_s = t_before + time.perf_counter() - t0
        train_time += epoch_s
        scores = validate(model, val, config.batch_size) if distributed.is_main() else None
        metrics = {
            "epoch": epoch,
            "train_loss": loss_sum / len(train),
            "train_accuracy": acc_sum / len(train),
            "epoch_s": epoch_s,
            # recovery steps per teacher-forced step (this rank's share of each batch)
            **({"train_recovery_share": recovered / max(steps_trained, 1)} if recovery else {}),
            **{f"val_{k}": v for k, v in distributed.broadcast(scores).items()},
        }
        history.append(metrics)
        log({f"epoch/{k}": v for k, v in metrics.items() if k != "epoch"}, epoch)
        state = training_state(epoch)
        if distributed.is_main():
            save_planner_checkpoint(ckpt_dir / "last.pt", state)
            if metrics[f"val_{key}"] >= max(h[f"val_{key}"] for h in history):
                save_planner_checkpoint(ckpt_dir / "best.pt", state)

    best = max(history, key=lambda h: (h[f"val_{key}"], h["epoch"]))
    chosen = ckpt_dir / ("best.pt" if config.select == "best" else "last.pt")
    if config.export is not None and distributed.is_main():
        with atomic_path(config.export) as tmp:
            shutil.copyfile(chosen, tmp)
    distributed.barrier()  # every rank returns once rank 0's files are written
    final = history[-1]
    return {
        "variant": pcfg.variant,
        "map_kind": config.map_kind,
        "train_houses": len({s.episode.scene_id for s in train.samples}),
        "encoder_dataset": str(encoder_source.root),
        "train_samples": len(train),
        "val_samples": len(val),
        **{f"skipped_train_{k}": v for k, v in train.skipped.items()},
        **{f"final_{k}": v for k, v in final.items() if k != "epoch"},
        "best_epoch": best["epoch"],
        "chosen_epoch": best["epoch"] if config.select == "best" else final["epoch"],
        f"best_val_{key}": best[f"val_{key}"],
        "checkpoint": str(chosen),
        # equal across two runs exactly when their chosen weights are bit for bit alike
        "weights_digest": weights_digest(read_planner_checkpoint(chosen)["model"])
        if distributed.is_main()
        else None,
        "export": config.export,
        "init": config.init,
        "init_encoders": config.init_encoders,
        "freeze_encoders": config.freeze_encoders,
        "data_load_s": load_s,
        "train_s": train_time,
        "ranks": world,
        "train_samples_per_s": len(train) * len(history) / max(train_time, 1e-9)
        if first_epoch == 0
        else None,
        "feature_digest": extractor.digest,
        **{f"features_{k}": v for k, v in (pretrained or {}).items()},
    }
