"""Furniture layouts stay in their footprint and differ per category; meshes face outwards."""

from __future__ import annotations

import numpy as np
import pytest

from topovln.sim.furniture import Part, furniture_parts
from topovln.sim.mesh import Mesh, part_mesh
from topovln.world.house import FURNITURE_CATEGORIES

SIZES = [(0.45, 0.45, 0.9), (1.0, 0.6, 0.8), (2.0, 1.6, 1.9)]


def _extent(part: Part) -> tuple[np.ndarray, np.ndarray]:
    m = part_mesh(part)
    return m.vertices.min(0), m.vertices.max(0)


@pytest.mark.parametrize("category", FURNITURE_CATEGORIES)
def test_parts_stay_inside_footprint_and_height(category):
    for sx, sy, h in SIZES:
        parts = furniture_parts(category, sx, sy, h, (0.5, 0.4, 0.3))
        assert len(parts) >= 2, category
        for p in parts:
            lo, hi = _extent(p)
            assert (lo >= [-sx / 2 - 1e-6, -sy / 2 - 1e-6, -1e-6]).all(), (category, p)
            assert (hi <= [sx / 2 + 1e-6, sy / 2 + 1e-6, h + 1e-6]).all(), (category, p)
            assert all(0 <= c <= 1 for c in p.rgb), (category, p)


def test_categories_look_different():
    signatures = {}
    for category in FURNITURE_CATEGORIES:
        parts = furniture_parts(category, 1.0, 0.6, 0.8, (0.5, 0.4, 0.3))
        sig = tuple(sorted((p.shape, *np.round(p.centre, 3), *np.round(p.size, 3)) for p in parts))
        signatures.setdefault(sig, []).append(category)
    assert [c for c in signatures.values() if len(c) > 1] == []


def test_unknown_category_and_bad_size_are_named():
    with pytest.raises(ValueError, match="'piano' is not one of"):
        furniture_parts("piano", 1, 1, 1, (0, 0, 0))
    with pytest.raises(ValueError, match="'bed' needs a positive size"):
        furniture_parts("bed", 0, 1, 1, (0, 0, 0))


def _assert_outward(mesh: Mesh, centre: np.ndarray) -> None:
    tri = mesh.vertices[mesh.triangles]
    geo = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    area = np.linalg.norm(geo, axis=1)
    ok = area > 1e-12  # poles of a UV sphere have degenerate triangles
    geo = geo[ok] / area[ok, None]
    mid = tri[ok].mean(1)
    assert ((geo * (mid - centre)).sum(1) > 0).all(), "a triangle winds inwards"
    assert ((geo * mesh.normals[mesh.triangles[ok, 0]]).sum(1) > 0.5).all()


@pytest.mark.parametrize(
    "part",
    [
        Part("box", (1.0, 2.0, 0.5), (0.3, 0.2, 0.5), (1, 1, 1)),
        Part("cylinder", (0.0, 0.0, 0.5), (0.2, 0.4), (1, 1, 1), "z"),
        Part("cylinder", (0.0, 1.0, 0.5), (0.02, 0.1), (1, 1, 1), "y"),
        Part("sphere", (0.0, 0.0, 1.0), (0.3,), (1, 1, 1)),
    ],
)
def test_meshes_wind_outwards(part):
    _assert_outward(part_mesh(part), np.asarray(part.centre))
    moved = part_mesh(part).transformed(np.pi / 2, (5.0, 0.0, 0.0))
    c = np.asarray(part.centre)
    _assert_outward(moved, np.array([5.0 - c[1], c[0], c[2]]))
