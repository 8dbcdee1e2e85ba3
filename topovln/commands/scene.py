"""``topovln scene export | info``: a generated house as a mesh file; what a scene file holds."""

from __future__ import annotations

import argparse
import json

from topovln.commands.scenes import add_scene_args, scene_from_args


def add(parser: argparse.ArgumentParser) -> None:
    sub = parser.add_subparsers(dest="action", required=True, metavar="ACTION")
    export = sub.add_parser(
        "export", help="write a generated house as a y-up textured .glb", description=None
    )
    export.add_argument("--scene-seed", type=int, required=True, help="house seed (>= 0)")
    export.add_argument("--out", required=True, help="output file (.glb)")
    export.set_defaults(handler=run_export)
    info = sub.add_parser("info", help="floors, bounds and navigable area of a scene (JSON)")
    add_scene_args(info)
    info.set_defaults(handler=run_info)


def run_export(args: argparse.Namespace) -> int:
    from topovln.sim.export import export_house
    from topovln.world import generate_house

    if args.scene_seed < 0:
        raise ValueError(f"--scene-seed {args.scene_seed}: seeds are >= 0")
    print(export_house(generate_house(args.scene_seed), args.out))
    return 0


def run_info(args: argparse.Namespace) -> int:
    from topovln.world import NavGrid

    scene, sid = scene_from_args(args)
    grid = NavGrid.from_scene(scene)
    report = {
        "scene_id": sid,
        "map_id": scene.seed,
        "bounds_m": [round(v, 3) for v in scene.bounds],
        "rooms": len(scene.rooms),
        "navigable_m2": round(grid.navigable_area, 2),
    }
    if hasattr(scene, "floors"):
        report["floors_m"] = [[round(h, 3), round(a, 1)] for h, a in scene.floors]
        report["floor_m"] = round(scene.floor_z, 3)
        report["triangles"] = int(len(scene.triangles))
    print(json.dumps(report, sort_keys=True))
    return 0
