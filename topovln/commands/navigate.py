"""``topovln navigate``: run one episode with a planner and a controller, and show it.

    topovln navigate --data data/topovln-cpu --episode 325 --planner models/planner/cmtp.pt \\
        --controller runs/controller_dagger-<time>/controller.pt --out runs/watch

``--planner`` is a planner checkpoint (its variant is read from the file) or a registered
planner name (``shortest_path``); ``--controller`` a controller file or ``expert``. The output
folder gets ``episode.png`` (the plan, the trajectory and the instruction), ``episode.mp4`` (the
panorama stream over the top-down plan), ``metrics.json`` and ``predictions.json`` (VLN-CE's
leaderboard format).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def add(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--data", required=True, help="dataset folder")
    parser.add_argument("--episode", type=int, required=True, help="episode id")
    parser.add_argument("--planner", required=True, help="planner checkpoint or name")
    parser.add_argument("--controller", required=True, help="controller file or 'expert'")
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--map", default="ag", choices=("ag", "predefined"), help="map kind")
    parser.add_argument("--maps-cache", default="cache/maps", help="map store folder")
    parser.add_argument("--sigma2", type=float, default=3.0, help="stubbornness bias (<= 0: none)")
    parser.set_defaults(handler=run)


def _component(value: str, names: dict, what: str) -> tuple[str, str | None]:
    """(registered name, checkpoint) of a --planner / --controller value."""
    if value in names:
        return value, None
    if not Path(value).is_file():
        raise FileNotFoundError(f"--{what} {value}: no such file, and not one of {sorted(names)}")
    return "", value


def run(args: argparse.Namespace) -> int:
    import cv2

    from topovln.data.files import find_episode
    from topovln.evaluate.vln import AgentEntry, VLNEvalConfig, evaluate_vln
    from topovln.io import atomic_write_text
    from topovln.modules.planner.checkpoint import read_planner_checkpoint
    from topovln.policies.registry import CONTROLLERS, PLANNERS, ControllerSpec, PlannerSpec
    from topovln.train.dataset import open_dataset
    from topovln.viz.video import write_mp4

    split, _ = find_episode(args.data, args.episode)
    planner, p_ckpt = _component(args.planner, PLANNERS.builders, "planner")
    if p_ckpt is not None:
        planner = read_planner_checkpoint(p_ckpt)["planner_config"]["variant"]
    controller, c_ckpt = _component(args.controller, CONTROLLERS.builders, "controller")
    controller = controller or "learned"
    config = VLNEvalConfig(
        dataset=args.data,
        maps_cache=args.maps_cache,
        agents=(
            AgentEntry(
                PlannerSpec(planner, p_ckpt),
                ControllerSpec(controller, c_ckpt, args.sigma2 if args.sigma2 > 0 else None),
            ),
        ),
        kinds=(args.map,),
        splits=(split,),
        episode_ids=(args.episode,),
        workers=1,
        backend="serial",
        pictures=1,
        videos=1,
    )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    result = evaluate_vln(
        config,
        open_dataset(args.data, args.maps_cache),
        out,
        seed=0,
        log_image=lambda name, img: cv2.imwrite(str(out / "episode.png"), img[..., ::-1]),
        log_video=lambda name, frames: write_mp4(out / "episode.mp4", frames),
    )
    (row,) = result.rows
    if row["episodes"] == 0:
        raise ValueError(f"episode {args.episode} has no node path in {args.map} maps")
    (pred,) = (out / "predictions").glob("*.json")
    pred.replace(out / "predictions.json")
    (out / "predictions").rmdir()
    metrics = {k: row[k] for k in ("ps", "cs", "sr", "os", "ne", "spl", "ndtw", "sdtw", "steps")}
    metrics.update(episode=args.episode, split=split, map=args.map, agent=row["agent"])
    atomic_write_text(out / "metrics.json", json.dumps(metrics, indent=1) + "\n")
    print(json.dumps(metrics))
    return 0
