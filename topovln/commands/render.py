"""``topovln render --scene-seed N --out DIR``: house plan and RGB-D panoramas as PNG files."""

from __future__ import annotations

import argparse


def add(parser: argparse.ArgumentParser) -> None:
    which = parser.add_mutually_exclusive_group(required=True)
    which.add_argument("--scene-seed", type=int, help="house seed (>= 0)")
    which.add_argument("--house", help="a house JSON file (as written by save_house)")
    parser.add_argument("--out", required=True, help="output folder")
    parser.add_argument("--points", type=int, default=3, help="panoramas to render (default 3)")
    parser.add_argument("--preset", choices=("cpu", "paper"), default="cpu", help="panorama size")
    parser.add_argument("--seed", type=int, default=0, help="seed of the panorama points")
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from topovln.sim import PanoramaConfig, SimConfig
    from topovln.viz.pictures import render_pictures
    from topovln.world import generate_house, load_house

    if args.points < 1:
        raise ValueError(f"--points {args.points}: render at least one panorama")
    if args.house is not None:
        house = load_house(args.house)
    elif args.scene_seed < 0:
        raise ValueError(f"--scene-seed {args.scene_seed}: seeds are >= 0")
    else:
        house = generate_house(args.scene_seed)
    paths = render_pictures(
        house, args.out, args.points, args.seed, SimConfig(pano=PanoramaConfig.preset(args.preset))
    )
    print("\n".join(str(p) for p in paths))
    return 0
