"""Panorama rig and simulator, rendered for real with SAPIEN (lavapipe on a CPU).

Geometry of the hand-built house (see conftest): room 0 spans x 0..4, y 0..3 with 0.1 m walls on
the centre lines, so from (3.0, 0.6) the wall face at x = 3.95 is 0.95 m along +x and the face at
y = 0.05 is 0.55 m along -y; the wardrobe's front (y = 2.35) is 1.75 m along +y.
"""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pytest

from topovln.sim import (
    Action,
    AgentState,
    PanoramaConfig,
    SimConfig,
    Simulator,
    camera_layout,
)
from topovln.world import NavGrid, generate_house
from topovln.world.house import (
    SEMANTIC_CEILING,
    SEMANTIC_DOOR,
    SEMANTIC_FLOOR,
    SEMANTIC_WALL,
    category_id,
)

CFG = PanoramaConfig(semantic=True)
H, W = CFG.height, CFG.width
HORIZON = H // 2  # first row below the horizon (elevation -0.7 degrees)


def col(yaw_deg: float) -> int:
    """Panorama column looking at world yaw ``yaw_deg`` (the geometry.py convention)."""
    return round(-yaw_deg / 360 * W) % W


# --- configuration and resampling maps (no rendering) -------------------------------------------
def test_config_validation_names_the_field():
    for kwargs, match in [
        ({"width": 200}, "width=200: expected a positive int divisible by 24"),
        ({"height": 1}, "height=1"),
        ({"n_cameras": 2}, "n_cameras=2"),
        ({"vertical_fov_deg": 170}, "vertical_fov_deg=170"),
        ({"near": 0}, "near=0"),
        ({"far": 200.0}, r"far=200.0: expected metres in \(near=0.05, 100.0\]"),
    ]:
        with pytest.raises(ValueError, match=match):
            PanoramaConfig(**kwargs)
    with pytest.raises(ValueError, match="preset 'gpu' is not one of"):
        PanoramaConfig.preset("gpu")
    assert PanoramaConfig.preset("paper").width % 24 == 0
    assert PanoramaConfig.preset("cpu", semantic=True).semantic
    with pytest.raises(ValueError, match="SimConfig.turn_deg=20"):
        SimConfig(turn_deg=20)
    with pytest.raises(ValueError, match="SimConfig.cache_quantum=-0.1"):
        SimConfig(cache_quantum=-0.1)


@pytest.mark.parametrize("cfg", [CFG, PanoramaConfig.preset("paper"), PanoramaConfig(n_cameras=3)])
def test_maps_stay_inside_one_camera(cfg):
    lay = camera_layout(cfg)
    cam = np.floor(lay.map_x / lay.width)
    u = lay.map_x - cam * lay.width
    # Bilinear taps at floor(u) and floor(u) + 1 must both lie in the same camera image.
    assert (u >= 0).all() and (u <= lay.width - 1).all()
    assert (lay.map_y >= 0).all() and (lay.map_y <= lay.height - 1).all()
    # Column 0 is the centre of camera 0 (yaw 0); a quarter turn right is the camera at yaw 270.
    assert lay.map_x[:, 0] == pytest.approx(lay.width / 2 - 0.5)
    if cfg.n_cameras == 4:
        assert lay.map_x[:, cfg.width // 4] == pytest.approx(3.5 * lay.width - 0.5)


# --- rendering ----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def sim(house):
    return Simulator(house, SimConfig(pano=CFG))


def test_shapes_and_dtypes(sim):
    pano = sim.render((3.0, 0.6))
    assert pano.rgb.shape == (H, W, 3) and pano.rgb.dtype == np.uint8
    assert pano.depth.shape == (H, W, 1) and pano.depth.dtype == np.float32
    assert pano.semantic.shape == (H, W) and pano.semantic.dtype == np.int16
    assert not pano.rgb.flags.writeable  # shared with the cache
    assert pano.rgb.std() > 10  # not a blank image


def test_depth_and_semantic_in_known_directions(sim):
    pano = sim.render((3.0, 0.6))
    d, sem = pano.depth[HORIZON, :, 0], pano.semantic
    cos_e = math.cos(math.radians(45 / H))  # the row centre is half a row below the horizon
    assert d[col(0)] == pytest.approx(0.95 / cos_e, abs=0.01)  # wall x = 4 straight ahead
    assert d[col(-90)] == pytest.approx(0.55 / cos_e, abs=0.01)  # a right turn: wall y = 0
    assert d[col(180)] == pytest.approx(2.95 / cos_e, abs=0.02)
    assert d[col(90)] == pytest.approx(1.75 / cos_e, abs=0.02)  # the wardrobe, to the left
    assert sem[HORIZON, col(90)] == category_id("wardrobe")
    assert sem[HORIZON, col(0)] == SEMANTIC_WALL
    assert sem[-1, col(180)] == SEMANTIC_FLOOR and sem[0, col(180)] == SEMANTIC_CEILING
    # The door to room 1 is 24..53 degrees to the left; its frame and the bed behind it show.
    assert SEMANTIC_DOOR in sem[:, col(50) : col(20)]
    assert category_id("bed") in sem[:, col(50) : col(20)]


def test_stitching_matches_a_flat_wall_across_seams(sim):
    # Facing the wall x = 0 (face at 0.05) from (1.0, 1.5): range = 0.95 / (cos e * cos dyaw) for
    # every ray within 45 degrees of yaw 180, which spans camera 2 and both its seams.
    pano = sim.render((1.0, 1.5))
    yaws = np.arange(135, 226)
    cols = np.array([col(y) for y in yaws])
    rows = np.arange(H)
    elev = 45 - (rows + 0.5) * 90 / H
    rows, elev = rows[np.abs(elev) < 30], elev[np.abs(elev) < 30]
    want = 0.95 / (np.cos(np.radians(elev))[:, None] * np.cos(np.radians(yaws - 180))[None])
    got = pano.depth[rows][:, cols, 0]
    assert np.abs(got / want - 1).max() < 0.03
    # Colour is continuous across the seams at yaw 135 and 225 (the wall is uniformly lit).
    band = pano.rgb[rows].astype(int)
    for seam in (col(135), col(225)):
        jump = np.abs(band[:, seam] - band[:, seam - 1]).max()
        assert jump <= 6, f"colour jumps by {jump} at seam column {seam}"


def test_render_is_world_fixed_and_deterministic(sim, house):
    fresh = Simulator(house, SimConfig(pano=CFG, cache_quantum=0.0))  # a second, uncached one
    state = AgentState(3.0, 0.6, 0.0)
    a = fresh.render(state.position)
    for _ in range(7):
        state, _ = fresh.step(state, Action.TURN_LEFT)
    b = fresh.render(state.position)
    c = sim.render((3.0, 0.6))
    for x, y in [(a, b), (a, c)]:
        assert np.array_equal(x.rgb, y.rgb) and np.array_equal(x.depth, y.depth)
        assert np.array_equal(x.semantic, y.semantic)
    assert fresh.renders == 2
    # Moving 0.3 m towards +x brings the wall ahead closer and leaves the side walls alone.
    moved = fresh.render((3.3, 0.6))
    assert moved.depth[HORIZON, col(0), 0] == pytest.approx(
        a.depth[HORIZON, col(0), 0] - 0.3, abs=0.01
    )
    assert moved.depth[HORIZON, col(-90), 0] == pytest.approx(
        a.depth[HORIZON, col(-90), 0], abs=0.01
    )


def test_cache_snaps_counts_and_evicts(house):
    sim = Simulator(house, SimConfig(pano=CFG, cache_size=2, cache_quantum=0.05))
    a = sim.render((2.0, 1.0))
    assert sim.render((2.02, 0.99)) is a  # same grid point
    assert (sim.cache.hits, sim.cache.misses, sim.renders) == (1, 1, 1)
    sim.render((2.5, 1.0))
    sim.render((3.0, 1.0))  # evicts (2.0, 1.0)
    again = sim.render((2.0, 1.0))
    assert again is not a and np.array_equal(again.rgb, a.rgb)
    assert (sim.cache.hits, sim.cache.misses, sim.renders, len(sim.cache)) == (1, 4, 4, 2)


def test_step_uses_the_simulator_navgrid(sim):
    blocked = AgentState(3.6, 0.6, 0.0)
    assert sim.step(blocked, Action.FORWARD) == (blocked, True)


def test_generated_house_renders_consistently_with_its_navgrid(sim):
    house = generate_house(seed=1)
    gen = Simulator(house, SimConfig(pano=CFG), NavGrid.from_house(house))
    points = gen.navgrid.sample_navigable(np.random.default_rng(1), 4)
    seen = set()
    for xy in points:
        pano = gen.render(xy)
        ids = set(np.unique(pano.semantic).tolist())
        assert {SEMANTIC_FLOOR, SEMANTIC_WALL, SEMANTIC_CEILING} <= ids
        assert 0 not in ids  # the house is closed: every ray hits something
        seen |= ids
        # A navigable point keeps the agent radius (less a grid cell) from every obstacle.
        assert pano.depth[HORIZON - 1 : HORIZON + 1].min() > 0.18 - 0.05 - 0.03
        assert pano.depth.max() < CFG.far
    assert any(i >= 10 for i in seen)  # some furniture


CHILD = """
import sys
import numpy as np
from topovln.sim import PanoramaConfig, SimConfig, Simulator
from topovln.world import generate_house

sim = Simulator(generate_house(seed=1), SimConfig(pano=PanoramaConfig(semantic=True)))
p = sim.render((float(sys.argv[2]), float(sys.argv[3])))
np.savez(sys.argv[1], rgb=p.rgb, depth=p.depth, semantic=p.semantic)
"""


def test_fresh_process_renders_identical_pixels(sim, tmp_path):
    # What an environment worker does: build the simulator from the house in a new interpreter.
    house = generate_house(seed=1)
    here = Simulator(house, SimConfig(pano=CFG))
    xy = here.navgrid.sample_navigable(np.random.default_rng(5), 1)[0]
    out = tmp_path / "pano.npz"
    cmd = [sys.executable, "-c", CHILD, str(out), repr(float(xy[0])), repr(float(xy[1]))]
    subprocess.run(cmd, check=True, capture_output=True, timeout=120)
    theirs, mine = np.load(out), here.render(xy)
    assert np.array_equal(theirs["rgb"], mine.rgb) and np.array_equal(theirs["depth"], mine.depth)
    assert np.array_equal(theirs["semantic"], mine.semantic)
