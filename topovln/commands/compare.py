"""``topovln compare RUN_A RUN_B``: two controller_eval runs of the same tasks, episode by episode.

Prints one JSON object: ``cells`` (per setting, map and split: each run's success, the episodes
only A / only B succeeded on, the exact McNemar p-value) and ``total`` (the same over every
episode). Paired, two runs' difference shows where their intervals still overlap.
"""

from __future__ import annotations

import argparse
import json


def add(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("run_a", help="run directory of a controller_eval (A)")
    parser.add_argument("run_b", help="run directory of a controller_eval of the same tasks (B)")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from topovln.evaluate.controller import compare_runs
    from topovln.evaluate.metrics import paired_sign_test

    cells = compare_runs(args.run_a, args.run_b)
    only_a, only_b = (sum(c[k] for c in cells) for k in ("only_a", "only_b"))
    total = {
        "episodes": sum(c["episodes"] for c in cells),
        "only_a": only_a,
        "only_b": only_b,
        "p_value": paired_sign_test(only_a, only_b),
    }
    print(json.dumps({"run_a": args.run_a, "run_b": args.run_b, "cells": cells, "total": total}))
    return 0
