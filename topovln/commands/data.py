"""``topovln data build | stats | show``: build a dataset, print its card, draw an episode.

    topovln data build --preset cpu --out DIR [--seed N]
    topovln data stats DIR                       # the card, as JSON
    topovln data show EPISODE_ID --data DIR [--out PNG]

A command module (top layer, beside topovln.cli): it draws with topovln.viz and shows progress
with topovln.tracking, which topovln.data itself may not import. Heavy modules are imported
inside the handlers.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from topovln.data.episode import Episode, GroundTruth
from topovln.world import House

REFERENCE = (200, 90, 20)  # BGR: the reference path
EXPERT = (40, 160, 40)  # the expert's ground-truth positions
START, GOAL = (0, 170, 0), (0, 0, 220)
TEXT_SCALE, LINE_H = 0.5, 20


def add(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="action", required=True, metavar="ACTION")
    p = sub.add_parser(
        "build",
        help="build a dataset folder",
        description="build a dataset folder: VLN-CE episode files per split, houses, card.json",
    )
    p.add_argument("--preset", choices=("cpu", "paper"), default="cpu")
    p.add_argument("--out", required=True, help="dataset folder (new, empty, or an earlier build)")
    p.add_argument("--seed", type=int, default=0, help="episode and instruction seed (>= 0)")
    p.set_defaults(handler=run_build)
    p = sub.add_parser(
        "import",
        help="a VLN-CE episode file naming mesh scenes as a dataset folder",
        description="a VLN-CE episode file (scene_id: mesh files such as mp3d/<scan>/<scan>.glb "
        "under --scenes-dir) as a dataset folder: maps, node paths, expert ground truth, card",
    )
    p.add_argument("--episodes", required=True, help="VLN-CE episode file (.json.gz or .json)")
    p.add_argument("--split", required=True, help="the split the episodes form (e.g. val_unseen)")
    p.add_argument("--scenes-dir", required=True, help="folder the episodes' scene ids are under")
    p.add_argument("--out", required=True, help="dataset folder (new or empty)")
    p.add_argument(
        "--like",
        default=None,
        help="take the maps, renderer, grid and expert settings from this dataset's card "
        "(default: the --preset's), e.g. to evaluate models trained on it",
    )
    p.add_argument("--preset", choices=("cpu", "paper"), default="cpu")
    p.add_argument("--maps-cache", default="cache/maps", help="map store (default cache/maps)")
    p.add_argument("--up-axis", choices=("y", "z"), default="y", help="mesh up axis (default y)")
    p.add_argument("--scale", type=float, default=1.0, help="mesh metres per unit")
    p.add_argument("--floor-height", type=float, default=None, help="floor (default: largest)")
    p.set_defaults(handler=run_import)
    p = sub.add_parser("stats", help="print a dataset's card as JSON")
    p.add_argument("data", help="dataset folder")
    p.set_defaults(handler=run_stats)
    p = sub.add_parser("show", help="draw an episode's path on its house plan (PNG)")
    p.add_argument("episode_id", type=int)
    p.add_argument("--data", required=True, help="dataset folder")
    p.add_argument("--out", default=None, help="PNG file (default: episode-<id>.png)")
    p.set_defaults(handler=run_show)


def run_build(args: argparse.Namespace) -> int:
    from topovln.data.build import build_dataset
    from topovln.data.config import DatasetConfig
    from topovln.tracking import progress

    card = build_dataset(DatasetConfig.preset(args.preset), args.out, args.seed, progress)
    print(
        json.dumps({"out": str(args.out), "episodes": card["episodes"], "timing": card["timing"]})
    )
    return 0


def run_import(args: argparse.Namespace) -> int:
    from dataclasses import replace

    from topovln.data.config import DatasetConfig
    from topovln.data.importer import import_vlnce
    from topovln.train.dataset import open_dataset
    from topovln.world import MeshSceneConfig

    base = (
        open_dataset(args.like, args.maps_cache).config
        if args.like
        else DatasetConfig.preset(args.preset)
    )
    config = replace(
        base,
        scenes_dir=str(args.scenes_dir),
        mesh=MeshSceneConfig(args.up_axis, args.scale, args.floor_height),
        maps_cache=str(args.maps_cache),
    )
    card = import_vlnce(args.episodes, args.split, args.out, config)
    print(json.dumps({"out": str(args.out), "episodes": card["episodes"], **card["import"]}))
    return 0


def run_stats(args: argparse.Namespace) -> int:
    from topovln.data.files import load_card

    print(json.dumps(load_card(args.data), indent=1))
    return 0


def run_show(args: argparse.Namespace) -> int:
    import cv2

    from topovln.data.files import find_episode, load_ground_truth
    from topovln.io import atomic_path
    from topovln.train.dataset import open_dataset

    split, ep = find_episode(args.data, args.episode_id)
    truth = load_ground_truth(args.data, split).get(ep.episode_id)
    scene = open_dataset(args.data, "cache/maps").house(ep.scene_id)  # a house or a mesh
    img = draw_episode(scene, ep, truth, split)
    out = Path(args.out or f"episode-{ep.episode_id}.png")
    with atomic_path(out) as tmp:
        if not cv2.imwrite(str(tmp), img):
            raise OSError(f"{out}: could not write the image")
    print(out)
    return 0


def draw_episode(
    house: House, ep: Episode, truth: GroundTruth | None = None, split: str = ""
) -> np.ndarray:
    """BGR image: the house plan with the reference path (blue, dots at its points), the
    expert's positions (green), the start (green dot with a heading tick), the goal (red dot and
    its success circle), and the instruction written under the plan."""
    import cv2

    from topovln.viz import TopDownCanvas, draw_house

    canvas = TopDownCanvas.for_house(house)
    img = draw_house(house, canvas=canvas)
    if truth is not None:
        canvas.polyline(img, truth.locations, EXPERT, 1)
    canvas.polyline(img, ep.reference_path, REFERENCE, 2)
    for p in ep.reference_path:
        canvas.point(img, p, REFERENCE, 3)
    start = np.asarray(ep.start_position)
    tip = start + 0.6 * np.array([np.cos(ep.start_heading), np.sin(ep.start_heading)])
    canvas.polyline(img, [start, tip], START, 3)
    canvas.point(img, start, START, 6)
    canvas.point(img, ep.goal_position, GOAL, 6)
    centre = tuple(int(v) for v in canvas.world_to_px(np.asarray(ep.goal_position)))
    cv2.circle(img, centre, int(ep.goal_radius * canvas.px_per_m), GOAL, 1, cv2.LINE_AA)

    head = (
        f"episode {ep.episode_id} ({split or 'split ?'}, {ep.scene_id}, trajectory "
        f"{ep.trajectory_id}): geodesic {ep.geodesic_distance:.1f} m"
    )
    nodes = ", ".join(
        f"{k} {'discarded' if v is None else len(v)}" for k, v in sorted(ep.node_paths.items())
    )
    if nodes:
        head += f"; nodes: {nodes}"
    width = img.shape[1] - 24
    lines = _wrap(head, width) + _wrap(ep.instruction_text, width)
    band = np.full((LINE_H * len(lines) + 16, img.shape[1], 3), 255, np.uint8)
    for i, line in enumerate(lines):
        cv2.putText(
            band,
            line,
            (12, 20 + LINE_H * i),
            cv2.FONT_HERSHEY_SIMPLEX,
            TEXT_SCALE,
            (20, 20, 20),
            1,
            cv2.LINE_AA,
        )
    return np.concatenate([img, band], axis=0)


def _wrap(text: str, width: int) -> list[str]:
    """Greedy word wrap to lines at most ``width`` pixels wide in the caption font."""
    import cv2

    lines: list[str] = []
    for word in text.split():
        trial = f"{lines[-1]} {word}" if lines else word
        (w, _), _ = cv2.getTextSize(trial, cv2.FONT_HERSHEY_SIMPLEX, TEXT_SCALE, 1)
        if lines and w <= width:
            lines[-1] = trial
        else:
            lines.append(word)
    return lines
