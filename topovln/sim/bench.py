"""Raw panorama rendering throughput (no cache), optionally compared across lavapipe threading.

``python -m topovln.sim.bench --preset cpu --n 300`` renders ``n`` panoramas at navigable points of
a generated house and prints panoramas per second. ``--compare-threads`` runs the measurement in
two fresh subprocesses, one with ``LP_NUM_THREADS=0`` (lavapipe rasterises on the calling thread)
and one with ``LP_NUM_THREADS`` = the number of CPUs (lavapipe's own default), because the
variable is read once when the Vulkan driver loads.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

import numpy as np


def measure(preset: str, n: int, seed: int = 0) -> float:
    """Panoramas per second of ``n`` uncached renders in house ``seed`` (after one warm-up)."""
    from topovln.sim.rig import PanoramaConfig
    from topovln.sim.simulator import SimConfig, Simulator
    from topovln.world import generate_house

    sim = Simulator(
        generate_house(seed), SimConfig(pano=PanoramaConfig.preset(preset), cache_quantum=0.0)
    )
    points = sim.navgrid.sample_navigable(np.random.default_rng(seed), n)
    sim.render(points[0])  # the first picture compiles shaders (seconds)
    start = time.perf_counter()
    for xy in points:
        sim.render(xy)
    return n / (time.perf_counter() - start)


def compare_threads(preset: str, n: int) -> dict[str, float]:
    """Panoramas per second with ``LP_NUM_THREADS=0`` and with one lavapipe thread per CPU, each
    measured in a fresh subprocess."""
    out = {}
    for threads in ("0", str(os.cpu_count() or 1)):
        env = {**os.environ, "LP_NUM_THREADS": threads}
        cmd = [sys.executable, "-m", "topovln.sim.bench", "--preset", preset, "--n", str(n)]
        res = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
        out[f"LP_NUM_THREADS={threads}"] = float(res.stdout.split()[0])
    return out


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--preset", default="cpu", help="PanoramaConfig preset (cpu | paper)")
    parser.add_argument("--n", type=int, default=300, help="panoramas to render")
    parser.add_argument("--compare-threads", action="store_true", help="LP_NUM_THREADS=0 vs not")
    args = parser.parse_args(argv)
    if args.compare_threads:
        for name, rate in compare_threads(args.preset, args.n).items():
            print(f"{name}: {rate:.1f} panoramas/s ({args.preset})")
    else:
        print(f"{measure(args.preset, args.n):.1f} panoramas/s")


if __name__ == "__main__":
    main()
