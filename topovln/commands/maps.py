"""``topovln maps build | stats | show``: one scene's maps from the command line (a scene without
room labels, such as a mesh file, gets its AG map only: the designer map places nodes by room)."""

from __future__ import annotations

import argparse
import json
from dataclasses import replace
from pathlib import Path

from topovln.commands.scenes import add_scene_args, scene_from_args


def add(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="action", required=True, metavar="ACTION")
    for name, help in (
        ("build", "build (or load) the maps of a house into the cache"),
        ("stats", "print map statistics as one JSON object"),
        ("show", "draw the maps over the house plan (PNG)"),
    ):
        p = sub.add_parser(name, help=help, description=help)
        add_scene_args(p)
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
    from topovln.jobs.maps import MapsJobConfig, scene_map_stats
    from topovln.maps import MapStore
    from topovln.viz.maps import draw_exploration, draw_map
    from topovln.viz.pictures import write_png

    cfg = MapsJobConfig.preset(args.preset)
    house, sid = scene_from_args(args)
    maps_cfg = cfg.maps if house.rooms else replace(cfg.maps, kinds=("ag",))  # no room labels
    maps = MapStore(args.cache, maps_cfg, cfg.sim).get(house, sid, args.seed)
    if args.action == "build":
        print(json.dumps({k: str(Path(args.cache) / sid / f"{k}.npz") for k in maps}))
    elif args.action == "stats":
        print(json.dumps(scene_map_stats(house, maps), sort_keys=True))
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
