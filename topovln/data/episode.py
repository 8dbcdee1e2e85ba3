"""Episodes and expert ground truth as typed records, and their VLN-CE dictionaries.

An :class:`Episode` holds world-frame values (x, y in metres, heading in radians); its VLN-CE
dictionary (:func:`episode_to_vlnce`) uses y-up positions and xyzw quaternions
(:mod:`topovln.data.vlnce`). Besides VLN-CE's fields, ``info`` carries ``node_paths``: for each
map kind ("ag", "predefined") the episode's path as node indices of that map, or null where the
episode is discarded for that map (start or goal too far from every node). Files without
``node_paths`` (plain VLN-CE) read as episodes with no node paths.

Reading is strict: a missing field, a wrong type or an impossible value raises ``ValueError``
naming the source file, the episode id (or index) and the field.

Example:
    >>> d = episode_to_vlnce(episode)                       # doctest: +SKIP
    >>> episode_from_vlnce(d, "train.json.gz", 0) == episode  # doctest: +SKIP
    True
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from topovln.data.vlnce import quaternion_to_yaw, vlnce_to_world, world_to_vlnce, yaw_to_quaternion
from topovln.world.geometry import N_SECTORS, TURN_RAD

# VLN-CE action ids, as topovln.sim.kinematics.Action (not imported: topovln.sim loads SAPIEN).
STOP, FORWARD, N_ACTIONS = 0, 1, 4
# A stored start rotation may differ from a multiple of 15 degrees by this much (radians).
HEADING_TOL = 1e-4
ROUNDED_KEY = "start_heading_rounded_from"  # info field: the file's heading (deg) before rounding


@dataclass(frozen=True)
class Episode:
    """One instruction-following episode, in world coordinates.

    Attributes:
        episode_id: unique within the dataset.
        trajectory_id: shared by the episodes (instructions) of one reference path.
        scene_id: the house; ``DIR/scenes/<scene_id>.json`` in a dataset folder.
        start_position: world (x, y), metres.
        start_heading: radians counter-clockwise from +x, a multiple of 15 degrees in [0, 2 pi);
            a file's other start rotations are rounded to the nearest 15-degree sector.
        goal_position: world (x, y).
        goal_radius: success distance, metres.
        instruction_text: the instruction.
        instruction_tokens: token ids, padded with 0 to the dataset's token length.
        reference_path: world (x, y) points from the start to the goal.
        geodesic_distance: shortest navigable start-goal distance, metres.
        node_paths: map kind -> node indices along the path in that map, or None where the
            episode is discarded for that map; empty when the file has none.
        heading_rounded_from: the file's start heading in degrees where it was not a multiple
            of 15 degrees and ``start_heading`` is its rounding; None otherwise. Written to
            ``info.start_heading_rounded_from``, so a rewritten file keeps the record.
    """

    episode_id: int
    trajectory_id: int
    scene_id: str
    start_position: tuple[float, float]
    start_heading: float
    goal_position: tuple[float, float]
    goal_radius: float
    instruction_text: str
    instruction_tokens: tuple[int, ...]
    reference_path: tuple[tuple[float, float], ...]
    geodesic_distance: float
    node_paths: dict[str, tuple[int, ...] | None] = field(default_factory=dict)
    heading_rounded_from: float | None = None

    @property
    def reference_xy(self) -> np.ndarray:
        """The reference path as a float64 array (N, 2)."""
        return np.asarray(self.reference_path, dtype=np.float64)

    def node_path(self, kind: str) -> tuple[int, ...] | None:
        """Node indices of the path in the ``kind`` map; None where discarded for that map."""
        if kind not in self.node_paths:
            raise KeyError(
                f"episode {self.episode_id} has no node path for map {kind!r} "
                f"(it has {sorted(self.node_paths)})"
            )
        return self.node_paths[kind]


@dataclass(frozen=True)
class GroundTruth:
    """The expert's run of one episode (``{split}_gt.json.gz``): ``locations[t]`` is the world
    (x, y) where ``actions[t]`` is taken; the last action is STOP."""

    locations: tuple[tuple[float, float], ...]
    actions: tuple[int, ...]

    @property
    def forward_steps(self) -> int:
        return sum(a == FORWARD for a in self.actions)


def heading_from_steps(steps: int) -> float:
    """The canonical heading value of ``steps`` 15-degree turns, in [0, 2 pi)."""
    return (int(steps) % N_SECTORS) * TURN_RAD


def episode_to_vlnce(ep: Episode) -> dict[str, Any]:
    """The VLN-CE dictionary of ``ep`` (key order as in VLN-CE's files)."""
    info: dict[str, Any] = {"geodesic_distance": ep.geodesic_distance}
    if ep.node_paths:
        info["node_paths"] = {
            k: None if p is None else list(p) for k, p in sorted(ep.node_paths.items())
        }
    if ep.heading_rounded_from is not None:
        info[ROUNDED_KEY] = ep.heading_rounded_from
    return {
        "episode_id": ep.episode_id,
        "trajectory_id": ep.trajectory_id,
        "scene_id": ep.scene_id,
        "start_position": world_to_vlnce(ep.start_position),
        "start_rotation": yaw_to_quaternion(ep.start_heading),
        "info": info,
        "goals": [{"position": world_to_vlnce(ep.goal_position), "radius": ep.goal_radius}],
        "instruction": {
            "instruction_text": ep.instruction_text,
            "instruction_tokens": list(ep.instruction_tokens),
        },
        "reference_path": [world_to_vlnce(p) for p in ep.reference_path],
    }


def ground_truth_to_vlnce(gt: GroundTruth) -> dict[str, Any]:
    return {
        "locations": [world_to_vlnce(p) for p in gt.locations],
        "forward_steps": gt.forward_steps,
        "actions": list(gt.actions),
    }


class _Field:
    """Typed access to one record's fields; failures name the source, the record and the
    field path."""

    def __init__(self, source: str, record: str):
        self.source, self.record = source, record

    def fail(self, path: str, value: Any, expected: str) -> ValueError:
        shown = repr(value)
        shown = shown if len(shown) <= 60 else shown[:57] + "..."
        return ValueError(
            f"{self.source}: {self.record}: field {path!r} is {shown}, expected {expected}"
        )

    def get(self, d: Any, key: str, path: str) -> Any:
        if not isinstance(d, dict):
            where = path.rpartition(".")[0] or "record"
            raise self.fail(where, d, "an object")
        if key not in d:
            raise ValueError(f"{self.source}: {self.record}: missing field {path!r}")
        return d[key]

    def integer(self, v: Any, path: str, lo: int | None = None) -> int:
        if isinstance(v, bool) or not isinstance(v, int) or (lo is not None and v < lo):
            raise self.fail(path, v, "an integer" + (f" >= {lo}" if lo is not None else ""))
        return v

    def number(self, v: Any, path: str, positive: bool = False) -> float:
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise self.fail(path, v, "a finite number")
        if positive and not v > 0:
            raise self.fail(path, v, "a number > 0")
        return float(v)

    def text(self, v: Any, path: str) -> str:
        if not isinstance(v, str) or not v:
            raise self.fail(path, v, "a non-empty string")
        return v

    def items(self, v: Any, path: str, min_len: int = 0) -> list:
        if not isinstance(v, list) or len(v) < min_len:
            raise self.fail(path, v, f"a list of at least {min_len} items" if min_len else "a list")
        return v

    def vector(self, v: Any, path: str, n: int) -> list[float]:
        if not isinstance(v, list) or len(v) != n:
            raise self.fail(path, v, f"a list of {n} numbers")
        if all(type(x) in (float, int) and math.isfinite(x) for x in v):  # no names to build
            return [float(x) for x in v]
        return [self.number(x, f"{path}[{i}]") for i, x in enumerate(v)]

    def integers(self, v: list, path: str, lo: int = 0) -> tuple[int, ...]:
        """The items of list ``v`` as integers >= ``lo``; the first that is not fails, named by
        its index."""
        if not all(type(x) is int and x >= lo for x in v):  # names only for a failure
            for i, x in enumerate(v):
                self.integer(x, f"{path}[{i}]", lo)
        return tuple(v)

    def position(self, v: Any, path: str) -> tuple[float, float]:
        return vlnce_to_world(self.vector(v, path, 3))

    def path(self, v: Any, path: str, min_len: int) -> tuple[tuple[float, float], ...]:
        items = self.items(v, path, min_len)
        return tuple(self.position(p, f"{path}[{i}]") for i, p in enumerate(items))


def _record_name(d: Any, index: int) -> str:
    eid = d.get("episode_id") if isinstance(d, dict) else None
    if isinstance(eid, int) and not isinstance(eid, bool):
        return f"episode {eid} (index {index})"
    return f"episode at index {index}"


def episode_from_vlnce(d: Any, source: str, index: int) -> Episode:
    """Parse one VLN-CE episode dictionary (the ``index``-th of file ``source``)."""
    f = _Field(source, _record_name(d, index))
    rotation = f.vector(f.get(d, "start_rotation", "start_rotation"), "start_rotation", 4)
    try:
        yaw = quaternion_to_yaw(rotation)
    except ValueError as e:
        raise f.fail("start_rotation", rotation, f"a heading ({e})") from None
    steps = round(yaw / TURN_RAD)
    rounded_from = None
    if abs(yaw - steps * TURN_RAD) > HEADING_TOL:  # the agent turns in 15-degree sectors
        rounded_from = round(math.degrees(yaw), 4)
    goals = f.items(f.get(d, "goals", "goals"), "goals", 1)
    if len(goals) != 1:
        raise f.fail("goals", goals, "a list of exactly one goal")
    instruction = f.get(d, "instruction", "instruction")
    tokens = f.items(
        f.get(instruction, "instruction_tokens", "instruction.instruction_tokens"),
        "instruction.instruction_tokens",
    )
    info = f.get(d, "info", "info")
    node_paths: dict[str, tuple[int, ...] | None] = {}
    if isinstance(info, dict) and "node_paths" in info:
        raw = info["node_paths"]
        if not isinstance(raw, dict):
            raise f.fail("info.node_paths", raw, "an object of map kind -> node list or null")
        for kind, nodes in raw.items():
            p = f"info.node_paths.{kind}"
            node_paths[kind] = None if nodes is None else f.integers(f.items(nodes, p, 1), p)
    if rounded_from is None and isinstance(info, dict) and ROUNDED_KEY in info:
        rounded_from = f.number(info[ROUNDED_KEY], f"info.{ROUNDED_KEY}")
    return Episode(
        episode_id=f.integer(f.get(d, "episode_id", "episode_id"), "episode_id"),
        trajectory_id=f.integer(f.get(d, "trajectory_id", "trajectory_id"), "trajectory_id"),
        scene_id=f.text(f.get(d, "scene_id", "scene_id"), "scene_id"),
        start_position=f.position(f.get(d, "start_position", "start_position"), "start_position"),
        start_heading=heading_from_steps(steps),
        goal_position=f.position(
            f.get(goals[0], "position", "goals[0].position"), "goals[0].position"
        ),
        goal_radius=f.number(
            f.get(goals[0], "radius", "goals[0].radius"), "goals[0].radius", positive=True
        ),
        instruction_text=f.text(
            f.get(instruction, "instruction_text", "instruction.instruction_text"),
            "instruction.instruction_text",
        ),
        instruction_tokens=f.integers(tokens, "instruction.instruction_tokens"),
        reference_path=f.path(f.get(d, "reference_path", "reference_path"), "reference_path", 2),
        geodesic_distance=f.number(
            f.get(info, "geodesic_distance", "info.geodesic_distance"),
            "info.geodesic_distance",
            positive=True,
        ),
        node_paths=node_paths,
        heading_rounded_from=rounded_from,
    )


def ground_truth_from_vlnce(d: Any, source: str, key: str) -> GroundTruth:
    """Parse one entry (episode id ``key``) of a ``{split}_gt.json.gz`` file."""
    f = _Field(source, f"episode {key}")
    locations = f.path(f.get(d, "locations", "locations"), "locations", 1)
    raw = f.items(f.get(d, "actions", "actions"), "actions", 1)
    actions = f.integers(raw, "actions")
    for i, a in enumerate(actions):
        if a >= N_ACTIONS:
            raise f.fail(f"actions[{i}]", a, f"an action 0..{N_ACTIONS - 1}")
    if actions[-1] != STOP or STOP in actions[:-1]:
        raise f.fail("actions", raw, "actions ending with STOP (0), and STOP only there")
    if len(locations) != len(actions):
        raise f.fail("locations", f"{len(locations)} locations", f"{len(actions)} (one per action)")
    gt = GroundTruth(locations, actions)
    steps = f.integer(f.get(d, "forward_steps", "forward_steps"), "forward_steps", 0)
    if steps != gt.forward_steps:
        raise f.fail("forward_steps", steps, f"{gt.forward_steps} (the FORWARD actions)")
    return gt
