"""Paired comparison of two evaluations of the same episodes (``topovln compare``).

``controller_eval``, ``planner_eval`` and ``vln_eval`` write ``episode_results.json``, one row
per episode. Two runs (or two models / agents of one planner_eval / vln_eval run) are paired
episode by episode: per cell, each side's success, the episodes only A / only B succeeded on,
and the exact McNemar p-value (:func:`~topovln.evaluate.metrics.paired_sign_test`). Paired, a
difference shows where the two sides' own intervals still overlap. Two planner_eval sides also
say where their plans part (``plans_part``): for the episodes only one side succeeded on, how
many plans first differ at each node index (1: the first planned node after the start; a plan
that is a prefix of the other parts at its own length).

Example:
    >>> result = compare_runs("runs/planner_eval_a", "runs/planner_eval_b")  # doctest: +SKIP
    >>> result["total"]["only_a"], result["total"]["p_value"]  # doctest: +SKIP
"""

from __future__ import annotations

import json
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from topovln.evaluate.metrics import paired_sign_test

EPISODES_FILE = "episode_results.json"
PLANS_FILE = "plans.json"


@dataclass(frozen=True)
class RunKind:
    """How one evaluation's episode rows pair: who ran them (the field naming the model or
    agent, None when a run has one), the cell's fields, the episode's, the success field, and
    whether the run writes its plans' nodes (:data:`PLANS_FILE`)."""

    job: str
    who: str | None
    cell: tuple[str, ...]
    episode: tuple[str, ...]
    success: str
    plans: bool = False


RUN_KINDS = (
    RunKind("vln_eval", "agent", ("map", "split"), ("episode_id",), "sr"),
    RunKind("planner_eval", "model", ("map", "split"), ("episode_id",), "sr", plans=True),
    RunKind("controller_eval", None, ("setting", "map", "split"), ("scene", "episode"), "success"),
)


@dataclass(frozen=True)
class Outcomes:
    """One side of a comparison: its run kind, whose rows (None for a controller_eval run),
    success per episode key (the cell's fields, then the episode's) and, for a planner_eval
    run, each episode's plan (node ids; None for other kinds)."""

    kind: RunKind
    who: str | None
    success: dict[tuple, bool]
    plans: dict[tuple, list[int]] | None = None


def load_outcomes(run: str | Path, who: str | None = None) -> Outcomes:
    """A run's per-episode successes; ``who`` picks one agent of a vln_eval run or one model of
    a planner_eval run (needed when it evaluated several)."""
    path = Path(run) / EPISODES_FILE
    if not path.is_file():
        raise FileNotFoundError(
            f"{path}: no such file (controller_eval, planner_eval and vln_eval runs write it)"
        )
    rows: list[dict[str, Any]] = json.loads(path.read_text())
    if not rows:
        raise ValueError(f"{path}: holds no episodes")
    kind = next(k for k in RUN_KINDS if k.who is None or k.who in rows[0])
    if kind.who is None:
        if who is not None:
            raise ValueError(
                f"{path}: a {kind.job} run has one agent (--agent-a / --agent-b pick a "
                "planner_eval run's model or a vln_eval run's agent)"
            )
    else:
        labels = list(dict.fromkeys(r[kind.who] for r in rows))
        if who is None and len(labels) > 1:
            raise ValueError(
                f"{path}: holds {kind.who}s {labels}: name one (--agent-a / --agent-b)"
            )
        who = labels[0] if who is None else who
        if who not in labels:
            raise ValueError(f"{path}: no {kind.who} {who!r}; it holds {labels}")
        rows = [r for r in rows if r[kind.who] == who]
    if rows[0][kind.success] is None:
        raise ValueError(f"{path}: {kind.who} {who!r} has no {kind.success} (it never stops)")
    fields = kind.cell + kind.episode
    success = {tuple(r[f] for f in fields): bool(r[kind.success]) for r in rows}
    return Outcomes(kind, who, success, load_plans(Path(run), who, success) if kind.plans else None)


def load_plans(run: Path, model: str, episodes: dict[tuple, bool]) -> dict[tuple, list[int]]:
    """A planner_eval run's plan of each of ``episodes`` (keys (map, split, episode_id)) for one
    model, read from its :data:`PLANS_FILE` (model -> map -> split -> episode id -> nodes)."""
    path = run / PLANS_FILE
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file (a planner_eval run writes it)")
    by_model = json.loads(path.read_text())
    if model not in by_model:
        raise ValueError(f"{path}: no plans of model {model!r}; it holds {list(by_model)}")
    plans = {}
    for key in episodes:
        kind, split, episode_id = key
        try:
            plans[key] = by_model[model][kind][split][str(episode_id)]
        except KeyError:
            raise ValueError(
                f"{path}: model {model!r} has no plan for {kind} / {split} episode {episode_id} "
                f"(its {EPISODES_FILE} has one)"
            ) from None
    return plans


def parting_index(a: list[int], b: list[int]) -> int:
    """The index of the first node where two plans differ (the shorter one's length where one
    is a prefix of the other, that length too where they are equal)."""
    return next(
        (i for i, (x, y) in enumerate(zip(a, b, strict=False)) if x != y), min(len(a), len(b))
    )


def plans_part(keys: list[tuple], a: Outcomes, b: Outcomes) -> dict[str, dict[str, int]]:
    """For the episodes of ``keys`` that only A / only B succeeded on, how many plans part at
    each node index (:func:`parting_index`; JSON's string keys, in index order)."""
    out = {}
    for side, winner, loser in (("only_a", a, b), ("only_b", b, a)):
        ks = [k for k in keys if winner.success[k] and not loser.success[k]]
        counts = sorted(Counter(parting_index(a.plans[k], b.plans[k]) for k in ks).items())
        out[side] = {str(i): n for i, n in counts}
    return out


def compare_runs(
    run_a: str | Path,
    run_b: str | Path,
    agent_a: str | None = None,
    agent_b: str | None = None,
) -> dict[str, Any]:
    """Pair two runs of the same episodes (the same recipe tasks, episodes and seed);
    ``agent_a`` / ``agent_b`` name each side's vln_eval agent or planner_eval model. ``cells``
    (one row per cell both runs hold) and ``total`` (their episodes), as the module docstring
    says; ``only_in_a`` / ``only_in_b`` list the cells one run lacks (a setting or split the
    other did not run), where there are any."""
    a, b = load_outcomes(run_a, agent_a), load_outcomes(run_b, agent_b)
    if a.kind != b.kind:
        raise ValueError(
            f"{run_a} is a {a.kind.job} run, {run_b} a {b.kind.job} run: compare two runs of "
            "one kind"
        )
    width = len(a.kind.cell)
    cells_a = dict.fromkeys(k[:width] for k in a.success)
    cells_b = dict.fromkeys(k[:width] for k in b.success)
    shared = [c for c in cells_a if c in cells_b]
    if not shared:
        raise ValueError(f"{run_a} and {run_b} share no cell ({', '.join(a.kind.cell)})")
    keys = [k for k in a.success if k[:width] in cells_b]
    only_first = sum(k not in b.success for k in keys)
    only_second = sum(k[:width] in cells_a and k not in a.success for k in b.success)
    if only_first or only_second:
        raise ValueError(
            f"{run_a} and {run_b} hold different episodes in the cells both have "
            f"({only_first} only in the first, {only_second} only in the second): compare runs "
            "of the same tasks and seed"
        )
    cells = []
    for cell in shared:
        mine = [k for k in keys if k[:width] == cell]
        row = {**dict(zip(a.kind.cell, cell, strict=True)), **paired(mine, a.success, b.success)}
        if a.kind.plans:
            row["plans_part"] = plans_part(mine, a, b)
        cells.append(row)
    out: dict[str, Any] = {"run_a": str(run_a), "run_b": str(run_b)}
    if a.kind.who is not None:
        out |= {f"{a.kind.who}_a": a.who, f"{a.kind.who}_b": b.who}
    out |= {"cells": cells, "total": paired(keys, a.success, b.success)}
    for side, mine, theirs in (("only_in_a", cells_a, cells_b), ("only_in_b", cells_b, cells_a)):
        if lacking := [dict(zip(a.kind.cell, c, strict=True)) for c in mine if c not in theirs]:
            out[side] = lacking  # a setting or split the other run did not run
    return out


def paired(keys: list[tuple], a: dict[tuple, bool], b: dict[tuple, bool]) -> dict[str, Any]:
    """Both sides' success over ``keys``, the episodes only one side succeeded on, McNemar's p."""
    only_a = sum(a[k] and not b[k] for k in keys)
    only_b = sum(b[k] and not a[k] for k in keys)
    return {
        "episodes": len(keys),
        "success_a": sum(a[k] for k in keys) / len(keys),
        "success_b": sum(b[k] for k in keys) / len(keys),
        "only_a": only_a,
        "only_b": only_b,
        "p_value": paired_sign_test(only_a, only_b),
    }
