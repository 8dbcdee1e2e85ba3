"""The one place where the world frame meets VLN-CE's on-disk frame.

World: x, y horizontal, z up; headings are yaws counter-clockwise from +x. VLN-CE (habitat): y
up, positions ``[x, y, z]``, rotations as quaternions ``[x, y, z, w]``, and an agent with the
identity rotation looks along -z. The world point (x, y) on the floor (height 0) is the VLN-CE
position ``[x, 0, -y]``: a proper rotation of the axes (world +y is VLN-CE -z), so the frame
stays right-handed and a counter-clockwise yaw in the world is a counter-clockwise turn about
VLN-CE's +y. A heading ``yaw`` is the rotation by ``yaw - pi/2`` about +y, because the agent's
rest direction, VLN-CE -z, is world yaw pi/2.

Example:
    >>> world_to_vlnce((1.0, 2.0))
    [1.0, 0.0, -2.0]
    >>> round(quaternion_to_yaw(yaw_to_quaternion(0.5)), 6)
    0.5
"""

from __future__ import annotations

import math
from collections.abc import Sequence

FLOOR_HEIGHT = 0.0
# A rotation whose axis leans off vertical by more than this (quaternion x, z parts) is no
# heading; values written by yaw_to_quaternion are exact zeros.
_TILT_TOL = 1e-6
_NORM_TOL = 1e-4


def world_to_vlnce(xy: Sequence[float]) -> list[float]:
    """VLN-CE position ``[x, 0, -y]`` of the world floor point ``(x, y)``."""
    x, y = (float(v) for v in xy)
    return [x, FLOOR_HEIGHT, -y + 0.0]  # + 0.0 turns -0.0 into 0.0


def vlnce_to_world(position: Sequence[float]) -> tuple[float, float]:
    """World ``(x, y)`` of a VLN-CE position ``[x, height, z]`` (the height is dropped)."""
    x, _, z = (float(v) for v in position)
    return (x, -z + 0.0)


def yaw_to_quaternion(yaw: float) -> list[float]:
    """VLN-CE rotation ``[x, y, z, w]`` of an agent facing world yaw ``yaw`` (radians); w >= 0
    except for the half turn itself."""
    theta = math.remainder(yaw - math.pi / 2, 2 * math.pi)  # in [-pi, pi]
    return [0.0, math.sin(theta / 2), 0.0, math.cos(theta / 2)]


def quaternion_to_yaw(q: Sequence[float]) -> float:
    """World yaw in [0, 2 pi) of an agent with VLN-CE rotation ``[x, y, z, w]``.

    Raises ``ValueError`` when ``q`` is not a unit quaternion about the vertical axis.
    """
    x, y, z, w = (float(v) for v in q)
    if abs(math.sqrt(x * x + y * y + z * z + w * w) - 1.0) > _NORM_TOL:
        raise ValueError(f"rotation {list(q)} is not a unit quaternion")
    if abs(x) > _TILT_TOL or abs(z) > _TILT_TOL:
        raise ValueError(f"rotation {list(q)} is not about the vertical axis (x and z must be 0)")
    return (2 * math.atan2(y, w) + math.pi / 2) % (2 * math.pi)
