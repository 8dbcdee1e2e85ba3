"""``topovln render --scene-seed N | --scene FILE --out DIR``: the scene's plan and RGB-D
panoramas as PNG files."""

from __future__ import annotations

import argparse

from topovln.commands.scenes import add_scene_args, scene_from_args


def add(parser: argparse.ArgumentParser) -> None:
    add_scene_args(parser, house_json=True)
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--points", type=int, default=3, help="panoramas to render (default 3)")
    parser.add_argument("--preset", choices=("cpu", "paper"), default="cpu", help="panorama size")
    parser.add_argument("--seed", type=int, default=0, help="seed of the panorama points")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from topovln.sim import PanoramaConfig, SimConfig
    from topovln.viz.pictures import render_pictures

    if args.points < 1:
        raise ValueError(f"--points {args.points}: render at least one panorama")
    house, _ = scene_from_args(args)
    paths = render_pictures(
        house, args.out, args.points, args.seed, SimConfig(pano=PanoramaConfig.preset(args.preset))
    )
    print("\n".join(str(p) for p in paths))
    return 0
