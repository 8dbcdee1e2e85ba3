"""Check that an instruction is true of its path: every claim, read from the text itself.

The checker trusts a claim only for *where* (arc length along the path) and *what* (room, door,
furniture ids) it refers to; the meaning (left or right, slight or sharp, which room type, how
many metres, which side) is parsed from the claim's span of the text with the lexicon, and the
geometry is recomputed from the raw path with its own method (chords of the polyline, its own
room segmentation), not from the generator's route analysis. Every meaningful word of the text
(directions, room types, furniture, colours, numbers, doors, "stop") must lie inside some claim.

Example:
    >>> failures = check_instruction(house, path, instruction)  # doctest: +SKIP
    >>> failures  # doctest: +SKIP
    []
"""

from __future__ import annotations

import math
import re

import numpy as np

from topovln.language.claims import Claim, Instruction
from topovln.language.colours import colour_name
from topovln.language.lexicon import ORDINAL_WORDS, Mention, find_mentions
from topovln.language.polyline import arc_lengths, as_path, cross2, point_at, rect_distance
from topovln.world.house import Furniture, House

STEP = 0.05  # sampling of the path (m)
MIN_RUN_M = 0.25  # room runs shorter than this are door-gap flicker
TURN_CHORD_M = 1.0  # headings before / after a turn are chords of this length
PLACE_TOL_M = 1.0  # a room change or crossing may be this far from where the claim puts it
ORDER_TOL_M = 1.0  # claims must follow the path in text order, up to this slack
LANDMARK_MAX_M = 3.0
STOP_NEAR_M = 1.5
DOORWAY_M = 1.0
# Turn word classes and the heading changes (degrees) each admits.
SLIGHT_DEG, REGULAR_DEG, AROUND_MIN_DEG = (15.0, 75.0), (45.0, 160.0), 110.0
SIDE_DEG = (20.0, 160.0)  # bearing of a thing "on your left" (sign gives the side)
AHEAD_MAX_DEG = 35.0

ALLOWED = {
    "turn": {"side", "around", "slight"},
    "exit": {"room"},
    "enter": {"room", "furniture", "colour", "side"},
    "traverse": {"room"},
    "door": {"door", "side", "ordinal"},
    "landmark": {"furniture", "colour", "side"},
    "distance": {"number", "distance"},
    "stop": {"stop", "room", "furniture", "colour", "door", "place"},
}


class _PathView:
    """The checker's own reading of the path: dense samples and room runs."""

    def __init__(self, house: House, path: np.ndarray) -> None:
        self.house = house
        self.path = as_path(path)
        self.cum = arc_lengths(self.path)
        self.length = float(self.cum[-1])
        self.ss = np.append(np.arange(0.0, self.length, STEP), self.length)
        self.pts = point_at(self.path, self.cum, self.ss)
        ids = [getattr(house.room_at(x, y), "id", -1) for x, y in self.pts]
        self.ids = np.array(ids)
        self.runs = self._runs()

    def _runs(self) -> list[tuple[int, float, float]]:
        runs: list[list] = []
        for rid, s in zip(self.ids, self.ss, strict=True):
            if rid < 0:
                continue
            if runs and runs[-1][0] == rid:
                runs[-1][2] = s
            else:
                runs.append([int(rid), float(s), float(s)])
        kept: list[list] = []
        for i, r in enumerate(runs):  # flicker joins the run before it; equal neighbours join
            if kept and r[2] - r[1] < MIN_RUN_M and i < len(runs) - 1:
                kept[-1][2] = r[2]
            elif kept and kept[-1][0] == r[0]:
                kept[-1][2] = r[2]
            else:
                kept.append(r)
        return [(r, a, b) for r, a, b in kept]

    def at(self, s: float) -> np.ndarray:
        return point_at(self.path, self.cum, s)

    def chord(self, a: float, b: float) -> np.ndarray:
        return self.at(b) - self.at(a)

    def bearing(self, d: np.ndarray, origin: np.ndarray, target: np.ndarray) -> float:
        """Signed angle (degrees, counter-clockwise > 0) of ``target`` seen from ``origin``
        while facing ``d``."""
        v = np.asarray(target) - origin
        return math.degrees(math.atan2(cross2(d, v), float(d @ v)))

    def nearest(self, dist: np.ndarray, mask: np.ndarray | None = None) -> tuple[float, float]:
        """(distance, arc length) of the sample minimising ``dist`` (given for the samples
        selected by ``mask``, or for all)."""
        ss = self.ss if mask is None else self.ss[mask]
        j = int(np.argmin(dist))
        return float(dist[j]), float(ss[j])

    def run_at(self, s: float) -> int:
        for k, (_, a, b) in enumerate(self.runs):
            if a - STEP <= s <= b + STEP:
                return k
        return int(np.argmin([min(abs(s - a), abs(s - b)) for _, a, b in self.runs]))


def _span_text(ins: Instruction, c: Claim) -> str:
    return ins.text[c.span[0] : c.span[1]]


def _words_before(text: str, pos: int, n: int) -> list[str]:
    return [w.lower() for w in text[:pos].split()[-n:]]


def _colour_of(text: str, mentions: list[Mention], m: Mention) -> str | None:
    """The colour word right before furniture mention ``m``, if any."""
    before = [c for c in mentions if c.kind == "colour" and c.end <= m.start]
    if before and text[before[-1].end : m.start].strip() == "":
        return before[-1].value
    return None


def _is_descriptor(text: str, mentions: list[Mention], m: Mention) -> bool:
    """Furniture after "with the [colour]" describes a room rather than naming a place."""
    start = m.start
    before = [c for c in mentions if c.kind == "colour" and c.end <= m.start]
    if before and text[before[-1].end : m.start].strip() == "":
        start = before[-1].start
    return _words_before(text, start, 2) == ["with", "the"]


def _side_ok(word: str, bearing: float) -> bool:
    """Whether a thing at ``bearing`` (degrees, counter-clockwise > 0) is ``word`` ("left",
    "right", "ahead") of the walker."""
    if word == "ahead":
        return abs(bearing) <= AHEAD_MAX_DEG
    lo, hi = SIDE_DEG
    return lo <= (bearing if word == "left" else -bearing) <= hi


class _Checker:
    def __init__(self, house: House, path: np.ndarray, ins: Instruction) -> None:
        self.house, self.ins = house, ins
        self.view = _PathView(house, path)
        self.mentions = find_mentions(ins.text)
        self.fail: list[str] = []
        end = self.view.at(self.view.length)
        room = house.room_at(end[0], end[1])
        self.goal = room.id if room is not None else self.view.runs[-1][0]
        self.doorway_rooms: set[int] = set()  # rooms of the door the path ends in, if said so

    def bad(self, c: Claim, why: str) -> None:
        self.fail.append(f"{c.kind} claim '{_span_text(self.ins, c)}' (s={c.s:.2f} m): {why}")

    def inside(self, c: Claim) -> list[Mention]:
        return [m for m in self.mentions if m.start >= c.span[0] and m.end <= c.span[1]]

    # -- shared checks -------------------------------------------------------------------

    def door_bearing(self, c: Claim, door_id: int | None) -> float | None:
        if c.s_ref is None or door_id is None or not 0 <= door_id < len(self.house.doors):
            self.bad(c, "a side is named but the claim gives no door and reference place")
            return None
        if c.s_ref < 0.3 or c.s_ref > c.s:
            self.bad(c, f"side reference s_ref={c.s_ref:.2f} m is not before the door")
            return None
        door = self.house.doors[door_id]
        v = self.view
        d = v.chord(max(0.0, c.s_ref - TURN_CHORD_M), c.s_ref)
        return v.bearing(d, v.at(c.s_ref), np.array([door.x, door.y]))

    def room_words(self, c: Claim, ms: list[Mention]) -> int | None:
        """Checks the one room named in ``ms`` against the claim's room; returns the room id."""
        rooms = [m for m in ms if m.kind == "room"]
        if len(rooms) != 1:
            self.bad(c, f"expected one room named, found {len(rooms)}")
            return None
        if c.room is None or not 0 <= c.room < len(self.house.rooms):
            self.bad(c, f"claim names no valid room id ({c.room!r})")
            return None
        actual = self.house.room(c.room).type
        if rooms[0].value != actual:
            self.bad(c, f"text says '{rooms[0].value}' but room {c.room} is a {actual}")
            return None
        return c.room

    def pieces(self, room_id: int, category: str, colour: str | None) -> list[Furniture]:
        """Furniture of ``category`` (and ``colour``, if given) in room ``room_id``."""
        return [
            f
            for f in self.house.furniture
            if f.room == room_id
            and f.category == category
            and (colour is None or colour_name(f.material.rgb) == colour)
        ]

    def descriptors(self, c: Claim, room_id: int, ms: list[Mention], stop: bool = False) -> None:
        """Room descriptors ("the bedroom with the blue bed", "with the green walls") hold for
        this room and for no other room of its type. In a stop claim other furniture names the
        stop place."""
        text, room = self.ins.text, self.house.room(room_id)
        others = [r for r in self.house.rooms if r.type == room.type and r.id != room_id]
        for m in ms:
            if m.kind == "furniture" and _is_descriptor(text, self.mentions, m):
                colour = _colour_of(text, self.mentions, m)
                what = f"{colour + ' ' if colour else ''}{m.value}"
                if not self.pieces(room_id, m.value, colour):
                    self.bad(c, f"room {room_id} has no {what}")
                elif any(self.pieces(r.id, m.value, colour) for r in others):
                    self.bad(c, f"another {room.type} also has a {what}")
            elif m.kind == "colour":
                if re.match(r"\s+walls\b", text[m.end :]):
                    if colour_name(room.wall.rgb) != m.value:
                        self.bad(c, f"the walls of room {room_id} are not {m.value}")
                    elif any(colour_name(r.wall.rgb) == m.value for r in others):
                        self.bad(c, f"another {room.type} also has {m.value} walls")
                elif not any(f.kind == "furniture" and f.start > m.end for f in ms):
                    self.bad(c, f"colour '{m.value}' names nothing")
            elif m.kind == "furniture" and not stop:
                self.bad(c, f"'{m.value}' is neither a descriptor nor a stop place")

    # -- one check per claim kind ------------------------------------------------------------

    def turn(self, c: Claim, ms: list[Mention]) -> None:
        v = self.view
        kinds = {m.kind for m in ms}
        sides = [m.value for m in ms if m.kind == "side"]
        if "around" not in kinds and (len(sides) != 1 or sides[0] == "ahead"):
            self.bad(c, "expected one of left / right (or around)")
            return
        if c.s <= 1e-6:  # the first turn, from the start heading
            if self.ins.start_heading is None:
                self.bad(c, "a turn at the start needs the instruction's start heading")
                return
            h = self.ins.start_heading
            before = np.array([math.cos(h), math.sin(h)])
            after = v.chord(0.0, min(TURN_CHORD_M, v.length))
        else:
            s_end = c.s if c.s_end is None else c.s_end
            before = v.chord(max(0.0, c.s - TURN_CHORD_M), c.s)
            after = v.chord(s_end, min(v.length, s_end + TURN_CHORD_M))
        if min(np.linalg.norm(before), np.linalg.norm(after)) < 0.3:
            self.bad(c, "turn too close to an end of the path to measure")
            return
        deg = v.bearing(before, np.zeros(2), after)
        if "around" in kinds:
            ok = abs(deg) >= AROUND_MIN_DEG
        else:
            signed = deg if sides[0] == "left" else -deg
            lo, hi = SLIGHT_DEG if "slight" in kinds else REGULAR_DEG
            ok = lo <= signed <= hi
        if not ok:
            self.bad(c, f"the path turns {deg:+.0f} deg there (counter-clockwise > 0)")

    def exit(self, c: Claim, ms: list[Mention]) -> float | None:
        room = self.room_words(c, ms)
        if room is None:
            return None
        runs = self.view.runs
        for k, (r, _, b) in enumerate(runs[:-1]):
            if r == room and abs(b - c.s) <= PLACE_TOL_M:
                return k + 0.5
        self.bad(c, f"the path does not leave room {room} near there")
        return None

    def enter(self, c: Claim, ms: list[Mention]) -> float | None:
        room = self.room_words(c, ms)
        if room is None:
            return None
        self.descriptors(c, room, ms)
        for m in ms:
            if m.kind == "side":
                bearing = self.door_bearing(c, c.door)
                if bearing is not None:
                    if c.door is not None and room not in self.house.doors[c.door].rooms:
                        self.bad(c, f"door {c.door} does not lead into room {room}")
                    elif not _side_ok(m.value, bearing):
                        self.bad(c, f"the door is at {bearing:+.0f} deg, not on the {m.value}")
        for k, (r, a, _) in enumerate(self.view.runs):
            if k > 0 and r == room and abs(a - c.s) <= PLACE_TOL_M:
                return float(k)
        self.bad(c, f"the path does not enter room {room} near there")
        return None

    def traverse(self, c: Claim, ms: list[Mention]) -> float | None:
        room = self.room_words(c, ms)
        if room is None or c.s_end is None:
            if c.s_end is None:
                self.bad(c, "a traverse claim needs s_end")
            return None
        v = self.view
        inside = (v.ss >= c.s) & (v.ss <= c.s_end)
        if c.s_end - c.s < 1.5 or not inside.any():
            self.bad(c, f"only {c.s_end - c.s:.1f} m of path, too short to walk down")
            return None
        share = float(np.mean(v.ids[inside] == room))
        if share < 0.8:
            self.bad(c, f"only {share:.0%} of that stretch is in room {room}")
        return float(v.run_at((c.s + c.s_end) / 2))

    def door(self, c: Claim, ms: list[Mention]) -> None:
        if c.door is None or not 0 <= c.door < len(self.house.doors):
            self.bad(c, f"claim names no valid door id ({c.door!r})")
            return
        door, v = self.house.doors[c.door], self.view
        dist, s_near = v.nearest(np.linalg.norm(v.pts - np.array([door.x, door.y]), axis=1))
        if dist > door.width / 2 + 0.1 or abs(s_near - c.s) > PLACE_TOL_M:
            self.bad(c, f"the path does not go through door {c.door} there ({dist:.2f} m off)")
            return
        sides = [m.value for m in ms if m.kind == "side"]
        ordinals = [m.value for m in ms if m.kind == "ordinal"]
        if sides:
            bearing = self.door_bearing(c, c.door)
            if bearing is not None and not _side_ok(sides[0], bearing):
                self.bad(c, f"the door is at {bearing:+.0f} deg, not {sides[0]}")
        if ordinals:
            if not sides or sides[0] == "ahead":
                self.bad(c, "an ordinal door needs a side")
                return
            want = ORDINAL_WORDS.index(ordinals[0]) + 1
            got = 1 + self.doors_passed(c, sides[0])
            if got != want:
                self.bad(c, f"it is door number {got} on the {sides[0]}, not {want}")

    def doors_passed(self, c: Claim, side: str) -> int:
        """Doors of the room walked through before door ``c.door``, passed (not crossed) on
        ``side``."""
        v = self.view
        k = v.run_at(max(0.0, c.s - 0.3))
        room, a, _ = v.runs[k]
        mask = (v.ss >= a) & (v.ss <= c.s)
        count = 0
        for door in self.house.doors:
            if door.id == c.door or room not in door.rooms:
                continue
            xy = np.array([door.x, door.y])
            if np.min(np.linalg.norm(v.pts - xy, axis=1)) < door.width / 2 + 0.05:
                continue  # crossed, not passed
            dist, s_near = v.nearest(np.linalg.norm(v.pts[mask] - xy, axis=1), mask)
            if not 0.3 <= dist <= 2.5 or s_near - a < 0.2 or s_near > c.s - 0.3:
                continue
            d = v.chord(max(0.0, s_near - 0.5), min(v.length, s_near + 0.5))
            bearing = v.bearing(d, v.at(s_near), xy)
            count += (bearing > 0) == (side == "left")
        return count

    def landmark(self, c: Claim, ms: list[Mention]) -> float | None:
        cats = [m for m in ms if m.kind == "furniture"]
        if not cats or len(cats) != len(c.furniture):
            self.bad(c, f"names {len(cats)} pieces of furniture, claim lists {len(c.furniture)}")
            return None
        v, text = self.view, self.ins.text
        bearings, where = [], []
        for m, fid in zip(cats, c.furniture, strict=True):
            if not 0 <= fid < len(self.house.furniture):
                self.bad(c, f"no furniture {fid}")
                return None
            f = self.house.furniture[fid]
            if f.category != m.value:
                self.bad(c, f"text says '{m.value}' but furniture {fid} is a {f.category}")
                continue
            colour = _colour_of(text, self.mentions, m)
            if colour is not None and colour_name(f.material.rgb) != colour:
                self.bad(c, f"furniture {fid} is not {colour}")
            in_room = v.ids == f.room  # a piece is passed in its own room, not through a wall
            if not in_room.any():
                self.bad(c, f"the path never enters room {f.room} of furniture {fid}")
                continue
            dist, s_near = v.nearest(rect_distance(v.pts[in_room], f.footprint), in_room)
            if dist > LANDMARK_MAX_M:
                self.bad(c, f"furniture {fid} is {dist:.1f} m from the path")
            d = v.chord(max(0.0, s_near - 0.5), min(v.length, s_near + 0.5))
            bearings.append(v.bearing(d, v.at(s_near), np.array([f.x, f.y])))
            where.append(s_near)
        sides = [m.value for m in ms if m.kind == "side"]
        if sides and bearings and not _side_ok(sides[0], bearings[0]):
            self.bad(c, f"it lies at {bearings[0]:+.0f} deg, not on the {sides[0]}")
        if len(bearings) == 2 and bearings[0] * bearings[1] >= 0:
            self.bad(c, "the two pieces are not on opposite sides of the path")
        return float(np.mean(where)) if where else None

    def distance(self, c: Claim, ms: list[Mention], reached: float, nxt: Claim | None) -> None:
        """``reached``: the furthest place (m) the phrases before it took the walker to."""
        v, text = self.view, _span_text(self.ins, c).lower()
        if c.s_end is None or not 0 <= c.s <= c.s_end <= v.length + 1e-6:
            self.bad(c, "a distance claim needs 0 <= s <= s_end <= path length")
            return
        m = c.s_end - c.s
        numbers = [int(x.value) for x in ms if x.kind == "number"]
        if numbers:
            if abs(numbers[0] - m) > max(0.6, 0.2 * m):
                self.bad(c, f"the stretch is {m:.1f} m, not about {numbers[0]}")
        elif "few steps" in text or "couple of steps" in text:
            if not 0.3 <= m <= 2.0:
                self.bad(c, f"the stretch is {m:.1f} m, not a few steps")
        else:
            self.bad(c, "says no distance")
        # Straight: 0.5 m chords along the stretch stay within 35 deg of the first one.
        ss = np.arange(c.s, max(c.s, c.s_end - 0.5) + 1e-9, 0.25)
        first = v.chord(c.s, min(c.s + 0.5, c.s_end))
        for s in ss:
            if abs(v.bearing(first, np.zeros(2), v.chord(s, min(s + 0.5, c.s_end)))) > 35:
                self.bad(c, f"the path bends at s={s:.1f} m")
                break
        end = v.length if nxt is None else nxt.s
        if abs(reached - c.s) > PLACE_TOL_M or abs(end - c.s_end) > PLACE_TOL_M:
            self.bad(c, "the stretch does not run between the phrases around it")

    def stop(self, c: Claim, ms: list[Mention], prev: Claim | None) -> float | None:
        v, text = self.view, self.ins.text
        if not any(m.kind == "stop" for m in ms):
            self.bad(c, "says neither stop nor wait")
        if abs(c.s - v.length) > 0.1:
            self.bad(c, f"a stop is at the end ({v.length:.2f} m)")
        goal, end = self.goal, v.at(v.length)
        kinds = {m.kind for m in ms}
        if "door" in kinds:  # "wait in the doorway of the bathroom"
            door = self.house.doors[c.door] if c.door is not None else None
            if (
                door is None
                or goal not in door.rooms
                or math.hypot(door.x - end[0], door.y - end[1]) > DOORWAY_M
            ):
                self.bad(c, "the end is not in a doorway of the goal room")
            else:
                self.doorway_rooms = set(door.rooms)
        if "room" in kinds:
            room = self.room_words(c, ms)
            if room is not None and room not in self.doorway_rooms | {goal}:
                self.bad(c, f"the path ends in room {goal}, not room {room}")
                return None
            if room is not None:
                self.descriptors(c, room, ms, stop=True)
        targets = [
            m for m in ms if m.kind == "furniture" and not _is_descriptor(text, self.mentions, m)
        ]
        for m in targets:
            colour = _colour_of(text, self.mentions, m)
            near = [
                f
                for f in self.pieces(goal, m.value, colour)
                if rect_distance(end[None], f.footprint)[0] <= STOP_NEAR_M
            ]
            if not near:
                what = f"{colour + ' ' if colour else ''}{m.value}"
                self.bad(c, f"no {what} of the goal room within {STOP_NEAR_M} m of the end")
        if "place" in kinds:
            r = self.house.room(goal)
            cx, cy = r.center
            if abs(end[0] - cx) > 0.25 * (r.x1 - r.x0) or abs(end[1] - cy) > 0.25 * (r.y1 - r.y0):
                self.bad(c, "the end is not in the middle of the room")
        if not kinds & {"room", "furniture", "door", "place"}:
            # "... and stop": right after entering the goal room.
            ok = (
                prev is not None
                and prev.kind in ("enter", "traverse")
                and prev.room == goal
                and v.length - max(prev.s, prev.s_end or prev.s) <= 3.0
            )
            if not ok:
                self.bad(c, "a bare stop must follow entering the goal room close to the end")
        return float(len(v.runs) - 1)

    # -- whole instruction ---------------------------------------------------------------------

    def run(self) -> list[str]:
        ins, v = self.ins, self.view
        claims = sorted(ins.claims, key=lambda c: c.span)
        for m in self.mentions:
            if not any(c.span[0] <= m.start and m.end <= c.span[1] for c in claims):
                self.fail.append(f"'{ins.text[m.start : m.end]}' at {m.start} belongs to no claim")
        for a, b in zip(claims[:-1], claims[1:], strict=False):
            if b.span[0] < a.span[1]:
                self.fail.append(
                    f"claims '{_span_text(ins, a)}' and '{_span_text(ins, b)}' overlap"
                )
        places: list[tuple[float, Claim]] = []
        rooms: list[tuple[float, Claim]] = []
        reached = 0.0
        for i, c in enumerate(claims):
            if not 0 <= c.span[0] < c.span[1] <= len(ins.text):
                self.fail.append(f"{c.kind} claim span {c.span} is outside the text")
                continue
            if not -1e-6 <= c.s <= v.length + 1e-6 or np.linalg.norm(v.at(c.s) - c.xy) > 0.25:
                self.bad(c, "its place is not on the path")
                continue
            ms = self.inside(c)
            stray = {m.kind for m in ms} - ALLOWED[c.kind]
            if stray:
                self.bad(c, f"words of kind {sorted(stray)} do not belong in it")
            prev = claims[i - 1] if i else None
            nxt = claims[i + 1] if i + 1 < len(claims) else None
            at = c.s
            if c.kind == "turn":
                self.turn(c, ms)
            elif c.kind == "door":
                self.door(c, ms)
            elif c.kind == "distance":
                self.distance(c, ms, reached, nxt)
            elif c.kind == "landmark":
                at = self.landmark(c, ms) or c.s  # order by where it really is nearest
            else:
                check = {"exit": self.exit, "enter": self.enter, "traverse": self.traverse}
                key = self.stop(c, ms, prev) if c.kind == "stop" else check[c.kind](c, ms)
                if key is not None:
                    rooms.append((key, c))
            places.append((at, c))
            reached = max(reached, c.s, c.s_end or c.s)
        self.order(places, rooms)
        self.ending(claims)
        return self.fail

    def order(self, places: list[tuple[float, Claim]], rooms: list[tuple[float, Claim]]) -> None:
        furthest = -math.inf
        for s, c in places:
            if s < furthest - ORDER_TOL_M:
                self.bad(c, f"comes after a phrase about s={furthest:.1f} m but happens earlier")
            furthest = max(furthest, s)
        for (k0, a), (k1, b) in zip(rooms[:-1], rooms[1:], strict=False):
            if k1 < k0:
                self.bad(
                    b, f"room change named after '{_span_text(self.ins, a)}' happens before it"
                )

    def ending(self, claims: list[Claim]) -> None:
        stops = [c for c in claims if c.kind == "stop"]
        if len(stops) != 1 or claims[-1].kind != "stop":
            self.fail.append(f"expected exactly one stop claim, last; found {len(stops)}")
        goal = self.goal
        named = [
            c
            for c in claims
            if c.kind in ("exit", "enter", "traverse", "stop") and c.room is not None
        ]
        if named:
            last = named[-1]
            ok = {goal} | (self.doorway_rooms if last.kind == "stop" else set())
            if last.kind == "exit" and last.room == goal:
                self.bad(last, "the last room named is left, but the path ends in it")
            elif last.kind != "exit" and last.room not in ok:
                self.bad(
                    last, f"the last room named is room {last.room}; the goal is in room {goal}"
                )


def check_instruction(house: House, path: np.ndarray, instruction: Instruction) -> list[str]:
    """Failed claims of ``instruction`` about ``path`` ((N, 2) world xy) in ``house``, one line
    each; an empty list means every phrase is grounded.

    Example:
        >>> ins = generate_instructions(house, path, rng)[0]  # doctest: +SKIP
        >>> check_instruction(house, path, ins)  # doctest: +SKIP
        []
    """
    return _Checker(house, path, instruction).run()
