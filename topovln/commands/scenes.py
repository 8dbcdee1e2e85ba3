"""Choosing a scene on the command line: a generated house (``--scene-seed N``) or a file
(``--scene FILE``: a mesh, .glb / .gltf / .obj / .ply, or a house JSON), with the mesh loading
options.

Example:
    >>> scene, sid = scene_from_args(parser.parse_args(["--scene", "house.glb"]))  # doctest: +SKIP
"""

from __future__ import annotations

import argparse
from pathlib import Path


def add_scene_args(parser: argparse.ArgumentParser, house_json: bool = False) -> None:
    """``--scene-seed`` / ``--scene`` (one of them required) and the mesh options;
    ``house_json`` also accepts ``--house FILE.json`` (older spelling of ``--scene``)."""
    which = parser.add_mutually_exclusive_group(required=True)
    which.add_argument("--scene-seed", type=int, help="generated house seed (>= 0)")
    which.add_argument(
        "--scene", help="scene file: a mesh (.glb, .gltf, .obj, .ply) or a house JSON"
    )
    if house_json:
        which.add_argument("--house", help="a house JSON file (as written by save_house)")
    parser.add_argument(
        "--up-axis", choices=("y", "z"), default="y", help="mesh up axis (default y, as Habitat)"
    )
    parser.add_argument("--scale", type=float, default=1.0, help="mesh metres per unit")
    parser.add_argument(
        "--floor-height", type=float, default=None, help="mesh floor height (default: largest)"
    )


def scene_from_args(args: argparse.Namespace):
    """(scene, scene id) chosen by :func:`add_scene_args`' options."""
    from topovln.world import MeshSceneConfig, generate_house, load_scene_file, scene_id

    path = getattr(args, "scene", None) or getattr(args, "house", None)
    if path is not None:
        config = MeshSceneConfig(args.up_axis, args.scale, args.floor_height)
        scene = load_scene_file(path, config)
        return scene, Path(path).name if hasattr(scene, "digest") else scene_id(scene.seed)
    if args.scene_seed < 0:
        raise ValueError(f"--scene-seed {args.scene_seed}: seeds are >= 0")
    return generate_house(args.scene_seed), scene_id(args.scene_seed)
