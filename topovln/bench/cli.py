"""``topovln bench KIND``: run one benchmark and print its JSON report."""

from __future__ import annotations

import argparse
import importlib
import inspect
import json

# KIND -> ("module:function", help). The function takes the parsed options it names as keyword
# arguments.
BENCHES: dict[str, tuple[str, str]] = {
    "env": ("topovln.bench.env:bench_env", "renderer vs NavEnv vs ParallelEnv(2) throughput"),
    "maps": ("topovln.bench.maps:bench_maps", "time to build one house's maps, by phase"),
    "expert": ("topovln.bench.expert:bench_expert", "expert follower: success and speed"),
    "planner": (
        "topovln.bench.planner:bench_planner",
        "planner training episodes/s on real dataset batches, padding, decoding ms",
    ),
    "controller": (
        "topovln.bench.controller:bench_controller",
        "DAgger collection frames/s (1 and 2 workers), C_high train samples/s",
    ),
    "scene": (
        "topovln.bench.scene:bench_scene",
        "a house exported to .glb and loaded back: grid IoU, geodesic error, panorama PSNR",
    ),
    "collect": (
        "topovln.bench.collect:bench_collect",
        "DAgger collection frames/s: local backend vs Ray, 1 and 2 workers, and their ratios",
    ),
    "vln": ("topovln.bench.vln:bench_vln", "VLN evaluation: env steps/s, policy ms, agent steps/s"),
}


def add(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("kind", choices=sorted(BENCHES), help="what to benchmark")
    parser.add_argument("--scene-seed", type=int, default=0, help="house seed (default 0)")
    parser.add_argument("--preset", choices=("cpu", "paper"), default="cpu")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--data", default="data/topovln-cpu", help="dataset folder (planner)")
    parser.add_argument("--maps-cache", default="cache/maps", help="map store (planner)")
    parser.add_argument("--device", default="cpu", help="torch device (planner), e.g. cuda")
    parser.add_argument(
        "--controller", default="models/controller/cpu.pt", help="controller file (vln)"
    )
    parser.set_defaults(handler=run)


def run(args: argparse.Namespace) -> int:
    if args.scene_seed < 0:
        raise ValueError(f"--scene-seed {args.scene_seed}: seeds are >= 0")
    module, _, func = BENCHES[args.kind][0].partition(":")
    bench = getattr(importlib.import_module(module), func)
    options = {
        "scene_seed": args.scene_seed,
        "preset": args.preset,
        "seed": args.seed,
        "data": args.data,
        "maps_cache": args.maps_cache,
        "device": args.device,
        "controller": args.controller,
    }
    names = inspect.signature(bench).parameters
    report = bench(**{k: v for k, v in options.items() if k in names})
    print(json.dumps(report, sort_keys=True))
    return 0
