"""Raw panorama rendering throughput (no cache), optionally compared across lavapipe threading.

``python -m topovln.sim.bench --preset cpu --n 300`` renders ``n`` panoramas at navigable points of
a generated house and prints panoramas per second. ``--compare-threads`` runs the measurement in
two fresh subprocesses, one with ``LP_NUM_THREADS=0`` (lavapipe rasterises on the calling thread)
and one with ``LP_NUM_THREADS`` = the number of CPUs (lavapipe's own default), because the
variable is read once when the Vulkan driver loads.

Measured on the project's 2-core CPU machine (lavapipe), generated house 0, while other jobs kept
the load at 4-5: the cpu preset costs about 9 CPU ms per panorama with either threading, and gave
58-82 panoramas/s with lavapipe's threads against 58-65 with ``LP_NUM_THREADS=0``; the paper
preset about 50 CPU ms (16 panoramas/s). As ``LP_NUM_THREADS=0`` is not clearly faster, the
simulator leaves the variable to the caller (it may still pay off with many worker processes).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

import numpy as np


def measure(preset: str, n: int, seed: int = 0) -> tuple[float, float]:
    """``(panoramas per second, CPU milliseconds per panorama)`` of ``n`` uncached renders in
    house ``seed`` after one warm-up. CPU time counts every thread of the process, so it shows
    the cost of a panorama even when other processes share the cores."""
    from topovln.sim.rig import PanoramaConfig
    from topovln.sim.simulator import SimConfig, Simulator
    from topovln.world import generate_house

    sim = Simulator(
        generate_house(seed), SimConfig(pano=PanoramaConfig.preset(preset), cache_quantum=0.0)
    )
    points = sim.navgrid.sample_navigable(np.random.default_rng(seed), n)
    sim.render(points[0])  # warm-up: the first picture sets up the renderer's pipelines
    start, cpu = time.perf_counter(), time.process_time()
    for xy in points:
        sim.render(xy)
    return n / (time.perf_counter() - start), 1000 * (time.process_time() - cpu) / n


def compare_threads(preset: str, n: int) -> dict[str, tuple[float, float]]:
    """:func:`measure` with ``LP_NUM_THREADS=0`` and with one lavapipe thread per CPU, each in a
    fresh subprocess."""
    out = {}
    for threads in ("0", str(os.cpu_count() or 1)):
        env = {**os.environ, "LP_NUM_THREADS": threads}
        cmd = [sys.executable, "-m", "topovln.sim.bench", "--preset", preset, "--n", str(n)]
        res = subprocess.run(cmd, env=env, capture_output=True, text=True, check=True)
        rate, cpu = res.stdout.split()[:2]
        out[f"LP_NUM_THREADS={threads}"] = (float(rate), float(cpu))
    return out


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--preset", default="cpu", help="PanoramaConfig preset (cpu | paper)")
    parser.add_argument("--n", type=int, default=300, help="panoramas to render")
    parser.add_argument("--compare-threads", action="store_true", help="LP_NUM_THREADS=0 vs not")
    args = parser.parse_args(argv)
    if args.compare_threads:
        for name, (rate, cpu) in compare_threads(args.preset, args.n).items():
            print(f"{name}: {rate:.1f} panoramas/s, {cpu:.2f} CPU ms/panorama ({args.preset})")
    else:
        rate, cpu = measure(args.preset, args.n)
        print(f"{rate:.1f} {cpu:.2f} panoramas/s, CPU ms/panorama")


if __name__ == "__main__":
    main()
