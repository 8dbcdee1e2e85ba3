"""Paired comparison of two evaluations of the same episodes (``topovln compare``).

Both ``controller_eval`` and ``vln_eval`` write ``episode_results.json``, one row per episode.
Two runs (or two agents of one ``vln_eval`` run) are paired episode by episode: per cell, each
side's success, the episodes only A / only B succeeded on, and the exact McNemar p-value
(:func:`~topovln.evaluate.metrics.paired_sign_test`). Paired, a difference shows where the
two sides' own intervals still overlap.

Cells and episodes of each run kind:

- controller_eval: cell (setting, map, split), episode (scene, episode); success ``success``;
- vln_eval: one agent's rows, cell (map, split), episode ``episode_id``; success ``sr``.

Example:
    >>> result = compare_runs("runs/vln_a", "runs/vln_b")  # doctest: +SKIP
    >>> result["total"]["only_a"], result["total"]["p_value"]  # doctest: +SKIP
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from topovln.evaluate.metrics import paired_sign_test

EPISODES_FILE = "episode_results.json"


@dataclass(frozen=True)
class Outcomes:
    """One side of a comparison: success per episode key (the cell's fields, then the
    episode's), and the names of the cell's fields."""

    cell: tuple[str, ...]
    success: dict[tuple, bool]
    agent: str | None = None


def load_outcomes(run: str | Path, agent: str | None = None) -> Outcomes:
    """A run's per-episode successes; ``agent`` picks one agent of a vln_eval run (needed when
    it evaluated several)."""
    path = Path(run) / EPISODES_FILE
    if not path.is_file():
        raise FileNotFoundError(
            f"{path}: no such file (controller_eval and vln_eval runs write it)"
        )
    rows: list[dict[str, Any]] = json.loads(path.read_text())
    if rows and "agent" in rows[0]:  # vln_eval
        labels = list(dict.fromkeys(r["agent"] for r in rows))
        if agent is None and len(labels) > 1:
            raise ValueError(f"{path}: holds agents {labels}: name one (--agent-a / --agent-b)")
        agent = labels[0] if agent is None else agent
        if agent not in labels:
            raise ValueError(f"{path}: no agent {agent!r}; it holds {labels}")
        success = {
            (r["map"], r["split"], r["episode_id"]): bool(r["sr"])
            for r in rows
            if r["agent"] == agent
        }
        return Outcomes(("map", "split"), success, agent)
    if agent is not None:
        raise ValueError(
            f"{path}: a controller_eval run has no agents (--agent-a / --agent-b pick one of a "
            "vln_eval run's)"
        )
    success = {
        (r["setting"], r["map"], r["split"], r["scene"], r["episode"]): bool(r["success"])
        for r in rows
    }
    return Outcomes(("setting", "map", "split"), success)


def compare_runs(
    run_a: str | Path,
    run_b: str | Path,
    agent_a: str | None = None,
    agent_b: str | None = None,
) -> dict[str, Any]:
    """Pair two runs of the same episodes (the same recipe tasks, episodes and seed): ``cells``
    (one row per cell) and ``total`` (every episode), as the module docstring says."""
    a, b = load_outcomes(run_a, agent_a), load_outcomes(run_b, agent_b)
    if a.cell != b.cell:
        raise ValueError(
            f"{run_a} and {run_b} are different kinds of evaluation (cells {a.cell} and "
            f"{b.cell}): compare two controller_eval or two vln_eval runs"
        )
    if a.success.keys() != b.success.keys():
        raise ValueError(
            f"{run_a} and {run_b} hold different episodes "
            f"({len(a.success.keys() - b.success.keys())} only in the first, "
            f"{len(b.success.keys() - a.success.keys())} only in the second): compare runs of "
            "the same tasks and seed"
        )
    if not a.success:
        raise ValueError(f"{run_a}: {EPISODES_FILE} holds no episodes")
    width = len(a.cell)
    cells = [
        {
            **dict(zip(a.cell, cell, strict=True)),
            **paired([k for k in a.success if k[:width] == cell], a.success, b.success),
        }
        for cell in dict.fromkeys(k[:width] for k in a.success)
    ]
    out: dict[str, Any] = {"run_a": str(run_a), "run_b": str(run_b)}
    if a.agent is not None:
        out |= {"agent_a": a.agent, "agent_b": b.agent}
    return out | {"cells": cells, "total": paired(list(a.success), a.success, b.success)}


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
