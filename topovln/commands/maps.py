"""``topovln maps build | stats | show``: one house's maps from the command line."""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def add(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="action", required=True, metavar="ACTION")
    for name, help in (
        ("build", "build (or load) the maps of a house into the cache"),
        ("stats", "print map statistics as one JSON object"),
        ("show", "draw the maps over the house plan (PNG)"),
    ):
        p = sub.add_parser(name, help=help, description=help)
        p.add_argument("--scene-seed", type=int, required=True, help="house seed (>= 0)")
        p.add_argument("--cache", default="cache/maps", help="map store (default cache/maps)")
        p.add_argument(
            "--preset",
            choices=("cpu", "paper"),
            default="cpu",
            help="panorama size of the node pictures",
        )
        p.add_argument("--seed", type=int, default=0, help="exploration seed")
        if name == "show":
            p.add_argument("--out", default=None, help="output folder (default: maps-<scene>/)")
        p.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    from topovln.jobs.maps import MapsJobConfig, house_map_stats
    from topovln.maps import MapStore
    from topovln.viz.maps import draw_exploration, draw_map
    from topovln.viz.pictures import write_png
    from topovln.world import generate_house, scene_id

    if args.scene_seed < 0:
        raise ValueError(f"--scene-seed {args.scene_seed}: seeds are >= 0")
    cfg = MapsJobConfig.preset(args.preset)
    house = generate_house(args.scene_seed)
    sid = scene_id(args.scene_seed)
    maps = MapStore(args.cache, cfg.maps, cfg.sim).get(house, sid, args.seed)
    if args.action == "build":
        print(json.dumps({k: str(Path(args.cache) / sid / f"{k}.npz") for k in maps}))
    elif args.action == "stats":
        print(json.dumps(house_map_stats(args.scene_seed, maps), sort_keys=True))
    else:
        out = Path(args.out or f"maps-{sid}")
        paths = [
            write_png(out / f"{kind}.png", draw_map(house, topo)) for kind, topo in maps.items()
        ]
        if "ag" in maps:
            paths.append(
                write_png(out / "exploration.png", draw_exploration(house, maps["ag"].trajectories))
            )
        print("\n".join(str(p) for p in paths))
    return 0
