"""The dataset card: what a build made, measured (``DIR/card.json``).

Per split: houses, paths, episodes; instruction length in words (whitespace-separated, as R2R
counts; R2R averages about 29); tokens per instruction and how many were truncated; reference
path length and geodesic distance (metres); distinct rooms per path; expert actions per path;
for each map kind the node path discard rate, the reasons, and node path lengths; the grounding
check pass rate. Over the whole dataset: vocabulary size, pass rate with the first failures,
discard rates per map kind and split. Everything is deterministic for a build seed except the
``timing`` block.
"""

from __future__ import annotations

from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from topovln.data.nodepaths import DISCARD_REASONS

R2R_MEAN_WORDS = 29.0  # Anderson et al. 2018: "on average 29 words"
MAX_LISTED_FAILURES = 20


@dataclass
class EpisodeRecord:
    """What the card needs of one episode."""

    episode_id: int
    words: int
    tokens: int
    grounding_failures: list[str]


@dataclass
class PathRecord:
    """What the card needs of one reference path and its episodes."""

    scene_id: str
    length: float
    geodesic: float
    rooms: int
    actions: int
    node_paths: dict[str, tuple[int, ...] | None]
    discard_reasons: dict[str, str]
    episodes: list[EpisodeRecord] = field(default_factory=list)


def distribution(values: Sequence[float]) -> dict[str, float]:
    """Mean, 10th / 50th / 90th percentiles, min and max (rounded to 3 decimals)."""
    if not len(values):
        return {"n": 0}
    v = np.asarray(values, dtype=np.float64)
    p10, p50, p90 = np.percentile(v, [10, 50, 90])
    return {
        k: round(float(x), 3)
        for k, x in (
            ("mean", v.mean()),
            ("p10", p10),
            ("p50", p50),
            ("p90", p90),
            ("min", v.min()),
            ("max", v.max()),
        )
    } | {"n": int(len(v))}


def _rate(part: int, whole: int) -> float | None:
    return round(part / whole, 4) if whole else None


def split_card(paths: Sequence[PathRecord], kinds: Sequence[str], max_tokens: int) -> dict:
    episodes = [e for p in paths for e in p.episodes]
    passed = sum(not e.grounding_failures for e in episodes)
    maps = {}
    for kind in kinds:
        kept = [p.node_paths[kind] for p in paths if p.node_paths[kind] is not None]
        reasons = Counter(p.discard_reasons[kind] for p in paths if kind in p.discard_reasons)
        discarded = len(paths) - len(kept)
        maps[kind] = {
            "paths_discarded": discarded,
            "discard_rate": _rate(discarded, len(paths)),
            "reasons": {r: reasons.get(r, 0) for r in DISCARD_REASONS},
            "nodes_per_path": distribution([len(n) for n in kept]),
        }
    return {
        "scenes": sorted({p.scene_id for p in paths}),
        "paths": len(paths),
        "episodes": len(episodes),
        "instruction_words": distribution([e.words for e in episodes]),
        "instruction_tokens": distribution([e.tokens for e in episodes]),
        "instructions_truncated": sum(e.tokens > max_tokens for e in episodes),
        "path_length_m": distribution([p.length for p in paths]),
        "geodesic_m": distribution([p.geodesic for p in paths]),
        "rooms_per_path": distribution([p.rooms for p in paths]),
        "expert_actions": distribution([p.actions for p in paths]),
        "maps": maps,
        "grounding": {
            "checked": len(episodes),
            "passed": passed,
            "pass_rate": _rate(passed, len(episodes)),
        },
    }


def dataset_card(
    splits: dict[str, Sequence[PathRecord]],
    kinds: Sequence[str],
    max_tokens: int,
    vocab_size: int,
    extra: dict,
) -> dict:
    """The card of a build; ``extra`` (seed, config, timing, ...) is merged in at the top."""
    per_split = {s: split_card(p, kinds, max_tokens) for s, p in splits.items()}
    episodes = [e for paths in splits.values() for p in paths for e in p.episodes]
    failures = [
        {"episode_id": e.episode_id, "failure": f} for e in episodes for f in e.grounding_failures
    ]
    passed = sum(not e.grounding_failures for e in episodes)
    return {
        **extra,
        "episodes": {s: c["episodes"] for s, c in per_split.items()},
        "vocab_size": vocab_size,
        "instruction_words": distribution([e.words for e in episodes]),
        "r2r_mean_instruction_words": R2R_MEAN_WORDS,
        "discard_rates": {
            k: {s: c["maps"][k]["discard_rate"] for s, c in per_split.items()} for k in kinds
        },
        "grounding": {
            "checked": len(episodes),
            "passed": passed,
            "pass_rate": _rate(passed, len(episodes)),
            "failures": failures[:MAX_LISTED_FAILURES],
            "failures_total": len(failures),
        },
        "splits": per_split,
    }
