"""``topovln compare RUN_A [RUN_B]``: two evaluations of the same episodes, episode by episode.

Two controller_eval, planner_eval or vln_eval runs, or two models / agents of one planner_eval
/ vln_eval run (``RUN_B`` defaults to ``RUN_A``; ``--agent-a`` / ``--agent-b`` name them).
Prints one JSON object: ``cells`` (per cell: each side's success, the episodes only A / only B
succeeded on, the exact McNemar p-value; for planner_eval runs also ``plans_part``, the node
index where the plans of those episodes first differ) and ``total`` (the same over every
episode); see :mod:`topovln.evaluate.compare`.
"""

from __future__ import annotations

import argparse
import json


def add(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("run_a", help="a controller_eval, planner_eval or vln_eval run directory")
    parser.add_argument(
        "run_b", nargs="?", help="a run directory of the same episodes (default: RUN_A)"
    )
    for side in ("a", "b"):
        parser.add_argument(
            f"--agent-{side}", help=f"RUN_{side.upper()}'s vln_eval agent or planner_eval model"
        )
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from topovln.evaluate.compare import compare_runs

    run_b = args.run_b or args.run_a
    print(json.dumps(compare_runs(args.run_a, run_b, args.agent_a, args.agent_b)))
    return 0
