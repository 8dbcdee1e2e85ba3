"""An instruction and the record of what each of its phrases claims about the path.

A claim ties a span of the text to a place on the path (arc length ``s`` from the start, metres)
and to the house things it names (room, door, furniture ids). The grounding checker reads the
meaning (left or right, which room type, how many metres) from the text of the span itself and
uses the claim only to know where and what to look at.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

CLAIM_KINDS = ("turn", "exit", "enter", "traverse", "door", "landmark", "distance", "stop")


@dataclass(frozen=True)
class Claim:
    """One checkable statement.

    Attributes:
        kind: one of CLAIM_KINDS.
        span: characters ``[start, end)`` of the instruction text that make the claim.
        s: arc length (m) along the path where the claim applies (a turn's first bend, a room
            boundary, a door crossing, where a landmark is nearest, a stretch's start, the end).
        xy: the path point at ``s``.
        vertex: index of the input path's vertex nearest to ``xy``.
        word: the claim's key word(s): turn class ("left", "slight right", "around"), room type,
            furniture category, "door", "few steps", "stop".
        s_end: end (m) of a stretch (turn, traverse, distance).
        s_ref: where a side ("on your left", "ahead") is judged: the walker's direction there,
            and the named thing's position relative to it.
        angle: turn: signed heading change (radians, counter-clockwise > 0) the generator measured.
        room, room_type: the room named (exit / enter / traverse / stop).
        door: the door crossed or named.
        furniture: furniture ids named (two for "between", descriptors of a room or stop place).
        side: "left", "right" or "ahead" when the text says so.
        ordinal: 2 for "the second door on your right".
        metres: distance claimed; ``measured``: distance the generator measured.
    """

    kind: str
    span: tuple[int, int]
    s: float
    xy: tuple[float, float]
    vertex: int
    word: str
    s_end: float | None = None
    s_ref: float | None = None
    angle: float | None = None
    room: int | None = None
    room_type: str | None = None
    door: int | None = None
    furniture: tuple[int, ...] = ()
    side: str | None = None
    ordinal: int | None = None
    metres: float | None = None
    measured: float | None = None

    def __post_init__(self) -> None:
        if self.kind not in CLAIM_KINDS:
            raise ValueError(f"Claim.kind: expected one of {CLAIM_KINDS}, got {self.kind!r}")


@dataclass(frozen=True)
class Instruction:
    """Instruction text, the claims its phrases make, its detail ``level`` and the start heading
    (radians) it assumes, if it says how to turn first."""

    text: str
    claims: tuple[Claim, ...]
    level: str
    start_heading: float | None = None

    @property
    def num_words(self) -> int:
        """Whitespace-separated words, as R2R length statistics count them."""
        return len(self.text.split())

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)
