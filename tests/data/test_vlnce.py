"""World <-> VLN-CE frame conversion: round trips, handedness, habitat's -z forward axis."""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from topovln.data.vlnce import quaternion_to_yaw, vlnce_to_world, world_to_vlnce, yaw_to_quaternion
from topovln.world.geometry import TURN_RAD


def test_position_round_trip_and_axes():
    rng = np.random.default_rng(0)
    for xy in rng.uniform(-20, 20, size=(50, 2)):
        p = world_to_vlnce(xy)
        assert p[1] == 0.0 and p[0] == xy[0] and p[2] == -xy[1]
        assert vlnce_to_world(p) == tuple(xy)
    assert world_to_vlnce((0.0, 0.0)) == [0.0, 0.0, 0.0]
    assert math.copysign(1.0, world_to_vlnce((1.0, 0.0))[2]) == 1.0  # no -0.0 on disk


def test_axis_map_is_a_proper_rotation():
    # Columns: images of world x, y, z (up) in VLN-CE coordinates.
    ex = np.subtract(world_to_vlnce((1, 0)), world_to_vlnce((0, 0)))
    ey = np.subtract(world_to_vlnce((0, 1)), world_to_vlnce((0, 0)))
    ez = np.array([0.0, 1.0, 0.0])  # world up is VLN-CE +y
    assert np.linalg.det(np.stack([ex, ey, ez], axis=1)) == pytest.approx(1.0)


@pytest.mark.parametrize("steps", range(24))
def test_quaternion_faces_the_heading(steps):
    yaw = steps * TURN_RAD
    q = yaw_to_quaternion(yaw)
    assert q[0] == 0.0 and q[2] == 0.0 and np.linalg.norm(q) == pytest.approx(1.0)
    # habitat agents look along -z when unrotated
    forward = Rotation.from_quat(q).apply([0.0, 0.0, -1.0])
    expected = world_to_vlnce((math.cos(yaw), math.sin(yaw)))
    np.testing.assert_allclose(forward, expected, atol=1e-12)
    assert quaternion_to_yaw(q) == pytest.approx(yaw % (2 * math.pi), abs=1e-12)


def test_identity_rotation_is_world_yaw_90():
    assert quaternion_to_yaw([0.0, 0.0, 0.0, 1.0]) == pytest.approx(math.pi / 2)
    assert yaw_to_quaternion(math.pi / 2) == [0.0, 0.0, 0.0, 1.0]


def test_non_heading_rotations_are_rejected():
    with pytest.raises(ValueError, match="unit quaternion"):
        quaternion_to_yaw([0.0, 0.5, 0.0, 0.5])
    tilted = Rotation.from_euler("x", 10, degrees=True).as_quat()
    with pytest.raises(ValueError, match="vertical axis"):
        quaternion_to_yaw(tilted)
