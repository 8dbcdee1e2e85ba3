"""``topovln compare RUN_A [RUN_B]``: two evaluations of the same episodes, episode by episode.

Two controller_eval runs, two vln_eval runs, or two agents of one vln_eval run (``RUN_B``
defaults to ``RUN_A``; ``--agent-a`` / ``--agent-b`` name the agents). Prints one JSON object:
``cells`` (per cell: each side's success, the episodes only A / only B succeeded on, the exact
McNemar p-value) and ``total`` (the same over every episode); see
:mod:`topovln.evaluate.compare`.
"""

from __future__ import annotations

import argparse
import json


def add(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("run_a", help="run directory of a controller_eval or vln_eval (A)")
    parser.add_argument(
        "run_b", nargs="?", help="run directory of an evaluation of the same episodes (B; RUN_A)"
    )
    parser.add_argument("--agent-a", help="vln_eval runs: the agent (its label) of RUN_A")
    parser.add_argument("--agent-b", help="vln_eval runs: the agent (its label) of RUN_B")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from topovln.evaluate.compare import compare_runs

    run_b = args.run_b or args.run_a
    print(json.dumps(compare_runs(args.run_a, run_b, args.agent_a, args.agent_b)))
    return 0
