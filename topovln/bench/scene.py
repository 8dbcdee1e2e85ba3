"""``topovln bench scene``: a house against itself exported to .glb and loaded back as a mesh.

The report compares the two scenes the way the pipeline sees them: the navigable grids (IoU of
the free cells), geodesic distances between sampled pairs of points (relative error), and
panoramas rendered at the same points (PSNR of the RGB, mean absolute depth error).

Example:
    >>> report = scene_round_trip(3, pairs=20, views=4)            # doctest: +SKIP
    >>> report["grid_iou"] > 0.95                                   # doctest: +SKIP
    True
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import numpy as np

from topovln.sim import PanoramaConfig, SimConfig, Simulator
from topovln.sim.export import export_house
from topovln.world import NavGrid, generate_house, load_mesh_scene
from topovln.world.mesh_grid import grid_iou


def psnr(a: np.ndarray, b: np.ndarray) -> float:
    """Peak signal-to-noise ratio (dB) of two uint8 images; inf when they are identical."""
    mse = float(np.mean((a.astype(np.float64) - b.astype(np.float64)) ** 2))
    return math.inf if mse == 0 else 10 * math.log10(255.0**2 / mse)


def scene_round_trip(
    scene_seed: int = 0,
    pairs: int = 100,
    views: int = 8,
    preset: str = "cpu",
    seed: int = 0,
    out: str | Path | None = None,
) -> dict:
    """Export house ``scene_seed`` to ``out`` (a temporary file when None), load it back and
    compare; geodesic pairs and panorama points are drawn from the free space of both grids."""
    house = generate_house(scene_seed)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(out) if out is not None else Path(tmp) / f"house-{scene_seed:04d}.glb"
        export_house(house, path)
        mesh = load_mesh_scene(path)
        size = path.stat().st_size
    native_grid, mesh_grid = NavGrid.from_house(house), mesh.navgrid()
    rng = np.random.default_rng(seed)

    def shared(n: int) -> np.ndarray:
        pts = native_grid.sample_navigable(rng, 4 * n)
        return pts[mesh_grid.is_navigable(pts)][:n]

    errors = []
    for a, b in shared(2 * pairs).reshape(-1, 2, 2):
        d0, d1 = native_grid.geodesic_distance(a, b), mesh_grid.geodesic_distance(a, b)
        if math.isfinite(d0) and d0 > 0.5:
            errors.append(abs(d1 - d0) / d0 if math.isfinite(d1) else math.inf)
    errors = np.asarray(errors)
    config = SimConfig(pano=PanoramaConfig.preset(preset), cache_quantum=0.0)
    native_sim = Simulator(house, config, native_grid)
    mesh_sim = Simulator(mesh, config, mesh_grid)
    psnrs, depth_err = [], []
    for xy in shared(views):
        p0, p1 = native_sim.render(xy), mesh_sim.render(xy)
        psnrs.append(psnr(p0.rgb, p1.rgb))
        depth_err.append(float(np.abs(p0.depth - p1.depth).mean()))
    finite = errors[np.isfinite(errors)]
    return {
        "scene_seed": scene_seed,
        "glb_bytes": size,
        "triangles": int(len(mesh.triangles)),
        "floors_m": [[round(h, 3), round(a, 1)] for h, a in mesh.floors[:3]],
        "navigable_m2": {
            "house": round(native_grid.navigable_area, 2),
            "mesh": round(mesh_grid.navigable_area, 2),
        },
        "grid_iou": round(grid_iou(native_grid, mesh_grid), 4),
        "geodesic_pairs": int(len(errors)),
        "geodesic_unreachable": int((~np.isfinite(errors)).sum()),
        "geodesic_rel_error": {
            "mean": round(float(finite.mean()), 5) if len(finite) else None,
            "p95": round(float(np.percentile(finite, 95)), 5) if len(finite) else None,
            "max": round(float(errors.max()), 5) if len(errors) else None,
            "within_2pct": round(float((errors <= 0.02).mean()), 4) if len(errors) else None,
        },
        "panoramas": len(psnrs),
        "psnr_db": {
            "mean": round(float(np.mean(psnrs)), 2),
            "min": round(float(np.min(psnrs)), 2),
        },
        "depth_abs_error_m": round(float(np.mean(depth_err)), 4),
    }


def bench_scene(scene_seed: int = 0, preset: str = "cpu", seed: int = 0) -> dict:
    """The round-trip report of house ``scene_seed`` (100 geodesic pairs, 8 panoramas)."""
    return scene_round_trip(scene_seed, preset=preset, seed=seed)
