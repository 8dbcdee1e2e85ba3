"""Settings of the instruction generator."""

from __future__ import annotations

import math
from dataclasses import dataclass

LEVELS = ("terse", "medium", "detailed")


@dataclass(frozen=True)
class InstructionConfig:
    """How paths are read and how much detail instructions carry.

    Attributes:
        resample_step: spacing (m) of the points the path is resampled to before analysis.
        simplify_tolerance: Douglas-Peucker tolerance (m) that removes grid jitter before turns
            are measured.
        turn_min_deg: smallest heading change (degrees) described as a turn.
        slight_max_deg: turns up to this many degrees are "slight" (bear / veer).
        around_min_deg: turns beyond this many degrees are "turn around".
        turn_merge_m: bends of one sign closer than this (m) along the path are one turn.
        landmark_max_m: furniture farther than this (m) from the path is not named as passed.
        stop_near_m: furniture within this (m) of the goal may be named as the stop place.
        doorway_m: a goal within this (m) of a door centre may be described as "in the doorway".
        level_weights: relative frequency of terse, medium and detailed instructions; the n
            instructions of one path cycle through the levels in a random order drawn with these
            weights, so they differ in how much they say.
    """

    resample_step: float = 0.05
    simplify_tolerance: float = 0.15
    turn_min_deg: float = 30.0
    slight_max_deg: float = 60.0
    around_min_deg: float = 135.0
    turn_merge_m: float = 1.5
    landmark_max_m: float = 1.5
    stop_near_m: float = 1.0
    doorway_m: float = 0.75
    level_weights: tuple[float, float, float] = (1.0, 1.0, 1.0)

    def __post_init__(self) -> None:
        positive = (
            "resample_step",
            "simplify_tolerance",
            "turn_merge_m",
            "landmark_max_m",
            "stop_near_m",
            "doorway_m",
        )
        for name in positive:
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"InstructionConfig.{name}: expected a positive number, got {v!r}")
        if self.resample_step > 0.25:
            raise ValueError(
                f"InstructionConfig.resample_step: expected <= 0.25 m, got {self.resample_step!r}"
            )
        if self.landmark_max_m > 3.0:
            raise ValueError(
                "InstructionConfig.landmark_max_m: expected <= 3.0 m (the grounding limit), "
                f"got {self.landmark_max_m!r}"
            )
        if not 0 < self.turn_min_deg < self.slight_max_deg < self.around_min_deg < 180:
            raise ValueError(
                "InstructionConfig: expected 0 < turn_min_deg < slight_max_deg < around_min_deg "
                f"< 180, got {self.turn_min_deg!r}, {self.slight_max_deg!r}, "
                f"{self.around_min_deg!r}"
            )
        w = self.level_weights
        if len(w) != len(LEVELS) or any(not (x >= 0) for x in w) or sum(w) <= 0:
            raise ValueError(
                "InstructionConfig.level_weights: expected three non-negative weights for "
                f"{LEVELS} with a positive sum, got {w!r}"
            )
