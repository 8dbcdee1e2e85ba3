"""Grounded navigation instructions from a reference path through a house.

The path is read into a route (:mod:`topovln.language.route`): room visits, door crossings,
turns, furniture passed, the goal's surroundings. Each instruction picks a detail level (terse,
medium, detailed), chooses which events to mention at that level, words them with varied
templates (:mod:`topovln.language.phrases`), and joins them into capitalised sentences. Every
phrase that states something about the path is recorded as a :class:`Claim`, so
:func:`topovln.language.grounding.check_instruction` can verify it.

Example:
    >>> import numpy as np
    >>> rng = np.random.default_rng(0)
    >>> ins = generate_instructions(house, path, rng, n=3)  # doctest: +SKIP
    >>> ins[0].text  # doctest: +SKIP
    'Exit the bedroom and turn left. Walk down the hallway and stop next to the fridge.'
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from topovln.language.claims import Claim, Instruction
from topovln.language.config import LEVELS, InstructionConfig
from topovln.language.phrases import Clause, Part, Writer
from topovln.language.polyline import nearest_vertex
from topovln.language.route import Passing, Route, analyse_route
from topovln.world.geometry import wrap_angle
from topovln.world.house import House

MAX_TRIES = 20  # redraws of an instruction that repeats an earlier one for the same path
LONG_ROOM_M = 2.5  # rooms crossed over this distance may get "walk down the hallway"
# How often a category is chosen as a landmark relative to others (chairs are everywhere).
SALIENCE = {"chair": 0.3, "nightstand": 0.5, "plant": 0.6, "cabinet": 0.7, "counter": 0.7}


@dataclass(frozen=True)
class _Detail:
    """Probabilities of mentioning each kind of event at one detail level."""

    mid_rooms: float  # rooms between the start room and the goal room
    exit_start: float  # "exit the bedroom" at the start
    turns: float
    landmarks: int  # at most this many
    landmark: float
    distance: float  # a distance phrase on a straight stretch between mentioned events
    door: float
    side: float  # "on your left" where it holds
    initial: float  # the first turn from the start heading
    stop_place: float  # a place (furniture, doorway, middle) rather than just the room
    traverse: float


_DETAIL = {
    "terse": _Detail(0.15, 0.7, 0.1, 1, 0.2, 0.0, 0.1, 0.3, 0.6, 0.4, 0.2),
    "medium": _Detail(0.5, 0.9, 0.35, 1, 0.5, 0.15, 0.25, 0.5, 0.8, 0.6, 0.4),
    "detailed": _Detail(0.8, 1.0, 0.6, 2, 0.6, 0.3, 0.4, 0.7, 1.0, 0.8, 0.6),
}


def _initial_turn(w: Writer, start_heading: float | None) -> Clause | None:
    # Only onto a straight first metre: the turn is then onto a clear first leg.
    if start_heading is None or w.route.length < 1.0 or w.route.bends_between(0.0, 1.0):
        return None
    d = w.route.direction(0.0)
    angle = float(wrap_angle(math.atan2(d[1], d[0]) - start_heading))
    if abs(math.degrees(angle)) < w.cfg.turn_min_deg:
        return None
    return Clause([w.turn(0.0, 0.0, angle)], None, 0.0, 0.0)


def _transitions(w: Writer, det: _Detail, used_turns: set[float]) -> list[Clause]:
    route, out = w.route, []
    turns = [t for t in route.turns if t.clear and abs(math.degrees(t.angle)) >= w.cfg.turn_min_deg]
    last_index = len(route.visits) - 1
    for c in route.crossings:
        prev, nxt = route.visits[c.index - 1], route.visits[c.index]
        first, last = c.index == 1, c.index == last_index
        if not (first or last or w.chance(det.mid_rooms)):
            continue
        exit_clause = w.exit(prev) if first and w.chance(det.exit_start) else None
        fused = next(
            (t for t in turns if max(c.s - 1.5, prev.s0 + 0.1) <= t.s and t.s_end <= c.s + 0.5),
            None,
        )
        # "turn left into the hallway", unless the exit is said first (the turn comes before it).
        if fused is not None and exit_clause is None and w.chance(det.turns):
            turn = w.turn(fused.s, fused.s_end, fused.angle)
        else:
            turn = None
        door = c.door is not None and w.chance(det.door)
        traverse = not last and nxt.s1 - c.s >= LONG_ROOM_M and w.chance(det.traverse)
        enter = not traverse or w.chance(0.3)
        imp: list[Part] = []
        if turn is not None:
            used_turns.add(fused.s)
            imp.append(turn)
            if door:
                imp.append(w.door(c, with_side=False, lead="through"))
        elif door:
            imp.append(w.door(c, with_side=w.chance(det.side)))
        if enter:
            side = not imp and w.chance(det.side)
            imp.append(w.enter(c, "into" if imp else "verb", side=side))
        if exit_clause is not None:
            if imp and imp[0][1]["kind"] == "enter" and w.chance(0.4):
                # "exit the bedroom into the hallway"
                exit_clause = Clause(exit_clause.imp + [w.enter(c, "into", False)], None, c.s, c.s)
                imp = []
            out.append(exit_clause)
        if imp:
            sub = [w.enter(c, "sub", False)] if enter and turn is None else None
            out.append(Clause(imp, sub, min(d["s"] for _, d in imp if d), c.s))
        if traverse:
            out.append(w.traverse(nxt, c.s))
    return out


def _landmarks(w: Writer, det: _Detail) -> list[Clause]:
    route = w.route
    cands: list[list[Passing]] = []
    singles = [p for p in route.passings if p.furniture not in route.stop_furniture]
    for i, a in enumerate(singles):
        cands.append([a])
        for b in singles[i + 1 :]:
            if b.s - a.s <= 1.0 and {a.side, b.side} == {"left", "right"}:
                cands.append([a, b])
    cat = {f.id: f.category for f in w.house.furniture}
    weight = np.array([min(SALIENCE.get(cat[p.furniture], 1.0) for p in c) for c in cands])
    order = np.argsort(-(w.rng.random(len(cands)) ** (1.0 / np.maximum(weight, 1e-3))))
    chosen: list[list[Passing]] = []
    for k in order:
        if len(chosen) >= det.landmarks:
            break
        c = cands[int(k)]
        taken = {p.furniture for x in chosen for p in x}
        taken_cats = {cat[i] for i in taken}
        if any(p.furniture in taken or cat[p.furniture] in taken_cats for p in c):
            continue
        if any(abs(p.s - q.s) < 1.0 for x in chosen for q in x for p in c):
            continue
        if w.chance(det.landmark):
            chosen.append(c)
    return [w.landmark(c) for c in chosen]


def _with_distances(w: Writer, det: _Detail, clauses: list[Clause]) -> list[Clause]:
    out, prev_end = [], 0.0
    for c in clauses:
        gap = c.s - prev_end
        straight = not w.route.bends_between(prev_end, c.s)
        if straight and 0.6 <= gap <= 8.0 and w.chance(det.distance):
            out.append(w.distance(prev_end, c.s))
        out.append(c)
        prev_end = max(prev_end, c.end)
    return out


def _stop(w: Writer, det: _Detail, clauses: list[Clause]) -> Clause:
    route = w.route
    goal = route.visits[-1]
    places = [
        name
        for name, ok in (
            ("furniture", bool(route.stop_furniture)),
            ("doorway", route.stop_door is not None),
            ("middle", route.stop_middle),
        )
        if ok
    ]
    named = [
        d
        for c in clauses
        for _, d in c.imp
        if d and d["kind"] in ("enter", "traverse") and d.get("room") == goal.room
    ]
    entered_last = bool(clauses) and any(
        d and d["kind"] in ("enter", "traverse") and d.get("room") == goal.room
        for _, d in clauses[-1].imp
    )
    describe = not named  # a room named once is not described again
    if places and w.chance(det.stop_place):
        return w.stop(w.pick(places), name_room=not named or w.chance(0.2), describe=describe)
    if entered_last and route.length - clauses[-1].end <= 2.5:
        return w.stop("here", name_room=False, describe=False)
    return w.stop("room", name_room=True, describe=describe)


def _sentences(w: Writer, clauses: list[Clause]) -> tuple[str, list[tuple[int, int, dict]]]:
    text, spans = "", []

    def put(piece: str, claim: dict[str, Any] | None) -> None:
        nonlocal text
        if claim is not None:
            spans.append((len(text), len(text) + len(piece), claim))
        text += piece

    i = 0
    while i < len(clauses):
        size = int(w.rng.choice([1, 2, 3], p=[0.3, 0.45, 0.25]))
        group = clauses[i : i + size]
        i += len(group)
        use_sub = len(group) >= 2 and group[0].sub is not None and w.chance(0.35)
        start = len(text) + (1 if text else 0)
        if text:
            text += " "
        for k, c in enumerate(group):
            parts = c.sub if (k == 0 and use_sub) else c.imp
            if k == 1 and use_sub:
                text += ", "
            elif k > 0:
                final = k == len(group) - 1 and len(group) == 3
                text += " and " if final else w.pick((" and ", ", then ", " and then ", ", then "))
            for j, (piece, claim) in enumerate(parts):
                if j:
                    text += " "
                put(piece, claim)
        text = text[:start] + text[start].upper() + text[start + 1 :] + "."
    return text, spans


def _instruction(w: Writer, level: str, start_heading: float | None) -> Instruction:
    det = _DETAIL[level]
    used_turns: set[float] = set()
    clauses = _transitions(w, det, used_turns)
    clauses += [
        w.turn_clause(t)
        for t in w.route.turns
        if t.clear
        and t.s not in used_turns
        and abs(math.degrees(t.angle)) >= w.cfg.turn_min_deg
        and w.chance(det.turns)
    ]
    # A landmark passed during a turn into a room would be worded out of order: leave it out.
    busy = [(c.s, c.end) for c in clauses if c.end - c.s > 0.1]
    clauses += [
        m for m in _landmarks(w, det) if not any(a - 0.3 <= m.s <= b + 0.3 for a, b in busy)
    ]
    clauses.sort(key=lambda c: c.s)  # stable: an exit stays before the entry at the same door
    first = _initial_turn(w, start_heading)
    if first is not None and w.chance(det.initial):
        clauses.insert(0, first)
    clauses = _with_distances(w, det, clauses)
    clauses.append(_stop(w, det, clauses))
    text, spans = _sentences(w, clauses)
    claims = []
    for a, b, d in spans:
        xy = w.route.at(d["s"])
        claims.append(
            Claim(
                span=(a, b),
                xy=(float(xy[0]), float(xy[1])),
                vertex=nearest_vertex(w.route.path, xy),
                **d,
            )
        )
    return Instruction(text, tuple(claims), level, start_heading)


def _levels(rng: np.random.Generator, n: int, weights: tuple[float, float, float]) -> list[str]:
    """Blocks of distinct levels (a weighted random order each), so the n instructions of a path
    differ in detail."""
    w = np.asarray(weights, dtype=np.float64)
    live = np.flatnonzero(w > 0)
    out: list[str] = []
    while len(out) < n:
        order = rng.choice(live, size=len(live), replace=False, p=w[live] / w[live].sum())
        out += [LEVELS[int(k)] for k in order]
    return out[:n]


def generate_instructions(
    house: House,
    path: np.ndarray,
    rng: np.random.Generator,
    n: int = 3,
    config: InstructionConfig | None = None,
    start_heading: float | None = None,
) -> list[Instruction]:
    """``n`` different grounded instructions for ``path`` ((N, 2) world xy, metres) in ``house``.

    ``start_heading`` (radians, counter-clockwise from +x), when given, lets an instruction open
    with the turn from it onto the path ("Turn around and ..."). The instructions differ in
    wording and in which details they mention (terse, medium, detailed); each records its
    claims. Deterministic for a given ``rng`` state.

    Example:
        >>> ins = generate_instructions(house, path, np.random.default_rng(0))  # doctest: +SKIP
        >>> [i.level for i in ins]  # doctest: +SKIP
        ['medium', 'terse', 'detailed']
    """
    if not isinstance(n, int) or n < 1:
        raise ValueError(f"generate_instructions: n must be a positive int, got {n!r}")
    config = config or InstructionConfig()
    route: Route = analyse_route(house, path, config)
    w = Writer(house, route, rng, config)
    out: list[Instruction] = []
    seen: set[str] = set()
    for level in _levels(rng, n, config.level_weights):
        for _ in range(MAX_TRIES):
            ins = _instruction(w, level, start_heading)
            if ins.text not in seen:
                break
        seen.add(ins.text)
        out.append(ins)
    return out
