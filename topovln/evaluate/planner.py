"""Planner evaluation in isolation (the paper's Table 1) and cross-modal attention pictures.

A plan is executed by teleporting along its nodes, so the final position is its last node. Per
(model, map kind, split): SR (geodesic distance from the last node to the goal < the goal radius,
3 m), OS (some plan node within it), NE (metres), plus SPL, nDTW and SDTW of the node sequence,
each with a 95% interval (Wilson for SR / OS, percentile bootstrap otherwise), and
``off_edge_plans``: the share of plans with a hop between nodes no map edge joins (teleporting
crosses it; a controller following the plan has to find its way). CMTP-NS never
stops: only its OS (and path length) are reported; SR, NE and the success-based metrics are null,
as the paper's "-".

A model trained on another dataset reads this one's instructions through its own vocabulary (the
words its checkpoint records; ``tokens_translated`` in its rows): the ids of two datasets'
vocabularies differ as soon as their train instructions do.

The output folder receives `results.json` (a list of rows: `model`, `variant`, `map`, `split`,
`episodes`, `sr`, `os`, `ne`, ..., and `<metric>_ci` = [low, high]; rates are fractions in [0,
1], distances metres), `episode_results.json` (one row per model and episode: `model`, `map`,
`split`, `episode_id`, `scene`, its metrics and `off_edge_hops`; two models or runs pair episode
by episode with :mod:`topovln.evaluate.compare`), `table.md` (Table 1's layout, rates in
percent) and `plans.json` (every plan's nodes per model, map and split, by episode id). The
attention examples come back for drawing (topovln.viz.attention).

Example:
    >>> config = PlannerEvalConfig(models=(PlannerModelEntry("CMTP", "models/planner/cmtp.pt"),))
    >>> result = evaluate_planners(config, source, "runs/eval", seed=0)  # doctest: +SKIP
    >>> result.rows[0]["sr"], result.rows[0]["sr_ci"]  # doctest: +SKIP
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from topovln.data.files import SPLITS, load_vocab
from topovln.data.source import DatasetMaps
from topovln.devices import check_device, resolve_device
from topovln.evaluate.compare import EPISODES_FILE, PLANS_FILE
from topovln.evaluate.metrics import episode_metrics, summarize, wilson_interval
from topovln.io import atomic_write_text
from topovln.maps import MAP_KINDS
from topovln.modules.features import FeatureConfig, NodeFeatureExtractor, build_extractor
from topovln.modules.planner import CMTP, PlannerConfig, PlannerInputs
from topovln.modules.planner.checkpoint import (
    load_planner,
    predict_plans,
    stop_aware,
)
from topovln.train.planner_data import PlannerData, load_planner_data

# Metrics a never-stopping planner (cmtp_ns) has.
NO_STOP_METRICS = ("os", "path_length")
KIND_LABELS = {"ag": "AG", "predefined": "Predefined"}
# Column heads of table.md, per split.
TABLE_METRICS = ("SR % ↑", "OS % ↑", "NE m ↓", "off-edge %")


@dataclass(frozen=True)
class PlannerModelEntry:
    """One evaluated model: its row label and its checkpoint (planner_train's export)."""

    # Label of the model's rows ("CMTP", "GNN", ...).
    name: str
    # Planner checkpoint file.
    checkpoint: str
    # Decoding as trained when null; True / False forces the neighbours-only mask (each next
    # node an out-neighbour of the last), which changes no weights (cmtp variants).
    neighbours_only: bool | None = None
    # Beam width of decoding (cmtp variants); null: as trained (the presets: 1, greedy).
    beam_width: int | None = None
    # True joins each decoded hop between nodes no edge joins by the fewest-hop path over the
    # edges (cmtp variants; PlannerConfig.connect_hops); null: as trained (off).
    connect_hops: bool | None = None
    # True plans the shortest path to the node the goal head scores highest (cmtp variants
    # trained with a goal loss; PlannerConfig.goal_decoding); null: as trained (off).
    goal_decoding: bool | None = None
    # With goal_decoding, rerank the goal head's this many best nodes by both of CMTP's heads
    # (PlannerConfig.goal_candidates); null: as trained (1, the goal head alone).
    goal_candidates: int | None = None
    # With goal_decoding, re-score the goal after every hop (PlannerConfig.goal_replan); null:
    # as trained (off).
    goal_replan: bool | None = None

    def __post_init__(self) -> None:
        if not self.name or not self.checkpoint:
            raise ValueError(
                f"PlannerModelEntry: name={self.name!r} and checkpoint="
                f"{self.checkpoint!r} must be non-empty"
            )
        width = self.beam_width
        if width is not None and (
            not isinstance(width, int) or isinstance(width, bool) or width < 1
        ):
            raise ValueError(
                f"PlannerModelEntry {self.name!r}: beam_width={width!r} must be null or an "
                "integer >= 1"
            )

    def decoding(self) -> dict[str, Any]:
        """The decoding fields this entry overrides (`load_planner`'s ``decoding``)."""
        fields = {
            "neighbours_only": self.neighbours_only,
            "beam_width": self.beam_width,
            "connect_hops": self.connect_hops,
            "goal_decoding": self.goal_decoding,
            "goal_candidates": self.goal_candidates,
            "goal_replan": self.goal_replan,
        }
        return {k: v for k, v in fields.items() if v is not None}


@dataclass(frozen=True)
class PlannerEvalConfig:
    """What planner_eval evaluates."""

    # Dataset folder.
    dataset: str = "data/topovln-cpu"
    # Map store the dataset's maps are read from.
    maps_cache: str = "cache/maps"
    # The models, in table order.
    models: tuple[PlannerModelEntry, ...] = ()
    # Map kinds evaluated ("ag", "predefined").
    kinds: tuple[str, ...] = ("ag", "predefined")
    # Splits evaluated.
    splits: tuple[str, ...] = ("val_seen", "val_unseen")
    # Episodes planned per batch.
    batch_size: int = 32
    # Confidence level of the intervals.
    confidence: float = 0.95
    # Bootstrap resamples for the non-rate metrics' intervals.
    bootstrap_resamples: int = 2000
    # Name of the (cmtp-variant) model whose attention is drawn; None draws none.
    attention_model: str | None = "CMTP"
    # Episodes drawn (chosen at random from the seed).
    attention_episodes: int = 3
    # Split and map kind of the drawn episodes.
    attention_split: str = "val_unseen"
    attention_kind: str = "ag"
    # torch intra-op threads (0 keeps torch's default).
    threads: int = 0
    # Where the models plan: "auto" (CUDA when available), "cpu", "cuda", ...
    device: str = "auto"

    def __post_init__(self) -> None:
        check_device(self)
        names = [m.name for m in self.models]
        if len(set(names)) != len(names):
            raise ValueError(f"PlannerEvalConfig.models: names repeat: {names}")
        for name, values, allowed in (
            ("kinds", self.kinds, MAP_KINDS),
            ("splits", self.splits, SPLITS),
        ):
            if not values or any(v not in allowed for v in values):
                raise ValueError(
                    f"PlannerEvalConfig.{name}={list(values)!r}: expected a "
                    f"non-empty list from {list(allowed)}"
                )
        if self.batch_size < 1 or self.bootstrap_resamples < 1 or self.attention_episodes < 0:
            raise ValueError(
                f"PlannerEvalConfig: batch_size={self.batch_size}, "
                f"bootstrap_resamples={self.bootstrap_resamples} must be >= 1 and "
                f"attention_episodes={self.attention_episodes} >= 0"
            )
        if not 0 < self.confidence < 1:
            raise ValueError(
                f"PlannerEvalConfig.confidence={self.confidence!r}: expected a level in (0, 1)"
            )
        if self.attention_model is not None and self.models and self.attention_model not in names:
            raise ValueError(
                f"PlannerEvalConfig.attention_model={self.attention_model!r}: "
                f"not among the models {names}"
            )
        if self.attention_split not in SPLITS or self.attention_kind not in MAP_KINDS:
            raise ValueError(
                f"PlannerEvalConfig: attention_split={self.attention_split!r} / "
                f"attention_kind={self.attention_kind!r} must be a split / map kind"
            )


def plan_metrics(data: PlannerData, plans: list[np.ndarray]) -> list:
    """EpisodeMetrics of every sample's plan, executed by teleporting along its nodes."""
    out = []
    for row, plan in enumerate(plans):
        ep = data.samples[row].episode
        out.append(
            episode_metrics(
                data.topo(row).positions[plan],
                data.plan_goal_distances(row, plan),
                ep.reference_xy,
                ep.geodesic_distance,
                ep.goal_radius,
            )
        )
    return out


def off_edge_hops(data: PlannerData, plans: list[np.ndarray]) -> np.ndarray:
    """Per plan, its hops between two different nodes that no map edge joins (int [len(plans)]).

    Teleporting along a plan crosses them for free; a controller that follows the plan (the
    integrated agent) has to reach a node it has no edge to, possibly behind a wall."""
    edges: dict[int, set[tuple[int, int]]] = {}
    out = np.zeros(len(plans), dtype=np.int64)
    for row, plan in enumerate(plans):
        topo = data.topo(row)
        joined = edges.setdefault(id(topo), set(map(tuple, topo.edges.tolist())))
        hops = zip(plan[:-1].tolist(), plan[1:].tolist(), strict=True)
        out[row] = sum(a != b and (a, b) not in joined for a, b in hops)
    return out


@torch.no_grad()
def plan_attention(model: CMTP, data: PlannerData, row: int, plan: np.ndarray) -> np.ndarray:
    """First cross-modal layer's attention [len(plan), words] from the plan's nodes onto the
    instruction (mean over heads), with the whole plan as the trajectory."""
    device = next(model.parameters()).device
    batch = data.collate([row]).to(device)
    context = model.encode(PlannerInputs.from_tensordict(batch))
    prefix = torch.as_tensor(plan, dtype=torch.int64, device=device)[None]
    out = model.step(context, prefix, return_attention=True)
    return out.attention[0].mean(0)[prefix[0]].cpu().numpy()


def _cell(row: dict[str, Any], name: str, percent: bool) -> str:
    value, ci = row[name], row[f"{name}_ci"]
    if value is None:
        return "-"
    scale = 100.0 if percent else 1.0
    digits = 1 if percent else 2
    return f"{value * scale:.{digits}f} [{ci[0] * scale:.{digits}f}, {ci[1] * scale:.{digits}f}]"


def markdown_table(rows: list[dict[str, Any]], splits: tuple[str, ...], confidence: float) -> str:
    """Table 1's layout: a block per map kind, a row per model, SR / OS / NE per split."""
    models = list(dict.fromkeys(r["model"] for r in rows))
    kinds = list(dict.fromkeys(r["map"] for r in rows))
    index = {(r["model"], r["map"], r["split"]): r for r in rows}
    head = "| Map | Model | " + " | ".join(f"{s} {m}" for s in splits for m in TABLE_METRICS) + " |"
    lines = [head, "|" + "---|" * (2 + len(TABLE_METRICS) * len(splits))]
    for kind in kinds:
        for model in models:
            cells = []
            for split in splits:
                r = index.get((model, kind, split))
                cells += (
                    ["n/a"] * len(TABLE_METRICS)
                    if r is None
                    else [
                        _cell(r, "sr", True),
                        _cell(r, "os", True),
                        _cell(r, "ne", False),
                        _cell(r, "off_edge_plans", True),
                    ]
                )
            lines.append(f"| {KIND_LABELS.get(kind, kind)} | {model} | " + " | ".join(cells) + " |")
    episodes = sorted({(r["map"], r["split"], r["episodes"]) for r in rows})
    counts = ", ".join(f"{KIND_LABELS.get(k, k)} {s}: {n}" for k, s, n in episodes)
    lines += [
        "",
        f"Values: mean [{confidence:.0%} interval] (Wilson for SR / OS, bootstrap for "
        f"NE). Episodes: {counts}. CMTP-NS never stops, so its SR and NE are '-'. Off-edge: "
        "plans with a hop between nodes no map edge joins.",
    ]
    return "\n".join(lines) + "\n"


@dataclass(frozen=True)
class AttentionExample:
    """What an attention picture shows: an episode, its plan and the attention."""

    scene_id: str
    kind: str
    episode_id: int
    plan_xy: np.ndarray  # float [T, 2]: the plan's node positions
    words: list[str]  # the instruction's tokens
    attention: np.ndarray  # float [T, len(words)]
    goal: tuple[float, float]
    reference: np.ndarray  # float [M, 2]: the ground-truth path
    final_distance: float  # geodesic metres from the plan's last node to the goal


@dataclass(frozen=True)
class PlannerEvalResult:
    rows: list[dict[str, Any]]
    summary: dict[str, Any]
    attention: list[AttentionExample]


def evaluate_planners(
    config: PlannerEvalConfig, source: DatasetMaps, out_dir: str | os.PathLike[str], seed: int
) -> PlannerEvalResult:
    """Evaluate every model on every (map kind, split) of `source` (the dataset folder
    config.dataset); writes the files described above into `out_dir`."""
    if not config.models:
        raise ValueError("PlannerEvalConfig.models is empty: list the checkpoints to evaluate")
    if config.threads:
        torch.set_num_threads(config.threads)
    device = resolve_device(config.device)
    out_dir = Path(out_dir)
    vocab = load_vocab(config.dataset)
    extractors: dict[str, NodeFeatureExtractor] = {}
    datasets: dict[tuple[str, str, str, int, str], PlannerData] = {}

    def data_for(
        fcfg: FeatureConfig, pcfg: PlannerConfig, digest: str, split: str, kind: str
    ) -> PlannerData:
        if digest not in extractors:
            extractors[digest] = build_extractor(fcfg)
            if extractors[digest].digest != digest:
                raise ValueError(
                    f"node features changed since training: the checkpoint used {digest}, the "
                    f"configured extractor now gives {extractors[digest].digest}"
                )
        key = (digest, split, kind, pcfg.max_instr_len, pcfg.edge_frame)
        if key not in datasets:
            datasets[key] = load_planner_data(
                source,
                split,
                (kind,),
                extractors[digest],
                fcfg.cache_dir,
                pcfg.max_instr_len,
                edge_frame=pcfg.edge_frame,
            )
        return datasets[key]

    rng = np.random.default_rng(seed)
    rows: list[dict[str, Any]] = []
    per_episode: list[dict[str, Any]] = []
    plans_out: dict[str, dict[str, dict[str, dict[str, list[int]]]]] = {}
    attention: list[AttentionExample] = []
    for entry in config.models:
        try:
            model, pcfg, fcfg, meta = load_planner(entry.checkpoint, entry.decoding(), vocab)
        except ValueError as e:
            raise ValueError(f"PlannerEvalConfig.models {entry.name!r}: {e}") from None
        model = model.to(device)
        if entry.name == config.attention_model and not isinstance(model, CMTP):
            raise ValueError(
                f"PlannerEvalConfig.attention_model={entry.name!r} is a "
                f"{pcfg.variant!r} model; attention pictures need a cmtp variant"
            )
        keep = (
            (lambda name: True)
            if stop_aware(pcfg.variant)
            else (lambda name: name in NO_STOP_METRICS)
        )
        for kind in config.kinds:
            for split in config.splits:
                data = data_for(fcfg, pcfg, meta["feature_digest"], split, kind)
                plans = predict_plans(model, data, config.batch_size)
                metrics = plan_metrics(data, plans)
                summary = summarize(
                    metrics,
                    rng,
                    config.confidence,
                    config.bootstrap_resamples,
                    keep,
                )
                off = off_edge_hops(data, plans)
                crossing = int((off > 0).sum())
                per_episode += [
                    {
                        "model": entry.name,
                        "map": kind,
                        "split": split,
                        "episode_id": sample.episode.episode_id,
                        "scene": sample.episode.scene_id,
                        **{k: v if keep(k) else None for k, v in asdict(m).items()},
                        "off_edge_hops": int(hops),
                    }
                    for sample, m, hops in zip(data.samples, metrics, off, strict=True)
                ]
                rows.append(
                    {
                        "model": entry.name,
                        "variant": pcfg.variant,
                        "map": kind,
                        "split": split,
                        "checkpoint": entry.checkpoint,
                        "neighbours_only": pcfg.neighbours_only,
                        "beam_width": pcfg.beam_width,
                        "connect_hops": pcfg.connect_hops,
                        "goal_decoding": pcfg.goal_decoding,
                        "goal_candidates": pcfg.goal_candidates,
                        "goal_replan": pcfg.goal_replan,
                        "trained_on": meta["map_kind"],
                        "tokens_translated": meta["tokens_translated"],
                        **summary,
                        "off_edge_plans": crossing / len(plans),
                        "off_edge_plans_ci": list(
                            wilson_interval(crossing, len(plans), config.confidence)
                        ),
                        "off_edge_hops": int(off.sum()),
                        "hops": int(sum(len(p) - 1 for p in plans)),
                    }
                )
                plans_out.setdefault(entry.name, {}).setdefault(kind, {})[split] = {
                    str(s.episode.episode_id): p.tolist()
                    for s, p in zip(data.samples, plans, strict=True)
                }
                if (
                    entry.name == config.attention_model
                    and kind == config.attention_kind
                    and split == config.attention_split
                ):
                    attention = attention_examples(
                        model,
                        data,
                        plans,
                        vocab.words,
                        config.attention_episodes,
                        np.random.default_rng(seed),
                    )
    atomic_write_text(out_dir / "results.json", json.dumps(rows, indent=1) + "\n")
    atomic_write_text(out_dir / EPISODES_FILE, json.dumps(per_episode, indent=0) + "\n")
    atomic_write_text(out_dir / "table.md", markdown_table(rows, config.splits, config.confidence))
    atomic_write_text(out_dir / PLANS_FILE, json.dumps(plans_out) + "\n")
    summary: dict[str, Any] = {"rows": len(rows)}
    for r in rows:
        for name in ("sr", "os", "ne"):
            summary[f"{r['model']}/{r['map']}/{r['split']}/{name}"] = r[name]
    return PlannerEvalResult(rows, summary, attention)


def attention_examples(
    model: CMTP,
    data: PlannerData,
    plans: list[np.ndarray],
    words: tuple[str, ...],
    n: int,
    rng: np.random.Generator,
) -> list[AttentionExample]:
    """Attention of `n` samples drawn at random (in sample order)."""
    rows = sorted(int(r) for r in rng.choice(len(data), size=min(n, len(data)), replace=False))
    out = []
    for row in rows:
        sample, plan = data.samples[row], plans[row]
        ep = sample.episode
        out.append(
            AttentionExample(
                scene_id=ep.scene_id,
                kind=sample.kind,
                episode_id=ep.episode_id,
                plan_xy=data.topo(row).positions[plan],
                words=[words[t] for t in sample.tokens],
                attention=plan_attention(model, data, row, plan),
                goal=ep.goal_position,
                reference=ep.reference_xy,
                final_distance=float(data.goal_distance(row, plan)[-1]),
            )
        )
    return out
